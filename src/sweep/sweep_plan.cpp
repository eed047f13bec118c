#include "sweep/sweep_plan.h"

#include <fmt/format.h>

#include <algorithm>
#include <numeric>

#include "core/group.h"
#include "model/estimator_axes.h"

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
    size_t combinations = 1;
    for (const auto& list : config.AxesOf(e)) combinations *= list.size();
    const size_t per_n = config.reward_offsets.size() * config.BaselinesOf(e).size() *
                         config.RewardToGoOf(e).size() * combinations;
    for (int n : config.batch_sizes) {
      plan.cells += per_n;
      GroupSpec g{.id = fmt::format("{}:{}/N={}", e, env.Label(), n),
                  .env = e,
                  .batch_size = n,
                  .replicates = config.ReplicatesOf(e),
                  .sample_count = config.SampleEstimatesOf(e),
                  .variants = {},
                  .cost = 0};
      for (double c : config.reward_offsets)
        for (const Baseline& b : config.BaselinesOf(e))
          for (bool rtg : config.RewardToGoOf(e))
            for (const Variant& v :
                 ExpandAxes({.baseline = b, .reward_to_go = rtg, .offset = c}, config.AxesOf(e))) {
              const std::string why = WhyImpossible(v, env, n);
              if (!why.empty()) {
                nlohmann::json skip = {{"env", env.Name()},
                                       {"label", env.Label()},
                                       {"batch_size", n},
                                       {"reward_offset", c},
                                       {"baseline", BaselineName(b.kind)},
                                       {"reward_to_go", rtg},
                                       {"reason", why}};
                if (!v.OnSumsPath()) WriteAxisFields(v, env.Discount(), skip);
                plan.skipped.push_back(std::move(skip));
                continue;
              }
              g.variants.push_back(v);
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
