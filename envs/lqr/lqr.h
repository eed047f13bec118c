// The linear-quadratic regulator with a linear Gaussian policy: the one continuous-state,
// continuous-action problem whose policy gradient and estimator covariance are known exactly.
//
//   dynamics   x_{t+1} = A x_t + B a_t + w_t,   w_t ~ N(0, W),  x_0 ~ N(x0_mean, x0_cov);
//   policy     a_t = -K x_t + sigma eps_t,      sigma = exp(log_std), eps_t ~ N(0, I_m);
//   reward     r_t = -(x_t' Q x_t + a_t' R a_t) for t = 0 .. H-1, and the last step also pays
//              -x_H' Q_final x_H; return sum_t discount^t r_t; no early termination.
//   parameters theta = [K row-major (m x n entries), log_std], named K[i][j] and log_std.
//   scores     d log pi / d K_ij = -eps_i x_j / sigma,   d log pi / d log_std = |eps|^2 - m.
//
// Reward offsets are not applied here (the estimator layer adds c to every reward).
#pragma once

#include <Eigen/Core>
#include <string>

namespace pgvar {

struct LqrDef {
  Eigen::MatrixXd A;        // n x n, required
  Eigen::MatrixXd B;        // n x m, required
  Eigen::MatrixXd Q;        // n x n, required, symmetric PSD
  Eigen::MatrixXd R;        // m x m, required, symmetric positive definite
  Eigen::MatrixXd Q_final;  // n x n, symmetric PSD; empty means zero
  Eigen::MatrixXd W;        // n x n, symmetric PSD; empty means zero
  Eigen::VectorXd x0_mean;  // n; empty means zero
  Eigen::MatrixXd x0_cov;   // n x n, symmetric PSD; empty means zero
  int horizon = 20;
  double discount = 1.0;
  Eigen::MatrixXd K;  // m x n; empty means zero
  double log_std = 0.0;

  int StateDim() const { return static_cast<int>(A.rows()); }
  int ActionDim() const { return static_cast<int>(B.cols()); }
  int NumParams() const { return StateDim() * ActionDim() + 1; }
};

// Throws std::invalid_argument naming the first bad field of `def` ("lqr: Q must be symmetric
// positive semi-definite"). Run on a def whose empty optional fields are already filled in.
void ValidateLqrDef(const LqrDef& def);

// `def` with every empty optional field filled with its default (zeros of the right shape).
// REQUIRES: A and B are set.
LqrDef WithLqrDefaults(LqrDef def);

// The double integrator of the default sweep's `di` block (dt = 0.1, H = 20, K = [0.8 1.2],
// log_std = -1), defaults filled in: the system the tests and benchmarks share.
LqrDef DoubleIntegratorDef();

// `def` with Q, R, Q_final, W and x0_cov replaced by (S + S')/2: validation accepts a matrix
// symmetric to 1e-12 of its size, the oracle's formulas assume exact symmetry. A symmetric
// matrix is returned bit for bit. REQUIRES: ValidateLqrDef(def) passes.
LqrDef Symmetrized(LqrDef def);

}  // namespace pgvar
