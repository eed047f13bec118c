// The best objectives (tabular_optimum.h): the dynamic program against exhaustive search over
// every deterministic time-dependent policy of tiny tables, and the stationary bracket.
#include "envs/tabular/tabular_optimum.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>

#include "envs/tabular/tabular_grids.h"

namespace pgvar {
namespace {

TabularDef Tiny(uint32_t seed, int horizon) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  TabularDef def;
  def.states = 3, def.actions = 2, def.horizon = horizon, def.discount = 0.9;
  std::vector<std::vector<TabularBranch>> lists;
  for (int k = 0; k < 6; ++k) {
    const double p = 0.2 + 0.6 * u(rng);
    lists.push_back({{p, static_cast<int>(rng() % 3), u(rng), u(rng) < 0.2},
                     {1 - p, static_cast<int>(rng() % 3), -u(rng), false}});
  }
  SetBranches(def, lists);
  def.initial = Eigen::VectorXd::Constant(3, 1.0 / 3);
  return def;
}

// J of the time-dependent deterministic policy `bits` (bit t * states + s: the action at (t, s)).
double TimeDependentJ(const TabularDef& def, uint32_t bits) {
  std::vector<double> d(def.initial.data(), def.initial.data() + def.states), next(def.states);
  double j = 0, disc = 1;
  for (int t = 0; t < def.horizon; ++t, disc *= def.discount) {
    std::fill(next.begin(), next.end(), 0.0);
    for (int s = 0; s < def.states; ++s) {
      const int a = (bits >> (t * def.states + s)) & 1;
      for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
        const TabularBranch& b = def.branches[k];
        j += disc * d[s] * b.prob * b.reward;
        if (!b.terminated) next[b.next] += d[s] * b.prob;
      }
    }
    d.swap(next);
  }
  return j;
}

TEST(TabularOptimum, DynamicProgramIsTheBestTimeDependentPolicyAndBracketsTheStationary) {
  for (uint32_t seed = 1; seed <= 8; ++seed) {
    const TabularDef def = Tiny(seed, 4);
    double best = -INFINITY;
    for (uint32_t bits = 0; bits < (1u << (def.states * def.horizon)); ++bits)
      best = std::max(best, TimeDependentJ(def, bits));
    EXPECT_NEAR(TimeDependentOptimum(def), best, 1e-12);
    const double stationary = StationaryOptimum(def).value();
    EXPECT_LE(stationary, best + 1e-12);
    EXPECT_LE(StationaryLowerBound(def), stationary + 1e-12);
  }
}

TEST(TabularOptimum, FrozenLakeBracket) {
  for (const char* name : {"FrozenLake-v1", "FrozenLake8x8-v1"}) {
    const TabularDef def = *TabularPreset(name);
    const double upper = TimeDependentOptimum(def), lower = StationaryLowerBound(def);
    std::printf("%s: J* (time-dependent) %.6f, a stationary policy reaches %.6f\n", name, upper,
                lower);
    EXPECT_LE(lower, upper + 1e-12);
    EXPECT_GT(lower, 0.0);
  }
}

}  // namespace
}  // namespace pgvar
