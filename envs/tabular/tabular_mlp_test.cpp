// A network policy over one-hot states on a finite MDP (policy/one_hot_mlp.h,
// tabular_mlp_oracle.h): its exact gradient against finite differences of its exact objective,
// its b* against the trace it minimises, the network with no hidden layer against the tabular
// softmax it is, and the sweep's Monte Carlo cells against the exact oracle (means per component
// within Bonferroni limits from the exact covariance, total variances within 4 standard errors),
// bit-identical for 1 and 2 threads.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "config/config.h"
#include "config/json_check.h"
#include "model/env_model.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

using nlohmann::json;

json ChainMlp(json hidden, const char* activation) {
  json policy = {
      {"type", "mlp"}, {"hidden", hidden}, {"init", {{"seed", 3}, {"output_gain", 1.0}}}};
  if (!hidden.empty()) policy["activation"] = activation;  // none without a hidden layer
  return {{"name", "chain"}, {"label", "chain-mlp"}, {"horizon", 12}, {"policy", policy}};
}

json FrozenLakeMlp() {
  return {{"name", "tabular"},
          {"label", "fl-mlp"},
          {"preset", "FrozenLake-v1"},
          {"horizon", 30},
          {"policy",
           {{"type", "mlp"},
            {"hidden", {6}},
            {"activation", "relu"},
            {"init", {{"scheme", "glorot"}, {"seed", 5}, {"output_gain", 2.0}}}}}};
}

TEST(TabularMlp, ExactGradientIsTheDerivativeOfTheExactObjective) {
  for (const json& spec : {ChainMlp({5, 4}, "tanh"), FrozenLakeMlp()}) {
    const auto env = MakeEnv(spec, "envs[0]");
    const Eigen::VectorXd theta = env->PolicyParams();
    for (double offset : {0.0, 1.0}) {
      const Eigen::VectorXd g = env->Oracle()->Gradient(offset);
      ASSERT_EQ(g.size(), theta.size());
      const double h = 1e-5;
      double worst = 0;
      for (Eigen::Index k = 0; k < theta.size(); ++k) {
        Eigen::VectorXd up = theta, down = theta;
        up[k] += h;
        down[k] -= h;
        const double fd = (env->WithPolicyParams(up)->Oracle()->Objective(offset) -
                           env->WithPolicyParams(down)->Oracle()->Objective(offset)) /
                          (2 * h);
        worst = std::max(worst, std::abs(fd - g[k]));
        ASSERT_NEAR(fd, g[k], 1e-7 * (1 + g.norm())) << spec["label"] << " parameter " << k;
      }
      RecordProperty(spec["label"].get<std::string>() + "_worst_abs_error", std::to_string(worst));
    }
  }
}

// With no hidden layer the network is z(s) = W e_s + b: a tabular softmax whose logits are
// theta[s, a] = W(a, s) + b(a). Its gradient is the tabular one, with d/db the sum over states.
TEST(TabularMlp, NoHiddenLayerIsTheTabularSoftmaxItParametrises) {
  json mlp = ChainMlp(json::array(), "tanh");
  const auto net_env = MakeEnv(mlp, "envs[0]");
  const Eigen::VectorXd theta = net_env->PolicyParams();  // W (2 x 5) row by row, then b (2)
  const int states = 5, actions = 2;
  json logits = json::array();
  for (int s = 0; s < states; ++s)
    logits.push_back({theta[0 * states + s] + theta[10], theta[1 * states + s] + theta[11]});
  json tab = {{"name", "chain"}, {"horizon", 12}, {"logits", logits}};
  const auto tab_env = MakeEnv(tab, "envs[0]");
  for (double offset : {0.0, 3.0}) {
    EXPECT_NEAR(net_env->Oracle()->Objective(offset), tab_env->Oracle()->Objective(offset), 1e-12);
    const Eigen::VectorXd gn = net_env->Oracle()->Gradient(offset);
    const Eigen::VectorXd gt = tab_env->Oracle()->Gradient(offset);
    for (int a = 0; a < actions; ++a) {
      double sum = 0;
      for (int s = 0; s < states; ++s) {
        EXPECT_NEAR(gn[a * states + s], gt[s * actions + a], 1e-12);
        sum += gt[s * actions + a];
      }
      EXPECT_NEAR(gn[10 + a], sum, 1e-12);
    }
  }
}

