// Env snapshot/restore (bit-identical replay after Restore) and the nested Monte Carlo
// decomposition on the envs with no exact decomposition: on the cart-pole the four terms must add
// up to an independently measured total, on the lqr to the oracle's exact total, within 4
// standard errors; the result does not depend on the thread count. Fixed seeds.
#include "stats/nested_mc.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <functional>
#include <vector>

#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/linear_policy.h"
#include "envs/lqr/lqr_groups.h"
#include "model/env_model.h"
#include "stats/stats.h"

namespace pgvar {
namespace {

// A stochastic policy that mostly balances (cartpole_test.cpp's golden policy).
LinearSoftmaxPolicy Balancing() {
  LinearSoftmaxPolicy::Weights w = LinearSoftmaxPolicy::Weights::Zero();
  w.row(1) << 0.5, 1.0, 15.0, 8.0, 0.0;
  return LinearSoftmaxPolicy(w);
}

template <class Obs>
bool SameBits(const Obs& a, const Obs& b) {
  return std::memcmp(&a, &b, sizeof(Obs)) == 0;
}

// Runs `steps` steps from a snapshot taken after `before` steps, twice: once straight on, once
// after Restore into an env that has meanwhile run other episodes. Same bits both times.
template <class E, class P>
void ExpectRestoreReplays(E env, E other, const P& policy, int before, int steps) {
  Stream rng({3, 4}, Purpose::kTest, 0, 0);
  auto obs = env.Reset(rng);
  for (int t = 0; t < before; ++t) obs = env.Step(policy.Sample(obs, rng), rng).obs;
  const auto saved = env.Snapshot();
  const auto start = obs;
  std::vector<decltype(obs)> first, second;
  {
    Stream s({3, 4}, Purpose::kTest, 0, 1);
    auto o = start;
    for (int t = 0; t < steps; ++t) first.push_back(o = env.Step(policy.Sample(o, s), s).obs);
  }
  Stream junk({3, 4}, Purpose::kTest, 0, 2);
  auto j = other.Reset(junk);
  for (int t = 0; t < 7; ++t) j = other.Step(policy.Sample(j, junk), junk).obs;
  other.Restore(saved);
  Stream s({3, 4}, Purpose::kTest, 0, 1);
  auto o = start;
  for (int t = 0; t < steps; ++t) second.push_back(o = other.Step(policy.Sample(o, s), s).obs);
  ASSERT_EQ(first.size(), second.size());
  for (size_t t = 0; t < first.size(); ++t)
    EXPECT_TRUE(SameBits(first[t], second[t])) << "step " << t;
}

TEST(Snapshot, Box2DCartpoleReplaysBitForBit) {
  ExpectRestoreReplays(Cartpole{}, Cartpole{}, Balancing(), 12, 60);
  // SetState(State()) alone is not a restore: the pole's centre is recomputed from the angle.
  Cartpole a, b;
  Stream rng({3, 4}, Purpose::kTest, 0, 0);
  auto o = a.Reset(rng);
  for (int t = 0; t < 12; ++t) o = a.Step(Balancing().Sample(o, rng), rng).obs;
  b.Restore(a.Snapshot());
  const auto sa = a.Snapshot(), sb = b.Snapshot();
  EXPECT_EQ(std::memcmp(&sa, &sb, sizeof sa), 0);
}

TEST(Snapshot, AnalyticCartpoleAndLqrReplayBitForBit) {
  ExpectRestoreReplays(CartpoleAnalytic{}, CartpoleAnalytic{}, Balancing(), 12, 60);
  LqrDef d;
  d.A = (Eigen::MatrixXd(2, 2) << 1, 0.1, 0, 1).finished();
  d.B = (Eigen::MatrixXd(2, 1) << 0, 0.1).finished();
  d.Q = Eigen::MatrixXd::Identity(2, 2);
  d.R = Eigen::MatrixXd::Identity(1, 1);
  d.W = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  d.x0_cov = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  d.K = (Eigen::MatrixXd(1, 2) << 0.8, 1.2).finished();
  d.horizon = 40;
  d = WithLqrDefaults(d);
  const Lqr21Policy policy(2, 1, (Eigen::VectorXd(3) << 0.8, 1.2, -1.0).finished());
  ExpectRestoreReplays(Lqr21Env(d), Lqr21Env(d), policy, 5, 20);
}

std::unique_ptr<EnvModel> Model(const char* json) {
  return MakeEnv(nlohmann::json::parse(json), "envs[0]");
}

// tr Cov(g) of one episode from `episodes` plain episodes (the sweep's own rollout, on streams of
// its own), with its standard error.
std::pair<double, double> PlainTotal(const EnvModel& env, const Variant& v, int64_t episodes) {
  GroupPlan plan;
  plan.key = {99, 1234};
  plan.batch_size = 1;
  plan.replicates = episodes;
  plan.threads = 2;
  plan.variants = {v};
  plan.optimal_b = {0.0};
  plan.truths = {Eigen::VectorXd::Zero(env.NumParams())};
  plan.needs = NeedsOf(plan.variants);
  const GroupResult r = env.Run(plan);
  const double total = r.variants[0].all.TotalVariance();
  return {total, TotalVarianceCI(total, r.variants[0].block_totals)->se};
}

TEST(NestedDecomposition, CartpoleTermsAddUpToTheMeasuredTotal) {
  const auto env = Model(R"({"name": "cartpole", "label": "cp", "policy": "softmax"})");
  const std::vector<NestedVariant> vs = {
      {.reward_to_go = false, .offset = 0, .constant = 0, .value = false},
      {.reward_to_go = true, .offset = 0, .constant = 0, .value = false},
      {.reward_to_go = true, .offset = 10, .constant = 0, .value = false}};
  const DecomposeSpec spec{
      .on = true, .force_nested = true, .outer = 300, .actions = 3, .continuations = 3};
  const auto ds = env->NestedDecomposition(vs, spec, {7, 8}, 2);
  const auto one_thread = env->NestedDecomposition(vs, spec, {7, 8}, 1);
  for (size_t k = 0; k < vs.size(); ++k) {
    const auto& d = ds[k];
    SCOPED_TRACE(k);
    EXPECT_EQ(d.conditioning, Conditioning::kState);
    const auto [total, se] = PlainTotal(*env,
                                        {.baseline = {BaselineKind::kNone},
                                         .reward_to_go = vs[k].reward_to_go,
                                         .offset = vs[k].offset},
                                        4000);
    EXPECT_LE(std::abs(d.Sum() - total), 4 * std::hypot(d.sum_se, se))
        << d.Sum() << " vs " << total;
    EXPECT_LE(std::abs(d.outer_total - total), 4 * std::hypot(d.outer_total_se, se));
    EXPECT_GT(d.trajectory, 0);  // the continuations differ (the reset is random, the physics not)
    EXPECT_GT(d.env_steps, 100 * spec.outer);
    // The same bits on one thread.
    EXPECT_EQ(d.state, one_thread[k].state);
    EXPECT_EQ(d.action, one_thread[k].action);
    EXPECT_EQ(d.trajectory, one_thread[k].trajectory);
    EXPECT_EQ(d.cross_time, one_thread[k].cross_time);
  }
}

constexpr const char* kDoubleIntegrator = R"({"name": "lqr", "label": "di", "horizon": 10,
  "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]], "Q": [[1, 0], [0, 0.1]], "R": [[0.01]],
  "W": [[1e-3, 0], [0, 1e-3]], "x0_mean": [1, 0], "x0_cov": [[0.1, 0], [0, 0.1]],
  "K": [[0.8, 1.2]], "log_std": -1})";

