// The bandit's Monte Carlo numbers against its closed forms. Every tolerance is a multiple of a
// standard error measured in the same run; seeds are fixed.
#include "envs/bandit/bandit.h"

#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "model/env_model.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

constexpr double kZ = 4.0;

BanditDef TestDef() {
  BanditDef d;
  d.means = {0.0, 0.5, 1.0, -0.3};
  d.stddev = {1.0, 0.5, 2.0, 1.0};
  d.logits = {0.2, -0.4, 0.1, 0.6};
  return d;
}

std::unique_ptr<EnvModel> TestEnv(const std::string& rewards = "gaussian") {
  nlohmann::json j = {{"name", "bandit"},
                      {"means", {0.0, 0.5, 1.0, -0.3}},
                      {"logits", {0.2, -0.4, 0.1, 0.6}},
                      {"rewards", rewards}};
  if (rewards == "gaussian")
    j["stddev"] = {1.0, 0.5, 2.0, 1.0};
  else
    j["means"] = {0.1, 0.5, 0.9, 0.3};
  return MakeEnv(j, "env");
}

double Exact(const EnvModel& env, BaselineKind kind, double b, double c, int n) {
  const EpisodeEstimator e{false,
                           kind == BaselineKind::kNone       ? ExactBaseline::kNone
                           : kind == BaselineKind::kConstant ? ExactBaseline::kConstant
                                                             : ExactBaseline::kOptimal,
                           b, c};
  return env.Oracle()->EpisodeCovariance(e)->trace() / n;
}

TEST(BanditOracle, GradientMatchesFiniteDifferencesOfJ) {
  const BanditDef def = TestDef();
  const BanditOracle oracle(def);
  const Eigen::VectorXd g = oracle.Gradient(0.0);
  const double eps = 1e-6;
  for (size_t k = 0; k < def.logits.size(); ++k) {
    BanditDef up = def, dn = def;
    up.logits[k] += eps;
    dn.logits[k] -= eps;
    const double fd =
        (BanditOracle(up).Objective(0.0) - BanditOracle(dn).Objective(0.0)) / (2 * eps);
    EXPECT_NEAR(g[k], fd, 1e-8) << k;
  }
}

TEST(BanditOracle, OptimalBaselineMinimisesTheTrace) {
  const BanditOracle oracle(TestDef());
  const double b = oracle.OptimalBaseline(false, 3.0);
  auto trace = [&](double x) {
    return oracle.EpisodeCovariance({false, ExactBaseline::kConstant, x, 3.0})->trace();
  };
  EXPECT_NEAR(oracle.EpisodeCovariance({false, ExactBaseline::kOptimal, 0, 3.0})->trace(), trace(b),
              1e-12);
  EXPECT_LT(trace(b), trace(b + 0.01));
  EXPECT_LT(trace(b), trace(b - 0.01));
}

// Mean and total variance of none, constant and optimal, at several N and offsets.
TEST(BanditMonteCarlo, MeanAndTotalVarianceMatchTheOracle) {
  for (const std::string rewards : {"gaussian", "bernoulli"}) {
    const auto env = TestEnv(rewards);
    for (int n : {1, 4, 16}) {
      std::vector<Variant> variants;
      for (double c : {0.0, 10.0}) {
        variants.push_back({{BaselineKind::kNone}, false, c});
        variants.push_back({{BaselineKind::kConstant, 2.5}, false, c});
        variants.push_back({{BaselineKind::kOptimal}, false, c});
      }
      const auto cells = MeasureGroup(*env, n, 20000, 11, 2, variants);
      for (const CellMeasurement& m : cells) {
        SCOPED_TRACE(rewards + " N=" + std::to_string(n) + " " + BaselineLabel(m.variant.baseline) +
                     " c=" + std::to_string(m.variant.offset));
        EXPECT_LT(m.MaxZ().value(), kZ);
        ASSERT_TRUE(m.exact_total.has_value());
        ASSERT_TRUE(m.ci95.has_value());
        EXPECT_NEAR(
            m.exact_total.value(),
            Exact(*env, m.variant.baseline.kind, m.variant.baseline.value, m.variant.offset, n),
            1e-12);
        EXPECT_LT(std::abs(m.stats.TotalVariance() - *m.exact_total), kZ * m.ci95->se);
      }
    }
  }
}

// Projection of the mean estimate on the true gradient, as a fraction of |grad J|, and its SE.
std::pair<double, double> BiasRatio(const CellMeasurement& m) {
  const Eigen::VectorXd u = m.truth.gradient.normalized();
  const double g = m.truth.gradient.norm();
  const double se = std::sqrt(u.dot(m.stats.Covariance() * u) / m.stats.Count()) / g;
  return {m.stats.Mean().dot(u) / g, se};
}

