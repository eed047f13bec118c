// `pgvar train`: follow each run's gradient estimate and record the objective along the way.
//
// A run is a point of the grid env x N x offset x baseline x reward-to-go x learning rate; each
// repeats `seeds` independent trainings. Training s of a run at iteration k scores one batch of N
// episodes at theta_k on streams keyed by (seed, env spec at theta_0, N, s, k) with purpose
// kTrain: every variant and learning rate of one (env, N, s) starts from the same batch, and
// their batches part once their theta does. Evaluations (exact J, or Monte Carlo on kEvaluation
// streams keyed by (env, s, k)) never count as training samples. src/train/TRAIN_NOTES.md.
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <optional>
#include <string>
#include <vector>

#include "core/baseline.h"
#include "model/env_model.h"
#include "train/train_config.h"

namespace pgvar {

struct TrainRun {
  size_t env = 0;
  int batch_size = 1;
  Variant variant;
  double learning_rate = 0;
  int iterations = 0;
  int eval_every = 1;
};

// One training, evaluated at iterations 0, eval_every, 2 eval_every, ... and the last.
struct TrainCurve {
  std::vector<int> iteration;
  std::vector<double> objective;     // J(theta_k) at offset 0: exact, or a Monte Carlo mean
  std::vector<double> objective_se;  // the Monte Carlo standard error (0 where exact)
  std::vector<double> entropy;       // NaN where unknown
  std::vector<double> step_norm;     // |theta_k - theta_{k-1}| (NaN at k = 0)
  std::vector<double>
      noise_scale;  // exact B(theta_k) of the run's estimator, NaN without a closed form
  Eigen::VectorXd first_estimate;  // the estimate at theta_0 (for B where there is no oracle)
  int64_t train_episodes = 0;      // episodes scored (and fitted on, for fitted_value)
  bool diverged = false;           // theta or the estimate left the finite numbers; updates stopped
};

// The runs of a config, in report order: env, N, offset, baseline, reward-to-go (the sweep's
// cell order), then learning rate. Cells that cannot exist (loo at N = 1) are left out.
std::vector<TrainRun> PlanTraining(const TrainConfig& config);

// J(theta_k) at offset 0 (exact, or a Monte Carlo mean with its standard error) and the policy
// entropy at one evaluation point.
struct Evaluation {
  double objective = 0, objective_se = 0, entropy = NAN;
};

// Training `seed_index` of `run`. Deterministic: a function of its arguments alone.
TrainCurve TrainOnce(const TrainConfig& config, const TrainRun& run, int seed_index);

// Every training of every run, spread over `threads` OpenMP threads by (run, seed) pair; the same
// curves for any thread count. curves[r][s] is training s of runs[r].
std::vector<std::vector<TrainCurve>> TrainAll(const TrainConfig& config,
                                              const std::vector<TrainRun>& runs, int threads);

}  // namespace pgvar
