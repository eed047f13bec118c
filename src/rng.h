// Counter-based random streams (Philox4x64-10 from Random123).
//
// Every episode owns its own stream, addressed by what it belongs to: the sweep seed and the
// cell group (the key), and the purpose, replicate and episode (the counter). Nothing depends on
// which thread runs an episode or in what order, so results are bit-identical for any thread
// count, and any single episode can be replayed on its own.
#pragma once

#include <cstdint>
#include <string_view>

#include <Random123/philox.h>
#include <boost/random/normal_distribution.hpp>
#include <Random123/uniform.hpp>

namespace pgvar {

// Why a stream is drawn. Independent purposes never share random numbers.
enum class Purpose : uint64_t {
  kBatch = 0,      // the batch whose gradient estimate is measured
  kFitBatch = 1,   // the independent batch a fitted baseline is trained on
  kReference = 2,  // episodes for a reference (Monte Carlo) truth
  kFiniteDiff = 3, // common random numbers for finite differences
  kTest = 4,       // unit tests and benchmarks that need a stream of their own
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

// One random stream. Not copyable, so a stream cannot be repeated by accident.
class Stream {
 public:
  Stream(StreamKey key, Purpose purpose, uint64_t replicate, uint64_t episode)
      : key_{{key.seed, key.group}}, ctr_{{0, episode, replicate, static_cast<uint64_t>(purpose)}} {}
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;

  // A uniform random bit generator, so that library distributions can draw from a stream.
  using result_type = uint64_t;
  static constexpr result_type min() { return 0; }
  static constexpr result_type max() { return ~result_type{0}; }
  result_type operator()() { return Bits(); }

  // The next 64 random bits.
  uint64_t Bits() {
    if (used_ == 4) Refill();
    return block_[used_++];
  }

  // Uniform in (0, 1]: never 0, so log() of it is finite.
  double Uniform() { return r123::u01<double>(Bits()); }

  // Standard normal, by Boost's ziggurat: one 64-bit draw almost always, and no state kept
  // between calls. (Random123's own Box-Muller was half the cost of a bandit step here: sincos.)
  double Normal() { return boost::random::normal_distribution<double>()(*this); }

 private:
  using Philox = r123::Philox4x64;
  void Refill() {
    block_ = Philox()(ctr_, key_);
    ctr_.v[0]++;
    used_ = 0;
  }

  Philox::key_type key_;
  Philox::ctr_type ctr_;
  Philox::ctr_type block_{};
  int used_ = 4;
};

}  // namespace pgvar
