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
  std::string exact_note;             // why exact_total is null
  double seconds = 0, episodes = 0, steps = 0;  // of the group's shared rollouts
  int shared_by = 1;                            // cells that share those rollouts
  Eigen::MatrixXd samples;                      // kept replicate estimates, one per column

  // bias = mean - truth; its standard error per component combines the Monte Carlo one with the
  // truth's own (for a reference truth).
  Eigen::VectorXd Bias() const { return stats.Mean() - truth.gradient; }
  Eigen::VectorXd BiasStderr() const;
  double MaxZ() const;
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
  // Called after each group with (cells done, cells total).
  std::function<void(size_t, size_t)> progress;
};

// Runs the whole grid and returns the report.
nlohmann::json RunSweep(const SweepConfig& config, const SweepOptions& options);

}  // namespace pgvar
