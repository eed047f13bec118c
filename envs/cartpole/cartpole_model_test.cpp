// The cart-pole through the sweep machinery: config parsing, the reference truth and its cache,
// every applicable baseline against the reference, the dense fitted value, and fdcheck.
// Fixed seeds; every statistical tolerance is 4 standard errors measured in the same run.
// References are cached in a temporary directory of this process (PGVAR_REFERENCE_DIR), never
// in the repository.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <new>
#include <nlohmann/json.hpp>
#include <sstream>

#include "cli/fdcheck.h"
#include "config/config.h"
#include "config/json_check.h"
#include "core/group.h"
#include "core/rollout.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/linear_policy.h"
#include "model/env_model.h"
#include "model/reference.h"
#include "model/stream_key.h"
#include "sweep/sweep.h"
#include "testing/allocation_counter.h"
#include "testing/binary_test_fixture.h"

// ---- Allocation counter for the hot-loop test ----
namespace {
using pgvar_test::g_news;
}  // namespace

namespace pgvar {
namespace {

namespace fs = std::filesystem;
constexpr double kZ = 4.0;

// A reference cache directory of this process, set before any test runs.
class ReferenceDirEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("pgvar_cartpole_ref_" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    ::setenv("PGVAR_REFERENCE_DIR", dir_.c_str(), 1);
  }
  void TearDown() override { fs::remove_all(dir_); }

 private:
  fs::path dir_;
};
[[maybe_unused]] const auto* const kRefDir =
    ::testing::AddGlobalTestEnvironment(new ReferenceDirEnvironment);

// Sets PGVAR_REFERENCE_DIR for one scope.
class ScopedReferenceDir {
 public:
  explicit ScopedReferenceDir(const std::string& dir) : old_(std::getenv("PGVAR_REFERENCE_DIR")) {
    ::setenv("PGVAR_REFERENCE_DIR", dir.c_str(), 1);
  }
  ~ScopedReferenceDir() { ::setenv("PGVAR_REFERENCE_DIR", old_.c_str(), 1); }