TEST(TabularMlp, OptimalBaselineMinimisesTheTraceInTheNetworksParameters) {
  const auto env = MakeEnv(ChainMlp({5}, "tanh"), "envs[0]");
  const ExactOracle& o = *env->Oracle();
  for (bool rtg : {false, true})
    for (double offset : {0.0, 10.0}) {
      const double b = o.OptimalBaseline(rtg, offset);
      auto trace = [&](double c) {
        return o
            .EpisodeCovariance({.reward_to_go = rtg,
                                .baseline = ExactBaseline::kConstant,
                                .constant = c,
                                .offset = offset})
            ->trace();
      };
      const double at =
          o.EpisodeCovariance(
               {.reward_to_go = rtg, .baseline = ExactBaseline::kOptimal, .offset = offset})
              ->trace();
      EXPECT_NEAR(at, trace(b), 1e-9 * at);
      const double d = 0.05 * (1 + std::abs(b));
      EXPECT_GT(trace(b - d), at);
      EXPECT_GT(trace(b + d), at);
      // The quadratic's own minimum from three traces, independently of the probes inside.
      const double lo = trace(b - d), hi = trace(b + d);
      const double vertex = b + d * (lo - hi) / (2 * (lo + hi - 2 * at));
      EXPECT_NEAR(vertex, b, 1e-6 * (1 + std::abs(b)));
    }
}

// Two-sided Bonferroni z for m comparisons at family-wise rate 1e-3, at least 4.
double ZLimit(int m) {
  double lo = 0.0, hi = 40.0;
  for (int i = 0; i < 200; ++i) {
    const double mid = 0.5 * (lo + hi);
    (std::erfc(mid / std::sqrt(2.0)) > 1e-3 / m ? lo : hi) = mid;
  }
  return std::max(4.0, hi);
}

TEST(TabularMlp, MonteCarloCellsAgreeWithTheExactOracle) {
  for (const json& env_spec : {ChainMlp({8, 8}, "tanh"), FrozenLakeMlp()}) {
    const json spec = {{"seed", 11},
                       {"replicates", 20000},
                       {"batch_sizes", {1}},
                       {"reward_offsets", {0, 1}},
                       {"reward_to_go", {false, true}},
                       {"baselines", {"none", "value", "optimal"}},
                       {"envs", {env_spec}}};
    const SweepConfig config = ParseConfig(spec);
    SweepOptions options;
    options.threads = 2;
    const json report = RunSweep(config, options);
    const json& cells = report["cells"];
    ASSERT_EQ(cells.size(), 12u);
    const auto env = MakeEnv(env_spec, "envs[0]");
    int m = 0;
    std::vector<Eigen::MatrixXd> covs;
    for (const json& c : cells) {
      const std::string b = c["baseline"];
      const Result<Eigen::MatrixXd> cov =
          env->Oracle()->EpisodeCovariance({.reward_to_go = c["reward_to_go"].get<bool>(),
                                            .baseline = b == "none"    ? ExactBaseline::kNone
                                                        : b == "value" ? ExactBaseline::kValue
                                                                       : ExactBaseline::kOptimal,
                                            .offset = c["reward_offset"].get<double>()});
      ASSERT_TRUE(cov.has_value()) << cov.error();
      covs.push_back(*cov);
      for (Eigen::Index k = 0; k < cov->rows(); ++k) m += (*cov)(k, k) > 1e-12 * cov->trace();
    }
    const double z_limit = ZLimit(m);
    double worst_z = 0, worst_variance_z = 0;
    for (size_t i = 0; i < cells.size(); ++i) {
      const json& c = cells[i];
      SCOPED_TRACE(c["label"].get<std::string>() + " " + c["baseline"].get<std::string>() +
                   " rtg " + c["reward_to_go"].dump() + " c " + c["reward_offset"].dump());
      const std::vector<double> mean = c["mean_gradient"], truth = c["truth"]["gradient"];
      for (size_t k = 0; k < mean.size(); ++k) {
        const double var = covs[i](k, k);
        if (!(var > 1e-12 * covs[i].trace())) continue;
        const double z = (mean[k] - truth[k]) / std::sqrt(var / 20000.0);
        worst_z = std::max(worst_z, std::abs(z));
        EXPECT_LE(std::abs(z), z_limit) << "component " << k;
      }
      const double exact = c["variance"]["exact_total"], total = c["variance"]["total"],
                   se = c["variance"]["stderr"];
      EXPECT_NEAR(exact, covs[i].trace(), 1e-9 * exact);
      worst_variance_z = std::max(worst_variance_z, std::abs(total - exact) / se);
      EXPECT_LE(std::abs(total - exact), 4 * se) << "total " << total << ", exact " << exact;
      EXPECT_GE(c["variance"]["by_block"].size(), 4u);
    }
    RecordProperty(env_spec["label"].get<std::string>() + "_worst_z",
                   std::to_string(worst_z) + " (limit " + std::to_string(z_limit) + ")");
    RecordProperty(env_spec["label"].get<std::string>() + "_worst_variance_z",
                   std::to_string(worst_variance_z));
    options.threads = 1;
    const json one = RunSweep(config, options);
    for (size_t i = 0; i < cells.size(); ++i) {
      EXPECT_EQ(one["cells"][i]["mean_gradient"], cells[i]["mean_gradient"]);
      EXPECT_EQ(one["cells"][i]["variance"]["total"], cells[i]["variance"]["total"]);
    }
  }
}

