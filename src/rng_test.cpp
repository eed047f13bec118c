// Stream indices fill 32-bit counter words: a larger one is refused rather than wrapped onto the
// stream of a smaller one.
#include "rng.h"

#include <cmath>
#include <cstring>
#include <stdexcept>

#include <boost/random/normal_distribution.hpp>

#include <gtest/gtest.h>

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
  EXPECT_GT(slow, 100);  // the tail was taken (P ~ 5.8e-4 a draw)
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
      for (int k = 0; k < 40; ++k)
        ASSERT_EQ(batched.Bits(), alone.Bits()) << "episode " << first + j << ", draw " << k;
    }
  }
  EXPECT_THROW(streams.Fill(Stream::kIndexLimit - 2, 3), std::out_of_range);
  EXPECT_NO_THROW(streams.Fill(Stream::kIndexLimit - 3, 3));
}

}  // namespace
}  // namespace pgvar
