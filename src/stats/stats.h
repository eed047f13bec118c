// Streaming statistics of replicate gradient estimates.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <limits>
#include <optional>
#include <vector>

namespace pgvar {

// Mean and full covariance of a stream of vectors (Welford's update; Chan et al.'s merge),
// plus the per-replicate comparisons with a known true gradient that a cell reports.
// Merging is exact in the sense of the formulas, but floating point: merge in a fixed order
// to get bit-identical results.
class GradientAccumulator {
 public:
  // `truth` is the gradient that cosines and squared errors are taken against.
  GradientAccumulator(int dim, Eigen::VectorXd truth);

  void Clear();
  void Add(const Eigen::VectorXd& g);
  void Merge(const GradientAccumulator& other);

  int64_t Count() const { return n_; }
  const Eigen::VectorXd& Mean() const { return mean_; }
  // The unbiased sample covariance. REQUIRES: Count() >= 2.
  Eigen::MatrixXd Covariance() const { return m2_ / static_cast<double>(n_ - 1); }
  double TotalVariance() const { return m2_.trace() / static_cast<double>(n_ - 1); }
  // Mean cosine between an estimate and the truth (estimates of norm 0 count as cosine 0).
  double MeanCosine() const { return n_ ? cos_sum_ / n_ : 0.0; }
  // Fraction of estimates with a negative cosine to the truth: pointing the wrong way.
  double WrongDirectionFraction() const { return n_ ? static_cast<double>(wrong_) / n_ : 0.0; }
  // Mean squared error E |g - truth|^2.
  double MeanSquaredError() const { return n_ ? sq_err_sum_ / n_ : 0.0; }

 private:
  int64_t n_ = 0;
  Eigen::VectorXd truth_;
  double truth_norm_;
  Eigen::VectorXd mean_;
  Eigen::MatrixXd m2_;              // sum of (g - mean)(g - mean)^T
  Eigen::VectorXd delta_, delta2_;  // scratch for Add()
  double cos_sum_ = 0.0;
  int64_t wrong_ = 0;
  double sq_err_sum_ = 0.0;
};

// The 97.5% quantile of Student's t with `dof` degrees of freedom, by bisection on its exact
// distribution function.
double StudentT975(int dof);

// The mean of a sample's finite values and its standard error sd / sqrt(n), with n - 1 in the
// variance (NaN for fewer than two values: one value says nothing of its spread). The one place
// a scalar mean with its standard error is computed.
struct MeanWithStderr {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double se = std::numeric_limits<double>::quiet_NaN();
  int64_t count = 0;  // the finite values
  // The half-width of the 95% Student-t interval of the mean; NaN for fewer than two values.
  double Ci95HalfWidth() const;
};
MeanWithStderr MeanAndStderr(const std::vector<double>& sample);

// A 95% confidence interval for the total variance tr(Cov), by batch means: the replicates are
// split into B fixed blocks, tr(Cov) is estimated in each, and the spread of those B estimates
// gives the standard error of the whole-sample estimate, SE = sd(T_b) / sqrt(B), with a
// Student-t quantile on B - 1 degrees of freedom. nullopt with fewer than 2 usable blocks.
struct Interval {
  double lo, hi;
  double se;  // the standard error the interval was built from
};
std::optional<Interval> TotalVarianceCI(double total, const std::vector<double>& block_totals);

// Two estimators of one cell group measured on the same replicates (common random numbers),
// compared by batch means over the same blocks, so that the pairing enters the errors:
//   ratio = tr Cov_A / tr Cov_B, its 95% interval by the delta method on log(ratio): per block
//     d_b = T_A,b / mean(T_A) - T_B,b / mean(T_B), SE(log ratio) = sd(d) / sqrt(B), the interval
//     ratio * exp(+-t SE) with Student's t on B - 1 degrees of freedom (always positive);
//   difference = MSE_A - MSE_B, its interval from the per-block differences, t on B - 1.
// nullopt with fewer than 2 blocks or a reference without variance (tr Cov_B = 0).
struct PairedComparison {
  double ratio;
  Interval ratio_ci;  // se: of log(ratio)
  double difference;
  Interval difference_ci;
};
std::optional<PairedComparison> ComparePaired(double total_a, const std::vector<double>& blocks_a,
                                              double total_b, const std::vector<double>& blocks_b,
                                              double mse_a, const std::vector<double>& mse_blocks_a,
                                              double mse_b,
                                              const std::vector<double>& mse_blocks_b);

// Least-squares slope of log y against log x, with its standard error from the residuals
// (n - 2 degrees of freedom). REQUIRES: x, y > 0 and the same length. nullopt for fewer than 3
// points (no error estimate).
struct Slope {
  double slope, se;
  int points = 0;  // how many (x, y) pairs the fit used
};
std::optional<Slope> LogLogSlope(const std::vector<double>& x, const std::vector<double>& y);

// Weighted least-squares slope of log y against log x, each point weighted by 1 / var(log y)
// with var(log y) = (se_y / y)^2 (the delta method). Its standard error is the weighted fit's,
// sqrt(1 / S_xx), inflated by sqrt(chi^2 / (n - 2)) when the points scatter more than their errors
// say (a curved relation, or errors that are too small). REQUIRES: x, y, se_y > 0, equal lengths.
// nullopt for fewer than 3 points.
std::optional<Slope> WeightedLogLogSlope(const std::vector<double>& x, const std::vector<double>& y,
                                         const std::vector<double>& se_y);

// How R replicates are split into blocks: fixed by R alone, never by the thread count.
int BlockCount(int64_t replicates);
// Replicates [BlockBegin(b), BlockBegin(b + 1)) form block b.
int64_t BlockBegin(int64_t replicates, int blocks, int b);

}  // namespace pgvar
