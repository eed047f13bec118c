// The lqr env through the sweep machinery: config errors with their JSON paths, Monte Carlo
// through MeasureGroup (the sweep's own path) against the exact oracle, bit-identity for any
// thread count through the binary, and fdcheck. Fixed seeds; every tolerance is 4 standard
// errors measured in the same run.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/fdcheck.h"
#include "config/config.h"
#include "config/json_check.h"
#include "model/env_model.h"
#include "sweep/sweep.h"
#include "testing/binary_test_fixture.h"

namespace pgvar {
namespace {

constexpr double kZ = 4.0;

// The double integrator (DoubleIntegrator in lqr.h).
const nlohmann::json kDi = nlohmann::json::parse(R"({"name": "lqr", "label": "di",
  "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]],
  "Q": [[1, 0], [0, 0.1]], "R": [[0.01]], "Q_final": [[0, 0], [0, 0]],
  "W": [[1e-3, 0], [0, 1e-3]],
  "x0_mean": [1, 0], "x0_cov": [[0.1, 0], [0, 0.1]],
  "horizon": 20, "discount": 1,
  "K": [[0.8, 1.2]], "log_std": -1})");

// Another shape (run-time sizes): 3 states, 2 actions, singular W and x0_cov, a final cost,
// a discount.
const nlohmann::json kThreeByTwo = nlohmann::json::parse(R"({"name": "lqr", "label": "3x2",
  "A": [[0.9, 0.2, 0], [-0.1, 1.0, 0.1], [0, 0.05, 0.95]],
  "B": [[1, 0], [0, 0.5], [0.2, 1]],
  "Q": [[2, 0.5, 0], [0.5, 1, 0], [0, 0, 0.5]], "R": [[0.3, 0.1], [0.1, 0.2]],
  "Q_final": [[1, 0, 0], [0, 1, 0], [0, 0, 1]],
  "W": [[0.01, -0.01, 0.005], [-0.01, 0.01, -0.005], [0.005, -0.005, 0.0025]],
  "x0_mean": [0.5, -0.2, 1], "x0_cov": [[0.2, 0.1, 0], [0.1, 0.2, 0], [0, 0, 0]],
  "horizon": 7, "discount": 0.9,
  "K": [[0.3, 0.1, -0.2], [0, 0.4, 0.2]], "log_std": -0.5})");

std::string Name(const CellMeasurement& m) {
  return fmt::format("N={} {}{} c={}", m.batch_size, BaselineLabel(m.variant.baseline),
                     m.variant.reward_to_go ? "+rtg" : "", m.variant.offset);
}

// ---- Config ----

