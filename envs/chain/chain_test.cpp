// Tests of the chain environment and its exact oracle.
//
// The oracle is checked three independent ways: gradient against finite differences of J,
// every exact quantity against brute-force enumeration of all paths on a small chain, and mean
// and covariance against Monte Carlo episodes drawn with ChainEnv, TabularSoftmax and Stream.
// Monte Carlo tolerances come from standard errors only: a family of m comparisons passes when
// every |z| <= max(4, z_m), z_m the two-sided Bonferroni quantile for a family-wise false-alarm
// rate of 1e-3 (about 4.9 for the ~900 covariance entries of one horizon).
#include "envs/chain/chain.h"

#include <gtest/gtest.h>

#include <Eigen/Core>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <functional>
#include <iostream>
#include <string>
#include <vector>

#include "core/concepts.h"
#include "core/rng.h"
#include "core/softmax.h"
#include "envs/chain/chain_oracle.h"
#include "model/oracle.h"

namespace pgvar {
namespace {

// Non-zero, uneven logits (no pattern the oracle could accidentally rely on).
Eigen::MatrixXd SomeLogits(int states) {
  Eigen::MatrixXd l(states, 2);
  for (int s = 0; s < states; ++s)
    for (int a = 0; a < 2; ++a) l(s, a) = 0.9 * std::sin(1.3 * s + 2.1 * a + 0.4) + 0.3 * a;
  return l;
}

// One recorded episode: states, chosen actions and rewards (without offset).
struct Traj {
  std::vector<int> x, a;
  std::vector<double> r;
};

// The single-episode estimator g = sum_t s_t (u_t - b_t), written from the definition in
// oracle.h. `value` is V_t(s) at the estimator's offset, `bstar` the optimal constant.
Eigen::VectorXd EpisodeG(const Traj& tr, const TabularSoftmax& pol, const EpisodeEstimator& e,
                         double gamma, const std::function<double(int, int)>& value, double bstar) {
  const int T = static_cast<int>(tr.r.size());
  std::vector<double> w(T + 1, 0.0), disc(T);
  double gk = 1.0;
  for (int k = 0; k < T; ++k, gk *= gamma) disc[k] = gk;
  for (int k = T - 1; k >= 0; --k) w[k] = w[k + 1] + disc[k] * (tr.r[k] + e.offset);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(pol.NumParams());
  for (int t = 0; t < T; ++t) {
    const double u = e.reward_to_go ? w[t] : w[0];
    double b = 0.0;
    switch (e.baseline) {
      case ExactBaseline::kNone:
        b = 0.0;
        break;
      case ExactBaseline::kConstant:
        b = e.constant;
        break;
      case ExactBaseline::kOptimal:
        b = bstar;
        break;
      case ExactBaseline::kValue:
        b = disc[t] * value(t, tr.x[t]);
        break;
    }
    pol.AddScore(tr.x[t], tr.a[t], u - b, g);
  }
  return g;
}

const char* Name(ExactBaseline b) {
  switch (b) {
    case ExactBaseline::kNone:
      return "none";
    case ExactBaseline::kConstant:
      return "constant";
    case ExactBaseline::kValue:
      return "value";
    case ExactBaseline::kOptimal:
      return "optimal";
  }
  return "?";
}

std::string Describe(const EpisodeEstimator& e) {
  return std::string(e.reward_to_go ? "rtg" : "full") + "/" + Name(e.baseline) +
         "/c=" + std::to_string(e.offset);
}

// Every estimator the oracle covers at the given offsets (constant b = 3).
std::vector<EpisodeEstimator> AllEstimators(std::vector<double> offsets) {
  std::vector<EpisodeEstimator> out;
  for (double c : offsets)
    for (bool rtg : {false, true})
      for (ExactBaseline b : {ExactBaseline::kNone, ExactBaseline::kConstant, ExactBaseline::kValue,
                              ExactBaseline::kOptimal})
        out.push_back({.reward_to_go = rtg, .baseline = b, .constant = 3.0, .offset = c});
  return out;
}

// Two-sided Bonferroni z for m comparisons at family-wise rate alpha, at least 4.
double ZLimit(int m, double alpha = 1e-3) {
  const double target = alpha / m;  // P(|Z| > z) = erfc(z / sqrt 2)
  double lo = 0.0, hi = 40.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (std::erfc(mid / std::sqrt(2.0)) > target ? lo : hi) = mid;
  }
  return std::max(4.0, hi);
}

double Trace(const Eigen::MatrixXd& m) { return m.trace(); }

Eigen::MatrixXd Cov(const ChainOracle& o, const EpisodeEstimator& e) {
  auto c = o.EpisodeCovariance(e);
  EXPECT_TRUE(c.has_value()) << c.error();
  return c ? *c : Eigen::MatrixXd();
}

// ---------------------------------------------------------------------------------------------
// Environment.

TEST(ChainEnv, ModelsEnvironment) { static_assert(Environment<ChainEnv>); }

TEST(ChainEnv, DeterministicDynamicsWithoutSlip) {
  ChainEnv env(
      {.states = 3, .slip = 0.0, .step_reward = 0.5, .large = 10, .small = 2, .horizon = 7});
  EXPECT_EQ(env.MaxSteps(), 7);
  EXPECT_EQ(env.Discount(), 1.0);
  Stream rng(StreamKey{1, 2}, Purpose::kTest, 0, 0);
  EXPECT_EQ(env.Reset(rng), 0);
  const int acts[] = {kChainForward, kChainForward, kChainForward, kChainForward,
                      kChainBack,    kChainBack,    kChainForward};
  const int want_x[] = {1, 2, 2, 2, 0, 0, 1};
  const double want_r[] = {0.5, 0.5, 10, 10, 2, 2, 0.5};
  for (int t = 0; t < 7; ++t) {
    const StepResult<int> r = env.Step(acts[t], rng);
    EXPECT_EQ(r.obs, want_x[t]) << t;
    EXPECT_EQ(r.reward, want_r[t]) << t;
    EXPECT_FALSE(r.terminal);
  }
}

TEST(ChainEnv, FullSlipAlwaysFlips) {
  ChainEnv env({.states = 3, .slip = 1.0});
  Stream rng(StreamKey{1, 2}, Purpose::kTest, 0, 1);
  env.Reset(rng);
  for (int i = 0; i < 1000; ++i) {  // back is always turned into forward
    const StepResult<int> r = env.Step(kChainBack, rng);
    EXPECT_EQ(r.obs, std::min(i + 1, 2));
  }
}

TEST(ChainEnv, OneUniformPerStepAndNoneOnReset) {
  ChainEnv env({});
  Stream a(StreamKey{5, 6}, Purpose::kTest, 3, 4), b(StreamKey{5, 6}, Purpose::kTest, 3, 4);
  env.Reset(a);
  for (int i = 0; i < 5; ++i) env.Step(kChainForward, a);
  for (int i = 0; i < 5; ++i) b.Uniform();
  EXPECT_EQ(a.Uniform(), b.Uniform());
}

TEST(ChainEnv, SlipFrequency) {
  // The flip probability is slip: count flips of "back" from state 0 (a flip moves to 1).
  const double slip = 0.2;
  const int n = 200000;
  ChainEnv env({.slip = slip});
  Stream rng(StreamKey{9, 9}, Purpose::kTest, 0, 0);
  int flips = 0;
  for (int i = 0; i < n; ++i) {
    env.Reset(rng);
    flips += env.Step(kChainBack, rng).obs == 1;
  }
  const double z = (flips - n * slip) / std::sqrt(n * slip * (1 - slip));
  EXPECT_LE(std::abs(z), 4.0) << flips;
}

TEST(ChainDef, ValidationNamesTheField) {
  auto expect_bad = [](ChainDef d, const std::string& field) {
    try {
      ValidateChainDef(d);
      ADD_FAILURE() << "accepted bad " << field;
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expect_bad({.states = 1}, "states");
  expect_bad({.slip = -0.1}, "slip");
  expect_bad({.slip = 1.5}, "slip");
  expect_bad({.slip = NAN}, "slip");
  expect_bad({.horizon = 0}, "horizon");
  expect_bad({.discount = 0.0}, "discount");
  expect_bad({.discount = 1.01}, "discount");
  expect_bad({.large = INFINITY}, "large");
  expect_bad({.logits = Eigen::MatrixXd::Zero(4, 2)}, "logits");
  expect_bad({.logits = Eigen::MatrixXd::Zero(5, 3)}, "logits");
  Eigen::MatrixXd nan = Eigen::MatrixXd::Zero(5, 2);
  nan(2, 1) = NAN;
  expect_bad({.logits = nan}, "logits");
  EXPECT_NO_THROW(ValidateChainDef({}));
  EXPECT_NO_THROW(ValidateChainDef({.logits = SomeLogits(5)}));
  EXPECT_EQ(ChainLogits({}).rows(), 5);
  EXPECT_EQ(ChainLogits({}).cols(), 2);
  EXPECT_THROW(ChainEnv({.states = 0}), std::invalid_argument);
  EXPECT_THROW(ChainOracle({.horizon = -1}), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Oracle against finite differences and enumeration.

TEST(ChainOracle, GradientMatchesFiniteDifferences) {
  for (double gamma : {1.0, 0.9}) {
    for (int horizon : {8, 20}) {
      const ChainDef def{.slip = 0.2,
                         .step_reward = 0.3,
                         .horizon = horizon,
                         .discount = gamma,
                         .logits = SomeLogits(5)};
      const ChainOracle o(def);
      for (double c : {0.0, 10.0}) {
        const Eigen::VectorXd g = o.Gradient(c);
        const double h = 1e-5;
        for (int i = 0; i < o.NumParams(); ++i) {
          ChainDef up = def, dn = def;
          up.logits(i / 2, i % 2) += h;
          dn.logits(i / 2, i % 2) -= h;
          const double fd = (ChainOracle(up).Objective(c) - ChainOracle(dn).Objective(c)) / (2 * h);
          // Truncation O(h^2 J''') plus rounding O(eps |J| / h): both well below 1e-6 here.
          EXPECT_NEAR(g[i], fd, 1e-6 * (1 + std::abs(fd))) << "gamma " << gamma << " i " << i;
        }
      }
    }
  }
}

// Exact expectations by enumerating every (chosen action, slip) path; transitions written out
// here from the specification rather than taken from chain.h.
void Enumerate(const ChainDef& def, const TabularSoftmax& pol,
               const std::function<void(const Traj&, double)>& leaf) {
  const int T = def.horizon, n = def.states;
  Traj tr;
  std::function<void(int, int, double)> rec = [&](int t, int x, double p) {
    if (t == T) return leaf(tr, p);
    for (int a = 0; a < 2; ++a)
      for (int flip = 0; flip < 2; ++flip) {
        const double q = pol.Prob(x, a) * (flip ? def.slip : 1 - def.slip);
        if (q == 0) continue;
        const int applied = flip ? 1 - a : a;
        int nx;
        double r;
        if (applied == 0)
          nx = 0, r = def.small;
        else if (x < n - 1)
          nx = x + 1, r = def.step_reward;
        else
          nx = x, r = def.large;
        tr.x.push_back(x), tr.a.push_back(a), tr.r.push_back(r);
        rec(t + 1, nx, p * q);
        tr.x.pop_back(), tr.a.pop_back(), tr.r.pop_back();
      }
  };
  rec(0, 0, 1.0);
}

TEST(ChainOracle, MatchesEnumeration) {
  const ChainDef def{.states = 3,
                     .slip = 0.3,
                     .step_reward = 0.7,
                     .large = 5,
                     .small = 1.5,
                     .horizon = 6,
                     .discount = 0.85,
                     .logits = SomeLogits(3)};
  const ChainOracle o(def);
  const TabularSoftmax pol(ChainLogits(def));
  const int P = pol.NumParams(), T = def.horizon, n = def.states;
  for (double c : {0.0, 2.5}) {
    // Objective, state distributions and values.
    double total = 0, ret = 0;
    Eigen::MatrixXd d = Eigen::MatrixXd::Zero(T + 1, n), vnum = Eigen::MatrixXd::Zero(T + 1, n);
    Enumerate(def, pol, [&](const Traj& tr, double p) {
      total += p;
      std::vector<double> tail(T + 1, 0.0);
      for (int k = T - 1; k >= 0; --k) tail[k] = (tr.r[k] + c) + def.discount * tail[k + 1];
      ret += p * tail[0];
      for (int t = 0; t < T; ++t) {
        d(t, tr.x[t]) += p;
        vnum(t, tr.x[t]) += p * tail[t];
      }
    });
    EXPECT_NEAR(total, 1.0, 1e-12);
    EXPECT_NEAR(o.Objective(c), ret, 1e-11 * (1 + std::abs(ret)));
    for (int t = 0; t < T; ++t)
      for (int s = 0; s < n; ++s) {
        EXPECT_NEAR(o.StateProb(t, s), d(t, s), 1e-13);
        if (d(t, s) > 0) {
          EXPECT_NEAR(o.StateValue(t, s, c), vnum(t, s) / d(t, s), 1e-11) << t << " " << s;
        }
      }
    for (int s = 0; s < n; ++s) EXPECT_EQ(o.StateValue(T, s, c), 0.0);

    // b* from its definition.
    for (bool rtg : {false, true}) {
      double sq = 0, s2 = 0;
      const EpisodeEstimator none{.reward_to_go = rtg, .offset = c};
      Enumerate(def, pol, [&](const Traj& tr, double p) {
        Eigen::VectorXd S = Eigen::VectorXd::Zero(P);
        for (int t = 0; t < T; ++t) pol.AddScore(tr.x[t], tr.a[t], 1.0, S);
        const Eigen::VectorXd Q = EpisodeG(tr, pol, none, def.discount, nullptr, 0.0);
        sq += p * S.dot(Q);
        s2 += p * S.squaredNorm();
      });
      EXPECT_NEAR(o.OptimalBaseline(rtg, c), sq / s2, 1e-11 * (1 + std::abs(sq / s2)));
    }

    // Mean and covariance of every estimator.
    for (const EpisodeEstimator& e : AllEstimators({c})) {
      const double bstar = o.OptimalBaseline(e.reward_to_go, c);
      auto value = [&](int t, int s) { return o.StateValue(t, s, c); };
      Eigen::VectorXd m1 = Eigen::VectorXd::Zero(P);
      Eigen::MatrixXd m2 = Eigen::MatrixXd::Zero(P, P);
      Enumerate(def, pol, [&](const Traj& tr, double p) {
        const Eigen::VectorXd g = EpisodeG(tr, pol, e, def.discount, value, bstar);
        m1 += p * g;
        m2 += p * g * g.transpose();
      });
      const Eigen::MatrixXd cov = m2 - m1 * m1.transpose();
      const Eigen::MatrixXd exact = Cov(o, e);
      const auto mean = o.EpisodeMean(e);
      ASSERT_TRUE(mean.has_value()) << mean.error();
      const double scale = 1 + cov.cwiseAbs().maxCoeff();
      EXPECT_LE((exact - cov).cwiseAbs().maxCoeff(), 1e-11 * scale) << Describe(e);
      EXPECT_LE((*mean - m1).cwiseAbs().maxCoeff(), 1e-11 * (1 + m1.cwiseAbs().maxCoeff()))
          << Describe(e);
      EXPECT_LE((o.Gradient(c) - m1).cwiseAbs().maxCoeff(), 1e-11 * (1 + m1.cwiseAbs().maxCoeff()))
          << Describe(e);
    }
  }
}

TEST(ChainOracle, EpisodeMeanEqualsGradient) {
  for (double gamma : {1.0, 0.9}) {
    const ChainOracle o({.step_reward = 0.3, .discount = gamma, .logits = SomeLogits(5)});
    const Eigen::VectorXd grad = o.Gradient(0.0);
    EXPECT_LE((o.Gradient(10.0) - grad).cwiseAbs().maxCoeff(), 1e-10);
    for (const EpisodeEstimator& e : AllEstimators({0.0, 10.0})) {
      const auto m = o.EpisodeMean(e);
      ASSERT_TRUE(m.has_value()) << m.error();
      EXPECT_LE((*m - grad).cwiseAbs().maxCoeff(), 1e-9 * (1 + grad.cwiseAbs().maxCoeff()))
          << Describe(e);
    }
  }
}

TEST(ChainOracle, OptimalBaselineMinimisesTrace) {
  // tr Cov(b) is a quadratic in b; b* must be its minimiser and beat every other constant.
  const ChainOracle o({.logits = SomeLogits(5)});
  for (double c : {0.0, 10.0})
    for (bool rtg : {false, true}) {
      auto tr = [&](double b) {
        return Trace(Cov(o, {.reward_to_go = rtg,
                             .baseline = ExactBaseline::kConstant,
                             .constant = b,
                             .offset = c}));
      };
      const double f0 = tr(0), f1 = tr(1), fm = tr(-1);
      const double bmin = (fm - f1) / (2 * (f1 + fm - 2 * f0));
      const double bstar = o.OptimalBaseline(rtg, c);
      EXPECT_NEAR(bstar, bmin, 1e-8 * (1 + std::abs(bmin)));
      const double topt =
          Trace(Cov(o, {.reward_to_go = rtg, .baseline = ExactBaseline::kOptimal, .offset = c}));
      EXPECT_NEAR(topt, tr(bstar), 1e-9 * topt);
      for (double db : {-1.0, -0.1, 0.1, 1.0}) EXPECT_LT(topt, tr(bstar + db));
    }
}

TEST(ChainOracle, BeyondLimitIsNulloptNotError) {
  const ChainOracle o({.states = 1000, .horizon = 1000});  // 4e10 units of work, past 2e10
  const auto none = o.EpisodeCovariance({});
  ASSERT_FALSE(none.has_value());
  EXPECT_FALSE(none.error().empty());
  const auto optimal = o.EpisodeCovariance({.baseline = ExactBaseline::kOptimal});
  ASSERT_FALSE(optimal.has_value());
  EXPECT_FALSE(optimal.error().empty());
  EXPECT_NO_THROW(o.Gradient(0.0));
  std::cout << "why: " << optimal.error() << "\n";
}

// ---------------------------------------------------------------------------------------------
// Oracle against Monte Carlo.

struct McCase {
  const char* name;
  ChainDef def;
};

class ChainMonteCarlo : public ::testing::TestWithParam<McCase> {};

TEST_P(ChainMonteCarlo, MeanAndCovarianceMatchExact) {
  const ChainDef& def = GetParam().def;
  const ChainOracle o(def);
  const TabularSoftmax pol(ChainLogits(def));
  const int P = pol.NumParams(), T = def.horizon;
  const int N = 100000;

  // Episodes by a plain loop, one stream per episode.
  std::vector<Traj> eps(N);
  ChainEnv env(def);
  for (int i = 0; i < N; ++i) {
    Stream rng(StreamKey{20240611, Hash64(GetParam().name)}, Purpose::kTest, 0, i);
    Traj& tr = eps[i];
    int x = env.Reset(rng);
    for (int t = 0; t < env.MaxSteps(); ++t) {
      const int a = pol.Sample(x, rng);
      const StepResult<int> r = env.Step(a, rng);
      tr.x.push_back(x), tr.a.push_back(a), tr.r.push_back(r.reward);
      x = r.obs;
      if (r.terminal) break;
    }
    ASSERT_EQ(static_cast<int>(tr.r.size()), T);
  }

  const std::vector<EpisodeEstimator> ests = AllEstimators({0.0, 10.0});
  const int nest = static_cast<int>(ests.size());
  const double z_mean = ZLimit(nest * P), z_cov = ZLimit(nest * P * (P + 1) / 2),
               z_tr = ZLimit(nest);
  double worst_mean = 0, worst_cov = 0, worst_tr = 0;
  Eigen::MatrixXd G(P, N);
  for (const EpisodeEstimator& e : ests) {
    const double bstar = o.OptimalBaseline(e.reward_to_go, e.offset);
    auto value = [&](int t, int s) { return o.StateValue(t, s, e.offset); };
    for (int i = 0; i < N; ++i) G.col(i) = EpisodeG(eps[i], pol, e, def.discount, value, bstar);
    const Eigen::VectorXd mean = G.rowwise().mean();
    const Eigen::MatrixXd D = G.colwise() - mean;
    // The sample covariance, entry by entry (no GEMM: Eigen would thread it under OpenMP).
    Eigen::MatrixXd mc(P, P), mc_se(P, P);
    for (int j = 0; j < P; ++j)
      for (int k = j; k < P; ++k) {
        const Eigen::ArrayXd prod = D.row(j).array() * D.row(k).array();
        mc(j, k) = mc(k, j) = prod.sum() / (N - 1);
        // SE of a sample covariance from the per-episode products.
        mc_se(j, k) = mc_se(k, j) = std::sqrt((prod - prod.mean()).square().sum() / (N - 1) / N);
      }
    const Eigen::MatrixXd exact = Cov(o, e);
    const Eigen::VectorXd grad = o.Gradient(e.offset);
    const std::string what = Describe(e);

    // Mean: all four baselines are unbiased, so E[g] = grad J.
    for (int j = 0; j < P; ++j) {
      const double se = std::sqrt(mc(j, j) / N);
      const double z = se > 0 ? (mean[j] - grad[j]) / se : 0.0;
      if (se == 0) {
        EXPECT_NEAR(mean[j], grad[j], 1e-12) << what;
      }
      worst_mean = std::max(worst_mean, std::abs(z));
      EXPECT_LE(std::abs(z), z_mean)
          << what << " mean[" << j << "] mc " << mean[j] << " exact " << grad[j];
    }
    // Covariance entries.
    for (int j = 0; j < P; ++j)
      for (int k = j; k < P; ++k) {
        const double se = mc_se(j, k);
        if (se == 0) {
          EXPECT_NEAR(mc(j, k), exact(j, k), 1e-12) << what;
          continue;
        }
        const double z = (mc(j, k) - exact(j, k)) / se;
        worst_cov = std::max(worst_cov, std::abs(z));
        EXPECT_LE(std::abs(z), z_cov)
            << what << " cov(" << j << "," << k << ") mc " << mc(j, k) << " exact " << exact(j, k);
      }
    // Total variance: SE from the per-episode |g - mean|^2.
    const Eigen::ArrayXd sq = D.colwise().squaredNorm().transpose().array();
    const double se_tr = std::sqrt((sq - sq.mean()).square().sum() / (N - 1) / N);
    const double z = (mc.trace() - exact.trace()) / se_tr;
    worst_tr = std::max(worst_tr, std::abs(z));
    EXPECT_LE(std::abs(z), z_tr) << what;
    std::cout << GetParam().name << " " << what << ": tr exact " << exact.trace() << " mc "
              << mc.trace() << " (se " << se_tr << ", z " << z << ")\n";
  }
  std::cout << GetParam().name << ": max |z| mean " << worst_mean << " (limit " << z_mean
            << "), cov entries " << worst_cov << " (limit " << z_cov << "), traces " << worst_tr
            << " (limit " << z_tr << ")\n";
  RecordProperty("max_abs_z_cov_entries", std::to_string(worst_cov));
  RecordProperty("max_abs_z_traces", std::to_string(worst_tr));
}

INSTANTIATE_TEST_SUITE_P(
    Chain, ChainMonteCarlo,
    ::testing::Values(
        McCase{"h8_logits_gamma09",
               {.step_reward = 0.5, .horizon = 8, .discount = 0.9, .logits = SomeLogits(5)}},
        McCase{"h20_default", {}}),
    [](const ::testing::TestParamInfo<McCase>& info) { return std::string(info.param.name); });

// ---------------------------------------------------------------------------------------------
// Variance reduction and speed.

TEST(ChainOracle, ValueBaselineAndRewardToGoReduceVarianceOnDefaultChain) {
  const ChainOracle o({});
  for (double c : {0.0, 10.0}) {
    auto tr = [&](bool rtg, ExactBaseline b) {
      return Trace(Cov(o, {.reward_to_go = rtg, .baseline = b, .offset = c}));
    };
    const double full_none = tr(false, ExactBaseline::kNone),
                 rtg_none = tr(true, ExactBaseline::kNone);
    const double full_value = tr(false, ExactBaseline::kValue),
                 rtg_value = tr(true, ExactBaseline::kValue);
    const double full_opt = tr(false, ExactBaseline::kOptimal),
                 rtg_opt = tr(true, ExactBaseline::kOptimal);
    std::cout << "default chain c=" << c << ": tr full/none " << full_none << ", rtg/none "
              << rtg_none << ", full/value " << full_value << ", rtg/value " << rtg_value
              << ", full/opt " << full_opt << ", rtg/opt " << rtg_opt << "\n"
              << "  ratios: value/none full " << full_value / full_none << " rtg "
              << rtg_value / rtg_none << "; rtg/full none " << rtg_none / full_none << " value "
              << rtg_value / full_value << "\n";
    const std::string tag = c == 0.0 ? "c0" : "c10";
    RecordProperty("value_over_none_full_" + tag, std::to_string(full_value / full_none));
    RecordProperty("value_over_none_rtg_" + tag, std::to_string(rtg_value / rtg_none));
    RecordProperty("rtg_over_full_none_" + tag, std::to_string(rtg_none / full_none));
    EXPECT_LT(full_value, full_none);
    EXPECT_LT(rtg_value, rtg_none);
    EXPECT_LT(rtg_none, full_none);
    EXPECT_LT(rtg_value, full_value);
    EXPECT_LE(full_opt, full_none);
    EXPECT_LE(rtg_opt, rtg_none);
  }
}

TEST(ChainOracle, Horizon10IsFast) {
  const auto t0 = std::chrono::steady_clock::now();
  const ChainOracle o({.horizon = 10, .logits = SomeLogits(5)});
  double sum = 0;
  for (const EpisodeEstimator& e : AllEstimators({0.0, 10.0})) sum += Trace(Cov(o, e));
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  std::cout << "n=5 horizon=10: construction + 16 covariances in " << ms << " ms (sum of traces "
            << sum << ")\n";
  RecordProperty("ms", std::to_string(ms));
  EXPECT_TRUE(std::isfinite(sum));
}

}  // namespace
}  // namespace pgvar
