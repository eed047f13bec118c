// Running a sweep: the grid of a config, split into cell groups, measured, and reported.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "config.h"
#include "env_model.h"
#include "stats.h"
#include "verdict.h"

namespace pgvar {

// Everything measured for one cell.
struct CellMeasurement {
  Variant variant;
  int batch_size = 0;
  int64_t replicates = 0;
  Truth truth;
  GradientAccumulator stats{0, Eigen::VectorXd()};
  std::optional<Interval> ci95;
  std::optional<double> exact_total;  // tr(Cov) of the batch estimate from the oracle
  std::optional<Eigen::MatrixXd> exact_covariance;  // the oracle's Cov of one batch estimate
  std::string exact_note;             // why exact_total is null
  double rounding = 0;                // RoundingTolerance of one batch estimate
  bool deterministic = false;         // IdenticallyZero: the estimate is 0 whatever the batch
  double seconds = 0, episodes = 0, steps = 0;  // of the group's shared rollouts
  int shared_by = 1;                            // cells that share those rollouts
  Eigen::MatrixXd samples;                      // kept replicate estimates, one per column

  // bias = mean - truth; its standard error per component combines the Monte Carlo one with the
  // truth's own (for a reference truth).
  Eigen::VectorXd Bias() const { return stats.Mean() - truth.gradient; }
  Eigen::VectorXd BiasStderr() const;
  // max_k |bias_k| / stderr_k over the components whose standard error is above rounding
  // (descriptive: the verdict is Test()); nullopt where no component has one.
  std::optional<double> MaxZ() const;
  // A variance at rounding level: the estimate did not vary beyond its own rounding.
  bool Degenerate() const;
  // The cell's joint bias test (verdict.h).
  BiasTest Test() const;
};

// Measures every variant of `env` at batch size n over `replicates` batches.
// REQUIRES: n >= MinBatchSize of every variant's baseline.
// The estimates of the first `sample_count` replicates are kept.
std::vector<CellMeasurement> MeasureGroup(const EnvModel& env, int n, int64_t replicates,
                                          uint64_t seed, int threads,
                                          const std::vector<Variant>& variants,
                                          int64_t sample_count = 0);

// One cell of the report (schema pgvar-report/1).
nlohmann::json CellJson(const EnvModel& env, const CellMeasurement& m);

struct SweepOptions {
  int threads = 1;
  double alpha = 0.01;  // family-wise level of the bias verdicts (ApplyFamilyVerdicts)
  // Called after each group with (cells done, cells total).
  std::function<void(size_t, size_t)> progress;
};

// Runs the whole grid and returns the report.
nlohmann::json RunSweep(const SweepConfig& config, const SweepOptions& options);

}  // namespace pgvar