TEST(BanditMonteCarlo, BatchMeanIsBiasedByNMinusOneOverNAndLooIsNot) {
  const auto env = TestEnv();
  for (int n : {2, 4}) {
    const auto cells = MeasureGroup(
        *env, n, 40000, 5, 2,
        {{{BaselineKind::kBatchMean}, false, 0.0}, {{BaselineKind::kLoo}, false, 0.0}});
    const auto [bm, bm_se] = BiasRatio(cells[0]);
    const auto [loo, loo_se] = BiasRatio(cells[1]);
    RecordProperty("batch_mean_ratio_N" + std::to_string(n), std::to_string(bm));
    std::cout << "N=" << n << " batch_mean ratio " << bm << " +- " << bm_se << " (expected "
              << (n - 1.0) / n << "), loo ratio " << loo << " +- " << loo_se << "\n";
    EXPECT_LT(std::abs(bm - (n - 1.0) / n), kZ * bm_se);
    EXPECT_GT(std::abs(bm - 1.0), kZ * bm_se);  // the bias is detectable
    EXPECT_LT(std::abs(loo - 1.0), kZ * loo_se);
    EXPECT_LT(cells[1].MaxZ().value(), kZ);
  }
}

TEST(BanditMonteCarlo, OffsetInflatesVarianceWithoutABaselineOnly) {
  const auto env = TestEnv();
  std::vector<Variant> variants;
  for (BaselineKind k : {BaselineKind::kNone, BaselineKind::kLoo, BaselineKind::kOptimal})
    for (double c : {0.0, 10.0, 100.0}) variants.push_back({{k}, false, c});
  const auto cells = MeasureGroup(*env, 8, 8000, 3, 2, variants);
  auto total = [&](int i) { return cells[i].stats.TotalVariance(); };
  auto se = [&](int i) { return cells[i].ci95->se; };
  // none: strictly growing, by far more than the noise.
  EXPECT_GT(total(1) - total(0), kZ * std::hypot(se(0), se(1)));
  EXPECT_GT(total(2) - total(1), kZ * std::hypot(se(1), se(2)));
  // loo and optimal: flat.
  for (int base : {3, 6})
    for (int i : {base + 1, base + 2})
      EXPECT_LT(std::abs(total(i) - total(base)), kZ * std::hypot(se(i), se(base)))
          << BaselineLabel(cells[i].variant.baseline) << " c=" << cells[i].variant.offset;
}

TEST(BanditMonteCarlo, ConfidenceIntervalCoversTheExactTotal) {
  // 200 independent sweeps of one cell: the 95% interval should hold the exact total about 95%
  // of the time; the binomial standard error of the coverage is sqrt(.95 * .05 / 200).
  const auto env = TestEnv();
  const int trials = 200;
  int covered = 0;
  for (int s = 0; s < trials; ++s) {
    const auto cells =
        MeasureGroup(*env, 4, 400, 1000 + s, 2, {{{BaselineKind::kNone}, false, 1.0}});
    const CellMeasurement& m = cells[0];
    covered += m.ci95->lo <= *m.exact_total && *m.exact_total <= m.ci95->hi;
  }
  const double coverage = covered / double(trials);
  RecordProperty("coverage", std::to_string(coverage));
  std::cout << "95% CI coverage over " << trials << " runs: " << coverage << "\n";
  EXPECT_GT(coverage, 0.95 - kZ * std::sqrt(0.95 * 0.05 / trials));
}

TEST(BanditMonteCarlo, BitIdenticalForAnyThreadCount) {
  const auto env = TestEnv();
  const std::vector<Variant> variants = {{{BaselineKind::kLoo}, true, 10.0},
                                         {{BaselineKind::kOptimalBatch}, false, 0.0},
                                         {{BaselineKind::kTime}, false, 1.0},
                                         {{BaselineKind::kFittedValue}, false, 0.0}};
  const auto one = MeasureGroup(*env, 8, 999, 17, 1, variants);
  const auto two = MeasureGroup(*env, 8, 999, 17, 2, variants);
  const auto three = MeasureGroup(*env, 8, 999, 17, 3, variants);
  for (size_t v = 0; v < variants.size(); ++v) {
    EXPECT_TRUE(one[v].stats.Mean() == two[v].stats.Mean());
    EXPECT_TRUE(one[v].stats.Covariance() == two[v].stats.Covariance());
    EXPECT_TRUE(one[v].stats.Covariance() == three[v].stats.Covariance());
    EXPECT_EQ(one[v].stats.MeanSquaredError(), three[v].stats.MeanSquaredError());
  }
}

// On a one-step bandit, the time baseline is the leave-one-out mean, and the value baseline
// is the constant J: both must agree with what they reduce to.
TEST(BanditMonteCarlo, PerStepBaselinesReduceToTheirOneStepForms) {
  const auto env = TestEnv();
  const double j = env->Oracle()->Objective(2.0);
  const auto cells = MeasureGroup(*env, 6, 500, 9, 1,
                                  {{{BaselineKind::kTime}, false, 2.0},
                                   {{BaselineKind::kLoo}, false, 2.0},
                                   {{BaselineKind::kValue}, false, 2.0},
                                   {{BaselineKind::kConstant, j}, false, 2.0}});
  EXPECT_LT((cells[0].stats.Mean() - cells[1].stats.Mean()).norm(), 1e-10);
  EXPECT_LT((cells[2].stats.Mean() - cells[3].stats.Mean()).norm(), 1e-10);
}

}  // namespace
}  // namespace pgvar