 private:
  std::string old_;
};

std::unique_ptr<EnvModel> Env(const nlohmann::json& spec) { return MakeEnv(spec, "envs[0]"); }

const nlohmann::json kSoftmax = {{"name", "cartpole"}, {"policy", "softmax"}};
// A Gaussian policy that balances a little (J ~ 43) and whose reference is affordable in a test
// (~1.3e5 episodes; the zero-weight one needs ~2e6, most of it for the log_std component).
const nlohmann::json kGaussian = {
    {"name", "cartpole"}, {"policy", "gaussian"}, {"weights", {0, 0, 10, 2, 0}}, {"log_std", 2}};

std::string Message(const nlohmann::json& spec) {
  try {
    Env(spec);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

std::string ConfigMessage(const nlohmann::json& config) {
  try {
    ParseConfig(config);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "(accepted)";
}

// ---- Config ----

TEST(CartpoleModelConfig, ParamsHaveEveryDefaultFilledIn) {
  EXPECT_EQ(Env({{"name", "cartpole"}})->Params(),
            nlohmann::json::parse(R"({"policy": "softmax", "weights": [[0,0,0,0,0],[0,0,0,0,0]],
              "max_steps": 200, "velocity_iterations": 8, "position_iterations": 3})"));
  EXPECT_EQ(
      Env({{"name", "cartpole_analytic"}, {"policy", "gaussian"}, {"log_std", -0.5}})->Params(),
      nlohmann::json::parse(R"({"policy": "gaussian", "integrator": "semi_implicit_euler",
              "weights": [0,0,0,0,0], "log_std": -0.5, "max_steps": 200})"));
  const auto e = Env({{"name", "cartpole"},
                      {"weights", {{1, 2, 3, 4, 5}, {6, 7, 8, 9, 10}}},
                      {"max_steps", 50},
                      {"velocity_iterations", 6},
                      {"label", "cp"}});
  EXPECT_EQ(e->Label(), "cp");
  EXPECT_EQ(e->NumParams(), 10);
  EXPECT_EQ(e->Horizon(), 50);
  EXPECT_EQ(e->PolicyParams()[6], 7.0) << "W row by row";
  EXPECT_EQ(e->ParamNames()[6], "right.x_dot");
  EXPECT_EQ(e->Params()["velocity_iterations"], 6);
  EXPECT_EQ(Env(kGaussian)->ParamNames().back(), "log_std");
  EXPECT_EQ(e->Oracle(), nullptr);
  EXPECT_TRUE(e->SupportsFittedValue());
  EXPECT_FALSE(e->SupportsValue());
  EXPECT_TRUE(e->SupportsFiniteDiff());
}

TEST(CartpoleModelConfig, ErrorsNameThePath) {
  using J = nlohmann::json;
  const std::vector<std::pair<J, std::string>> cases = {
      {{{"name", "cartpole"}, {"weights", {{0, 0, 0, 0, 0}, {0, 0, 0, 0}}}},
       "envs[0].weights[1]: expected 5 numbers, got 4"},
      {{{"name", "cartpole"}, {"weights", {{0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}, {0, 0, 0, 0, 0}}}},
       "envs[0].weights: expected 2 rows (one per action: left, right), got 3"},
      {{{"name", "cartpole"}, {"weights", {0, 0, 0, 0, 0}}},
       "envs[0].weights: expected a 2x5 nested array (one row of weights for [x, x_dot, theta, "
       "theta_dot, 1] per action: left, right), got an array of 5 numbers"},
      {{{"name", "cartpole"}, {"weights", {{0, 0, "a", 0, 0}, {0, 0, 0, 0, 0}}}},
       "envs[0].weights[0][2]: expected a number, got a string"},
      {{{"name", "cartpole"}, {"policy", "gaussian"}, {"weights", {0, 0, 0, 0}}},
       "envs[0].weights: expected 5 numbers, got 4"},
      {{{"name", "cartpole"}, {"policy", "gaussian"}, {"weights", {{0, 0, 0, 0, 0}}}},
       "envs[0].weights: the gaussian policy takes 5 weights for [x, x_dot, theta, theta_dot, 1] "
       "(a flat array), got a nested array of 1 rows"},
      {{{"name", "cartpole"}, {"log_std", 0}},
       "envs[0].log_std: only the gaussian policy has a log_std"},
      {{{"name", "cartpole"}, {"policy", "gaussian"}, {"log_std", 99}},
       "envs[0].log_std: expected a log standard deviation in [-20, 20], got 99"},
      {{{"name", "cartpole"}, {"policy", "greedy"}},
       "envs[0].policy: unknown policy \"greedy\" (known: softmax, gaussian)"},
      {{{"name", "cartpole"}, {"max_steps", 0}},
       "envs[0].max_steps: expected an integer in [1, 100000], got 0"},
      {{{"name", "cartpole"}, {"velocity_iterations", 2.5}},
       "envs[0].velocity_iterations: expected an integer, got 2.5"},
      {{{"name", "cartpole"}, {"horizon", 10}},
       "envs[0].horizon: unknown key (known keys: name, label, "
       "policy, weights, log_std, max_steps, velocity_iterations, "
       "position_iterations)"},
      {{{"name", "cartpole_analytic"}, {"position_iterations", 3}},
       "envs[0].position_iterations: only the Box2D \"cartpole\" has solver iterations "
       "(cartpole_analytic "
       "integrates the classic equations)"},
      {{{"name", "cartpole_analytic"}, {"integrator", "rk4"}},
       "envs[0].integrator: unknown integrator \"rk4\" (known: euler, Gymnasium's default; "
       "semi_implicit_euler, pgvar's default, which Box2D also does)"},
      {{{"name", "cartpole_analytic"}, {"integrator", 1}},
       "envs[0].integrator: expected a string, got a number"},
      {{{"name", "cartpole"}, {"integrator", "euler"}},
       "envs[0].integrator: only \"cartpole_analytic\" has an integrator (the Box2D \"cartpole\" "
       "steps "
       "with Box2D's own semi-implicit Euler)"},
      {{{"name", "cartpole_analytic"}, {"horizon", 10}},
       "envs[0].horizon: unknown key (known keys: name, "
       "label, policy, weights, log_std, max_steps, integrator)"},
  };
  for (const auto& [spec, message] : cases) EXPECT_EQ(Message(spec), message) << spec.dump();
}

TEST(CartpoleModelConfig, OracleBaselinesAreAClearConfigError) {
  nlohmann::json config = {{"baselines", {"none", "optimal"}}, {"envs", {kSoftmax}}};
  EXPECT_EQ(ConfigMessage(config),
            "baselines[1]: \"optimal\" needs an exact oracle, which env \"cartpole\" (envs[0]) "
            "does not have");
  config = {{"envs",
             {{{"name", "cartpole_analytic"}, {"label", "an"}, {"baselines", {"loo", "value"}}}}}};
  EXPECT_EQ(ConfigMessage(config),
            "envs[0].baselines[1]: \"value\" needs an exact oracle, which env \"an\" (envs[0]) "
            "does not have");
  // The fitted baselines are fine: the cart-pole fits dense features.
  config = {{"baselines", {"fitted_value", "fitted_value_same_batch"}}, {"envs", {kSoftmax}}};
  EXPECT_EQ(ConfigMessage(config), "(accepted)");
}

TEST(CartpoleModelConfig, AnEnvMayOverrideReplicatesAndBaselines) {
  const nlohmann::json bandit = {{"name", "bandit"}, {"means", {0, 1}}};
  nlohmann::json cart = kSoftmax;
  cart["replicates"] = 40;
  cart["baselines"] = {"loo", "time"};
  const nlohmann::json config = {{"replicates", 100},
                                 {"batch_sizes", {1, 4}},
                                 {"baselines", {"none", "optimal"}},
                                 {"envs", {bandit, cart}}};
  const SweepConfig c = ParseConfig(config);
  EXPECT_EQ(c.ReplicatesOf(0), 100);
  EXPECT_EQ(c.ReplicatesOf(1), 40);
  ASSERT_EQ(c.BaselinesOf(1).size(), 2u);
  EXPECT_EQ(c.BaselinesOf(1)[1].kind, BaselineKind::kTime);
  const nlohmann::json report = RunSweep(c, {});
  int bandit_cells = 0, cart_cells = 0;
  for (const auto& cell : report["cells"]) {
    if (cell["env"] == "bandit") {
      ++bandit_cells;
      EXPECT_EQ(cell["replicates"], 100);
    } else {
      ++cart_cells;
      EXPECT_EQ(cell["replicates"], 40);
      EXPECT_EQ(cell["truth"]["source"], "reference");
      EXPECT_TRUE(cell["truth"].contains("stderr"));
      EXPECT_TRUE(cell["truth"].contains("objective_stderr"));
    }
  }
  EXPECT_EQ(bandit_cells, 4);  // 2 sizes x 2 baselines
  EXPECT_EQ(cart_cells, 2);    // loo and time need N >= 2: N = 4 only
  EXPECT_EQ(report["skipped"].size(), 2u);

  cart["baselines"] = {"loo", "lo"};
  EXPECT_EQ(ConfigMessage({{"envs", {cart}}})
                .find("envs[0].baselines[1]: unknown baseline \"lo\" (known: "),
            0u);
  cart["baselines"] = {"loo"};
  cart["replicates"] = 1;
  EXPECT_EQ(ConfigMessage({{"envs", {cart}}}),
            "envs[0].replicates: expected an integer in [2, 1000000000], got 1");
}

TEST(CartpoleModelConfig, DefaultSweepHasTheSoftmaxCartpole) {
  const SweepConfig c = ParseConfig(ParseJsonText(DefaultSweepConfig(), "(default)"));
  bool found = false;
  for (size_t e = 0; e < c.envs.size(); ++e)
    if (c.envs[e]->Name() == "cartpole") {
      found = true;
      EXPECT_EQ(c.envs[e]->Params()["policy"], "softmax");
    }
  EXPECT_TRUE(found);
}

// ---- Reference truth ----

TEST(CartpoleReference, StderrBelowTwoPercentAndTheOffsetScalesItExactly) {
  const auto env = Env(kSoftmax);
  const Truth t = env->TruthAt(0.0);
  EXPECT_EQ(t.source, "reference");
  ASSERT_TRUE(t.gradient_stderr && t.objective_stderr);
  const double rel = t.gradient_stderr->norm() / t.gradient.norm();
  std::printf("softmax reference: |grad| = %.4g, |stderr| / |grad| = %.4f, E[T] = %.4f +- %.4f\n",
              t.gradient.norm(), rel, t.objective, *t.objective_stderr);
  RecordProperty("reference_relative_stderr", std::to_string(rel));
  EXPECT_LT(rel, 0.02);
  // E[T] of the uniform random policy, against an independent estimate.
  const std::vector<double> lengths = env->ReturnsAt(env->PolicyParams(), {99, 99}, 20000, 2);
  double m = 0, ss = 0;
  for (double x : lengths) m += x / lengths.size();
  for (double x : lengths) ss += (x - m) * (x - m);
  const double se = std::sqrt(ss / (lengths.size() - 1) / lengths.size());
  EXPECT_LT(std::abs(t.objective - m), kZ * std::hypot(se, *t.objective_stderr))
      << m << " +- " << se;
  // J_c = (1 + c) E[T], grad J_c = (1 + c) grad E[T], standard errors with them.
  const Truth t10 = env->TruthAt(10.0);
  EXPECT_EQ(t10.objective, 11.0 * t.objective);
  EXPECT_EQ(t10.gradient, (11.0 * t.gradient).eval());
  EXPECT_EQ(*t10.gradient_stderr, (11.0 * *t.gradient_stderr).eval());
  EXPECT_EQ(*t10.objective_stderr, 11.0 * *t.objective_stderr);
  const Truth tm3 = env->TruthAt(-3.0);
  EXPECT_EQ(tm3.gradient, (-2.0 * t.gradient).eval()) << "c < -1 flips the objective";
  EXPECT_EQ(*tm3.gradient_stderr, (2.0 * *t.gradient_stderr).eval());
  EXPECT_EQ(env->TruthAt(-1.0).gradient.norm(), 0.0);
}

TEST(CartpoleReference, CachedUnderItsKeyAndReloadedBitIdentical) {
  const fs::path dir =
      fs::temp_directory_path() / ("pgvar_cache_test_" + std::to_string(::getpid()));
  fs::remove_all(dir);
  ScopedReferenceDir scoped(dir.string());
  auto files = [&] {
    int n = 0;
    if (fs::exists(dir))
      for (const auto& f : fs::directory_iterator(dir)) n += f.path().extension() == ".json";
    return n;
  };
  const nlohmann::json spec = {{"name", "cartpole_analytic"}, {"max_steps", 100}};
  const Truth a = Env(spec)->TruthAt(0.0);
  ASSERT_EQ(files(), 1);
  const fs::path file = fs::directory_iterator(dir)->path();
  std::ifstream in(file);
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["schema"], "pgvar-reference/1");
  EXPECT_EQ(j["key"]["env"], "cartpole_analytic");
  EXPECT_EQ(j["key"]["params"]["max_steps"], 100);
  EXPECT_EQ(j["key"]["reference"]["target_relative_stderr"], 0.02);
  EXPECT_EQ(file.filename().string(),
            fmt::format("{:016x}.json", Hash64(CanonicalEncoding(j["key"]))));

  // A new model with the same spec reads the file: the very same numbers. Poisoning the file's
  // numbers shows that they come from it.
  nlohmann::json poisoned = j;
  poisoned["reference"]["objective"] = 1234.5;
  std::ofstream(file) << poisoned.dump();
  EXPECT_EQ(Env(spec)->TruthAt(0.0).objective, 1234.5);
  std::ofstream(file) << j.dump();
  const Truth b = Env(spec)->TruthAt(0.0);
  EXPECT_EQ(a.gradient, b.gradient);
  EXPECT_EQ(*a.gradient_stderr, *b.gradient_stderr);
  EXPECT_EQ(a.objective, b.objective);
  EXPECT_EQ(*a.objective_stderr, *b.objective_stderr);

  // A corrupt file, or one of another key, is recomputed (to the same bits) and replaced.
  std::ofstream(file) << "{not json";
  EXPECT_EQ(Env(spec)->TruthAt(0.0).gradient, a.gradient);
  nlohmann::json other = j;
  other["key"]["params"]["max_steps"] = 101;
  std::ofstream(file) << other.dump();
  EXPECT_EQ(Env(spec)->TruthAt(0.0).gradient, a.gradient);
  EXPECT_EQ(nlohmann::json::parse(std::ifstream(file))["key"], j["key"]);

  // Other parameters: another file.
  Env({{"name", "cartpole_analytic"}, {"max_steps", 60}})->TruthAt(0.0);
  EXPECT_EQ(files(), 2);
  {  // An empty PGVAR_REFERENCE_DIR turns the cache off.
    ScopedReferenceDir off("");
    EXPECT_EQ(ReferenceCachePath(j["key"]), "");
    Env({{"name", "cartpole_analytic"}, {"max_steps", 40}})->TruthAt(0.0);
  }
  EXPECT_EQ(files(), 2);
  fs::remove_all(dir);
}

// ---- Every applicable baseline against the reference ----

std::string Name(const CellMeasurement& m) {
  return fmt::format("N={} c={} {}{}", m.batch_size, m.variant.offset,
                     BaselineLabel(m.variant.baseline), m.variant.reward_to_go ? "+rtg" : "");
}

TEST(CartpoleSweep, EveryApplicableBaselineRunsAndTheUnbiasedOnesAgreeWithTheReference) {
  const auto env = Env(kSoftmax);
  std::vector<Variant> variants;
  for (BaselineKind k :
       {BaselineKind::kNone, BaselineKind::kBatchMean, BaselineKind::kLoo, BaselineKind::kTime,
        BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch})
    for (bool rtg : {false, true}) variants.push_back({{k}, rtg, 0.0});
  variants.push_back({{BaselineKind::kLoo}, true, 10.0});
  for (int n : {2, 16}) {
    const auto cells = MeasureGroup(*env, n, 2000, 13, 2, variants);
    for (const CellMeasurement& m : cells) {
      const BaselineKind k = m.variant.baseline.kind;
      std::cout << Name(m) << ": max_z " << m.MaxZ().value() << ", tr Cov "
                << m.stats.TotalVariance() << "\n";
      RecordProperty(Name(m), std::to_string(m.MaxZ().value()));
      ASSERT_TRUE(std::isfinite(m.stats.TotalVariance())) << Name(m);
      if (k == BaselineKind::kNone || k == BaselineKind::kLoo || k == BaselineKind::kTime ||
          k == BaselineKind::kFittedValue) {
        EXPECT_LT(m.MaxZ().value(), kZ) << Name(m);
      }
      // batch_mean includes the episode's own return: E[g] = ((N - 1) / N) grad J, half of it at
      // N = 2, which 2000 batches detect.
      if (k == BaselineKind::kBatchMean && n == 2) {
        EXPECT_GT(m.MaxZ().value(), kZ) << Name(m);
      }
    }
    // Rewards are all 1 + c: every estimate at c = 10 is 11 times the one at c = 0, and so is the
    // truth, so z does not move.
    const CellMeasurement& loo0 = cells[5];
    const CellMeasurement& loo10 = cells.back();
    ASSERT_EQ(loo0.variant.baseline.kind, BaselineKind::kLoo);
    ASSERT_TRUE(loo0.variant.reward_to_go);
    EXPECT_LT((loo10.stats.Mean() - 11.0 * loo0.stats.Mean()).norm(),
              1e-9 * loo10.stats.Mean().norm());
    EXPECT_NEAR(loo10.MaxZ().value(), loo0.MaxZ().value(), 1e-9);
  }
}

TEST(CartpoleSweep, GaussianPolicyAndTheAnalyticEnvAgreeWithTheirReferences) {
  std::vector<Variant> variants;
  for (BaselineKind k :
       {BaselineKind::kNone, BaselineKind::kLoo, BaselineKind::kTime, BaselineKind::kFittedValue})
    for (bool rtg : {false, true}) variants.push_back({{k}, rtg, 0.0});
  const nlohmann::json analytic = {{"name", "cartpole_analytic"},
                                   {"policy", "softmax"},
                                   {"weights", {{0, 0, 0, 0, 0}, {0.1, 0.5, 3, 1, 0}}}};
  for (const nlohmann::json& spec : {kGaussian, analytic}) {
    const auto env = Env(spec);
    const Truth t = env->TruthAt(0.0);
    std::printf("%s: J = %.4g, |stderr| / |grad| = %.4f\n", spec.dump().c_str(), t.objective,
                t.gradient_stderr->norm() / t.gradient.norm());
    EXPECT_LT(t.gradient_stderr->norm(), 0.02 * t.gradient.norm());
    for (const CellMeasurement& m : MeasureGroup(*env, 8, 1500, 17, 2, variants)) {
      std::cout << spec["name"] << " " << spec["policy"] << " " << Name(m) << ": max_z "
                << m.MaxZ().value() << "\n";
      EXPECT_LT(m.MaxZ().value(), kZ) << spec.dump() << " " << Name(m);
    }
  }
}

TEST(CartpoleSweep, BitIdenticalForOneAndTwoThreads) {
  std::vector<Variant> variants;
  for (BaselineKind k :
       {BaselineKind::kNone, BaselineKind::kLoo, BaselineKind::kOptimalBatch, BaselineKind::kTime,
        BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch})
    variants.push_back({{k}, true, 1.0});
  // The group alone (MeasureGroup would also compute the references, which have their own test).
  auto run = [&](const EnvModel& env, int threads) {
    GroupPlan plan;
    plan.key = {3, Hash64("threads")};
    plan.batch_size = 4;
    plan.replicates = 64;
    plan.threads = threads;
    plan.variants = variants;
    plan.optimal_b.assign(variants.size(), 0.0);
    plan.truths.assign(variants.size(), Eigen::VectorXd::Zero(env.NumParams()));
    plan.needs = NeedsOf(variants);
    return env.Run(plan);
  };
  for (const nlohmann::json& spec : {kSoftmax, kGaussian}) {
    const auto env = Env(spec);
    const GroupResult one = run(*env, 1), two = run(*env, 2);
    for (size_t i = 0; i < variants.size(); ++i) {
      const std::string name = spec.dump() + " " + BaselineLabel(variants[i].baseline);
      EXPECT_EQ(one.variants[i].all.Mean(), two.variants[i].all.Mean()) << name;
      EXPECT_EQ(one.variants[i].all.Covariance(), two.variants[i].all.Covariance()) << name;
      EXPECT_EQ(one.variants[i].block_totals, two.variants[i].block_totals) << name;
    }
    EXPECT_EQ(one.steps, two.steps);
  }
}

// ---- The dense fitted value ----

using Features = DenseValueFeatures<CartpoleObs>;
using Fit = detail::DenseFit<Features::kCount, Features::kFree>;

TEST(DenseValueFit, FeaturesAreTheDocumentedMonomials) {
  static_assert(Features::kCount == 17 && Features::kFree == 3);
  Features::Vector phi;
  Features::Compute({1, 2, 3, 5}, 50, 1.0 / 200, phi);
  Features::Vector want;
  want << 1, 0.25, 0.0625, 1, 2, 3, 5, 1, 2, 3, 5, 4, 6, 10, 9, 15, 25;
  EXPECT_EQ(phi, want);
}

TEST(DenseValueFit, SolvesTheDocumentedRidgeSystemAndBothWaysOfAddingAgree) {
  Stream rng({1, Hash64("dense fit")}, Purpose::kTest, 0, 0);
  Fit by_step, by_episode;
  by_step.Clear();
  by_episode.Clear();
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(17, 17);
  Eigen::VectorXd b0 = Eigen::VectorXd::Zero(17), b1 = Eigen::VectorXd::Zero(17);
  int steps = 0;
  for (int ep = 0; ep < 6; ++ep) {
    const int len = 5 + ep * 3;
    double rb = 0, db = 0;
    std::vector<Features::Vector> phis;
    std::vector<double> rbs, dbs;
    by_episode.BeginEpisode();
    for (int t = 0; t < len; ++t) {
      Features::Vector phi;
      Features::Compute({0.1 * rng.Normal(), rng.Normal(), 0.05 * rng.Normal(), rng.Normal()}, t,
                        1.0 / 40, phi);
      by_episode.AddStep(phi, rb, db);
      phis.push_back(phi);
      rbs.push_back(rb);
      dbs.push_back(db);
      rb += 1 + rng.Uniform();  // any rewards
      db += 1;
    }
    by_episode.EndEpisode(rb, db);
    for (int t = 0; t < len; ++t) {
      by_step.Add(phis[t], rb - rbs[t], db - dbs[t]);
      a += phis[t] * phis[t].transpose();
      b0 += (rb - rbs[t]) * phis[t];
      b1 += (db - dbs[t]) * phis[t];
      ++steps;
    }
  }
  by_step.Solve();
  by_episode.Solve();
  // The documented system: A_kk *= 1 + 1e-9 for the first 3 features, 1 + 100 / steps otherwise.
  for (int k = 0; k < 17; ++k) a(k, k) *= 1 + (k < 3 ? 1e-9 : 100.0 / steps);
  const Eigen::VectorXd want0 = a.ldlt().solve(b0), want1 = a.ldlt().solve(b1);
  EXPECT_LT((by_step.beta0 - want0).norm(), 1e-8 * want0.norm());
  EXPECT_LT((by_step.beta1 - want1).norm(), 1e-8 * want1.norm());
  EXPECT_LT((by_episode.beta0 - want0).norm(), 1e-8 * want0.norm());
  EXPECT_LT((by_episode.beta1 - want1).norm(), 1e-8 * want1.norm());
}

TEST(DenseValueFit, FitsATargetInTheFreeFeaturesExactly) {
  // Targets w_t = T - t (what every cart-pole episode has) lie in span{1, tau}: recovered exactly.
  Fit fit;
  fit.Clear();
  for (int len : {7, 12, 30})
    for (int t = 0; t < len; ++t) {
      Features::Vector phi;
      Features::Compute({0.01 * t, -0.02 * t, 0.003 * t * t, 0.1}, t, 1.0 / 200, phi);
      fit.Add(phi, 20.0 - t, 20.0 - t);
    }
  fit.Solve();
  for (int t : {0, 5, 25}) {
    Features::Vector phi;
    Features::Compute({0, 0, 0, 0.1}, t, 1.0 / 200, phi);
    EXPECT_NEAR(fit.Fit0(phi), 20.0 - t, 1e-6);
  }
}

TEST(DenseValueFit, TheRolloutAllocatesNothingOnceWarm) {
  if (!pgvar_test::kCountsAllocations)
    GTEST_SKIP() << "no allocation counter under ThreadSanitizer";
  const LinearSoftmaxPolicy policy;
  Cartpole env;
  BatchNeeds needs;
  needs.norms = needs.time = needs.fitted = needs.fitted_same_batch = true;
  const BatchRollout<Cartpole, LinearSoftmaxPolicy> rollout(policy, needs, nullptr, 0);
  RolloutScratch<CartpoleObs, int> scratch;
  BatchSums sums;
  const StreamKey key{5, 5};
  for (uint64_t r = 0; r < 20; ++r)
    rollout.Run(env, key, r, 16, scratch, sums);  // grow the buffers
  const long before = g_news.load();
  for (uint64_t r = 0; r < 20; ++r) rollout.Run(env, key, r, 16, scratch, sums);  // same lengths
  EXPECT_EQ(g_news.load() - before, 0);
}

// A vector observation has no value table: asking for the value channel is refused (it was a
// silent zero), and the fitted baselines follow from DenseValueFeatures, not from a claim.
TEST(DenseValueFit, TheRolloutRefusesAValueChannelItCannotCompute) {
  const LinearSoftmaxPolicy policy;
  BatchNeeds needs;
  needs.value = true;
  const ValueTable table{.states = 1, .v0 = {0.0}, .v1 = {0.0}};
  EXPECT_THROW((BatchRollout<Cartpole, LinearSoftmaxPolicy>(policy, needs, &table, 1)),
               std::logic_error);
  static_assert(!kRolloutSupportOf<CartpoleObs>.state_tables);
  static_assert(kRolloutSupportOf<CartpoleObs>.dense_fit);
}

// ---- Finite differences ----

FdCheckEnv FdCheck(const nlohmann::json& spec, double eps, int64_t episodes) {
  const SweepConfig c = ParseConfig({{"seed", 7}, {"envs", {spec}}});
  FdCheckOptions o;
  o.eps = eps;
  o.episodes = episodes;
  o.threads = 2;
  const std::vector<FdCheckEnv> r = RunFdCheck(c, o);
  std::cout << FdCheckText(r, o);
  return r[0];
}

// Agreement, and a check with teeth: the combined standard error is below 10% of |grad|, so a
// wrong gradient (a sign, a factor) would show.
void ExpectAgreement(const FdCheckEnv& r) {
  double se2 = 0, g2 = 0;
  for (const FdCheckComponent& c : r.components) {
    EXPECT_LT(std::abs(c.z), kZ) << c.name << ": fd " << c.fd << " +- " << c.fd_stderr << ", score "
                                 << c.score << " +- " << c.score_stderr;
    se2 += c.fd_stderr * c.fd_stderr + c.score_stderr * c.score_stderr;
    g2 += c.score * c.score;
  }
  std::printf("max |z| %.2f, |combined stderr| / |grad| = %.3f\n", r.max_abs_z,
              std::sqrt(se2 / g2));
  EXPECT_LT(std::sqrt(se2 / g2), 0.10);
}

TEST(CartpoleFdCheck, GaussianPolicyAgreesWithin4Sigma) {
  const FdCheckEnv r = FdCheck(kGaussian, 0.1, 20000);
  ExpectAgreement(r);
  RecordProperty("max_abs_z", std::to_string(r.max_abs_z));
}

// eps = 0.1 and 2e4 episodes per side: with common random numbers a flip of a discrete action
// is a rare jump of the episode length, so the variance of the difference grows as 1/eps.
TEST(CartpoleFdCheck, SoftmaxPolicyAgreesAtLargerEpsAndBatch) {
  const FdCheckEnv r = FdCheck(kSoftmax, 0.1, 20000);
  ExpectAgreement(r);
  RecordProperty("max_abs_z", std::to_string(r.max_abs_z));
}

TEST(CartpoleFdCheck, CommonRandomNumbersAndThreadCountDoNotChangeReturns) {
  const auto env = Env(kGaussian);
  const Eigen::VectorXd theta = env->PolicyParams();
  EXPECT_EQ(env->ReturnsAt(theta, {1, 2}, 300, 1), env->ReturnsAt(theta, {1, 2}, 300, 2));
  Eigen::VectorXd moved = theta;
  moved[3] += 1e-12;  // too small to change any episode's length
  EXPECT_EQ(env->ReturnsAt(moved, {1, 2}, 300, 2), env->ReturnsAt(theta, {1, 2}, 300, 2));
  EXPECT_NE(env->ReturnsAt(theta, {1, 3}, 300, 2), env->ReturnsAt(theta, {1, 2}, 300, 2));
}

// ---- pgvar fdcheck through the binary ----

class FdCheckCli : public BinaryTest {
 protected:
  Outcome Run(const std::string& args) { return BinaryTest::Run("fdcheck " + args); }
  void ExpectRejected(const std::string& args, const std::string& message) {
    const Outcome o = Run(args);
    EXPECT_EQ(o.status, 2) << o.err;
    EXPECT_NE(o.err.find(message), std::string::npos) << "stderr was: " << o.err;
    EXPECT_TRUE(o.out.empty()) << o.out;
  }
  fs::path dir_;
};

TEST_F(FdCheckCli, BadInputIsExitStatus2WithAPathNamedMessage) {
  const std::string good = Write("good.json", R"({"envs": [{"name": "cartpole_analytic"}]})");
  ExpectRejected(
      Write("bandit.json", R"({"envs": [{"name": "bandit", "means": [0, 1]}]})"),
      "pgvar: error: envs[0]: env \"bandit\" (bandit) cannot rerun its episodes at perturbed "
      "parameters, so fdcheck does not support it (supported: " +
          pgvar::EnvNamesWhere([](const pgvar::EnvModel& e) { return e.SupportsFiniteDiff(); }) +
          ")");
  ExpectRejected(
      Write("bad.json", R"({"envs": [{"name": "cartpole", "weights": [[0,0,0,0,0],[0,0,0,0]]}]})"),
      "pgvar: error: envs[0].weights[1]: expected 5 numbers, got 4");
  ExpectRejected(good + " --eps -1", "--eps");
  ExpectRejected(good + " --eps 0", "--eps");
  ExpectRejected(good + " --episodes 1", "--episodes");
  ExpectRejected((dir_ / "missing.json").string(), "missing.json");
  ExpectRejected(good + " --out " + (dir_ / "no" / "such" / "dir.json").string(),
                 "cannot write here");
  const Outcome o = Run("");
  EXPECT_EQ(o.status, 2);
}

TEST_F(FdCheckCli, PrintsATableAndWritesAReport) {
  const std::string config =
      Write("c.json", R"({"seed": 4, "envs": [{"name": "cartpole_analytic", "label": "an"}]})");
  const std::string report = (dir_ / "fd.json").string();
  const Outcome o = Run(config + " --episodes 400 --eps 0.2 --threads 2 --out " + report);
  EXPECT_EQ(o.status, 0) << o.out << o.err;
  EXPECT_NE(o.out.find("## an (cartpole_analytic, softmax policy)"), std::string::npos) << o.out;
  EXPECT_NE(o.out.find("right.theta_dot"), std::string::npos) << o.out;
  const nlohmann::json j = nlohmann::json::parse(Read(report));
  EXPECT_EQ(j["schema"], "pgvar-fdcheck/1");
  ASSERT_EQ(j["envs"].size(), 1u);
  EXPECT_EQ(j["envs"][0]["components"].size(), 10u);
  EXPECT_EQ(j["envs"][0]["finite_difference_episodes"], 400);
  EXPECT_EQ(j["meta"]["eps"], 0.2);
  // The same with one thread: the same numbers.
  const std::string report1 = (dir_ / "fd1.json").string();
  EXPECT_EQ(Run(config + " --episodes 400 --eps 0.2 --threads 1 --out " + report1).status, 0);
  const nlohmann::json j1 = nlohmann::json::parse(Read(report1));
  EXPECT_EQ(j1["envs"][0]["components"], j["envs"][0]["components"]);
}

}  // namespace
}  // namespace pgvar
