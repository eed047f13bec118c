// The chain's exact variance decomposition against brute-force enumeration of every path of a
// small chain (state and history conditioning, every baseline with a closed form, both
// weightings, an offset, discount < 1), and against the nested Monte Carlo (src/stats/nested_mc.h)
// within 4 of its standard errors.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <functional>
#include <map>
#include <vector>

#include "core/softmax.h"
#include "envs/chain/chain.h"
#include "envs/chain/chain_oracle.h"
#include "model/env_model.h"
#include "stats/nested_mc.h"

namespace pgvar {
namespace {

ChainDef SmallChain() {
  ChainDef d;
  d.states = 3;
  d.horizon = 4;
  d.slip = 0.2;
  d.step_reward = 0.5;
  d.large = 4.0;
  d.small = 1.0;
  d.discount = 0.9;
  d.logits.resize(3, 2);
  d.logits << 0.3, -0.2, 0.0, 0.7, -0.5, 0.4;
  return d;
}

struct Terms {
  double state = 0, action = 0, trajectory = 0, cross_time = 0;
};

// The four terms from their definitions, by enumerating all 4^H (action, applied action) paths.
Terms BruteForce(const ChainDef& def, const ChainOracle& oracle, const EpisodeEstimator& e,
                 Conditioning cond) {
  const TabularSoftmax pol(ChainLogits(def));
  const int H = def.horizon, P = 2 * def.states;
  const double bstar =
      e.baseline == ExactBaseline::kOptimal ? oracle.OptimalBaseline(e.reward_to_go, e.offset) : 0;
  struct Path {
    double p;
    std::vector<int> x, a;
    std::vector<Eigen::VectorXd> g;  // g_t
  };
  std::vector<Path> paths;
  const int count = 1 << (2 * H);
  for (int code = 0; code < count; ++code) {
    Path path{1.0, {}, {}, {}};
    std::vector<double> r;
    int x = 0;
    for (int t = 0; t < H; ++t) {
      const int a = (code >> (2 * t)) & 1, flip = (code >> (2 * t + 1)) & 1;
      path.p *= pol.Prob(x, a) * (flip ? def.slip : 1 - def.slip);
      path.x.push_back(x);
      path.a.push_back(a);
      const ChainMove mv = ChainApply(def, x, flip ? 1 - a : a);
      r.push_back(mv.reward);
      x = mv.next;
    }
    std::vector<double> w(H + 1, 0.0);
    for (int k = H - 1; k >= 0; --k)
      w[k] = w[k + 1] + std::pow(def.discount, k) * (r[k] + e.offset);
    for (int t = 0; t < H; ++t) {
      double b = 0;
      if (e.baseline == ExactBaseline::kConstant) b = e.constant;
      if (e.baseline == ExactBaseline::kOptimal) b = bstar;
      if (e.baseline == ExactBaseline::kValue)
        b = std::pow(def.discount, t) * oracle.StateValue(t, path.x[t], e.offset);
      Eigen::VectorXd g = Eigen::VectorXd::Zero(P);
      pol.AddScore(path.x[t], path.a[t], (e.reward_to_go ? w[t] : w[0]) - b, g);
      path.g.push_back(g);
    }
    paths.push_back(std::move(path));
  }
  Terms out;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(P);
  double second = 0;
  for (const Path& p : paths) {
    Eigen::VectorXd g = Eigen::VectorXd::Zero(P);
    for (const auto& gt : p.g) g += gt;
    mean += p.p * g;
    second += p.p * g.squaredNorm();
  }
  const double total = second - mean.squaredNorm();
  double per_step = 0;
  for (int t = 0; t < H; ++t) {
    // The conditioning key of (path, t): s_t alone, or the whole prefix of choices up to s_t.
    auto key = [&](int code, bool with_action) {
      const long prefix =
          cond == Conditioning::kState ? paths[code].x[t] : (code & ((1 << (2 * t)) - 1));
      return std::pair<long, int>(prefix, with_action ? paths[code].a[t] : -1);
    };
    std::map<std::pair<long, int>, std::pair<double, Eigen::VectorXd>> by_s, by_sa;
    Eigen::VectorXd m = Eigen::VectorXd::Zero(P);
    double g2 = 0;
    for (int code = 0; code < count; ++code) {
      const Path& p = paths[code];
      for (auto* table : {&by_s, &by_sa}) {
        auto& entry = (*table)[key(code, table == &by_sa)];
        if (entry.second.size() == 0) entry.second = Eigen::VectorXd::Zero(P);
        entry.first += p.p;
        entry.second += p.p * p.g[t];
      }
      m += p.p * p.g[t];
      g2 += p.p * p.g[t].squaredNorm();
    }
    double es2 = 0, esa2 = 0;  // E|E[g|s]|^2, E|E[g|s,a]|^2
    for (const auto& [k, v] : by_s)
      if (v.first > 0) es2 += (v.second / v.first).squaredNorm() * v.first;
    for (const auto& [k, v] : by_sa)
      if (v.first > 0) esa2 += (v.second / v.first).squaredNorm() * v.first;
    out.state += es2 - m.squaredNorm();
    out.action += esa2 - es2;
    out.trajectory += g2 - esa2;
    per_step += g2 - m.squaredNorm();
  }
  out.cross_time = total - per_step;
  return out;
}

TEST(ChainDecomposition, MatchesBruteForceEnumeration) {
  const ChainDef def = SmallChain();
  const ChainOracle oracle(def);
  for (const Conditioning cond : {Conditioning::kState, Conditioning::kHistory})
    for (const bool rtg : {false, true})
      for (const ExactBaseline b : {ExactBaseline::kNone, ExactBaseline::kConstant,
                                    ExactBaseline::kValue, ExactBaseline::kOptimal})
        for (const double c : {0.0, 7.0}) {
          const EpisodeEstimator e{
              .reward_to_go = rtg, .baseline = b, .constant = 2.5, .offset = c};
          const Terms want = BruteForce(def, oracle, e, cond);
          const auto got = oracle.Decomposition(e, cond);
          ASSERT_TRUE(got.has_value());
          const double scale = std::abs(want.state) + std::abs(want.action) +
                               std::abs(want.trajectory) + std::abs(want.cross_time);
          const double tol = 1e-10 * scale;
          SCOPED_TRACE(testing::Message() << "cond " << static_cast<int>(cond) << " rtg " << rtg
                                          << " b " << static_cast<int>(b) << " c " << c);
          EXPECT_NEAR(got->state, want.state, tol);
          EXPECT_NEAR(got->action, want.action, tol);
          EXPECT_NEAR(got->trajectory, want.trajectory, tol);
          EXPECT_NEAR(got->cross_time, want.cross_time, tol);
          // The four add up to the oracle's own exact total.
          const double total = oracle.EpisodeCovariance(e)->trace();
          EXPECT_NEAR(got->Sum(), total, 1e-10 * scale);
          EXPECT_EQ(got->method, "exact");
        }
  // For reward-to-go the two conditionings agree (the past does not enter g_t).
  const EpisodeEstimator rtg{.reward_to_go = true, .baseline = ExactBaseline::kNone, .offset = 3.0};
  EXPECT_NEAR(oracle.Decomposition(rtg, Conditioning::kState)->action,
              oracle.Decomposition(rtg, Conditioning::kHistory)->action, 1e-9);
}

TEST(ChainDecomposition, ExactAgreesWithNestedMonteCarloWithin4StandardErrors) {
  ChainDef def;  // the default chain5, a shorter horizon to keep the test fast
  def.horizon = 8;
  def.logits = SmallChain().logits.replicate(2, 1).topRows(5);
  const ChainOracle oracle(def);
  const TabularSoftmax policy(ChainLogits(def));
  std::vector<EpisodeEstimator> es;
  std::vector<NestedVariant> vs;
  for (const bool rtg : {false, true})
    for (const ExactBaseline b : {ExactBaseline::kNone, ExactBaseline::kValue})
      for (const double c : {0.0, 10.0}) {
        es.push_back({.reward_to_go = rtg, .baseline = b, .constant = 0, .offset = c});
        vs.push_back(
            {.reward_to_go = rtg, .offset = c, .constant = 0, .value = b == ExactBaseline::kValue});
      }
  // The value table as the sweep builds it (env_model.h): gamma^t V_t(s) and its offset part.
  ValueTable table;
  table.states = def.states;
  double disc = 1;
  for (int t = 0; t < def.horizon; ++t, disc *= def.discount)
    for (int s = 0; s < def.states; ++s) {
      table.v0.push_back(disc * oracle.StateValue(t, s, 0));
      table.v1.push_back(disc * (oracle.StateValue(t, s, 1) - oracle.StateValue(t, s, 0)));
    }
  const DecomposeSpec spec{
      .on = true, .force_nested = true, .outer = 3000, .actions = 3, .continuations = 3};
  const auto nested =
      NestedDecompose<ChainEnv>(policy, std::function<ChainEnv()>([&] { return ChainEnv(def); }),
                                vs, &table, spec, {11, 22}, 2);
  for (size_t k = 0; k < es.size(); ++k) {
    const auto& n = nested[k];
    const auto exact = oracle.Decomposition(es[k], n.conditioning);
    ASSERT_TRUE(exact.has_value());
    SCOPED_TRACE(testing::Message() << "variant " << k);
    EXPECT_EQ(n.conditioning, es[k].reward_to_go ? Conditioning::kState : Conditioning::kHistory);
    EXPECT_LE(std::abs(n.state - exact->state), 4 * n.state_se)
        << n.state << " vs " << exact->state;
    EXPECT_LE(std::abs(n.action - exact->action), 4 * n.action_se)
        << n.action << " vs " << exact->action;
    EXPECT_LE(std::abs(n.trajectory - exact->trajectory), 4 * n.trajectory_se);
    EXPECT_LE(std::abs(n.cross_time - exact->cross_time), 4 * n.cross_time_se);
    EXPECT_LE(std::abs(n.outer_total - exact->Sum()), 4 * n.outer_total_se);
    EXPECT_GT(n.state_se + n.action_se + n.trajectory_se, 0);
  }
}

TEST(ChainDecomposition, SnapshotRestoresTheState) {
  ChainEnv env(SmallChain());
  Stream rng({1, 2}, Purpose::kTest, 0, 0);
  env.Reset(rng);
  env.Step(kChainForward, rng);
  const auto saved = env.Snapshot();
  std::vector<int> first, second;
  {
    Stream s({1, 2}, Purpose::kTest, 0, 1);
    for (int k = 0; k < 10; ++k) first.push_back(env.Step(k % 2, s).obs);
  }
  env.Restore(saved);
  Stream s({1, 2}, Purpose::kTest, 0, 1);
  for (int k = 0; k < 10; ++k) second.push_back(env.Step(k % 2, s).obs);
  EXPECT_EQ(first, second);
}

}  // namespace
}  // namespace pgvar
