// pgvar train: its config, the envs' training hooks, the learning itself, and the report.
#include "train/train.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "config/json_check.h"
#include "stats/stats.h"
#include "testing/binary_test_fixture.h"
#include "train/train_config.h"
#include "train/train_report.h"

namespace pgvar {
namespace {

const char* kBanditEnv =
    R"({"name": "bandit", "label": "b", "means": [0, 0.2, 0.4, 0.6, 0.8, 1.0], "stddev": 1.0})";

nlohmann::json Config(const std::string& env, const std::string& extra, const std::string& train) {
  return nlohmann::json::parse(R"({"seed": 3, "envs": [)" + env + "]" +
                               (extra.empty() ? "" : ", " + extra) + R"(, "train": )" + train +
                               "}");
}

std::string ConfigErrorOf(const nlohmann::json& j) {
  try {
    ParseTrainConfig(j);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(TrainConfig, EveryBadFieldIsNamedByItsPath) {
  EXPECT_EQ(ConfigErrorOf(nlohmann::json::parse(std::string(R"({"envs": [)") + kBanditEnv + "]}"))
                .rfind("train: required", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"optimizer": "rmsprop"})"))
                .rfind("train.optimizer:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"learning_rates": [0.1, -1]})"))
                .rfind("train.learning_rates[1]:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"learning_rates": [0.1, 0.1]})"))
                .rfind("train.learning_rates[1]:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"seeds": 1})")).rfind("train.seeds:", 0), 0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"target": 1.5})")).rfind("train.target:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"iterations": 10, "eval_every": 11})"))
                .rfind("train.eval_every:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"iterations": 10, "budget_episodes": 640})"))
                .rfind("train.iterations:", 0),
            0u);
  EXPECT_EQ(
      ConfigErrorOf(Config(kBanditEnv, R"("batch_sizes": [4, 64])", R"({"budget_episodes": 32})"))
          .rfind("train.budget_episodes:", 0),
      0u);
  EXPECT_EQ(ConfigErrorOf(Config(kBanditEnv, "", R"({"speed": 1})")).rfind("train", 0), 0u);
  EXPECT_EQ(ConfigErrorOf(Config(R"({"name": "chain", "learning_rates": [0]})", "", "{}"))
                .rfind("envs[0].learning_rates[0]:", 0),
            0u);
  const TrainConfig own =
      ParseTrainConfig(Config(R"({"name": "chain", "learning_rates": [0.3, 0.7]})", "", "{}"));
  EXPECT_EQ(own.train.LearningRatesOf(0), (std::vector<double>{0.3, 0.7}));
  EXPECT_EQ(PlanTraining(own).size(), 14u);  // the 7 default batch sizes x 2 learning rates
  EXPECT_EQ(
      ConfigErrorOf(Config(kBanditEnv, "",
                           R"({"iterations": 10, "learning_rates": [0.5], "optimizer": "adam"})")),
      "");
}

// Training follows only the estimators of the batch-sums path, and does not decompose: a config
// asking for an estimator axis or for "decompose" is refused at its path, not silently followed
// with the plain estimator.
TEST(TrainConfig, EstimatorAxesAndTheDecompositionAreRefusedAtTheirPath) {
  const char* chain = R"({"name": "chain", "label": "c", "horizon": 5})";
  EXPECT_EQ(
      ConfigErrorOf(Config(chain,
                           R"("reward_to_go": [true], "baselines": ["value"], "gae_lambda": [0.9])",
                           "{}"))
          .rfind("gae_lambda: pgvar train follows", 0),
      0u);
  EXPECT_EQ(ConfigErrorOf(
                Config(R"({"name": "chain", "reward_to_go": [true], "estimator_discount": [0.9]})",
                       "", "{}"))
                .rfind("envs[0].estimator_discount:", 0),
            0u);
  EXPECT_EQ(ConfigErrorOf(Config(R"({"name": "chain", "decompose": true})", "", "{}"))
                .rfind("envs[0].decompose:", 0),
            0u);
  // The defaults, written out, are the default estimator: accepted. So is the env's own discount
  // as estimator_discount, which is the null cell (estimator_axes.h, CheckAxesFor).
  EXPECT_EQ(
      ConfigErrorOf(Config(
          chain, R"("estimators": ["score_function"], "normalize_advantages": [false])", "{}")),
      "");
  EXPECT_EQ(ConfigErrorOf(Config(
                R"({"name": "chain", "discount": 0.9, "estimator_discount": [0.9]})", "", "{}")),
            "");
}

