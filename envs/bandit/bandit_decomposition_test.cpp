// The bandit's closed-form variance decomposition: its terms add up to the exact covariance,
// state and cross_time vanish, and each term agrees with the nested Monte Carlo
// (src/stats/nested_mc.h) within 4 standard errors.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "envs/bandit/bandit.h"
#include "stats/nested_mc.h"

namespace pgvar {
namespace {

BanditDef SomeBandit() {
  return BanditDef{.means = {0.0, 0.5, 1.0, -0.3},
                   .stddev = {1.0, 0.5, 2.0, 0.0},
                   .rewards = BanditRewards::kGaussian,
                   .logits = {0.1, 0.0, -0.2, 0.4}};
}

TEST(BanditDecomposition, AddsUpToTheExactCovariance) {
  for (const BanditDef& def : {SomeBandit(), BanditDef{.means = {0.2, 0.9, 0.5},
                                             .stddev = {},
                                             .rewards = BanditRewards::kBernoulli,
                                             .logits = {}}}) {
    const BanditOracle oracle(def);
    for (const ExactBaseline b : {ExactBaseline::kNone, ExactBaseline::kConstant,
                                  ExactBaseline::kValue, ExactBaseline::kOptimal})
      for (const double c : {0.0, 10.0, 100.0}) {
        const EpisodeEstimator e{
            .reward_to_go = false, .baseline = b, .constant = 5.0, .offset = c};
        const auto d = oracle.EpisodeDecomposition(e);
        ASSERT_TRUE(d.has_value());
        const double total = oracle.EpisodeCovariance(e)->trace();
        EXPECT_NEAR(d->Sum(), total, 1e-12 * (1 + total));
        EXPECT_EQ(d->state, 0.0);
        EXPECT_EQ(d->cross_time, 0.0);
        EXPECT_GE(d->action, -1e-12);
        EXPECT_GE(d->trajectory, 0.0);
      }
  }
}

TEST(BanditDecomposition, AgreesWithNestedMonteCarloWithin4StandardErrors) {
  const BanditDef def = SomeBandit();
  const BanditOracle oracle(def);
  const TabularSoftmax policy = BanditPolicy(def);
  const double bstar = oracle.OptimalBaseline(false, 10.0);
  const std::vector<NestedVariant> vs = {
      {.reward_to_go = false, .offset = 0, .constant = 0, .value = false},
      {.reward_to_go = false, .offset = 10, .constant = 0, .value = false},
      {.reward_to_go = false, .offset = 10, .constant = bstar, .value = false}};
  const std::vector<EpisodeEstimator> es = {
      {.reward_to_go = false, .baseline = ExactBaseline::kNone, .constant = 0, .offset = 0},
      {.reward_to_go = false, .baseline = ExactBaseline::kNone, .constant = 0, .offset = 10},
      {.reward_to_go = false, .baseline = ExactBaseline::kOptimal, .constant = 0, .offset = 10}};
  const DecomposeSpec spec{.on = true,
                           .force_nested = true,
                           .outer = 20000,
                           .actions = 4,
                           .continuations = 4,
                           .total_episodes = 20000};
  const auto nested =
      NestedDecompose<BanditEnv>(policy, std::function<BanditEnv()>([&] { return BanditEnv(def); }),
                                 vs, nullptr, spec, {5, 6}, 2);
  for (size_t k = 0; k < es.size(); ++k) {
    const auto exact = *oracle.EpisodeDecomposition(es[k]);
    const auto& n = nested[k];
    SCOPED_TRACE(k);
    EXPECT_EQ(n.conditioning, Conditioning::kState);
    EXPECT_LE(std::abs(n.state - exact.state), 4 * n.state_se);
    EXPECT_LE(std::abs(n.action - exact.action), 4 * n.action_se);
    EXPECT_LE(std::abs(n.trajectory - exact.trajectory), 4 * n.trajectory_se);
    EXPECT_NEAR(n.cross_time, 0.0, 1e-12 * n.outer_total);  // one step: nothing across time
  }
}

}  // namespace
}  // namespace pgvar
