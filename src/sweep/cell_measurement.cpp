// A cell's bias, its standard error and its test (sweep.h, CellMeasurement).
#include <algorithm>
#include <cmath>

#include "sweep/sweep.h"

namespace pgvar {

Eigen::VectorXd CellMeasurement::BiasStderr() const {
  Eigen::VectorXd var = stats.Covariance().diagonal() / static_cast<double>(stats.Count());
  if (truth.gradient_stderr) var += truth.gradient_stderr->cwiseAbs2();
  return var.cwiseSqrt();
}

std::optional<double> CellMeasurement::MaxZ() const {
  const Eigen::VectorXd bias = Bias(), se = BiasStderr();
  // A standard error at the rounding level of the mean is no spread at all (degenerate, or a
  // component no episode reached): dividing by it would give z of 1e17.
  const double floor =
      rounding / std::sqrt(static_cast<double>(std::max<int64_t>(1, stats.Count())));
  std::optional<double> z;
  for (int k = 0; k < bias.size(); ++k)
    if (se[k] > floor) z = std::max(z.value_or(0.0), std::abs(bias[k]) / se[k]);
  return z;
}

bool CellMeasurement::Degenerate() const { return stats.TotalVariance() <= rounding * rounding; }

BiasTest CellMeasurement::Test() const {
  BiasTestInput in;
  in.bias = Bias();
  in.covariance =
      Degenerate() ? Eigen::MatrixXd::Zero(in.bias.size(), in.bias.size()) : stats.Covariance();
  in.replicates = stats.Count();
  in.truth_stderr = truth.gradient_stderr;
  in.truth_covariance = truth.gradient_covariance;
  in.exact_covariance = exact_covariance;
  in.truth = truth.gradient;
  in.rounding = rounding;
  in.deterministic = deterministic;
  return TestBias(in);
}

}  // namespace pgvar
