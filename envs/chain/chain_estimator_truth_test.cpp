// truth_of_estimator on the chain (chain_estimator_truth.h) against brute-force enumeration of
// every trajectory of tiny chains (every chosen action and slip at every step), the estimator
// computed on each path from its definition, A_t = sum_k kappa^k delta_{t+k}; and against the
// moment recursion of envs/tabular/tabular_oracle.cpp (grad J, V_t).
#include "envs/chain/chain_estimator_truth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <vector>

#include "core/softmax.h"
#include "envs/chain/chain_oracle.h"

namespace pgvar {
namespace {

struct Step {
  int s, a;
  double r;
};
struct Path {
  double p;
  std::vector<Step> steps;
  int last;  // the state after the last step
};

std::vector<Path> AllPaths(const ChainDef& def) {
  const TabularSoftmax pi(ChainLogits(def));
  std::vector<Path> out;
  std::function<void(Path)> walk = [&](Path path) {
    if (static_cast<int>(path.steps.size()) == def.horizon) {
      out.push_back(path);
      return;
    }
    const int s = path.last;
    for (int a = 0; a < 2; ++a)
      for (int applied = 0; applied < 2; ++applied) {
        const double p = pi.Prob(s, a) * (applied == a ? 1 - def.slip : def.slip);
        if (p == 0) continue;
        const ChainMove m = ChainApply(def, s, applied);
        Path next = path;
        next.p *= p;
        next.steps.push_back({.s = s, .a = a, .r = m.reward});
        next.last = m.next;
        walk(next);
      }
  };
  walk(Path{.p = 1.0, .steps = {}, .last = 0});
  return out;
}

// b(t, s) in from-t units, 0 at t = horizon.
using Table = std::function<double(int, int)>;

// The estimator on one path, from its definition.
Eigen::VectorXd OnPath(const ChainDef& def, const Path& path, double c, double gp, bool textbook,
                       double lambda, const Table& b) {
  const TabularSoftmax pi(ChainLogits(def));
  const int h = def.horizon;
  auto bb = [&](int t, int s) { return t >= h ? 0.0 : b(t, s); };
  std::vector<double> delta(h);
  for (int t = 0; t < h; ++t) {
    const int next = t + 1 < h ? path.steps[t + 1].s : path.last;
    delta[t] = path.steps[t].r + c + gp * bb(t + 1, next) - bb(t, path.steps[t].s);
  }
  Eigen::VectorXd g = Eigen::VectorXd::Zero(2 * def.states);
  for (int t = 0; t < h; ++t) {
    double a = 0;
    for (int k = t; k < h; ++k) a += std::pow(gp * lambda, k - t) * delta[k];
    const double f = textbook ? std::pow(gp, t) : 1.0;
    pi.AddScore(path.steps[t].s, path.steps[t].a, f * a, g);
  }
  return g;
}

ChainDef Tiny(double discount) {
  ChainDef def;
  def.states = 3;
  def.horizon = 4;
  def.slip = 0.2;
  def.step_reward = 0.5;
  def.discount = discount;
  def.logits = (Eigen::MatrixXd(3, 2) << 0.3, -0.2, 0.1, 0.4, -0.5, 0.2).finished();
  return def;
}

TEST(ChainEstimatorTruth, DynamicProgramMatchesEnumeration) {
  for (double discount : {1.0, 0.9}) {
    const ChainDef def = Tiny(discount);
    const ChainOracle oracle(def);
    const std::vector<Path> paths = AllPaths(def);
    ASSERT_EQ(paths.size(), 256u);  // 4 branches a step, 4 steps
    const Eigen::MatrixXd noise =
        (Eigen::MatrixXd(4, 3) << 1.5, -2, 0.7, 3, 0.2, -1, 4, 2.5, 0.1, -0.3, 1.1, 2).finished();
    for (double c : {0.0, 2.5})
      for (int table = 0; table < 3; ++table)
        for (double gp : {discount, 0.8})
          for (bool textbook : {true, false})
            for (double lambda : {0.0, 0.3, 1.0}) {
              // table 0: none; 1: the oracle's exact V_t (env discount); 2: an arbitrary table.
              Eigen::MatrixXd tab = Eigen::MatrixXd::Zero(def.horizon, def.states);
              for (int t = 0; t < def.horizon; ++t)
                for (int s = 0; s < def.states; ++s)
                  tab(t, s) = table == 1   ? oracle.StateValue(t, s, c)
                              : table == 2 ? noise(t, s)
                                           : 0.0;
              Eigen::VectorXd enumerated = Eigen::VectorXd::Zero(2 * def.states);
              for (const Path& p : paths)
                enumerated += p.p * OnPath(def, p, c, gp, textbook, lambda,
                                           [&](int t, int s) { return tab(t, s); });
              const Eigen::VectorXd dp = ChainEstimatorMean(def, {.offset = c,
                                                                  .gamma = gp,
                                                                  .textbook = textbook,
                                                                  .lambda = lambda,
                                                                  .baseline = tab});
              EXPECT_LT((dp - enumerated).norm(), 1e-12 * (1 + enumerated.norm()))
                  << "gamma " << discount << " c " << c << " table " << table << " gamma' " << gp
                  << " textbook " << textbook << " lambda " << lambda;
              // GAE with the exact V and the env's own discount, textbook: unbiased at every
              // lambda.
              if (table == 1 && gp == discount && textbook) {
                EXPECT_LT((dp - oracle.Gradient(c)).norm(), 1e-12 * (1 + dp.norm())) << lambda;
              }
            }
  }
}

TEST(ChainEstimatorTruth, AllActionAndValuesMatchTheOracle) {
  for (double discount : {1.0, 0.9}) {
    const ChainDef def = Tiny(discount);
    const ChainOracle oracle(def);
    const ActionValueTable q = ChainActionValues(def);
    const TabularSoftmax pi(ChainLogits(def));
    Eigen::VectorXd enumerated = Eigen::VectorXd::Zero(2 * def.states);
    for (const Path& p : AllPaths(def))
      for (int t = 0; t < def.horizon; ++t) {
        const int s = p.steps[t].s;
        const double* row = &q.q[(t * q.states + s) * q.actions];
        for (int a = 0; a < 2; ++a) pi.AddScore(s, a, p.p * pi.Prob(s, a) * row[a], enumerated);
      }
    EXPECT_LT((enumerated - oracle.Gradient(0)).norm(), 1e-12);
    EXPECT_LT((ChainAllActionMean(def) - oracle.Gradient(0)).norm(), 1e-12);
    const Eigen::MatrixXd v = ChainValueTable(def, discount, 3.0);
    for (int t = 0; t <= def.horizon; ++t)
      for (int s = 0; s < def.states; ++s)
        EXPECT_NEAR(v(t, s), oracle.StateValue(t, s, 3.0), 1e-12);
  }
}

// The baselines that are random but independent of the scored episode, by enumerating pairs of
// paths: the one-hot fit on one independent episode (N = 1), and the time baseline at N = 2 (the
// other episode's G_t).
TEST(ChainEstimatorTruth, IndependentRandomBaselinesEnterThroughTheirMean) {
  ChainDef def = Tiny(1.0);
  def.states = 2;
  def.horizon = 3;
  def.logits = (Eigen::MatrixXd(2, 2) << 0.3, -0.2, 0.1, 0.4).finished();
  const std::vector<Path> paths = AllPaths(def);
  const double c = 1.5;
  for (double gp : {1.0, 0.7})
    for (double lambda : {0.0, 0.6}) {
      Eigen::VectorXd fitted = Eigen::VectorXd::Zero(4), time = Eigen::VectorXd::Zero(4);
      for (const Path& other : paths) {
        auto rtg = [&](int t, double discount) {
          double g = 0;
          for (int k = def.horizon - 1; k >= t; --k) g = other.steps[k].r + c + discount * g;
          return g;
        };
        const Table fit = [&](int t, int s) {
          return other.steps[t].s == s ? rtg(t, def.discount) : 0.0;
        };
        const Table others = [&](int t, int) { return rtg(t, gp); };
        for (const Path& p : paths) {
          fitted += other.p * p.p * OnPath(def, p, c, gp, true, lambda, fit);
          time += other.p * p.p * OnPath(def, p, c, gp, true, lambda, others);
        }
      }
      Variant v{.baseline = {BaselineKind::kFittedValue},
                .reward_to_go = true,
                .offset = c,
                .gae_lambda = lambda,
                .estimator_discount = gp};
      const auto f = ChainVariantMean(def, v, 1);
      ASSERT_TRUE(f) << f.error();
      EXPECT_LT((*f - fitted).norm(), 1e-12 * (1 + fitted.norm())) << gp << " " << lambda;
      v.baseline = {BaselineKind::kTime};
      const auto m = ChainVariantMean(def, v, 2);
      ASSERT_TRUE(m) << m.error();
      EXPECT_LT((*m - time).norm(), 1e-12 * (1 + time.norm())) << gp << " " << lambda;
    }
}

TEST(ChainEstimatorTruth, SaysWhyItHasNoMean) {
  Variant v{.baseline = {BaselineKind::kValue},
            .reward_to_go = true,
            .offset = 0,
            .normalize_advantages = true};
  const auto normalized = ChainVariantMean(Tiny(1.0), v, 4);
  ASSERT_FALSE(normalized);
  EXPECT_NE(normalized.error().find("normalize_advantages"), std::string::npos);
  v = {.baseline = {BaselineKind::kFittedValueSameBatch}, .reward_to_go = true};
  const auto same_batch = ChainVariantMean(Tiny(1.0), v, 4);
  ASSERT_FALSE(same_batch);
  EXPECT_NE(same_batch.error().find("scored batch"), std::string::npos);
}

}  // namespace
}  // namespace pgvar
