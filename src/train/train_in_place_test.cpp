// Setting an env's parameters in place at each training step (EnvModel::SetPolicyParams) gives the
// very curves that rebuilding it (WithPolicyParams) gives, bit for bit, for every env that sets
// them in place, tabular, network and linear policies alike.
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "train/train.h"
#include "train/train_config.h"

namespace pgvar {
namespace {

using nlohmann::json;

void ExpectSameCurves(const json& env, const json& baselines, int n) {
  SCOPED_TRACE(env.dump());
  TrainConfig config = ParseTrainConfig({{"seed", 5},
                                         {"batch_sizes", {n}},
                                         {"reward_offsets", {0}},
                                         {"baselines", baselines},
                                         {"reward_to_go", {true}},
                                         {"envs", {env}},
                                         {"train",
                                          {{"iterations", 12},
                                           {"seeds", 2},
                                           {"eval_every", 3},
                                           {"learning_rates", {0.05}},
                                           {"optimizer", "adam"},
                                           {"eval_episodes", 16}}}});
  const std::vector<TrainRun> runs = PlanTraining(config);
  ASSERT_FALSE(runs.empty());
  for (const TrainRun& run : runs) {
    config.train.rebuild_each_step = false;
    const TrainCurve in_place = TrainOnce(config, run, 0);
    config.train.rebuild_each_step = true;
    const TrainCurve rebuilt = TrainOnce(config, run, 0);
    EXPECT_EQ(in_place.objective, rebuilt.objective);
    EXPECT_EQ(in_place.entropy, rebuilt.entropy);
    EXPECT_EQ(in_place.noise_scale.size(), rebuilt.noise_scale.size());
    EXPECT_EQ(in_place.step_norm.back(), rebuilt.step_norm.back());
    EXPECT_NE(in_place.objective.front(), in_place.objective.back());  // it moved
  }
}

TEST(TrainInPlace, CurvesEqualThoseOfARebuiltEnv) {
  ExpectSameCurves({{"name", "bandit"}, {"means", {0, 0.5, 1}}, {"stddev", 1.0}},
                   {"none", "optimal"}, 8);
  ExpectSameCurves({{"name", "chain"}}, {"none", "value"}, 8);
  ExpectSameCurves({{"name", "tabular"}, {"preset", "FrozenLake-v1"}}, {"none", "value"}, 8);
  ExpectSameCurves({{"name", "chain"}, {"policy", {{"type", "mlp"}, {"hidden", {6}}}}},
                   {"none", "optimal"}, 8);
  ExpectSameCurves({{"name", "cartpole_analytic"},
                    {"policy", {{"type", "mlp"}, {"hidden", {4}}, {"head", "gaussian"}}}},
                   {"none"}, 4);
  ExpectSameCurves({{"name", "cartpole"}, {"policy", "softmax"}}, {"none"}, 4);
}

}  // namespace
}  // namespace pgvar
