// The optimal state baseline on the study's tables, at the uniform policy and away from it: how
// much of tr Cov each state baseline leaves, exactly (the figures TABULAR_NOTES.md quotes), and the
// ordering the minimiser guarantees.
#include <gtest/gtest.h>

#include <cstdio>

#include "envs/chain/chain_table.h"
#include "envs/tabular/tabular_grids.h"
#include "envs/tabular/tabular_oracle.h"

namespace pgvar {
namespace {

void Compare(const char* name, const TabularDef& def, bool rtg, double c) {
  const TabularOracle o(def);
  auto tr = [&](ExactBaseline b) {
    return o.EpisodeCovariance({.reward_to_go = rtg, .baseline = b, .offset = c}).value().trace();
  };
  const double none = tr(ExactBaseline::kNone), constant = tr(ExactBaseline::kOptimal),
               value = tr(ExactBaseline::kValue);
  const double per_step =
      o.TableCovariance(rtg, c, o.PerStepOptimalBaseline(rtg, c)).value().trace();
  const double best =
      o.TableCovariance(rtg, c, o.OptimalStateBaseline(rtg, c).value()).value().trace();
  std::printf("%-28s %s c=%-5g none %.6g  b* %.6g  value %.6g  per-step %.6g  optimal_state %.6g\n",
              name, rtg ? "rtg " : "full", c, none, constant, value, per_step, best);
  for (double other : {none, constant, value, per_step}) EXPECT_LE(best, other * (1 + 1e-12));
}

TEST(OptimalStateBaseline, OnTheStudysTablesAtTheUniformPolicyAndAwayFromIt) {
  ChainDef chain;
  ChainDef tilted = chain;
  tilted.logits = Eigen::MatrixXd(5, 2);
  tilted.logits << 0.5, -0.5, -0.3, 0.8, 0.2, 0.4, -1.0, 1.0, 0.6, 0.0;
  TabularDef lake = *TabularPreset("FrozenLake-v1");
  TabularDef lake_tilted = lake;
  lake_tilted.logits = Eigen::MatrixXd::Zero(16, 4);
  for (int s = 0; s < 16; ++s)
    lake_tilted.logits(s, 1) = lake_tilted.logits(s, 2) = 1.0;  // down, right
  for (bool rtg : {false, true})
    for (double c : {0.0, 10.0}) {
      Compare("chain5, uniform", ChainTable(chain), rtg, c);
      Compare("chain5, tilted", ChainTable(tilted), rtg, c);
      Compare("FrozenLake-v1, uniform", lake, rtg, c);
      Compare("FrozenLake-v1, down-right", lake_tilted, rtg, c);
    }
}

}  // namespace
}  // namespace pgvar
