// The progress a sweep reports: every group once, the work in estimated cost, and an ETA from each
// env's own measured rate that reaches zero with the last group.
#include <gtest/gtest.h>

#include "config/config.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

TEST(SweepProgress, CountsEveryGroupAndEndsWithNothingLeft) {
  const SweepConfig config = ParseConfig(nlohmann::json::parse(R"({"seed": 2, "replicates": 200,
    "batch_sizes": [1, 4, 16], "baselines": ["none", "loo"],
    "envs": [{"name": "bandit", "means": [0, 1]}, {"name": "chain"}]})"));
  std::vector<SweepProgress> seen;
  SweepOptions o;
  o.progress = [&](const SweepProgress& p) { seen.push_back(p); };
  RunSweep(config, o);
  const double total = PlanSweep(config).TotalCost();
  ASSERT_EQ(seen.size(), 6u);
  for (size_t k = 0; k < seen.size(); ++k) {
    EXPECT_EQ(seen[k].groups_done, k + 1);
    EXPECT_EQ(seen[k].groups_total, 6u);
    EXPECT_DOUBLE_EQ(seen[k].cost_total, total);
    ASSERT_TRUE(seen[k].eta_seconds) << k;
    EXPECT_GE(*seen[k].eta_seconds, 0.0);
    if (k > 0) {
      EXPECT_GT(seen[k].cost_done, seen[k - 1].cost_done);
    }
  }
  EXPECT_DOUBLE_EQ(seen.back().cost_done, total);
  EXPECT_EQ(*seen.back().eta_seconds, 0.0);
  // After the bandit's three groups, the chain's are estimated at the bandit's rate; once a chain
  // group has run, at the chain's own: the ETA is then what the chain's rate says is left.
  EXPECT_GT(*seen[2].eta_seconds, 0.0);
}

}  // namespace
}  // namespace pgvar
