#include "sweep_plan.h"

#include <algorithm>
#include <numeric>

#include <fmt/format.h>

#include "group.h"

namespace pgvar {

double SweepPlan::TotalCost() const {
  double c = 0;
  for (const GroupSpec& g : groups) c += g.cost;
  return c;
}

SweepPlan PlanSweep(const SweepConfig& config) {
  SweepPlan plan;
  for (size_t e = 0; e < config.envs.size(); ++e) {
    const EnvModel& env = *config.envs[e];
    const size_t per_n = config.reward_offsets.size() * config.BaselinesOf(e).size() *
                         config.RewardToGoOf(e).size();
    for (int n : config.batch_sizes) {
      plan.cells += per_n;
      GroupSpec g{.id = fmt::format("{}:{}/N={}", e, env.Label(), n), .env = e, .batch_size = n,
                  .replicates = config.ReplicatesOf(e), .sample_count = config.SampleEstimatesOf(e),
                  .variants = {}, .cost = 0};
      for (double c : config.reward_offsets)
        for (const Baseline& b : config.BaselinesOf(e))
          for (bool rtg : config.RewardToGoOf(e)) {
            if (n < MinBatchSize(b.kind)) {
              plan.skipped.push_back(
                  {{"env", env.Name()}, {"label", env.Label()}, {"batch_size", n},
                   {"reward_offset", c}, {"baseline", BaselineName(b.kind)}, {"reward_to_go", rtg},
                   {"reason", fmt::format("{} needs a batch of at least {} episodes",
                                          BaselineName(b.kind), MinBatchSize(b.kind))}});
              continue;
            }
            g.variants.push_back({.baseline = b, .reward_to_go = rtg, .offset = c});
          }
      if (g.variants.empty()) continue;
      // Episodes may end early, so Horizon() bounds the steps; the fitted baseline rolls out a
      // second, independent batch.
      const double batches = NeedsOf(g.variants).fitted ? 2.0 : 1.0;
      g.cost = batches * static_cast<double>(g.replicates) * n * env.Horizon();
      plan.groups.push_back(std::move(g));
    }
  }
  return plan;
}

std::vector<size_t> ShardGroups(const SweepPlan& plan, int index, int count) {
  std::vector<size_t> order(plan.groups.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return plan.groups[a].cost > plan.groups[b].cost; });
  std::vector<double> load(count, 0.0);
  std::vector<size_t> mine;
  for (size_t g : order) {
    const int s = static_cast<int>(std::min_element(load.begin(), load.end()) - load.begin());
    load[s] += plan.groups[g].cost;
    if (s == index) mine.push_back(g);
  }
  std::sort(mine.begin(), mine.end());
  return mine;
}

}  // namespace pgvar