// The cart-pole's Monte Carlo evaluation (on the pool's threads, ForEachOnPool) gives the same
// returns and entropies on one thread and on two.
TEST(TrainHooks, EvaluationIsTheSameForAnyThreadCount) {
  const auto cart = MakeEnv(nlohmann::json::parse(R"({"name": "cartpole", "max_steps": 40})"), "e");
  const EnvModel::EvaluationEpisodes one = cart->Evaluate({3, 4}, 48, 1),
                                     two = cart->Evaluate({3, 4}, 48, 2);
  EXPECT_EQ(one.returns, two.returns);
  EXPECT_EQ(one.entropies, two.entropies);
  EXPECT_GT(*std::max_element(one.returns.begin(), one.returns.end()),
            *std::min_element(one.returns.begin(), one.returns.end()));  // the episodes differ
}

TEST(TrainConfig, BudgetSetsTheIterationsAndOneEpisodeGridOfEvaluations) {
  const TrainConfig c = ParseTrainConfig(Config(kBanditEnv, R"("batch_sizes": [4, 16, 64])",
                                                R"({"budget_episodes": 6400, "eval_every": 5})"));
  EXPECT_EQ(c.train.IterationsAt(4), 1600);
  EXPECT_EQ(c.train.IterationsAt(64), 100);
  EXPECT_EQ(c.train.EvalEveryAt(64, 64), 5);
  EXPECT_EQ(c.train.EvalEveryAt(4, 64), 80);  // 320 episodes apart at every N
}

// The parameter vector the envs expose is the gradient's layout: a finite difference of the exact
// J along each coordinate of WithPolicyParams matches the oracle's gradient component.
void ExpectLayoutMatchesGradient(const std::string& spec) {
  const auto env = MakeEnv(nlohmann::json::parse(spec), "envs[0]");
  const Eigen::VectorXd theta = env->PolicyParams();
  const Eigen::VectorXd grad = env->Oracle()->Gradient(0.0);
  const double h = 1e-6;
  for (int k = 0; k < theta.size(); ++k) {
    Eigen::VectorXd up = theta, down = theta;
    up[k] += h;
    down[k] -= h;
    const double fd = (env->WithPolicyParams(up)->Oracle()->Objective(0) -
                       env->WithPolicyParams(down)->Oracle()->Objective(0)) /
                      (2 * h);
    EXPECT_NEAR(fd, grad[k], 1e-6 * (1 + std::abs(grad[k]))) << spec << " component " << k;
  }
  EXPECT_EQ(env->WithPolicyParams(theta)->Params(), env->Params());
  EXPECT_EQ(env->WithPolicyParams(theta)->Label(), env->Label());
}

TEST(TrainHooks, PolicyParamsAreTheGradientsLayout) {
  ExpectLayoutMatchesGradient(
      R"({"name": "bandit", "means": [0, 0.5, 1], "logits": [0.3, -0.2, 0.1]})");
  ExpectLayoutMatchesGradient(
      R"({"name": "chain", "states": 3, "horizon": 6, "logits": [[0.1, -0.4], [0.5, 0.2], [-0.3, 0.7]]})");
  ExpectLayoutMatchesGradient(
      R"({"name": "lqr", "horizon": 5, "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]],
      "Q": [[1, 0], [0, 0.1]], "R": [[0.01]], "W": [[1e-3, 0], [0, 1e-3]], "x0_mean": [1, 0],
      "x0_cov": [[0.1, 0], [0, 0.1]], "K": [[0.8, 1.2]], "log_std": -1})");
  ExpectLayoutMatchesGradient(
      R"({"name": "tabular", "map": ["SFH", "FFG"], "horizon": 8, "logits": [[0.1, -0.4, 0.2, 0],
      [0.5, 0.2, 0, 0.3], [0, 0, 0, 0], [-0.3, 0.7, 0.1, 0], [0.2, 0.2, -0.5, 0], [0, 0, 0, 0]]})");
}

