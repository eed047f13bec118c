// Stream indices fill 32-bit counter words: a larger one is refused rather than wrapped onto the
// stream of a smaller one.
#include "rng.h"

#include <stdexcept>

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

}  // namespace
}  // namespace pgvar
