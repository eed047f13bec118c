#include "model/stream_key.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "config/config.h"
#include "model/env_model.h"

namespace pgvar {
namespace {

using nlohmann::json;

TEST(CanonicalEncoding, WritesEachKindAsDocumented) {
  EXPECT_EQ(CanonicalEncoding(json(nullptr)), "n");
  EXPECT_EQ(CanonicalEncoding(json(true)), "t");
  EXPECT_EQ(CanonicalEncoding(json(false)), "f");
  EXPECT_EQ(CanonicalEncoding(json(0.1)), "d3fb999999999999a");
  EXPECT_EQ(CanonicalEncoding(json(1.0)), "d3ff0000000000000");
  EXPECT_EQ(CanonicalEncoding(json("x|y")), "s3:x|y");
  EXPECT_EQ(CanonicalEncoding(json::array({true, nullptr, "x"})), "a3[tns1:x]");
  EXPECT_EQ(CanonicalEncoding(json::array()), "a0[]");
  EXPECT_EQ(CanonicalEncoding(json::object()), "o0{}");
}

TEST(CanonicalEncoding, OrdersObjectMembersByKey) {
  const json written_b_first = json::parse(R"({"b": 1, "a": 2})");
  EXPECT_EQ(CanonicalEncoding(written_b_first), "o2{s1:ad4000000000000000s1:bd3ff0000000000000}");
  EXPECT_EQ(CanonicalEncoding(written_b_first),
            CanonicalEncoding(json::parse(R"({"a": 2.0, "b": 1.0})")));
}

TEST(CanonicalEncoding, IsOneKeyPerNumericValue) {
  // 20 and 20.0, -0 and +0 are one value; how a JSON library prints them does not enter the key.
  EXPECT_EQ(CanonicalEncoding(json(20)), CanonicalEncoding(json(20.0)));
  EXPECT_EQ(CanonicalEncoding(json(20u)), CanonicalEncoding(json(20.0)));
  EXPECT_EQ(CanonicalEncoding(json(-0.0)), "d0000000000000000");
  EXPECT_EQ(CanonicalEncoding(json(-3)), "dc008000000000000");
  // Values that differ in the last bit differ in the key, although both print with 17 digits.
  EXPECT_NE(CanonicalEncoding(json(0.1)), CanonicalEncoding(json(std::nextafter(0.1, 1.0))));
  // Integers past 2^53 have no exact double: they keep their digits.
  EXPECT_EQ(CanonicalEncoding(json(int64_t{9007199254740993})), "i9007199254740993");
  EXPECT_EQ(CanonicalEncoding(json(uint64_t{18446744073709551615u})), "i18446744073709551615");
  EXPECT_EQ(CanonicalEncoding(json(int64_t{9007199254740992})),
            CanonicalEncoding(json(9007199254740992.0)));
}

TEST(CanonicalEncoding, CannotBeFooledByStringsThatLookLikeStructure) {
  // Lengths prefix strings and counts prefix containers, so no two values share an encoding.
  EXPECT_NE(CanonicalEncoding(json::array({"a", "b"})), CanonicalEncoding(json::array({"ab"})));
  EXPECT_NE(CanonicalEncoding(json::array({json::array(), "x"})),
            CanonicalEncoding(json::array({json::array({"x"})})));
}

TEST(CanonicalEncoding, RefusesBinaryValues) {
  EXPECT_THROW(CanonicalEncoding(json::binary({1, 2, 3})), std::invalid_argument);
}

// The group keys of the default study's envs at N = 8, pinned (labels that differ only in the
// estimator axes share the env's parameters, so they share keys): if one of these changes, every
// number a sweep of that env draws changes with it, so it must change on purpose (and
// kStreamVersion too).
TEST(EnvStreamHash, IsPinnedForTheDefaultStudy) {
  const std::map<std::string, std::string> expected = {
      {"bandit10", "46eb7414f392f1f5"},
      {"cartpole", "71ec9fa78e668269"},
      {"cartpole-disc", "71ec9fa78e668269"},
      {"cartpole-gae", "71ec9fa78e668269"},
      {"chain5", "ad13fbf223cc3061"},
      {"chain5-aa", "ad13fbf223cc3061"},
      {"chain5-disc", "ad13fbf223cc3061"},
      {"chain5-gae", "ad13fbf223cc3061"},
      {"di", "53f55c53bed736e2"},
      {"di-H10", "52c7a93bd813df65"},
      {"di-H40", "e5b2e52b276e5203"},
      {"di-H5", "c4245f4879a357fc"},
      {"chain5-mlp", "0fa223971bada7d0"},
      {"chain5-mlp-twin", "dbbf5c4460c115d4"},
      {"frozenlake4x4", "3e51e724b100a7b2"},
  };
  const SweepConfig config = ParseConfig(ParseJsonText(DefaultSweepConfig(), "default config"));
  std::map<std::string, std::string> keys;
  for (const auto& env : config.envs)
    keys[env->Label()] =
        fmt::format("{:016x}", EnvStreamHash("group|N=8", env->Name(), env->Params()));
  EXPECT_EQ(keys, expected);
}

TEST(EnvStreamHash, SeparatesPurposesAndEnvs) {
  const json params = {{"arms", 3}};
  EXPECT_NE(EnvStreamHash("group|N=8", "bandit", params),
            EnvStreamHash("group|N=16", "bandit", params));
  EXPECT_NE(EnvStreamHash("group|N=8", "bandit", params),
            EnvStreamHash("group|N=8", "chain", params));
  EXPECT_NE(EnvStreamHash("train", "bandit", params),
            EnvStreamHash("train", "bandit", json{{"arms", 4}}));
}

}  // namespace
}  // namespace pgvar