TEST(TrainHooks, BestObjectives) {
  const auto bandit = MakeEnv(nlohmann::json::parse(kBanditEnv), "e");
  EXPECT_EQ(*bandit->BestObjective(), 1.0);
  // The chain's J* is the best deterministic stationary policy's: with these rewards (large 10 at
  // the end, small 2 back) always forward (logits +-40 make it deterministic in double precision).
  const auto chain = MakeEnv(nlohmann::json::parse(R"({"name": "chain"})"), "e");
  const double best = *chain->BestObjective();
  Eigen::VectorXd forward(10);
  for (int s = 0; s < 5; ++s) forward[2 * s] = -40, forward[2 * s + 1] = 40;
  EXPECT_NEAR(chain->WithPolicyParams(forward)->Oracle()->Objective(0), best, 1e-9 * best);
  EXPECT_GT(best, chain->Oracle()->Objective(0));
  const auto cart = MakeEnv(nlohmann::json::parse(R"({"name": "cartpole", "max_steps": 80})"), "e");
  EXPECT_EQ(*cart->BestObjective(), 80);
  // The Riccati optimum bounds every stationary linear Gaussian policy.
  const auto lqr =
      MakeEnv(nlohmann::json::parse(R"({"name": "lqr", "horizon": 20, "A": [[1, 0.1], [0, 1]],
      "B": [[0], [0.1]], "Q": [[1, 0], [0, 0.1]], "R": [[0.01]], "W": [[1e-3, 0], [0, 1e-3]],
      "x0_mean": [1, 0], "x0_cov": [[0.1, 0], [0, 0.1]], "K": [[0.8, 1.2]], "log_std": -1})"),
              "e");
  const double lqr_best = *lqr->BestObjective();
  for (const Eigen::Vector3d& theta : {Eigen::Vector3d(0.8, 1.2, -1), Eigen::Vector3d(5, 3, -6),
                                       Eigen::Vector3d(10, 4.5, -8), Eigen::Vector3d(2, 2, -3)})
    EXPECT_LT(lqr->WithPolicyParams(theta)->Oracle()->Objective(0), lqr_best);
  // A table's J* is the time-dependent dynamic program's: on a non-slippery map the shortest path
  // reaches the goal surely, and a near-deterministic policy along it attains it.
  const auto grid = MakeEnv(
      nlohmann::json::parse(R"({"name": "tabular", "map": ["SFF", "HFG"], "slippery": false})"),
      "e");
  EXPECT_NEAR(*grid->BestObjective(), 1.0, 1e-12);
  Eigen::VectorXd path = Eigen::VectorXd::Constant(24, -40);  // RIGHT, RIGHT, DOWN
  path[0 * 4 + 2] = path[1 * 4 + 2] = path[2 * 4 + 1] = 40;
  EXPECT_NEAR(grid->WithPolicyParams(path)->Oracle()->Objective(0), 1.0, 1e-9);
}

// On FrozenLake-v1, SGD on the estimate raises the exact J along the way (the curve is the
// oracle's J, not an estimate) above its start.
TEST(Train, FrozenLakeLearnsWithTheExactObjectiveAlongTheWay) {
  const TrainConfig c = ParseTrainConfig(
      Config(R"({"name": "tabular", "label": "fl", "preset": "FrozenLake-v1"})",
             R"("batch_sizes": [16], "baselines": ["value"], "reward_to_go": [true])",
             R"({"iterations": 200, "learning_rates": [4], "seeds": 8, "eval_every": 10})"));
  const std::vector<TrainRun> runs = PlanTraining(c);
  const auto curves = TrainAll(c, runs, 2);
  const nlohmann::json report = TrainReport(c, runs, curves, nlohmann::json::object());
  const double j0 = report["envs"][0]["objective_start"];
  EXPECT_NEAR(j0, c.sweep.envs[0]->Oracle()->Objective(0), 1e-15);
  const nlohmann::json& r = report["runs"][0];
  const double final_mean = r["final_objective"]["mean"], ci = r["final_objective"]["ci95"];
  EXPECT_GT(final_mean - ci, j0);  // its 95% interval over the seeds above the start
  EXPECT_LE(final_mean, *c.sweep.envs[0]->BestObjective());
}

