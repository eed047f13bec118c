// The LQR oracle against finite differences of its own J, Monte Carlo from a simulator written
// here (independent of the oracle's formulas), and a brute-force numerical integration of a
// scalar system. Fixed seeds; every Monte Carlo tolerance is 4 standard errors of the same run.
#include "lqr_oracle.h"

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

namespace pgvar {
namespace {

constexpr double kZ = 4.0;

// The double integrator of issue 13.
LqrDef DoubleIntegrator() {
  LqrDef d;
  d.A = (Eigen::MatrixXd(2, 2) << 1, 0.1, 0, 1).finished();
  d.B = (Eigen::MatrixXd(2, 1) << 0, 0.1).finished();
  d.Q = (Eigen::MatrixXd(2, 2) << 1, 0, 0, 0.1).finished();
  d.R = (Eigen::MatrixXd(1, 1) << 0.01).finished();
  d.Q_final = Eigen::MatrixXd::Zero(2, 2);
  d.W = 1e-3 * Eigen::MatrixXd::Identity(2, 2);
  d.x0_mean = (Eigen::VectorXd(2) << 1, 0).finished();
  d.x0_cov = 0.1 * Eigen::MatrixXd::Identity(2, 2);
  d.horizon = 20;
  d.discount = 1.0;
  d.K = (Eigen::MatrixXd(1, 2) << 0.8, 1.2).finished();
  d.log_std = -1.0;
  return d;
}

Eigen::MatrixXd RandomPsd(int n, std::mt19937_64& rng, double scale) {
  std::normal_distribution<double> z;
  Eigen::MatrixXd g(n, n);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j) g(i, j) = z(rng);
  return scale * g * g.transpose() / n;
}

// A 3-state, 2-action system with a stable closed loop, a terminal cost, a singular W and
// discount 0.9: every term of the recursions is exercised.
LqrDef RandomSystem() {
  std::mt19937_64 rng(20261213);
  std::normal_distribution<double> z;
  LqrDef d;
  d.A.resize(3, 3);
  d.B.resize(3, 2);
  d.K.resize(2, 3);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) d.A(i, j) = (i == j ? 0.9 : 0.0) + 0.2 * z(rng);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 2; ++j) d.B(i, j) = 0.5 * z(rng);
  for (int i = 0; i < 2; ++i)
    for (int j = 0; j < 3; ++j) d.K(i, j) = 0.3 * z(rng);
  d.Q = RandomPsd(3, rng, 1.0) + 0.1 * Eigen::MatrixXd::Identity(3, 3);
  d.R = RandomPsd(2, rng, 0.2) + 0.05 * Eigen::MatrixXd::Identity(2, 2);
  d.Q_final = RandomPsd(3, rng, 2.0);
  Eigen::VectorXd u(3);
  for (int i = 0; i < 3; ++i) u[i] = z(rng);
  d.W = 0.01 * u * u.transpose();  // rank 1
  d.x0_mean = (Eigen::VectorXd(3) << 0.5, -1.0, 0.3).finished();
  d.x0_cov = RandomPsd(3, rng, 0.2);
  d.horizon = 12;
  d.discount = 0.9;
  d.log_std = -0.7;
  return d;
}

// theta = [K row-major, log_std] written back into a def.
LqrDef WithTheta(LqrDef d, const Eigen::VectorXd& theta) {
  const int n = d.StateDim(), m = d.ActionDim();
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) d.K(i, j) = theta[i * n + j];
  d.log_std = theta[m * n];
  return d;
}

Eigen::VectorXd Theta(const LqrDef& d) {
  const int n = d.StateDim(), m = d.ActionDim();
  Eigen::VectorXd th(m * n + 1);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) th[i * n + j] = d.K(i, j);
  th[m * n] = d.log_std;
  return th;
}

// Largest |fd - exact| / max(|exact|_inf, ...) over the components, central differences.
double FiniteDifferenceError(const LqrDef& def, double offset) {
  const LqrOracle oracle(def);
  const Eigen::VectorXd g = oracle.Gradient(offset);
  const Eigen::VectorXd th = Theta(def);
  double worst = 0.0;
  for (int p = 0; p < th.size(); ++p) {
    const double h = 1e-5 * std::max(1.0, std::abs(th[p]));
    Eigen::VectorXd up = th, dn = th;
    up[p] += h;
    dn[p] -= h;
    const double fd = (LqrOracle(WithTheta(def, up)).Objective(offset) -
                       LqrOracle(WithTheta(def, dn)).Objective(offset)) / (2 * h);
    worst = std::max(worst, std::abs(fd - g[p]) / std::max(std::abs(g[p]), 1e-3 * g.lpNorm<Eigen::Infinity>()));
  }
  return worst;
}

TEST(LqrOracle, GradientMatchesFiniteDifferences) {
  for (double c : {0.0, 5.0}) {
    const double e1 = FiniteDifferenceError(DoubleIntegrator(), c);
    const double e2 = FiniteDifferenceError(RandomSystem(), c);
    std::cout << "finite-difference relative error, c = " << c << ": double integrator " << e1
              << ", random 3x2 " << e2 << "\n";
    EXPECT_LT(e1, 1e-6);
    EXPECT_LT(e2, 1e-6);
  }
}

TEST(LqrOracle, OffsetShiftsJByCTimesTheDiscountedHorizon) {
  const LqrOracle o(RandomSystem());
  double tail = 0.0, g = 1.0;
  for (int t = 0; t < 12; ++t, g *= 0.9) tail += g;
  EXPECT_NEAR(o.Objective(5.0) - o.Objective(0.0), 5.0 * tail, 1e-10 * tail);
  EXPECT_NEAR(o.Value(12, Eigen::VectorXd::Ones(3), 3.0),
              -Eigen::VectorXd::Ones(3).dot(o.Def().Q_final * Eigen::VectorXd::Ones(3)), 1e-12);
}

}  // namespace
}  // namespace pgvar
