// Network policies on the cart-pole (policy/mlp_policy.h): the whole estimator against finite
// differences of J (pgvar fdcheck's machinery, Gaussian head, common random numbers), the sweep's
// cells with their variance by block and bit-identity for 1 and 2 threads, and the limits.
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "cli/fdcheck.h"
#include "config/config.h"
#include "model/env_model.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

using nlohmann::json;

json Mlp(const char* env, const char* head, json hidden) {
  return {
      {"name", env},
      {"label", std::string(env) + "-mlp-" + head},
      {"policy",
       {{"type", "mlp"}, {"hidden", hidden}, {"head", head}, {"init", {{"output_gain", 1.0}}}}}};
}

TEST(CartpoleMlp, GaussianNetworkAgreesWithFiniteDifferences) {
  const SweepConfig c =
      ParseConfig({{"seed", 7}, {"envs", {Mlp("cartpole_analytic", "gaussian", {3})}}});
  FdCheckOptions o;
  o.eps = 0.1;
  o.episodes = 20000;
  o.threads = 2;
  const std::vector<FdCheckEnv> r = RunFdCheck(c, o);
  std::cout << FdCheckText(r, o);
  ASSERT_EQ(r[0].components.size(), 4u * 3 + 3 + 3 + 1 + 1);
  EXPECT_EQ(r[0].components[0].name, "layer0.W[0,0]");
  EXPECT_EQ(r[0].components.back().name, "log_std");
  for (const FdCheckComponent& k : r[0].components)
    EXPECT_LT(std::abs(k.z), 4.0) << k.name << ": fd " << k.fd << " +- " << k.fd_stderr
                                  << ", score " << k.score << " +- " << k.score_stderr;
  RecordProperty("max_abs_z", std::to_string(r[0].max_abs_z));
}

TEST(CartpoleMlp, SweepCellsReportTheVarianceByLayerTheSameForAnyThreadCount) {
  const json spec = {{"seed", 3},
                     {"replicates", 64},
                     {"batch_sizes", {8}},
                     {"reward_offsets", {0}},
                     {"reward_to_go", {true}},
                     {"baselines", {"none", "time"}},
                     {"envs", {Mlp("cartpole", "softmax", {4})}}};
  const SweepConfig config = ParseConfig(spec);
  SweepOptions options;
  options.threads = 2;
  const json two = RunSweep(config, options);
  options.threads = 1;
  const json one = RunSweep(config, options);
  ASSERT_EQ(two["cells"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    const json& c = two["cells"][i];
    EXPECT_EQ(c["mean_gradient"], one["cells"][i]["mean_gradient"]);
    EXPECT_EQ(c["variance"]["total"], one["cells"][i]["variance"]["total"]);
    const json& blocks = c["variance"]["by_block"];
    ASSERT_EQ(blocks.size(), 4u);
    EXPECT_EQ(blocks[0]["block"], "layer0.W");
    EXPECT_EQ(blocks[3]["block"], "layer1.b");
    double share = 0, total = 0;
    for (const json& b : blocks) {
      share += b["share"].get<double>();
      total += b["total"].get<double>();
    }
    EXPECT_NEAR(share, 1.0, 1e-12);
    EXPECT_NEAR(total, c["variance"]["total"].get<double>(),
                1e-12 * c["variance"]["total"].get<double>());
  }
}

TEST(CartpoleMlp, ALargeNetworkHasNoReferenceButSaysWhy) {
  const auto env = MakeEnv(Mlp("cartpole", "softmax", {64, 64}), "envs[0]");
  EXPECT_EQ(env->NumParams(), 4610);
  try {
    env->TruthAt(0.0);
    ADD_FAILURE() << "no error";
  } catch (const std::length_error& e) {
    EXPECT_NE(std::string(e.what()).find("4610 parameters"), std::string::npos) << e.what();
  }
}

TEST(CartpoleMlp, LinearKeysBesideANetworkAreRefused) {
  json spec = Mlp("cartpole", "gaussian", {4});
  spec["log_std"] = 0.5;
  try {
    MakeEnv(spec, "envs[0]");
    ADD_FAILURE() << "no error";
  } catch (const std::exception& e) {
    EXPECT_EQ(std::string(e.what()),
              "envs[0].log_std: a network policy takes its \"log_std\" inside \"policy\" "
              "(\"layers\", \"log_std\")");
  }
}

}  // namespace
}  // namespace pgvar