// The message for `spec` as the fourth env of a config (path envs[3]).
std::string ErrorOf(const nlohmann::json& spec) {
  nlohmann::json config = {{"envs",
                            {{{"name", "chain"}},
                             {{"name", "chain"}, {"label", "b"}},
                             {{"name", "chain"}, {"label", "c"}},
                             spec}}};
  try {
    ParseConfig(config);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

nlohmann::json With(const char* key, const nlohmann::json& value) {
  nlohmann::json s = kDi;
  s[key] = value;
  return s;
}
nlohmann::json Without(const char* key) {
  nlohmann::json s = kDi;
  s.erase(key);
  return s;
}

void ExpectError(const nlohmann::json& spec, const std::string& prefix) {
  const std::string what = ErrorOf(spec);
  EXPECT_EQ(what.rfind(prefix, 0), 0u) << "got: " << what << "\nwanted: " << prefix << "...";
}

TEST(LqrConfig, EveryErrorNamesItsJsonPath) {
  for (const char* key : {"A", "B", "Q", "R"})
    ExpectError(Without(key), fmt::format("envs[3].{}: required", key));
  ExpectError(With("R", {{-0.01}}), "envs[3].R: must be symmetric positive definite");
  ExpectError(With("R", {{0}}), "envs[3].R: must be symmetric positive definite");
  ExpectError(With("Q", {{1, 0.5}, {0, 0.1}}), "envs[3].Q: must be symmetric");
  ExpectError(With("Q", {{1, 0}, {0, -0.1}}),
              "envs[3].Q: must be symmetric positive semi-definite");
  ExpectError(With("W", {{1e-3, 0}, {0, -1e-3}}),
              "envs[3].W: must be symmetric positive semi-definite");
  ExpectError(With("x0_cov", {{0.1, 0.2}, {0.2, 0.1}}),
              "envs[3].x0_cov: must be symmetric positive semi-definite");
  ExpectError(With("Q_final", {{0, 1}, {0, 0}}), "envs[3].Q_final: must be symmetric");
  ExpectError(With("A", {{1, 0.1}, {0, 1}, {1, 1}}),
              "envs[3].A: expected a square matrix, got 3 x 2");
  ExpectError(With("A", {1, 0}),
              "envs[3].A: expected a matrix as an array of rows, got a flat array");
  ExpectError(With("A", {{1, 0.1}, {0}}), "envs[3].A[1]: expected 2 numbers, got 1");
  ExpectError(With("B", {{0}}), "envs[3].B: expected 2 rows, got 1");
  ExpectError(With("B", nlohmann::json::parse("[[], []]")),
              "envs[3].B: expected at least one column");
  ExpectError(With("R", 0.01),
              "envs[3].R: expected a matrix as an array of rows (1 x 1), got a number");
  ExpectError(With("R", {{0.01, 0}}), "envs[3].R[0]: expected 1 numbers, got 2");
  ExpectError(With("K", {{0.8}}), "envs[3].K[0]: expected 2 numbers, got 1");
  ExpectError(With("K", {{0.8, 1.2}, {0, 0}}), "envs[3].K: expected 1 rows, got 2");
  ExpectError(With("Q", {{1, "a"}, {0, 0.1}}), "envs[3].Q[0][1]: expected a number, got a string");
  ExpectError(With("x0_mean", {1, 0, 0}),
              "envs[3].x0_mean: expected 2 numbers (one per state), got 3");
  ExpectError(With("horizon", 0), "envs[3].horizon: expected an integer in [1, 100000], got 0");
  ExpectError(With("horizon", 2.5), "envs[3].horizon: expected an integer");
  ExpectError(With("discount", 1.5), "envs[3].discount: expected a number in (0, 1], got 1.5");
  ExpectError(With("discount", 0), "envs[3].discount: expected a number in (0, 1], got 0");
  ExpectError(With("log_std", 30),
              "envs[3].log_std: expected a log standard deviation in [-20, 20]");
  ExpectError(With("log_std", "x"), "envs[3].log_std: expected a number, got a string");
  ExpectError(With("sigma", 1), "envs[3].sigma: unknown key");
  EXPECT_EQ(ErrorOf(kDi), "(accepted)");
  EXPECT_EQ(ErrorOf(kThreeByTwo), "(accepted)");
}

// Found by review: an unstable closed loop overflowed J into a report of nulls, and a long
// horizon with many states allocated gigabytes of per-step tables before any limit was checked.
TEST(LqrConfig, ADivergingLoopAndOversizedTablesAreConfigErrors) {
  nlohmann::json unstable = {{"name", "lqr"}, {"A", {{2.0}}}, {"B", {{1.0}}},
                             {"Q", {{1.0}}},  {"R", {{1.0}}}, {"horizon", 2000}};
  ExpectError(unstable, "envs[3]: J or its gradient is not finite");
  unstable["horizon"] = 20;  // 2^20: large, but finite
  EXPECT_EQ(ErrorOf(unstable), "(accepted)");
  nlohmann::json big = {{"name", "lqr"}, {"B", nlohmann::json::array()}, {"horizon", 100000}};
  nlohmann::json rows = nlohmann::json::array();  // the 16 x 16 identity
  for (int i = 0; i < 16; ++i) {
    std::vector<double> row(16, 0.0);
    row[i] = 1.0;
    rows.push_back(row);
    big["B"].push_back(nlohmann::json::array({i == 0 ? 1.0 : 0.0}));
  }
  big["A"] = big["Q"] = rows;
  big["R"] = {{1.0}};
  ExpectError(big, "envs[3].horizon: horizon 100000 with 16 states needs");
}

TEST(LqrConfig, DefaultsAreFilledInAndWrittenToTheReport) {
  const auto env =
      MakeEnv({{"name", "lqr"}, {"A", {{1}}}, {"B", {{1}}}, {"Q", {{1}}}, {"R", {{1}}}}, "env");
  const nlohmann::json p = env->Params();
  EXPECT_EQ(p["Q_final"], nlohmann::json({{0.0}}));
  EXPECT_EQ(p["W"], nlohmann::json({{0.0}}));
  EXPECT_EQ(p["x0_cov"], nlohmann::json({{0.0}}));
  EXPECT_EQ(p["x0_mean"], nlohmann::json({0.0}));
  EXPECT_EQ(p["discount"], 1.0);
  EXPECT_EQ(p["horizon"], 20);
  EXPECT_EQ(p["K"], nlohmann::json({{0.0}}));
  EXPECT_EQ(p["log_std"], 0.0);
  EXPECT_EQ(env->Label(), "lqr");
  const auto di = MakeEnv(kDi, "env");
  EXPECT_EQ(di->ParamNames(), (std::vector<std::string>{"K[0][0]", "K[0][1]", "log_std"}));
  EXPECT_EQ(di->PolicyParams(), Eigen::Vector3d(0.8, 1.2, -1));
  EXPECT_EQ(MakeEnv(kThreeByTwo, "env")->ParamNames().size(), 7u);
  EXPECT_TRUE(di->SupportsValue() && di->SupportsFittedValue() && di->SupportsFiniteDiff());
  EXPECT_TRUE(MakeEnv(kThreeByTwo, "env")->SupportsValue());
  EXPECT_EQ(di->TruthAt(0.0).source, "exact");
}

// Fitted values need a fixed feature count: only the fixed-size shape has them, and the config
// says so for the others.
TEST(LqrConfig, FittedBaselinesOnARunTimeSizeShapeAreAConfigError) {
  nlohmann::json spec = kThreeByTwo;
  spec["baselines"] = {"none", "fitted_value"};
  try {
    ParseConfig({{"envs", {spec}}});
    FAIL() << "accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("envs[0].baselines[1]: \"fitted_value\" needs", 0), 0u)
        << e.what();
  }
}