// The default study compares a network over the chain's one-hot states with the tabular softmax of
// the same logits (chain5-mlp-twin, its logits written out in the config): they must stay the
// network's z(s), bit for bit, or the comparison compares two policies.
TEST(TabularMlp, TheStudysTabularTwinHasTheNetworksLogits) {
  const SweepConfig config = ParseConfig(ParseJsonText(DefaultSweepConfig(), "the default sweep"));
  const EnvModel* net = nullptr;
  const EnvModel* twin = nullptr;
  for (const auto& env : config.envs) {
    if (env->Label() == "chain5-mlp") net = env.get();
    if (env->Label() == "chain5-mlp-twin") twin = env.get();
  }
  ASSERT_TRUE(net && twin);
  EXPECT_EQ(net->Params()["logits"], twin->Params()["logits"]);
  EXPECT_EQ(net->Oracle()->Objective(0.0), twin->Oracle()->Objective(0.0));
}

// The all-action estimator through the network: its logit-space sum mapped by M
// (OneHotMlpPolicy::AddLogitGradient), against its exact mean (the tabular one mapped by M).
TEST(TabularMlp, AllActionCellsAgreeWithTheirExactMean) {
  const json spec = {{"seed", 13},
                     {"replicates", 4000},
                     {"batch_sizes", {1}},
                     {"reward_offsets", {0, 2}},
                     {"reward_to_go", {true}},
                     {"baselines", {"none", "value"}},
                     {"estimators", {"score_function", "all_action"}},
                     {"envs", {ChainMlp({5}, "tanh")}}};
  const json report = RunSweep(ParseConfig(spec), SweepOptions{});
  int all_action = 0;
  for (const json& c : report["cells"]) {
    if (c.value("estimator", "") != "all_action") continue;
    ++all_action;
    ASSERT_TRUE(c["truth_of_estimator"].is_object()) << c.dump();
    const int p = static_cast<int>(c["mean_gradient"].size());
    EXPECT_LE(c["truth_of_estimator"]["max_z"].get<double>(), ZLimit(p)) << c["label"];
    EXPECT_LT(c["truth_of_estimator"]["bias_norm"].get<double>(),
              1e-9 * (1 + std::sqrt(c["variance"]["total"].get<double>())));
  }
  EXPECT_EQ(all_action, 2);  // one per offset: the all-action estimator is run without a baseline
}

TEST(TabularMlp, ConfigErrorsNameTheirPath) {
  auto message = [](const json& j) {
    try {
      MakeEnv(j, "envs[0]");
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  json both = ChainMlp({4}, "tanh");
  both["logits"] = json::array();
  EXPECT_EQ(message(both),
            "envs[0].logits: give either \"logits\" (the tabular softmax) or a network \"policy\", "
            "not both");
  json gaussian = FrozenLakeMlp();
  gaussian["policy"]["head"] = "gaussian";
  EXPECT_EQ(message(gaussian),
            "envs[0].policy.head: this env's actions are discrete: the head must be \"softmax\"");
  json layers = FrozenLakeMlp();
  layers["policy"].erase("init");
  layers["policy"]["layers"] = {{{"W", {{1, 2}}}, {"b", {0}}}};
  EXPECT_EQ(
      message(layers),
      "envs[0].policy.layers: 1 layers given, but hidden [6] makes 2 (one per hidden layer and "
      "the output layer)");
  json wide = ChainMlp({4096}, "tanh");  // 1000 states x 4096 units, counted in 64 bits
  wide["states"] = 1000;
  EXPECT_EQ(message(wide),
            "envs[0].policy.hidden: 4108290 parameters, more than the 1048576 pgvar "
            "takes");
}

// A sweep whose accumulators would not fit is refused before any work, at the network's path.
TEST(TabularMlp, ASweepTooLargeForMemoryIsRefused) {
  json env = FrozenLakeMlp();
  env["policy"]["hidden"] = {64, 64};  // 5,508 parameters
  try {
    ParseConfig({{"seed", 1}, {"replicates", 1000}, {"envs", {env}}});
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).substr(0, 38), "envs[0].policy.hidden: 5508 parameters")
        << e.what();
  }
}

}  // namespace
}  // namespace pgvar
