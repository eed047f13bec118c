// Exit status 2 is for bad input only; everything else that goes wrong is an internal error.
#include "cli/exit_status.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "config/json_check.h"

namespace pgvar {
namespace {

struct Ended {
  int status;
  std::string err;
};

Ended RunCapturing(const std::function<int()>& body) {
  ::testing::internal::CaptureStderr();
  const int status = RunReportingErrors(body);
  return {status, ::testing::internal::GetCapturedStderr()};
}

TEST(ExitStatus, BodyStatusPassesThrough) {
  EXPECT_EQ(RunCapturing([] { return 0; }).status, 0);
  EXPECT_EQ(RunCapturing([] { return 1; }).status, 1);
}

TEST(ExitStatus, ConfigErrorIsBadInput) {
  const Ended e = RunCapturing([]() -> int { throw ConfigError("envs[0].states", "too many"); });
  EXPECT_EQ(e.status, kExitBadInput);
  EXPECT_EQ(e.err, "pgvar: error: envs[0].states: too many\n");
}

TEST(ExitStatus, OtherExceptionsAreInternalErrors) {
  for (const auto& thrower : std::vector<std::function<int()>>{
           []() -> int { throw std::logic_error("a broken invariant"); },
           []() -> int { throw std::length_error("ChainOracle::OptimalBaseline: too big"); },
           []() -> int { throw 42; }}) {
    const Ended e = RunCapturing(thrower);
    EXPECT_EQ(e.status, kExitInternalError);
    EXPECT_EQ(e.err.rfind("pgvar: internal error: ", 0), 0u) << e.err;
  }
}

}  // namespace
}  // namespace pgvar
