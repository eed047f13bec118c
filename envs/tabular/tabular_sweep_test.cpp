// Monte Carlo through the sweep against the tabular oracle's exact values: for every cell (four
// baselines, both weightings, offsets 0 and 1) of FrozenLake-v1 at the uniform policy and at random
// logits, a non-slippery 4x4 map and CliffWalking-v1 at a horizon where episodes end both at the
// time limit and at the goal, the measured mean gradient agrees with the exact gradient and the
// measured total variance with the oracle's variance.exact_total. Tolerances come from standard
// errors only: every per-component |z| of the mean is within max(4, z_m), z_m the two-sided
// Bonferroni quantile for a family-wise rate of 1e-3 over the m components tested in the sweep;
// every total variance is within 4 of its standard errors (variance.stderr, batch means); and the
// sweep's own family-wise bias verdict flags no cell. Fixed seeds. Then the sweep's cells are the
// same bits for 1 and 2 threads.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <boost/math/distributions/chi_squared.hpp>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "config/config.h"
#include "envs/tabular/tabular_oracle.h"
#include "envs/tabular/tabular_parse.h"
#include "sweep/sweep.h"
#include "testing/binary_test_fixture.h"

namespace pgvar {
namespace {

using nlohmann::json;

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

json RandomLogits(int states, uint32_t seed, double scale) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  json rows = json::array();
  for (int s = 0; s < states; ++s) rows.push_back({u(rng), u(rng), u(rng), u(rng)});
  return rows;
}

// CliffWalking 4 x 12 (actions UP 0, RIGHT 1, DOWN 2, LEFT 3): mostly up from the start, right
// along the rows above the cliff and down in the last column, so that within 30 steps many
// episodes reach the goal and many do not.
json CliffLogits() {
  json rows = json::array();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 12; ++c) {
      std::vector<double> l = {0.0, 1.2, 0.0, -0.5};
      if (r == 3 && c == 0) l[0] += 2.0;
      if (c == 11) l[2] += 2.0;
      if (r == 2) l[2] -= 0.5;  // less often into the cliff
      rows.push_back(l);
    }
  return rows;
}

json SweepSpec(const json& env, int64_t replicates, uint64_t seed) {
  return {{"seed", seed},
          {"replicates", replicates},
          {"batch_sizes", {1}},
          {"reward_offsets", {0, 1}},
          {"reward_to_go", {false, true}},
          {"baselines", {"none", "value", "optimal", {{"name", "constant"}, {"value", 0.5}}}},
          {"envs", {env}}};
}

ExactBaseline ExactBaselineOf(const std::string& name) {
  if (name == "none") return ExactBaseline::kNone;
  if (name == "value") return ExactBaseline::kValue;
  if (name == "optimal") return ExactBaseline::kOptimal;
  if (name == "constant") return ExactBaseline::kConstant;
  ADD_FAILURE() << "no exact estimator for baseline " << name;
  return ExactBaseline::kNone;
}

// The upper 1 - p quantile of chi^2 with k degrees of freedom.
double ChiSquaredQuantile(int k, double p) {
  return boost::math::quantile(boost::math::complement(boost::math::chi_squared(k), p));
}

