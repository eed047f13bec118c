// Verdicts on a cell's bias: a joint test of the mean bias vector per cell, multiplicity control
// over every cell of a report, and the smallest bias a cell could have detected.
//
// src/stats/VERDICT_NOTES.md explains the choices and quotes the audit
// (src/stats/verdict_audit_test.cpp).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace pgvar {

// Everything one cell's bias test needs.
struct BiasTestInput {
  Eigen::VectorXd bias;                         // mean estimate - truth
  Eigen::MatrixXd covariance;                   // sample covariance of one batch estimate
  int64_t replicates = 0;                       // R, the number of batch estimates behind the mean
  std::optional<Eigen::VectorXd> truth_stderr;  // a reference truth's own error
  std::optional<Eigen::MatrixXd> truth_covariance;  // all of it, when known (else diag(stderr^2))
  std::optional<Eigen::MatrixXd> exact_covariance;  // the oracle's covariance of one batch estimate
  Eigen::VectorXd truth;  // the gradient; its direction is the one `detectable` is along
  // The rounding level of one estimate (RoundingTolerance): spread or bias below it is noise.
  double rounding = 0.0;
  // The estimator is a fixed function of nothing random (batch_mean at N = 1, say): every
  // direction is a structural zero.
  bool deterministic = false;
};

// The result, as written to a cell's "bias.test".
struct BiasTest {
  std::optional<double> statistic;  // Hotelling's T^2 on the support, in C^+ units
  std::optional<double> p_value;    // nullopt: nothing could be tested
  int df = 0;                       // rank of the tested support
  int df_denominator = 0;           // R - df, Hotelling's F denominator
  int untested = 0;                 // sampling-zero directions: no spread, so no test
  std::string method;
  // lambda per unit squared bias along the truth's direction u: u^T C^+ u on the support, the
  // noncentrality a bias delta * u would give (delta^2 times this).
  double information = 0.0;
};

// The methods a test can report (BiasTest::method).
inline constexpr const char* kHotelling = "hotelling_t2";
inline constexpr const char* kHotellingWithReference = "hotelling_t2+reference_error";
inline constexpr const char* kStructuralBias = "structural_bias";
inline constexpr const char* kWithinRounding = "within_rounding";
inline constexpr const char* kPartial = "hotelling_t2+untested_sampling_zeros";
inline constexpr const char* kInconclusive = "inconclusive";
inline constexpr const char* kTooFewReplicates = "inconclusive_too_few_replicates";

// The rounding level of one batch estimate: Higham's bound for a recursive sum of M terms is
// (M - 1) eps sum |terms|. Each score component carries the rounding of its policy's
// normalisation (about p terms) and each component of the estimate sums N * H products (N
// episodes of at most H steps), so M = N H + p + 1; `scale` is the size of what is summed: the
// root-mean-square sizes of the unbaselined estimate and of the estimate itself (the baseline's
// term is their difference, so no larger than their sum). delta = 4 M eps (scale + |truth|); the
// factor 4 covers the baseline's own sum, the subtraction and the division by N.
double RoundingTolerance(int batch_size, int horizon, int params, double scale, double truth_norm);

// The joint test of one cell (see src/stats/VERDICT_NOTES.md):
//   - the covariance of the mean, C = Cov / R (plus a reference truth's covariance: all of it
//     where the reference has one, else diag(stderr^2)), is
//     split by an eigen-decomposition into its support and its null space, with the cutoff
//     max(delta^2 / R, 64 p eps lambda_max);
//   - on the support, Hotelling's T^2 = b^T C^+ b, with F = T^2 (R - d) / (d (R - 1)) ~ F(d, R -
//   d);
//   - a bias in the null space above delta is a structural zero (p = 0) when the estimator is
//     deterministic, or when the oracle's exact covariance, diagonalised within the null space,
//     cannot explain it (|w.b| > delta + 6 sqrt(w^T Sigma w / R)); otherwise it is a sampling
//     zero, counted as untested, and the p-value is that of the support alone.
BiasTest TestBias(const BiasTestInput& in);

nlohmann::json BiasTestJson(const BiasTest& t);

// Power of the cell's test against a bias delta * u along the truth's direction u: the smallest
// delta / |truth| detected with probability `power` at per-cell level `level`. nullopt when the
// test has no information along u.
std::optional<double> DetectableBias(int df, int df_denominator, double information,
                                     double truth_norm, double level, double power = 0.8);

// Decides "bias.significant" of every cell of a report over the whole family at level alpha, by
// Holm's step-down (family-wise error <= alpha under any dependence between cells), and writes
// "bias.detectable" at the Bonferroni level alpha / m (m = cells with a p-value), which is the
// strictest level Holm applies and so a bound every cell meets. Records the choice in
// meta.bias_test. REQUIRES: every cell has a "bias.test" (TestBias), 0 < alpha < 1.
void ApplyFamilyVerdicts(nlohmann::json& report, double alpha);

// Holm's step-down over p-values: which are rejected at family-wise level alpha.
std::vector<bool> HolmReject(const std::vector<double>& p, double alpha);

}  // namespace pgvar
