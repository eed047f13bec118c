// Stream indices fill 32-bit counter words: a larger one is refused rather than wrapped onto the
// stream of a smaller one.
#include "core/rng.h"

#include <gtest/gtest.h>

#include <boost/random/normal_distribution.hpp>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace pgvar {
namespace {

TEST(Stream, IndicesPastTheCounterAreRefused) {
  const StreamKey key{1, 2};
  const uint64_t limit = Stream::kIndexLimit;
  EXPECT_THROW(Stream(key, Purpose::kTest, limit, 0), std::out_of_range);
  EXPECT_THROW(Stream(key, Purpose::kTest, 0, limit), std::out_of_range);
  EXPECT_THROW(Stream(key, Purpose::kTest, ~uint64_t{0}, 0), std::out_of_range);
  Stream last(key, Purpose::kTest, limit - 1, limit - 1);
  Stream first(key, Purpose::kTest, 0, 0);
  EXPECT_NE(last.Bits(), first.Bits());
}

// What a stream is, independently of how it is computed (the size of its refills, the batched
// first blocks): word w of stream (key, purpose, replicate, episode) is half of Philox4x32-10's
// block w / 2 at counter (w / 2, episode, replicate, purpose), high half first, under the key
// Mix64(Mix64(seed) ^ group). Written out here with Random123 directly, over several refills.
TEST(Stream, IsPhiloxOfItsCounterBlockByBlock) {
  const StreamKey key{3, 0x9e3779b97f4a7c15ULL};
  const uint64_t k = Mix64(Mix64(key.seed) ^ key.group);
  const r123::Philox4x32::key_type philox_key = {
      {static_cast<uint32_t>(k), static_cast<uint32_t>(k >> 32)}};
  Stream rng(key, Purpose::kReference, 5, 1234);
  for (uint32_t block = 0; block < 100; ++block) {
    const r123::Philox4x32::ctr_type ctr = {
        {block, 1234, 5, static_cast<uint32_t>(Purpose::kReference)}};
    const r123::Philox4x32::ctr_type r = r123::Philox4x32()(ctr, philox_key);
    ASSERT_EQ(rng.Bits(), (uint64_t{r.v[0]} << 32) | r.v[1]) << "block " << block;
    ASSERT_EQ(rng.Bits(), (uint64_t{r.v[2]} << 32) | r.v[3]) << "block " << block;
  }
}

// Normal()'s inline fast path is Boost's ziggurat, bit for bit: the same values and the same
// words consumed, over enough draws to visit every layer's rejection path and the tail.
TEST(Stream, NormalIsBoostsZigguratBitForBit) {
  const StreamKey key{3, 4};
  Stream ours(key, Purpose::kTest, 0, 0), boosts(key, Purpose::kTest, 0, 0);
  boost::random::normal_distribution<double> normal;
  int slow = 0;
  for (int k = 0; k < 2000000; ++k) {
    const double a = ours.Normal(), b = normal(boosts);
    ASSERT_EQ(std::memcmp(&a, &b, sizeof a), 0) << "draw " << k << ": " << a << " vs " << b;
    if (std::abs(a) > 3.4426198558966523) ++slow;  // past the first layer: the tail
  }
  EXPECT_GT(slow, 100);                   // the tail was taken (P ~ 5.8e-4 a draw)
  EXPECT_EQ(ours.Bits(), boosts.Bits());  // and both consumed the same words
}

// The batched first blocks are only a faster way to the same streams: every episode of a batch,
// past its first block and into the refills, draws what its stream drawn alone draws.
TEST(EpisodeStreams, GiveTheSameBitsAsStreamsMadeOneByOne) {
  const StreamKey key{11, 12345};
  const uint64_t replicate = 77;
  EpisodeStreams streams(key, Purpose::kBatch, replicate);
  for (const uint64_t first : {uint64_t{0}, uint64_t{8}, uint64_t{1000003}}) {
    const int count = first == 8 ? 3 : EpisodeStreams::kWidth;
    streams.Fill(first, count);
    for (int j = 0; j < count; ++j) {
      Stream batched(streams, j);
      Stream alone(key, Purpose::kBatch, replicate, first + static_cast<uint64_t>(j));
      for (int k = 0; k < 150; ++k)  // the first block and two refills
        ASSERT_EQ(batched.Bits(), alone.Bits()) << "episode " << first + j << ", draw " << k;
    }
  }
  EXPECT_THROW(streams.Fill(Stream::kIndexLimit - 2, 3), std::out_of_range);
  EXPECT_NO_THROW(streams.Fill(Stream::kIndexLimit - 3, 3));
}

}  // namespace
}  // namespace pgvar