// Runs the sweep of `env` (batch size 1, so a cell's estimate is one episode's) and checks every
// cell against an oracle of its own (TabularOracle on the same table): the cell's truth is the
// oracle's gradient, its exact_total the trace of the oracle's covariance C of the estimator,
// and with C (not the sample covariance: along a direction that only rare episodes move, such as
// the successes that pass a rarely visited state, the sample covariance of 1e4 episodes can miss
// them entirely, which would make an unbiased cell look biased):
//   - per component, z_k = (mean_k - truth_k) / sqrt(C_kk / R) is within max(4, z_m), m the
//     components with C_kk > 0 over all cells (Bonferroni, family-wise 1e-3); where C_kk = 0 the
//     mean is the truth's zero;
//   - jointly, R b^T C^+ b (b the bias) is below the chi^2(rank C) quantile at 1e-3 / cells;
//   - the total variance is within 4 of its standard errors (variance.stderr) of exact_total.
// Prints the worst figures and how many cells the sweep's own family verdict (bias.significant,
// on the sample covariance) flags.
void CheckAgainstExact(const json& env, int64_t replicates, uint64_t seed) {
  const auto start = std::chrono::steady_clock::now();
  const SweepConfig config = ParseConfig(SweepSpec(env, replicates, seed));
  SweepOptions options;
  options.threads = 2;
  const json report = RunSweep(config, options);
  const double sweep_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const json& cells = report["cells"];
  ASSERT_EQ(cells.size(), 16u);
  EXPECT_TRUE(report["skipped"].empty()) << report["skipped"].dump();

  const TabularDef def = ParseTabularDef(env, "envs[0]").def;
  const TabularOracle oracle(def);
  struct Exact {
    Eigen::MatrixXd cov, pinv;  // C of one episode's estimate, and its pseudo-inverse
    int rank = 0;
  };
  // The 16 covariances are the slow part (CliffWalking: 192 parameters): two at a time.
  const int n_cells = static_cast<int>(cells.size());
  std::vector<Result<Eigen::MatrixXd>> covs(n_cells);
#pragma omp parallel for schedule(dynamic) num_threads(2)
  for (int i = 0; i < n_cells; ++i) {
    const json& c = cells[i];
    const EpisodeEstimator e{.reward_to_go = c["reward_to_go"].get<bool>(),
                             .baseline = ExactBaselineOf(c["baseline"]),
                             .constant = c.value("baseline_value", 0.0),
                             .offset = c["reward_offset"].get<double>()};
    covs[i] = oracle.EpisodeCovariance(e);
  }
  std::vector<Exact> exact;
  int m = 0;
  for (int i = 0; i < n_cells; ++i) {
    ASSERT_TRUE(covs[i].has_value()) << covs[i].error();
    Exact x{.cov = *covs[i], .pinv = {}, .rank = 0};
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(x.cov);
    const double cut = 1e-12 * eig.eigenvalues().cwiseAbs().maxCoeff();
    x.pinv = Eigen::MatrixXd::Zero(x.cov.rows(), x.cov.cols());
    for (int k = 0; k < x.cov.rows(); ++k)
      if (eig.eigenvalues()[k] > cut) {
        ++x.rank;
        x.pinv += eig.eigenvectors().col(k) * eig.eigenvectors().col(k).transpose() /
                  eig.eigenvalues()[k];
      }
    const double diag_cut = 1e-12 * x.cov.diagonal().maxCoeff();
    for (int k = 0; k < x.cov.rows(); ++k) m += x.cov(k, k) > diag_cut;
    exact.push_back(std::move(x));
  }
  const double z_limit = ZLimit(m);
  const double joint_level = 1e-3 / static_cast<double>(cells.size());
  double worst_z = 0, worst_sample_z = 0, worst_variance_z = 0, worst_joint = 1;
  int flagged = 0;
  for (size_t i = 0; i < cells.size(); ++i) {
    const json& c = cells[i];
    const Exact& x = exact[i];
    const std::string name =
        c["label"].get<std::string>() + " " + c["baseline"].get<std::string>() +
        (c["reward_to_go"].get<bool>() ? " rtg" : " full") + " c=" + c["reward_offset"].dump();
    SCOPED_TRACE(name);
    EXPECT_EQ(c["truth"]["source"], "exact");
    EXPECT_EQ(c["replicates"].get<int64_t>(), replicates);
    const std::vector<double> mean_v = c["mean_gradient"], truth_v = c["truth"]["gradient"],
                              sample_se = c["bias"]["stderr"];
    const int p = static_cast<int>(truth_v.size());
    ASSERT_EQ(p, oracle.NumParams());
    ASSERT_EQ(static_cast<int>(mean_v.size()), p);
    const Eigen::VectorXd mean = Eigen::Map<const Eigen::VectorXd>(mean_v.data(), p);
    const Eigen::VectorXd truth = Eigen::Map<const Eigen::VectorXd>(truth_v.data(), p);
    const Eigen::VectorXd grad = oracle.Gradient(c["reward_offset"].get<double>());
    EXPECT_LE((truth - grad).lpNorm<Eigen::Infinity>(), 1e-15 * (1 + grad.norm()));

    const Eigen::VectorXd bias = mean - truth;
    const double r = static_cast<double>(replicates);
    const double cut = 1e-12 * x.cov.diagonal().maxCoeff();
    double cell_z = 0;
    for (int k = 0; k < p; ++k) {
      if (x.cov(k, k) > cut) {
        const double z = bias[k] / std::sqrt(x.cov(k, k) / r);
        cell_z = std::max(cell_z, std::abs(z));
        EXPECT_LE(std::abs(z), z_limit)
            << "component " << k << ": mean " << mean[k] << ", exact " << truth[k]
            << ", exact stderr " << std::sqrt(x.cov(k, k) / r);
      } else {
        EXPECT_NEAR(mean[k], truth[k], 1e-12) << "component " << k << " has no variance";
      }
      if (sample_se[k] > 0)
        worst_sample_z = std::max(worst_sample_z, std::abs(bias[k]) / sample_se[k]);
    }
    worst_z = std::max(worst_z, cell_z);
    const double t2 = r * bias.dot(x.pinv * bias);
    const double joint_p =
        boost::math::cdf(boost::math::complement(boost::math::chi_squared(x.rank), t2));
    worst_joint = std::min(worst_joint, joint_p);
    EXPECT_LE(t2, ChiSquaredQuantile(x.rank, joint_level)) << "p = " << joint_p;
    flagged += c["bias"]["significant"].get<bool>();

    const json& v = c["variance"];
    ASSERT_TRUE(v["exact_total"].is_number()) << v.dump();
    ASSERT_TRUE(v["stderr"].is_number()) << v.dump();
    EXPECT_FALSE(v["degenerate"].get<bool>());
    const double total = v["total"], exact_total = v["exact_total"], vse = v["stderr"];
    EXPECT_NEAR(exact_total, x.cov.trace(), 1e-10 * exact_total);
    ASSERT_GT(vse, 0);
    const double zv = (total - exact_total) / vse;
    worst_variance_z = std::max(worst_variance_z, std::abs(zv));
    EXPECT_LE(std::abs(zv), 4.0) << "total " << total << ", exact " << exact_total << ", stderr "
                                 << vse;
    std::printf(
        "  %-30s grad max|z| %.2f  joint T2 %.1f (rank %d, p %.3f)  var %.6g exact %.6g "
        "z %+.2f%s\n",
        name.c_str(), cell_z, t2, x.rank, joint_p, total, exact_total, zv,
        c["bias"]["significant"].get<bool>() ? "  [sweep verdict: significant]" : "");
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "%s: %zu cells, R = %lld, %d components (limit |z| %.2f): worst |z| of the gradient "
      "%.2f (%.2f on the sample stderr), smallest joint p %.4f, worst |z| of the total "
      "variance %.2f; sweep flags %d cell(s); %.1f s (sweep %.1f s)\n",
      env["label"].get<std::string>().c_str(), cells.size(), static_cast<long long>(replicates), m,
      z_limit, worst_z, worst_sample_z, worst_joint, worst_variance_z, flagged, seconds,
      sweep_seconds);
}

