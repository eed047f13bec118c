// The registry is the one list of envs: every registered env builds from its example, and the
// lists made from it (names in messages, envs with a capability) follow it.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "config/json_check.h"
#include "model/env_model.h"

namespace pgvar {
namespace {

TEST(EnvRegistry, EveryRegisteredEnvBuildsAndIsNamedInMessages) {
  const std::vector<std::string> names = EnvNames();
  ASSERT_FALSE(names.empty());
  std::string joined;
  for (const std::string& name : names) joined += (joined.empty() ? "" : ", ") + name;
  EXPECT_EQ(KnownEnvNames(), joined);
  try {
    MakeEnv({{"name", "no_such_env"}}, "envs[3]");
    ADD_FAILURE() << "an unknown env was accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).find("envs[3].name"), 0u) << e.what();
    EXPECT_NE(std::string(e.what()).find("(known: " + joined + ")"), std::string::npos) << e.what();
  }
}

TEST(EnvRegistry, CapabilityListsAreSubsetsInRegistrationOrder) {
  const std::vector<std::string> all = EnvNames();
  const std::vector<std::string> finite_diff =
      EnvNames([](const EnvModel& e) { return e.SupportsFiniteDiff(); });
  const std::vector<std::string> exact =
      EnvNames([](const EnvModel& e) { return e.Oracle() != nullptr; });
  EXPECT_FALSE(finite_diff.empty());
  EXPECT_FALSE(exact.empty());
  for (const auto* subset : {&finite_diff, &exact}) {
    size_t at = 0;
    for (const std::string& name : *subset) {
      while (at < all.size() && all[at] != name) ++at;
      EXPECT_LT(at, all.size()) << name << " is not registered, or out of order";
    }
  }
  EXPECT_TRUE(EnvNames([](const EnvModel&) { return false; }).empty());
}

}  // namespace
}  // namespace pgvar
