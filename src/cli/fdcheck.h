// `pgvar fdcheck`: the score-function gradient against central finite differences of J.
//
// For every parameter k, J(theta + eps e_k) and J(theta - eps e_k) are estimated on the same
// episodes (common random numbers: episode i runs on stream (key, Purpose::kFiniteDiff, 0, i) for
// both signs and every k), so the difference d_i = (R_i(+) - R_i(-)) / (2 eps) of each episode
// is one sample, and the finite difference is their mean with stderr sd(d) / sqrt(M). The score
// function gradient is the sweep's own estimator (RunGroup) with reward-to-go and the `time`
// baseline, on batches from another stream. z_k = (fd_k - sf_k) / sqrt(se_fd^2 + se_sf^2); the
// O(eps^2) bias of the central difference is not in the error bar, so eps must be small enough
// for it to be negligible (README, "cartpole").
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "config/config.h"

namespace pgvar {

struct FdCheckOptions {
  double eps = 0.1;
  int64_t episodes = 20000;  // per finite-difference evaluation, and for the score function
  int score_batch = 64;      // batch size of the score-function estimator (time baseline)
  int threads = 1;
  double z_limit = 4.0;  // |z| above this is a disagreement
};

struct FdCheckComponent {
  std::string name;
  double theta = 0, fd = 0, fd_stderr = 0, score = 0, score_stderr = 0, z = 0;
};

struct FdCheckEnv {
  std::string name, label;
  nlohmann::json params;
  double objective = 0, objective_stderr = 0;  // J(theta) at offset 0
  int64_t fd_episodes = 0, score_episodes = 0;
  std::vector<FdCheckComponent> components;
  double max_abs_z = 0;
  double seconds = 0;
};

// Checks every env of the config (at offset 0), with the config's seed. Throws ConfigError,
// naming the env's path, before any work if an env cannot rerun its episodes at other
// parameters (EnvModel::SupportsFiniteDiff), or if the options are out of range.
std::vector<FdCheckEnv> RunFdCheck(const SweepConfig& config, const FdCheckOptions& options);

// The report (schema pgvar-fdcheck/1) and the table printed for people.
nlohmann::json FdCheckJson(const std::vector<FdCheckEnv>& envs, const FdCheckOptions& options,
                           const SweepConfig& config);
std::string FdCheckText(const std::vector<FdCheckEnv>& envs, const FdCheckOptions& options);

}  // namespace pgvar
