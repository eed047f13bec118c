// Counter-based random streams (Philox4x32-10 from Random123).
//
// Every episode owns its own stream, addressed by what it belongs to: the sweep seed and the
// cell group (the key), and the purpose, replicate and episode (the counter). Nothing depends on
// which thread runs an episode or in what order, so results are bit-identical for any thread
// count, and any single episode can be replayed on its own.
#pragma once

#include <Random123/philox.h>

#include <Random123/uniform.hpp>
#include <boost/random/normal_distribution.hpp>
#include <cstdint>
#include <string_view>

#include "core/philox_lanes.h"

namespace pgvar {

// Why a stream is drawn. Independent purposes never share random numbers.
enum class Purpose : uint64_t {
  kBatch = 0,       // the batch whose gradient estimate is measured
  kFitBatch = 1,    // the independent batch a fitted baseline is trained on
  kReference = 2,   // episodes for a reference (Monte Carlo) truth
  kFiniteDiff = 3,  // common random numbers for finite differences
  kTest = 4,        // unit tests and benchmarks that need a stream of their own
  kTrain = 5,       // the batches `pgvar train` follows its gradient estimate on
  kEvaluation = 6,  // Monte Carlo evaluation of J along a training run (never a training sample)
  kDecompose = 7,   // the nested Monte Carlo of the variance decomposition (src/stats/nested_mc.h)
  kPolicyInit = 8,  // a network policy's initial weights (src/policy/mlp_config.cpp)
};

struct StreamKey {
  uint64_t seed = 0;
  uint64_t group = 0;  // hash of what the trajectories depend on (env spec, batch size)
};

// 64-bit FNV-1a, used to turn a canonical description into a stream key.
constexpr uint64_t Hash64(std::string_view text, uint64_t h = 0xcbf29ce484222325ULL) {
  for (unsigned char c : text) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

// Names the random numbers a Stream draws; anything cached from streams records it. It names the
// words (which counter each comes from), not how they are computed: the first version refilled 8
// blocks at a time, and its name stayed when refills grew, since the words did not change
// (rng_test, Stream.IsPhiloxOfItsCounterBlockByBlock). The third part names how env streams are
// keyed: by a canonical encoding of the env's parameters (model/stream_key.h), where they were
// keyed by the JSON library's printing of them.
inline constexpr const char* kStreamVersion =
    "philox4x32-10, 8-block refills, canonical parameter keys";

// splitmix64's finaliser: a bijective mix of 64 bits.
constexpr uint64_t Mix64(uint64_t x) {
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// Throws std::out_of_range for a stream index past the 32-bit counter (Stream's constructor).
[[noreturn, gnu::cold, gnu::noinline]] void ThrowIndexOutOfRange(uint64_t replicate,
                                                                 uint64_t episode);

class EpisodeStreams;

// One random stream. Not copyable, so a stream cannot be repeated by accident.
//
// Philox4x32-10: the key is a 64-bit mix of (seed, group); the 128-bit counter is (block,
// episode, replicate, purpose). Its 32-bit multiplies vectorise, so after a first single block
// (enough for a one-step episode) the stream refills 32 blocks at a time (philox_lanes.h).
// Episode and replicate are 32-bit counter words: a larger index throws std::out_of_range
// rather than wrap onto the stream of a smaller one (the config keeps below kIndexLimit).
class Stream {
 public:
  static constexpr uint64_t kIndexLimit = uint64_t{1} << 32;  // episode, replicate < this

  Stream(StreamKey key, Purpose purpose, uint64_t replicate, uint64_t episode) {
    // The throw is out of line: a stream is made per episode in the hot loop, and an inlined
    // string-building throw there cost the bandit 60% of its speed (code size and inlining).
    if (replicate >= kIndexLimit || episode >= kIndexLimit) [[unlikely]]
      ThrowIndexOutOfRange(replicate, episode);
    key_ = KeyOf(key);
    ctr_ = {{0, static_cast<uint32_t>(episode), static_cast<uint32_t>(replicate),
             static_cast<uint32_t>(purpose)}};
  }
  // Episode `first + j` of `batch` (EpisodeStreams::Fill(first, count), j < count): the same
  // stream as the constructor above gives, with its first block already computed.
  inline Stream(const EpisodeStreams& batch, int j);
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;

  // A uniform random bit generator, so that library distributions can draw from a stream.
  using result_type = uint64_t;
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return ~result_type{0}; }
  result_type operator()() { return Bits(); }

  // The next 64 random bits.
  uint64_t Bits() {
    const uint64_t bits = Peek();
    ++used_;
    return bits;
  }

  // Uniform in (0, 1]: never 0, so log() of it is finite.
  double Uniform() { return r123::u01<double>(Bits()); }

  // Standard normal, by Boost's ziggurat: one 64-bit draw almost always, and no state kept
  // between calls. (Random123's own Box-Muller was half the cost of a bandit step here: sincos.)
  // Boost's draw ends at its first word ~99% of the time, in the ziggurat's layer test; that case
  // is done here, inline, on a word only peeked at, and any other goes to Boost from that same
  // word. The result is Boost's, bit for bit (rng_test), without a call per normal: out of line,
  // Boost's operator() was half of the bandit's random-number floor.
  double Normal() {
    const uint64_t u = Peek();
    // Boost's generate_int_float_pair<double, 8> of one 64-bit word: the low 8 bits pick the
    // layer and the sign, the next 56 (bit 11 cleared) make the uniform.
    const int bucket = static_cast<int>(u & 0xff);
    const double r = static_cast<double>((u & ~(uint64_t{1} << 11)) >> 8) * 0x1p-56;
    const double* layer_x = boost::random::detail::normal_table<double>::table_x;
    const int layer = bucket >> 1;
    const double x = r * layer_x[layer];
    if (x < layer_x[layer + 1]) [[likely]] {
      ++used_;
      // As Boost: x * sign, then normal_distribution's sigma * x + mean (which makes -0 +0).
      return 1.0 * (x * static_cast<double>((bucket & 1) * 2 - 1)) + 0.0;
    }
    return NormalSlow();
  }

 private:
  // Boost's whole draw, from the word Normal peeked at: ~3% of normals. Out of line and cold, so
  // that Normal stays small enough to inline and the callers' loops keep their registers.
  [[gnu::noinline, gnu::cold]] double NormalSlow() {
    return boost::random::normal_distribution<double>()(*this);
  }

  // The next 64 bits, not consumed.
  uint64_t Peek() {
    if (used_ == available_) [[unlikely]]
      Refill();
    return words_[used_];
  }

  using Philox = r123::Philox4x32;
  // Blocks per refill after the first: 32, 64 words, so that a chain episode's 40 or an LQR
  // one's 60 come from one refill. Philox's rounds are a chain of latencies, and 32 blocks side by
  // side cost little more than 8: the chain's random numbers (BM_ChainRandomFloor) took 9.8 ns a
  // step with 8-block refills left to the vectoriser, 3.9 with these (philox_lanes.h).
  static constexpr int kBlocks = kPhiloxLanes;

  // Out of line: inlined, its SIMD loop made every caller of Bits (the env steps, the policies'
  // samples) larger, and the bandit's one-block episodes rarely refill (2.7%, Boost's slow path).
  // Measured on an idle machine: BM_BanditRollout 10% faster than inline, the chain's and the lqr's
  // no slower.
  [[gnu::noinline]] void Refill() {
    const int blocks = ctr_.v[0] == 0 ? 1 : kBlocks;
    if (blocks == 1) {
      const Philox::ctr_type r = Philox()(ctr_, key_);
      words_[0] = (uint64_t{r.v[0]} << 32) | r.v[1];
      words_[1] = (uint64_t{r.v[2]} << 32) | r.v[3];
    } else {
      PhiloxLanes(ctr_, 0, key_, words_);
    }
    ctr_.v[0] += static_cast<uint32_t>(blocks);
    available_ = 2 * blocks;
    used_ = 0;
  }

  friend class EpisodeStreams;
  static Philox::key_type KeyOf(StreamKey key) {
    const uint64_t k = Mix64(Mix64(key.seed) ^ key.group);
    return {{static_cast<uint32_t>(k), static_cast<uint32_t>(k >> 32)}};
  }

  Philox::key_type key_;
  Philox::ctr_type ctr_;
  alignas(64) uint64_t words_[2 * kBlocks];  // in the order drawn
  int used_ = 0, available_ = 0;
};

// The first blocks of the streams of kWidth consecutive episodes of one replicate, computed in
// one SIMD loop. A one-step episode (the bandit) draws from its first block only, and computed
// one stream at a time that block was the largest cost of the step; across episodes the counters
// are independent, so kWidth of them cost about as much as one (a bandit episode's random
// numbers, BM_BanditRandomFloor: 11.7 ns with 8 lanes left to the vectoriser, 5.8 with 32 by
// philox_lanes.h). The streams are unchanged: the same bits as Stream(key, purpose, replicate,
// episode).
class EpisodeStreams {
 public:
  static constexpr int kWidth = kPhiloxLanes;

  EpisodeStreams(StreamKey key, Purpose purpose, uint64_t replicate)
      : key_(Stream::KeyOf(key)), replicate_(replicate), purpose_(purpose) {}

  // Computes the first blocks of episodes first .. first + count - 1, count <= kWidth (all
  // kWidth lanes are computed, in one pass of philox_lanes.h; the lanes past count go unused. The
  // counter word of the episode wraps past 2^32 in such a lane, never in one that is used).
  void Fill(uint64_t first, int count) {
    if (replicate_ >= Stream::kIndexLimit || first + count > Stream::kIndexLimit) [[unlikely]]
      ThrowIndexOutOfRange(replicate_, first + count - 1);
    first_ = first;
    const Stream::Philox::ctr_type base = {{0, static_cast<uint32_t>(first),
                                            static_cast<uint32_t>(replicate_),
                                            static_cast<uint32_t>(purpose_)}};
    PhiloxLanes(base, 1, key_, &words_[0][0]);
  }

 private:
  friend class Stream;
  Stream::Philox::key_type key_;
  uint64_t replicate_;
  Purpose purpose_;
  uint64_t first_ = 0;
  alignas(64) uint64_t words_[kWidth][2];  // episode j's first block, in the order drawn
};

inline Stream::Stream(const EpisodeStreams& batch, int j)
    : key_(batch.key_),
      ctr_{{1, static_cast<uint32_t>(batch.first_ + static_cast<uint64_t>(j)),
            static_cast<uint32_t>(batch.replicate_), static_cast<uint32_t>(batch.purpose_)}} {
  words_[0] = batch.words_[j][0];
  words_[1] = batch.words_[j][1];
  available_ = 2;  // the first block: two 64-bit words; the next refill is kBlocks blocks
}

}  // namespace pgvar
