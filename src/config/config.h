// The sweep config: the grid of cells to measure.
#pragma once

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "core/baseline.h"
#include "model/env_model.h"
#include "model/estimator_axes.h"

namespace pgvar {

struct SweepConfig {
  uint64_t seed = 7;
  int64_t replicates = 4000;
  std::vector<int> batch_sizes = {1, 2, 4, 8, 16, 32, 64};
  std::vector<double> reward_offsets = {0.0};
  std::vector<Baseline> baselines = {{BaselineKind::kNone}};
  std::vector<bool> reward_to_go = {false};
  int64_t sample_estimates = 0;           // replicate estimates kept per cell, for scatter plots
  AxisValues axes = DefaultAxisValues();  // the estimator axes (estimator_axes.h)
  std::vector<std::unique_ptr<EnvModel>> envs;
  nlohmann::json given;  // the config as given, for the report (with the seed actually used)

  // Replaces the seed (--seed), in `given` too, so that a report records the config it ran.
  void OverrideSeed(uint64_t s) {
    seed = s;
    given["seed"] = s;
  }

  // An env object may override the grid's "replicates" and "baselines" for itself (so that an
  // env with no oracle can sit next to `optimal`, or a slow env use fewer replicates).
  // env_axes[e] holds what env e uses; without an entry, the top-level values.
  struct EnvAxes {
    int64_t replicates;
    std::vector<Baseline> baselines;
    int64_t sample_estimates;
    std::vector<bool> reward_to_go;
    DecomposeSpec decompose = {};  // "decompose": the variance decomposition (decomposition.h)
    AxisValues axes;
  };
  std::vector<EnvAxes> env_axes;
  int64_t ReplicatesOf(size_t e) const {
    return e < env_axes.size() ? env_axes[e].replicates : replicates;
  }
  const std::vector<bool>& RewardToGoOf(size_t e) const {
    return e < env_axes.size() ? env_axes[e].reward_to_go : reward_to_go;
  }
  int64_t SampleEstimatesOf(size_t e) const {
    return e < env_axes.size() ? env_axes[e].sample_estimates : sample_estimates;
  }
  DecomposeSpec DecomposeOf(size_t e) const {
    return e < env_axes.size() ? env_axes[e].decompose : DecomposeSpec{};
  }
  const AxisValues& AxesOf(size_t e) const { return e < env_axes.size() ? env_axes[e].axes : axes; }
  const std::vector<Baseline>& BaselinesOf(size_t e) const {
    return e < env_axes.size() ? env_axes[e].baselines : baselines;
  }
};

// Parses and checks a whole config; throws ConfigError naming the JSON path of the first problem.
SweepConfig ParseConfig(const nlohmann::json& j);

// Throws ConfigError (at the baseline's JSON path, under `baselines_path`) for the first baseline
// that `env` (at `env_path`) cannot provide. ParseConfig calls it for every env.
void CheckBaselinesFor(const EnvModel& env, const std::vector<Baseline>& baselines,
                       const std::string& baselines_path, const std::string& env_path);

// Throws ConfigError unless some cell of the grid can run: a sweep whose every cell is skipped
// (loo only, batch_sizes [1]) is rejected before any work, and before anything is written.
void CheckSomeCellRuns(const SweepConfig& c);

// Parses JSON text; malformed JSON becomes a ConfigError with the line and column. `//` and
// `/* */` comments are skipped (nlohmann-json's ignore_comments), so that a config can say why.
nlohmann::json ParseJsonText(const std::string& text, const std::string& source);

// The sweep `pgvar sweep` runs without a config.
const char* DefaultSweepConfig();

}  // namespace pgvar