TEST(NestedDecomposition, LqrTermsAddUpToTheExactTotalAndAgreeWithALargerRun) {
  const auto env = Model(kDoubleIntegrator);
  std::vector<NestedVariant> vs;
  std::vector<EpisodeEstimator> es;
  for (const bool rtg : {false, true})
    for (const bool value : {false, true}) {
      vs.push_back({.reward_to_go = rtg, .offset = 10, .constant = 0, .value = value});
      es.push_back({.reward_to_go = rtg,
                    .baseline = value ? ExactBaseline::kValue : ExactBaseline::kNone,
                    .constant = 0,
                    .offset = 10});
    }
  const DecomposeSpec small{
      .on = true, .force_nested = true, .outer = 500, .actions = 3, .continuations = 3};
  DecomposeSpec large = small;
  large.outer = 2000;
  const auto a = env->NestedDecomposition(vs, small, {7, 8}, 2);
  const auto b = env->NestedDecomposition(vs, large, {7, 9}, 2);
  for (size_t k = 0; k < vs.size(); ++k) {
    SCOPED_TRACE(k);
    const double exact = env->Oracle()->EpisodeCovariance(es[k])->trace();
    EXPECT_LE(std::abs(a[k].Sum() - exact), 4 * a[k].sum_se) << a[k].Sum() << " vs " << exact;
    EXPECT_LE(std::abs(b[k].Sum() - exact), 4 * b[k].sum_se) << b[k].Sum() << " vs " << exact;
    EXPECT_LE(std::abs(a[k].state - b[k].state), 4 * std::hypot(a[k].state_se, b[k].state_se));
    EXPECT_LE(std::abs(a[k].action - b[k].action), 4 * std::hypot(a[k].action_se, b[k].action_se));
    EXPECT_LE(std::abs(a[k].trajectory - b[k].trajectory),
              4 * std::hypot(a[k].trajectory_se, b[k].trajectory_se));
    EXPECT_LE(std::abs(a[k].cross_time - b[k].cross_time),
              4 * std::hypot(a[k].cross_time_se, b[k].cross_time_se));
    EXPECT_EQ(a[k].conditioning,
              vs[k].reward_to_go ? Conditioning::kState : Conditioning::kHistory);
  }
}

}  // namespace
}  // namespace pgvar