// ---- Monte Carlo through the sweep path against the exact oracle ----

void ExpectMonteCarloMatchesTheOracle(const nlohmann::json& spec, int64_t replicates,
                                      uint64_t seed) {
  const auto env = MakeEnv(spec, "env");
  std::vector<Variant> variants;
  for (double c : {0.0, 10.0})
    for (Baseline b : {Baseline{BaselineKind::kNone}, Baseline{BaselineKind::kConstant, -5.0},
                       Baseline{BaselineKind::kValue}, Baseline{BaselineKind::kOptimal}})
      for (bool rtg : {false, true}) variants.push_back({b, rtg, c});
  double worst_mean = 0, worst_total = 0;
  for (int n : {1, 8}) {
    for (const CellMeasurement& m : MeasureGroup(*env, n, replicates, seed, 2, variants)) {
      SCOPED_TRACE(spec["label"].get<std::string>() + " " + Name(m));
      ASSERT_TRUE(m.exact_total && m.ci95) << m.exact_note;
      const double z_mean = m.MaxZ().value();
      const double z_total = (m.stats.TotalVariance() - *m.exact_total) / m.ci95->se;
      worst_mean = std::max(worst_mean, z_mean);
      worst_total = std::max(worst_total, std::abs(z_total));
      std::printf("%s %-26s max_z %.2f  total %.5g exact %.5g z %+.2f\n",
                  spec["label"].get<std::string>().c_str(), Name(m).c_str(), z_mean,
                  m.stats.TotalVariance(), *m.exact_total, z_total);
      EXPECT_LT(z_mean, kZ);
      EXPECT_LT(std::abs(z_total), kZ);
    }
  }
  ::testing::Test::RecordProperty("worst_mean_z", std::to_string(worst_mean));
  ::testing::Test::RecordProperty("worst_total_z", std::to_string(worst_total));
}

TEST(LqrSweep, DoubleIntegratorMonteCarloMatchesTheOracle) {
  ExpectMonteCarloMatchesTheOracle(kDi, 20000, 31);
}

TEST(LqrSweep, ThreeByTwoMonteCarloMatchesTheOracle) {
  ExpectMonteCarloMatchesTheOracle(kThreeByTwo, 20000, 32);
}

// The test has teeth: a gradient off by 5% is flagged at these replicate counts.
TEST(LqrSweep, AWrongTruthWouldBeCaught) {
  const auto env = MakeEnv(kDi, "env");
  const auto cells = MeasureGroup(*env, 8, 20000, 31, 2, {{{BaselineKind::kValue}, true, 0.0}});
  const CellMeasurement& m = cells[0];
  const Eigen::VectorXd se = m.BiasStderr();
  const Eigen::VectorXd off = 0.05 * m.truth.gradient;
  double z = 0;
  for (int k = 0; k < se.size(); ++k) z = std::max(z, std::abs(m.Bias()[k] + off[k]) / se[k]);
  EXPECT_GT(z, kZ) << "a 5% error in the truth would pass unnoticed";
}

// At a fixed horizon the offset adds c * sum_t gamma^t to the return, a constant: it moves
// neither the truth nor, with a baseline that follows it, the variance.
TEST(LqrSweep, TheOffsetMovesNoGradient) {
  const auto env = MakeEnv(kDi, "env");
  const Eigen::VectorXd g0 = env->TruthAt(0.0).gradient, g100 = env->TruthAt(100.0).gradient;
  EXPECT_LT((g100 - g0).norm(), 1e-12 * g0.norm());
  EXPECT_NEAR(env->TruthAt(100.0).objective - env->TruthAt(0.0).objective, 100.0 * 20, 1e-9 * 2000);
}