TEST(TrainHooks, EntropyOfUniformPolicies) {
  EXPECT_NEAR(*MakeEnv(nlohmann::json::parse(kBanditEnv), "e")->PolicyEntropy(), std::log(6.0),
              1e-12);
  EXPECT_NEAR(*MakeEnv(nlohmann::json::parse(R"({"name": "chain"})"), "e")->PolicyEntropy(),
              std::log(2.0), 1e-12);
  const auto cart = MakeEnv(nlohmann::json::parse(R"({"name": "cartpole", "max_steps": 50})"), "e");
  const EnvModel::EvaluationEpisodes e = cart->Evaluate({1, 2}, 8, 1);
  for (double h : e.entropies)
    EXPECT_NEAR(h, std::log(2.0), 1e-12);  // W = 0: a fair coin everywhere
}

const char* kBandit10 =
    R"({"name": "bandit", "label": "b10", "means": [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]})";

TrainConfig SmallBandit(int seeds, const std::string& optimizer = "sgd", int iterations = 60) {
  return ParseTrainConfig(Config(
      kBandit10, R"("batch_sizes": [8], "reward_offsets": [0, 100], "baselines": ["none", "loo"])",
      R"({"iterations": )" + std::to_string(iterations) + R"(, "learning_rates": [1], "seeds": )" +
          std::to_string(seeds) + R"(, "eval_every": 5, "optimizer": ")" + optimizer + R"("})"));
}

TEST(Train, SameCurvesForAnyThreadCount) {
  const TrainConfig c = SmallBandit(6, "adam");
  const std::vector<TrainRun> runs = PlanTraining(c);
  ASSERT_EQ(runs.size(), 4u);
  const auto one = TrainAll(c, runs, 1), two = TrainAll(c, runs, 2);
  for (size_t r = 0; r < runs.size(); ++r)
    for (int s = 0; s < 6; ++s) {
      EXPECT_EQ(one[r][s].objective, two[r][s].objective);
      EXPECT_EQ(one[r][s].first_estimate, two[r][s].first_estimate);
    }
}

TEST(Train, VariantsShareTheirFirstBatchAndThenPart) {
  const TrainConfig c = SmallBandit(2);
  const std::vector<TrainRun> runs =
      PlanTraining(c);  // (offset 0: none, loo), (offset 100: none, loo)
  const auto curves = TrainAll(c, runs, 1);
  // The same episodes scored two ways: none at offset 100 minus none at offset 0 is 100 S.
  const Eigen::VectorXd& g0 = curves[0][0].first_estimate;
  EXPECT_NE(g0, curves[2][0].first_estimate);
  // loo differs from none by a baseline, the episodes being the same: the difference is a
  // combination of the episodes' scores, and it vanishes in expectation; here, just that the two
  // seeds of one variant got other episodes.
  EXPECT_NE(curves[0][0].first_estimate, curves[0][1].first_estimate);
  EXPECT_EQ(curves[1][0].objective[0], curves[3][0].objective[0]);  // one theta_0, one J
  EXPECT_NE(curves[1][0].objective.back(), curves[3][0].objective.back());
}