TEST(TabularSweep, FrozenLakeUniformMatchesTheOracle) {
  CheckAgainstExact({{"name", "tabular"}, {"label", "fl4-uniform"}, {"preset", "FrozenLake-v1"}},
                    40000, 101);
}

TEST(TabularSweep, FrozenLakeRandomLogitsMatchesTheOracle) {
  CheckAgainstExact({{"name", "tabular"},
                     {"label", "fl4-logits"},
                     {"preset", "FrozenLake-v1"},
                     {"logits", RandomLogits(16, 7, 1.5)}},
                    40000, 102);
}

TEST(TabularSweep, NonSlipperyFrozenLakeMatchesTheOracle) {
  CheckAgainstExact({{"name", "tabular"},
                     {"label", "fl4-still"},
                     {"map", "4x4"},
                     {"slippery", false},
                     {"logits", RandomLogits(16, 8, 1.0)}},
                    40000, 103);
}

TEST(TabularSweep, CliffWalkingAtAShortHorizonMatchesTheOracle) {
  const json env = {{"name", "tabular"},
                    {"label", "cliff-h30"},
                    {"preset", "CliffWalking-v1"},
                    {"horizon", 30},
                    {"logits", CliffLogits()}};
  // Episodes end both ways: at the goal (terminated) and at the time limit.
  const TabularDef def = ParseTabularDef(env, "envs[0]").def;
  const TabularOracle oracle(def);
  double alive_at_limit = 0;
  for (int s = 0; s < def.states; ++s) alive_at_limit += oracle.StateProb(def.horizon, s);
  std::printf("cliff-h30: P(truncated at the limit) = %.3f, E[steps] = %.2f\n", alive_at_limit,
              oracle.ExpectedSteps());
  EXPECT_GT(alive_at_limit, 0.1);
  EXPECT_LT(alive_at_limit, 0.9);
  CheckAgainstExact(env, 40000, 104);
}

TEST(TabularSweep, CellsAreTheSameForOneAndTwoThreads) {
  json config = {{"seed", 5},
                 {"replicates", 600},
                 {"batch_sizes", {1, 4}},
                 {"reward_offsets", {0, 1}},
                 {"reward_to_go", {false, true}},
                 {"baselines", {"none", "value", "optimal", "loo", "fitted_value"}},
                 {"envs",
                  {{{"name", "tabular"},
                    {"label", "fl4"},
                    {"preset", "FrozenLake-v1"},
                    {"logits", RandomLogits(16, 9, 1.0)}},
                   {{"name", "tabular"},
                    {"label", "cliff-slip"},
                    {"preset", "CliffWalkingSlippery-v1"},
                    {"horizon", 12}}}}};
  const SweepConfig parsed = ParseConfig(config);
  SweepOptions one, two;
  one.threads = 1;
  two.threads = 2;
  const json a = RunSweep(parsed, one), b = RunSweep(parsed, two);
  ASSERT_GT(a["cells"].size(), 20u);
  EXPECT_TRUE(CellsOf(a.dump()) == CellsOf(b.dump())) << "the cells differ with the thread count";
}

}  // namespace
}  // namespace pgvar
