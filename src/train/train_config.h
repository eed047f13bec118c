// The config of `pgvar train`: a sweep config (config.h), whose grid gives the runs, plus a
// "train" object saying how to follow each run's gradient estimate. src/train/TRAIN_NOTES.md.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <vector>

#include "config/config.h"

namespace pgvar {

enum class Optimizer { kSgd, kAdam };
const char* OptimizerName(Optimizer o);

struct TrainSettings {
  int iterations = 200;  // gradient steps per training (not in budget mode)
  std::vector<double> learning_rates = {0.1};
  Optimizer optimizer = Optimizer::kSgd;
  int seeds = 16;               // independent trainings per run
  double target = 0.9;          // fraction of the way from J(theta_0) to J*
  int eval_every = 5;           // iterations between evaluations (at the largest N in budget mode)
  int64_t eval_episodes = 256;  // Monte Carlo episodes per evaluation, envs with no oracle
  std::optional<int64_t> budget_episodes;  // N x iterations fixed: iterations = budget / N
  // Not a config key: rebuild the env at every step (WithPolicyParams) instead of setting its
  // parameters in place, the path pgvar train took before; the benchmark times both.
  bool rebuild_each_step = false;
  // An env object's own "learning_rates" replace the train object's for that env (a cart-pole
  // and a bandit have gradients of other scales); empty: the train object's.
  std::vector<std::vector<double>> env_learning_rates;
  const std::vector<double>& LearningRatesOf(size_t e) const {
    return e < env_learning_rates.size() && !env_learning_rates[e].empty() ? env_learning_rates[e]
                                                                           : learning_rates;
  }

  // The iterations a run at batch size n takes, and how often it is evaluated.
  int IterationsAt(int n) const {
    return budget_episodes ? static_cast<int>(*budget_episodes / n) : iterations;
  }
  // In budget mode every N is evaluated on the same grid of episodes, eval_every iterations of
  // the largest N apart (rounded to whole iterations at smaller N).
  int EvalEveryAt(int n, int largest_n) const;
};

struct TrainConfig {
  SweepConfig sweep;
  TrainSettings train;
};

// Parses a train config; throws ConfigError naming the JSON path of the first problem (an env
// pgvar cannot train or evaluate included).
TrainConfig ParseTrainConfig(const nlohmann::json& j);

}  // namespace pgvar
