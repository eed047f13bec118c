// The exact oracle of the LQR environment (envs/lqr/lqr.h) under its linear Gaussian policy.
//
// First moments: J and grad J from the backward Riccati/Lyapunov recursion for the value
// matrices P_t and the forward recursion of the second moments E[x_t x_t'].
// Second moments of the single-episode estimator g: every entry of g is a sum of products of
// quadratic forms in one Gaussian vector (x_0, every eps_t, every w_t and a constant 1), so
// E[g g'] follows from Gaussian moments of quadratic forms; see the .cpp and envs/lqr/LQR_NOTES.md.
// Conventions are those of src/model/oracle.h (offset c added to every reward, the value baseline
// b_t = discount^t V_t(x_t), the optimal constant b* = E[S.Q] / E[|S|^2]).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "envs/lqr/lqr.h"
#include "model/oracle.h"

namespace pgvar {

class LqrOracle : public ExactOracle {
 public:
  // Validates `def` (ValidateLqrDef, after WithLqrDefaults) and runs the recursions.
  explicit LqrOracle(const LqrDef& def);

  // J(c) = E[R] at reward offset c.
  double Objective(double offset) const override;
  // grad J(c) over theta = [K row-major, log_std]; independent of c (the horizon is fixed).
  Eigen::VectorXd Gradient(double offset) const override;
  // Not tabular: throws std::logic_error. Use Value().
  double StateValue(int t, int state, double offset) const override;
  // V_t(x) = E[sum_{k>=t} discount^{k-t} (r_k + c) | x_t = x] = -(x' P_t x) + ValueConstant(t, c)
  // for 0 <= t <= horizon (V_horizon(x) = -x' Q_final x); throws std::out_of_range.
  double Value(int t, const Eigen::VectorXd& x, double offset) const;
  // P_t of V_t(x) = -(x' P_t x) + v_t(c).
  const Eigen::MatrixXd& ValueMatrix(int t) const;
  double ValueConstant(int t, double offset) const;
  // b* for the full return or reward-to-go estimator at offset c (0 if E[|S|^2] = 0).
  double OptimalBaseline(bool reward_to_go, double offset) const override;
  Result<void> HasOptimalBaseline() const override;
  // Exact Cov(g), or the reason past the work limit.
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const override;
  // Exact E[g] from the same moment computation as the covariance (equals Gradient()).
  Result<Eigen::VectorXd> EpisodeMean(const EpisodeEstimator& e) const;

  const LqrDef& Def() const { return def_; }

  // Limits of the second-moment computation (EpisodeCovariance, EpisodeMean, OptimalBaseline,
  // HasOptimalBaseline): its estimated work (about 1.5 ns a unit: kMaxWork is ~6 s) and the
  // doubles it holds (200 MB). The default double integrator fits up to horizon 140; the cost
  // model is in the .cpp (SecondMomentCost).
  static constexpr double kMaxWork = 4e9;
  static constexpr double kMaxMemory = 2.5e7;
  struct Cost {
    double work = 0.0;    // estimated operations
    double memory = 0.0;  // doubles held at once
  };
  // The estimated cost of one EpisodeCovariance call.
  Cost SecondMomentCost() const;

 private:
  // Whether the second-moment computation fits kMaxWork and kMaxMemory, or the reason not.
  Result<void> WithinLimits() const;

  LqrDef def_;
  int n_ = 0, m_ = 0, horizon_ = 0;
  double gamma_ = 1.0, sigma_ = 1.0;
  Eigen::MatrixXd F_;               // A - B K
  Eigen::MatrixXd noise_;           // sigma^2 B B' + W, the covariance of x_{t+1} given x_t
  std::vector<Eigen::MatrixXd> P_;  // horizon + 1 value matrices
  std::vector<Eigen::MatrixXd> N_;  // horizon: weight of x_{t+1}'s cost seen from step t
  std::vector<double> v0_;          // horizon + 1 value constants at offset 0
  std::vector<Eigen::MatrixXd> M_;  // horizon + 1 second moments E[x_t x_t']
  std::vector<double> tail_;        // tail_[k] = sum_{j<k} discount^j
  Eigen::VectorXd grad_;
};

}  // namespace pgvar