// ---- Thread count ----

class LqrCli : public BinaryTest {};

nlohmann::json WithoutTimings(nlohmann::json report) {
  for (auto& c : report["cells"]) c.erase("throughput");
  return report["cells"];
}

TEST_F(LqrCli, EveryVariantIsBitIdenticalForOneAndTwoThreads) {
  nlohmann::json di = kDi, other = kThreeByTwo;
  di["baselines"] = {"none",         {{"name", "constant"}, {"value", -3}},
                     "batch_mean",   "loo",
                     "optimal",      "optimal_batch",
                     "time",         "value",
                     "fitted_value", "fitted_value_same_batch"};
  other["baselines"] = {"none", "loo", "optimal", "time", "value"};
  const nlohmann::json config = {{"seed", 3},
                                 {"replicates", 200},
                                 {"batch_sizes", {1, 4}},
                                 {"reward_offsets", {0, 10}},
                                 {"reward_to_go", {false, true}},
                                 {"envs", {di, other}}};
  const std::string path = Write("lqr.json", config.dump());
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  ASSERT_EQ(Run("sweep " + path + " --threads 1 --out " + a).status, 0);
  const Outcome two = Run("sweep " + path + " --threads 2 --out " + b);
  ASSERT_EQ(two.status, 0) << two.err;
  const nlohmann::json ra = nlohmann::json::parse(Read(a)), rb = nlohmann::json::parse(Read(b));
  const nlohmann::json ca = WithoutTimings(ra), cb = WithoutTimings(rb);
  ASSERT_EQ(ca.size(), cb.size());
  for (size_t i = 0; i < ca.size(); ++i)
    EXPECT_TRUE(ca[i] == cb[i]) << "cell " << i << " differs: "
                                << nlohmann::json::diff(ca[i], cb[i]).dump().substr(0, 400);
  // 2 offsets x 2 weightings x (10 + 8 baselines at N = 4 and 1: loo and time need 2) + the
  // same x (5 + 3).
  EXPECT_EQ(ra["cells"].size(), 4u * 18 + 4u * 8);
}

TEST_F(LqrCli, BadConfigIsExitStatus2AndWritesNothing) {
  const std::string out = (dir_ / "r.json").string();
  nlohmann::json bad = kDi;
  bad["R"] = {{-1}};
  const Outcome o =
      Run("sweep " + Write("bad.json", nlohmann::json({{"envs", {bad}}}).dump()) + " --out " + out);
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("pgvar: error: envs[0].R: must be symmetric positive definite"),
            std::string::npos)
      << o.err;
  EXPECT_FALSE(std::filesystem::exists(out));
}

// ---- fdcheck ----

TEST(LqrFdCheck, FiniteDifferencesAgreeWithTheScoreFunctionAndTheExactGradient) {
  const SweepConfig c = ParseConfig({{"seed", 7}, {"envs", {kDi}}});
  FdCheckOptions o;
  o.eps = 0.01;
  o.episodes = 20000;
  o.threads = 2;
  const std::vector<FdCheckEnv> r = RunFdCheck(c, o);
  std::cout << FdCheckText(r, o);
  const Eigen::VectorXd exact = c.envs[0]->TruthAt(0.0).gradient;
  ASSERT_EQ(r[0].components.size(), 3u);
  for (size_t k = 0; k < r[0].components.size(); ++k) {
    const FdCheckComponent& x = r[0].components[k];
    EXPECT_LT(std::abs(x.z), kZ) << x.name;
    // The score-function estimate against the exact gradient.
    EXPECT_LT(std::abs(x.score - exact[k]), kZ * x.score_stderr) << x.name << " exact " << exact[k];
  }
  EXPECT_EQ(r[0].components[0].name, "K[0][0]");
  EXPECT_EQ(r[0].components[2].name, "log_std");
}

TEST(LqrFdCheck, ReturnsDoNotDependOnTheThreadCount) {
  const auto env = MakeEnv(kThreeByTwo, "env");
  const Eigen::VectorXd theta = env->PolicyParams();
  EXPECT_EQ(env->ReturnsAt(theta, {1, 2}, 300, 1), env->ReturnsAt(theta, {1, 2}, 300, 2));
  EXPECT_NE(env->ReturnsAt(theta, {1, 3}, 300, 2), env->ReturnsAt(theta, {1, 2}, 300, 2));
}

}  // namespace
}  // namespace pgvar
