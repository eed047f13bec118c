// The plan stage: stable, unique group ids, the skipped cells, and shards that split the groups
// exactly once each and near-evenly by estimated cost.
#include "sweep/sweep_plan.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <set>

#include "config/config.h"

namespace pgvar {
namespace {

SweepConfig Config() {
  return ParseConfig(nlohmann::json::parse(R"({"seed": 1, "replicates": 100,
    "batch_sizes": [1, 2, 8, 64], "baselines": ["none", "loo"], "reward_to_go": [false, true],
    "envs": [{"name": "bandit", "label": "b", "means": [0, 1]},
             {"name": "chain", "label": "c", "replicates": 300},
             {"name": "bandit", "label": "b2", "means": [0, 1, 2], "baselines": ["loo"]}]})"));
}

TEST(SweepPlan, OneGroupPerEnvAndBatchSizeWithStableIds) {
  const SweepConfig config = Config();
  const SweepPlan plan = PlanSweep(config);
  // b2 has only loo, which needs N >= 2: its N = 1 group is all skipped, so it is not planned.
  ASSERT_EQ(plan.groups.size(), 4u + 4u + 3u);
  EXPECT_EQ(plan.groups[0].id, "0:b/N=1");
  EXPECT_EQ(plan.groups[5].id, "1:c/N=2");
  EXPECT_EQ(plan.groups[8].id, "2:b2/N=2");
  std::set<std::string> ids;
  for (const GroupSpec& g : plan.groups) ids.insert(g.id);
  EXPECT_EQ(ids.size(), plan.groups.size());
  // Skipped: loo at N = 1 for b (x2 weightings) and c (x2) and b2 (x2).
  EXPECT_EQ(plan.skipped.size(), 6u);
  EXPECT_EQ(plan.cells, 4u * 4 + 4u * 4 + 4u * 2);
  EXPECT_EQ(plan.groups[0].variants.size(), 2u);  // none x {full, rtg}
  EXPECT_EQ(plan.groups[1].variants.size(), 4u);
  // The chain's cost counts its replicates, batch size and horizon.
  const GroupSpec& c64 = plan.groups[7];
  EXPECT_EQ(c64.id, "1:c/N=64");
  EXPECT_DOUBLE_EQ(c64.cost, 300.0 * 64 * config.envs[1]->Horizon());
  // The same config plans the same groups.
  const SweepPlan again = PlanSweep(Config());
  for (size_t g = 0; g < plan.groups.size(); ++g) EXPECT_EQ(again.groups[g].id, plan.groups[g].id);
}

TEST(SweepPlan, ShardsCoverEveryGroupOnceAndBalanceCost) {
  const SweepPlan plan = PlanSweep(Config());
  double max_cost = 0;
  for (const GroupSpec& g : plan.groups) max_cost = std::max(max_cost, g.cost);
  for (int count : {1, 2, 3, 5, 20}) {
    std::vector<int> owner(plan.groups.size(), -1);
    std::vector<double> load(count, 0.0);
    for (int s = 0; s < count; ++s) {
      const std::vector<size_t> mine = ShardGroups(plan, s, count);
      EXPECT_TRUE(std::is_sorted(mine.begin(), mine.end()));
      for (size_t g : mine) {
        EXPECT_EQ(owner[g], -1) << "group " << g << " in two shards of " << count;
        owner[g] = s;
        load[s] += plan.groups[g].cost;
      }
    }
    for (size_t g = 0; g < owner.size(); ++g)
      EXPECT_NE(owner[g], -1) << "group " << g << " in no shard";
    // Greedy by cost (longest first): no shard is more than one group's cost above another.
    const auto [lo, hi] = std::minmax_element(load.begin(), load.end());
    if (count <= static_cast<int>(plan.groups.size())) {
      EXPECT_LE(*hi - *lo, max_cost) << count << " shards";
    }
  }
}

}  // namespace
}  // namespace pgvar