// The lecture's claim, measured: SGD on the estimate raises the exact J, and at offset 100 the
// leave-one-out baseline gets to 90% of the way to the best arm sooner than no baseline, by a
// sign test over paired seeds the report itself carries.
TEST(Train, BaselineLearnsFasterAtALargeOffsetAndCurvesRise) {
  const TrainConfig c = SmallBandit(32, "sgd", 100);
  const std::vector<TrainRun> runs = PlanTraining(c);
  const auto curves = TrainAll(c, runs, 2);
  const nlohmann::json report = TrainReport(c, runs, curves, nlohmann::json::object());
  const double j0 = report["envs"][0]["objective_start"];
  for (const nlohmann::json& r : report["runs"]) {
    if (r["reward_offset"] != 0) continue;  // at offset 100 no baseline may wander off
    const double final_mean = r["final_objective"]["mean"], ci = r["final_objective"]["ci95"];
    EXPECT_GT(final_mean - ci, j0) << r["baseline"];
  }
  const nlohmann::json& loo100 = report["runs"][3];
  ASSERT_EQ(loo100["baseline"], "loo");
  ASSERT_EQ(loo100["reward_offset"], 100);
  EXPECT_GT(loo100["vs_none"]["sooner"].get<int>(), loo100["vs_none"]["later"].get<int>());
  EXPECT_LT(loo100["vs_none"]["sign_test_p"].get<double>(), 0.01);
  EXPECT_GT(loo100["iterations_to_target"]["reached_fraction"].get<double>(),
            report["runs"][2]["iterations_to_target"]["reached_fraction"].get<double>());
}

TEST(TrainReport, IterationsToTargetAgreeWithTheCurve) {
  const TrainConfig c = SmallBandit(8);
  const std::vector<TrainRun> runs = PlanTraining(c);
  const auto curves = TrainAll(c, runs, 1);
  const nlohmann::json report = TrainReport(c, runs, curves, nlohmann::json::object());
  const double target = report["envs"][0]["target_value"];
  EXPECT_NEAR(target,
              report["envs"][0]["objective_start"].get<double>() +
                  0.9 * (0.9 - report["envs"][0]["objective_start"].get<double>()),
              1e-12);
  for (size_t r = 0; r < runs.size(); ++r)
    for (size_t s = 0; s < curves[r].size(); ++s) {
      const nlohmann::json& k = report["runs"][r]["iterations_to_target"]["per_seed"][s];
      EXPECT_EQ(report["runs"][r]["curve"]["objective_per_seed"][s].get<std::vector<double>>(),
                curves[r][s].objective);
      const TrainCurve& cv = curves[r][s];
      for (size_t p = 0; p < cv.iteration.size(); ++p) {
        if (k.is_number() && cv.iteration[p] == k.get<int>()) {
          EXPECT_GE(cv.objective[p], target);
          break;
        }
        EXPECT_LT(cv.objective[p], target);  // before the crossing, or never reached
      }
    }
  EXPECT_EQ(nlohmann::json::parse(TrainReportText(report)), report);  // the text round-trips
  EXPECT_EQ(FirstReaching({0, 5, 10}, {0.1, 0.5, 0.9}, 0.5), 5);
  EXPECT_EQ(FirstReaching({0, 5, 10}, {0.1, 0.5, 0.9}, 0.95), -1);
}

class TrainBinary : public BinaryTest {};

TEST_F(TrainBinary, BadConfigExits2AndWritesNothing) {
  const std::string cfg =
      Write("c.json", Config(kBanditEnv, "", R"({"optimizer": "rmsprop"})").dump());
  const Outcome o = Run("train " + cfg + " --out " + (dir_ / "r.json").string());
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("train.optimizer"), std::string::npos) << o.err;
  EXPECT_FALSE(std::filesystem::exists(dir_ / "r.json"));
}

