// The tabular oracle against brute-force enumeration of every trajectory of small random tables
// with terminal branches, several actions and a random initial distribution: J, grad J, the
// exact covariance of every estimator, b*, the variance decomposition (both conditionings) and
// the estimator truth (GAE, gamma', all-action).
#include "envs/tabular/tabular_oracle.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <functional>
#include <random>

#include "core/softmax.h"
#include "envs/tabular/tabular_estimator_truth.h"

namespace pgvar {
namespace {

// A random table: `states` states, `actions` actions, 1-3 branches per (s, a), about one branch
// in four terminal, rewards in [-1, 2], random logits and initial distribution.
TabularDef RandomTable(int states, int actions, int horizon, double discount, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  TabularDef def;
  def.states = states, def.actions = actions, def.horizon = horizon, def.discount = discount;
  std::vector<std::vector<TabularBranch>> lists;
  for (int k = 0; k < states * actions; ++k) {
    const int n = 1 + static_cast<int>(rng() % 3);
    std::vector<TabularBranch> list;
    double total = 0;
    for (int j = 0; j < n; ++j) {
      TabularBranch b{.prob = 0.2 + u(rng),
                      .next = static_cast<int>(rng() % states),
                      .reward = -1 + 3 * u(rng),
                      .terminated = u(rng) < 0.25};
      total += b.prob;
      list.push_back(b);
    }
    for (auto& b : list) b.prob /= total;
    lists.push_back(list);
  }
  SetBranches(def, lists);
  def.initial = Eigen::VectorXd::Zero(states);
  def.initial[0] = 0.6, def.initial[states - 1] = 0.4;
  def.logits = Eigen::MatrixXd(states, actions);
  for (int s = 0; s < states; ++s)
    for (int a = 0; a < actions; ++a) def.logits(s, a) = -1 + 2 * u(rng);
  return def;
}

// One trajectory: its probability and, per step, (state, action, reward).
struct Step {
  int s, a;
  double r;
};
struct Path {
  double prob;
  std::vector<Step> steps;
};

std::vector<Path> Enumerate(const TabularDef& def) {
  const TabularSoftmax pi(TabularLogits(def));
  std::vector<Path> out;
  std::function<void(int, double, std::vector<Step>&)> go = [&](int s, double p,
                                                                std::vector<Step>& steps) {
    if (static_cast<int>(steps.size()) == def.horizon) {
      out.push_back({p, steps});
      return;
    }
    for (int a = 0; a < def.actions; ++a)
      for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
        const TabularBranch& b = def.branches[k];
        steps.push_back({s, a, b.reward});
        const double q = p * pi.Prob(s, a) * b.prob;
        if (b.terminated)
          out.push_back({q, steps});
        else
          go(b.next, q, steps);
        steps.pop_back();
      }
  };
  std::vector<Step> steps;
  for (int s = 0; s < def.states; ++s)
    if (def.initial[s] > 0) go(s, def.initial[s], steps);
  return out;
}

// The score of step (s, a), a vector over all parameters.
Eigen::VectorXd Score(const TabularDef& def, const TabularSoftmax& pi, int s, int a) {
  Eigen::VectorXd psi = Eigen::VectorXd::Zero(def.states * def.actions);
  pi.AddScore(s, a, 1.0, psi);
  return psi;
}

// Per-step weights u_t - b_t of a path for an estimator, given the value table V^c.
std::vector<double> Weights(const TabularDef& def, const Path& path, const EpisodeEstimator& e,
                            double b_star, const TabularOracle& oracle) {
  const int n = static_cast<int>(path.steps.size());
  std::vector<double> rho(n), w(n);
  double disc = 1, total = 0;
  for (int t = 0; t < n; ++t, disc *= def.discount)
    total += rho[t] = disc * (path.steps[t].r + e.offset);
  double tail = total, gt = 1;
  for (int t = 0; t < n; ++t, gt *= def.discount) {
    const double u = e.reward_to_go ? tail : total;
    tail -= rho[t];
    double b = 0;
    if (e.baseline == ExactBaseline::kConstant) b = e.constant;
    if (e.baseline == ExactBaseline::kOptimal) b = b_star;
    if (e.baseline == ExactBaseline::kValue)
      b = gt * oracle.StateValue(t, path.steps[t].s, e.offset);
    w[t] = u - b;
  }
  return w;
}

struct Brute {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};

Brute BruteForce(const TabularDef& def, const std::vector<Path>& paths, const EpisodeEstimator& e,
                 const TabularOracle& oracle, double* b_star_out = nullptr) {
  const TabularSoftmax pi(TabularLogits(def));
  const int P = def.states * def.actions;
  double b_star = 0;
  if (e.baseline == ExactBaseline::kOptimal) {  // E[S . Q] / E[|S|^2], Q = sum_t s_t u_t
    EpisodeEstimator plain = e;
    plain.baseline = ExactBaseline::kNone;
    double sq = 0, ss = 0;
    for (const Path& path : paths) {
      const std::vector<double> w = Weights(def, path, plain, 0, oracle);
      Eigen::VectorXd S = Eigen::VectorXd::Zero(P), Q = Eigen::VectorXd::Zero(P);
      for (size_t t = 0; t < path.steps.size(); ++t) {
        const Eigen::VectorXd psi = Score(def, pi, path.steps[t].s, path.steps[t].a);
        S += psi, Q += w[t] * psi;
      }
      sq += path.prob * S.dot(Q), ss += path.prob * S.squaredNorm();
    }
    b_star = sq / ss;
    if (b_star_out) *b_star_out = b_star;
  }
  Eigen::VectorXd m = Eigen::VectorXd::Zero(P);
  Eigen::MatrixXd second = Eigen::MatrixXd::Zero(P, P);
  for (const Path& path : paths) {
    const std::vector<double> w = Weights(def, path, e, b_star, oracle);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(P);
    for (size_t t = 0; t < path.steps.size(); ++t)
      g += w[t] * Score(def, pi, path.steps[t].s, path.steps[t].a);
    m += path.prob * g;
    second += path.prob * g * g.transpose();
  }
  return {m, second - m * m.transpose()};
}

class TabularOracleBrute : public ::testing::TestWithParam<int> {};

TEST_P(TabularOracleBrute, MomentsMatchEnumerationOfEveryTrajectory) {
  const int seed = GetParam();
  const TabularDef def = RandomTable(3, seed % 2 == 0 ? 2 : 3, 4, seed % 3 == 0 ? 1.0 : 0.9, seed);
  const TabularOracle oracle(def);
  const std::vector<Path> paths = Enumerate(def);
  double total = 0;
  for (const Path& p : paths) total += p.prob;
  ASSERT_NEAR(total, 1.0, 1e-12);
  for (double c : {0.0, 3.0}) {
    // J and grad J: E[R] and the plain estimator's mean.
    double j = 0;
    for (const Path& p : paths) {
      double disc = 1;
      for (const Step& s : p.steps) j += p.prob * disc * (s.r + c), disc *= def.discount;
    }
    EXPECT_NEAR(oracle.Objective(c), j, 1e-12);
    const Brute plain = BruteForce(def, paths, {.offset = c}, oracle);
    EXPECT_LT((oracle.Gradient(c) - plain.mean).norm(), 1e-12 * (1 + plain.mean.norm()));
    for (bool rtg : {false, true})
      for (ExactBaseline b : {ExactBaseline::kNone, ExactBaseline::kConstant, ExactBaseline::kValue,
                              ExactBaseline::kOptimal}) {
        const EpisodeEstimator e{.reward_to_go = rtg, .baseline = b, .constant = 1.5, .offset = c};
        double b_star = 0;
        const Brute brute = BruteForce(def, paths, e, oracle, &b_star);
        const Eigen::MatrixXd cov = oracle.EpisodeCovariance(e).value();
        const Eigen::VectorXd mean = oracle.EpisodeMean(e).value();
        SCOPED_TRACE(::testing::Message() << "c=" << c << " rtg=" << rtg << " b=" << int(b));
        EXPECT_LT((cov - brute.cov).norm(), 1e-10 * (1 + brute.cov.norm()));
        EXPECT_LT((mean - brute.mean).norm(), 1e-11 * (1 + brute.mean.norm()));
        if (b == ExactBaseline::kOptimal) {
          EXPECT_NEAR(oracle.OptimalBaseline(rtg, c), b_star, 1e-10 * (1 + std::abs(b_star)));
        }
      }
  }
}

// The decomposition's terms, by their definitions (decomposition.h), on the enumerated paths: g_t
// grouped by (t, s_t) and (t, s_t, a_t), an ended episode's g_t = 0 in a group of its own.
TEST_P(TabularOracleBrute, DecompositionMatchesEnumeration) {
  const int seed = GetParam();
  const TabularDef def = RandomTable(3, 2 + seed % 2, 4, 0.9, seed + 100);
  const TabularOracle oracle(def);
  const TabularSoftmax pi(TabularLogits(def));
  const std::vector<Path> paths = Enumerate(def);
  const int P = def.states * def.actions, A = def.actions;
  for (const EpisodeEstimator& e :
       {EpisodeEstimator{.reward_to_go = false, .offset = 2.0},
        EpisodeEstimator{.reward_to_go = true, .baseline = ExactBaseline::kValue, .offset = 2.0},
        EpisodeEstimator{
            .reward_to_go = false, .baseline = ExactBaseline::kConstant, .constant = 1.0}}) {
    double state = 0, action = 0, trajectory = 0;
    for (int t = 0; t < def.horizon; ++t) {
      // Sums of prob, prob g_t, prob |g_t|^2 per (s, a) group; the ended group has g_t = 0.
      std::vector<double> p(def.states * A, 0.0), g2(def.states * A, 0.0);
      std::vector<Eigen::VectorXd> g1(def.states * A, Eigen::VectorXd::Zero(P));
      for (const Path& path : paths) {
        if (t >= static_cast<int>(path.steps.size())) continue;
        const std::vector<double> w = Weights(def, path, e, 0, oracle);
        const Step& st = path.steps[t];
        const Eigen::VectorXd gt = w[t] * Score(def, pi, st.s, st.a);
        const int k = st.s * A + st.a;
        p[k] += path.prob, g1[k] += path.prob * gt, g2[k] += path.prob * gt.squaredNorm();
      }
      Eigen::VectorXd mean = Eigen::VectorXd::Zero(P);
      for (int k = 0; k < def.states * A; ++k) mean += g1[k];
      for (int s = 0; s < def.states; ++s) {
        double ps = 0;
        Eigen::VectorXd ms = Eigen::VectorXd::Zero(P);
        for (int a = 0; a < A; ++a) ps += p[s * A + a], ms += g1[s * A + a];
        if (ps == 0) continue;
        state += ms.squaredNorm() / ps;  // E|E[g_t | s]|^2 before the mean's square
        for (int a = 0; a < A; ++a) {
          const int k = s * A + a;
          if (p[k] == 0) continue;
          action += g1[k].squaredNorm() / p[k];
          trajectory += g2[k] - g1[k].squaredNorm() / p[k];
        }
        action -= ms.squaredNorm() / ps;
      }
      state -= mean.squaredNorm();
    }
    // The enumeration conditions on (t, s_t, a_t) with the past free: the state conditioning.
    const VarianceDecomposition d = oracle.Decomposition(e, Conditioning::kState).value();
    const double tr = oracle.EpisodeCovariance(e).value().trace();
    EXPECT_NEAR(d.state, state, 1e-10 * (1 + tr));
    EXPECT_NEAR(d.action, action, 1e-10 * (1 + tr));
    EXPECT_NEAR(d.trajectory, trajectory, 1e-10 * (1 + tr));
    EXPECT_NEAR(d.Sum(), tr, 1e-10 * (1 + tr));
    // The history conditioning moves the past's noise from trajectory to action, no more.
    const VarianceDecomposition h = oracle.Decomposition(e, Conditioning::kHistory).value();
    EXPECT_NEAR(h.state, d.state, 1e-12 * (1 + tr));
    EXPECT_NEAR(h.action + h.trajectory, d.action + d.trajectory, 1e-10 * (1 + tr));
    if (e.reward_to_go) {
      EXPECT_NEAR(h.action, d.action, 1e-10 * (1 + tr));
    }
  }
}

// truth_of_estimator: GAE(lambda) with a (t, s) table baseline, gamma' and the common weighting,
// against the same quantity summed over the enumerated paths; all-action against grad J(c).
TEST_P(TabularOracleBrute, EstimatorTruthMatchesEnumeration) {
  const int seed = GetParam();
  const TabularDef def = RandomTable(3, 2 + seed % 2, 4, 0.95, seed + 200);
  const TabularSoftmax pi(TabularLogits(def));
  const std::vector<Path> paths = Enumerate(def);
  const int P = def.states * def.actions;
  std::mt19937 rng(seed);
  Eigen::MatrixXd table(def.horizon, def.states);
  for (int t = 0; t < def.horizon; ++t)
    for (int s = 0; s < def.states; ++s) table(t, s) = std::uniform_real_distribution<>(-2, 2)(rng);
  for (const TabularEstimatorSpec& spec :
       {TabularEstimatorSpec{
            .offset = 1, .gamma = 0.8, .textbook = true, .lambda = 0.5, .baseline = table},
        TabularEstimatorSpec{
            .offset = -2, .gamma = 0.9, .textbook = false, .lambda = 1, .baseline = {}},
        TabularEstimatorSpec{
            .offset = 0, .gamma = 1, .textbook = true, .lambda = 0.3, .baseline = table}}) {
    Eigen::VectorXd brute = Eigen::VectorXd::Zero(P);
    for (const Path& path : paths) {
      const int n = static_cast<int>(path.steps.size());
      auto b = [&](int t) {
        return spec.baseline.size() == 0 || t >= n ? 0.0 : spec.baseline(t, path.steps[t].s);
      };
      for (int t = 0; t < n; ++t) {
        double adv = 0, kk = 1;
        for (int k = t; k < n; ++k, kk *= spec.gamma * spec.lambda)
          adv += kk * (path.steps[k].r + spec.offset + spec.gamma * b(k + 1) - b(k));
        const double f = spec.textbook ? std::pow(spec.gamma, t) : 1.0;
        brute += path.prob * f * adv * Score(def, pi, path.steps[t].s, path.steps[t].a);
      }
    }
    const Eigen::VectorXd exact = TabularEstimatorMean(def, spec);
    EXPECT_LT((exact - brute).norm(), 1e-11 * (1 + brute.norm()));
  }
  const TabularOracle oracle(def);
  for (double c : {0.0, 4.0})
    EXPECT_LT((TabularAllActionMean(def, c) - oracle.Gradient(c)).norm(), 1e-11);
}

// optimal_state: the table beta(t, s) that minimises tr Cov, against least squares over every
// table on the enumerated paths (g = g_0 - sum_t psi_t beta(t, s_t) is linear in the table), and
// no worse than the per-step form, the value baseline or the best constant.
TEST_P(TabularOracleBrute, OptimalStateBaselineMinimisesTheVarianceOverEveryTable) {
  const int seed = GetParam();
  const TabularDef def = RandomTable(3, 2 + seed % 2, 4, 0.9, seed + 300);
  const TabularOracle oracle(def);
  const TabularSoftmax pi(TabularLogits(def));
  const std::vector<Path> paths = Enumerate(def);
  const int P = def.states * def.actions, H = def.horizon, S = def.states, K = H * S;
  for (bool rtg : {false, true})
    for (double c : {0.0, 2.0}) {
      SCOPED_TRACE(::testing::Message() << "rtg=" << rtg << " c=" << c);
      // Normal equations E[Phi^T Phi] beta = E[Phi^T g_0], Phi's column (t, x) = 1{s_t = x} psi_t.
      Eigen::MatrixXd ata = Eigen::MatrixXd::Zero(K, K);
      Eigen::VectorXd atb = Eigen::VectorXd::Zero(K), mean = Eigen::VectorXd::Zero(P);
      double g2 = 0;
      for (const Path& path : paths) {
        const std::vector<double> w =
            Weights(def, path, {.reward_to_go = rtg, .offset = c}, 0, oracle);
        Eigen::VectorXd g0 = Eigen::VectorXd::Zero(P);
        Eigen::MatrixXd phi = Eigen::MatrixXd::Zero(P, K);
        for (size_t t = 0; t < path.steps.size(); ++t) {
          const Eigen::VectorXd psi = Score(def, pi, path.steps[t].s, path.steps[t].a);
          g0 += w[t] * psi;
          phi.col(static_cast<int>(t) * S + path.steps[t].s) = psi;
        }
        ata += path.prob * phi.transpose() * phi;
        atb += path.prob * phi.transpose() * g0;
        mean += path.prob * g0;
        g2 += path.prob * g0.squaredNorm();
      }
      const Eigen::VectorXd best = ata.completeOrthogonalDecomposition().solve(atb);
      const double brute_min = g2 - 2 * best.dot(atb) + best.dot(ata * best) - mean.squaredNorm();
      const Eigen::MatrixXd beta = oracle.OptimalStateBaseline(rtg, c).value();
      for (int t = 0; t < H; ++t)
        for (int x = 0; x < S; ++x)
          if (ata(t * S + x, t * S + x) > 1e-12) {
            EXPECT_NEAR(beta(t, x), best[t * S + x], 1e-9 * (1 + std::abs(best[t * S + x])))
                << "t=" << t << " x=" << x;
          }
      const double exact_min = oracle.TableCovariance(rtg, c, beta).value().trace();
      EXPECT_NEAR(exact_min, brute_min, 1e-10 * (1 + brute_min));
      const double per_step =
          oracle.TableCovariance(rtg, c, oracle.PerStepOptimalBaseline(rtg, c)).value().trace();
      const double value =
          oracle
              .EpisodeCovariance(
                  {.reward_to_go = rtg, .baseline = ExactBaseline::kValue, .offset = c})
              .value()
              .trace();
      const double constant =
          oracle
              .EpisodeCovariance(
                  {.reward_to_go = rtg, .baseline = ExactBaseline::kOptimal, .offset = c})
              .value()
              .trace();
      for (double other : {per_step, value, constant}) EXPECT_LE(exact_min, other * (1 + 1e-12));
    }
}

INSTANTIATE_TEST_SUITE_P(Seeds, TabularOracleBrute, ::testing::Values(1, 2, 3, 4, 5, 6));

// The offset moves the objective by c E[sum_t gamma^t], and with early termination its gradient.
TEST(TabularOracle, OffsetMovesTheObjectiveByTheExpectedDiscountedLength) {
  const TabularDef def = RandomTable(4, 2, 6, 0.9, 7);
  const TabularOracle oracle(def);
  EXPECT_NEAR(oracle.Objective(5.0) - oracle.Objective(0.0), 5.0 * oracle.ExpectedSteps(), 1e-12);
  EXPECT_GT((oracle.Gradient(5.0) - oracle.Gradient(0.0)).norm(), 1e-3);
}

TEST(TabularOracle, RefusesAnInconsistentTable) {
  TabularDef def = RandomTable(3, 2, 4, 1.0, 1);
  def.branches[0].prob += 0.01;
  try {
    TabularOracle oracle(def);
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("sum to 1.01"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace pgvar