TEST_F(TrainBinary, ReportIsTheSameOnOneAndTwoThreadsAndTabulates) {
  const std::string cfg = Write(
      "c.json",
      Config(R"({"name": "chain", "label": "c", "horizon": 10})",
             R"("batch_sizes": [4, 8], "reward_to_go": [false, true])",
             R"({"budget_episodes": 320, "learning_rates": [0.05], "seeds": 4, "eval_every": 4})")
          .dump());
  ASSERT_EQ(Run("train " + cfg + " --threads 1 --out " + (dir_ / "a.json").string()).status, 0);
  ASSERT_EQ(Run("train " + cfg + " --threads 2 --out " + (dir_ / "b.json").string()).status, 0);
  nlohmann::json a = nlohmann::json::parse(Read((dir_ / "a.json").string())),
                 b = nlohmann::json::parse(Read((dir_ / "b.json").string()));
  EXPECT_EQ(a["schema"], "pgvar-train/1");
  EXPECT_EQ(a["runs"].dump(), b["runs"].dump());
  EXPECT_EQ(a["budget"].dump(), b["budget"].dump());
  EXPECT_EQ(a["budget"]["critical_batch"].size(), 2u);
  const Outcome t = Run("table " + (dir_ / "a.json").string());
  EXPECT_EQ(t.status, 0);
  EXPECT_NE(t.out.find("### c · offset 0 · learning rate 0.05 · iterations to target"),
            std::string::npos)
      << t.out;
}

// The table of a training comparison cannot mislead: a variant that reached the target in 4 of 24
// seeds, early and by luck, is shown with its share and a median beyond the budget, not as the
// faster one; the final J and the sign test against none stand beside it.
TEST(TrainTable, AVariantThatReachedTheTargetInFewerSeedsIsNeverShownFaster) {
  auto run = [](const std::string& baseline, std::vector<nlohmann::json> per_seed, double final_j) {
    int reached = 0;
    double sum = 0;
    for (const nlohmann::json& x : per_seed)
      if (x.is_number()) ++reached, sum += x.get<double>();
    nlohmann::json r = {{"label", "b"},
                        {"reward_offset", 20.0},
                        {"learning_rate", 1.0},
                        {"baseline", baseline},
                        {"reward_to_go", false},
                        {"batch_size", 16},
                        {"iterations", 200},
                        {"iterations_to_target",
                         {{"per_seed", per_seed},
                          {"reached_fraction", reached / 24.0},
                          {"mean", sum / reached},
                          {"ci95", 12.0}}},
                        {"final_objective", {{"mean", final_j}, {"ci95", 0.01}}}};
    return r;
  };
  std::vector<nlohmann::json> lucky(24, nullptr), steady(24, 30);
  for (int k = 0; k < 4; ++k) lucky[k] = 9;
  nlohmann::json loo = run("loo", steady, 0.85);
  loo["vs_none"] = {{"sooner", 20}, {"later", 4}, {"ties", 0}, {"sign_test_p", 0.0015}};
  const nlohmann::json report = {{"runs", {run("none", lucky, 0.32), loo}},
                                 {"envs",
                                  {{{"label", "b"},
                                    {"objective_start", 0.38},
                                    {"objective_best", 0.9},
                                    {"target_value", 0.8},
                                    {"evaluation", "exact"}}}}};
  const std::string md = RenderTrainTable(report, "md");
  EXPECT_NE(md.find("| 16 | 4/24 · median > 200 · J 0.32 ± 0.01 | 24/24 · median 30 · J 0.85 ± "
                    "0.01 · vs none 20↑ 4↓ p 0.0015 |"),
            std::string::npos)
      << md;
  EXPECT_NE(md.find("J(θ₀) = 0.38 · J* = 0.9 · target 0.8 (exact J, at offset 0)"),
            std::string::npos)
      << md;
  // Exactly half reached it: the median is above the mean of the last to reach it and the budget.
  std::vector<nlohmann::json> half(24, nullptr);
  for (int k = 0; k < 12; ++k) half[k] = 10 + 5 * k;  // the 12th at 65
  const std::string md_half =
      RenderTrainTable(nlohmann::json{{"runs", {run("none", half, 0.5)}}}, "md");
  EXPECT_NE(md_half.find("12/24 · median > 132.5 ·"), std::string::npos) << md_half;
  const std::string csv = RenderTrainTable(report, "csv");
  EXPECT_NE(csv.find("b,20,1,16,none,9,12,0.16666666666666666,4,24,,0.32000000000000001,0.01,,,"),
            std::string::npos)
      << csv;
}

}  // namespace
}  // namespace pgvar
