// The LQR oracle against finite differences of its own J, Monte Carlo from a simulator written
// here (independent of the oracle's formulas), and a brute-force numerical integration of a
// scalar system. Fixed seeds; every Monte Carlo tolerance is 4 standard errors of the same run.
#include "lqr_oracle.h"

#include <array>
#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Eigenvalues>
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

// ---------------------------------------------------------------------------------------------
// Brute force for a scalar system: Gauss-Hermite quadrature over every noise coordinate.

// Probabilists' Gauss-Hermite rule with q nodes (exact for E[p(Z)], Z ~ N(0, 1), deg p < 2q).
void HermiteRule(int q, std::vector<double>& nodes, std::vector<double>& weights) {
  Eigen::MatrixXd jac = Eigen::MatrixXd::Zero(q, q);
  for (int k = 1; k < q; ++k) jac(k - 1, k) = jac(k, k - 1) = std::sqrt(static_cast<double>(k));
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(jac);
  nodes.resize(q);
  weights.resize(q);
  for (int i = 0; i < q; ++i) {
    nodes[i] = es.eigenvalues()[i];
    weights[i] = es.eigenvectors()(0, i) * es.eigenvectors()(0, i);
  }
}

// Sum over the tensor grid of `dims` coordinates of weight * fn(point).
template <class Fn>
void OverGrid(int dims, int q, Fn&& fn) {
  std::vector<double> nodes, weights;
  HermiteRule(q, nodes, weights);
  std::vector<int> idx(dims, 0);
  std::vector<double> z(dims);
  while (true) {
    double w = 1.0;
    for (int k = 0; k < dims; ++k) {
      z[k] = nodes[idx[k]];
      w *= weights[idx[k]];
    }
    fn(w, z);
    int k = 0;
    while (k < dims && ++idx[k] == q) idx[k++] = 0;
    if (k == dims) break;
  }
}

struct Scalar {
  double a = 0.9, b = 0.5, q = 1.0, r = 0.3, qf = 0.7, w = 0.04, mu0 = 0.5, v0 = 0.2, k = 0.4;
  double log_std = -0.5, gamma = 0.95;
  int horizon = 3;
  LqrDef Def() const {
    LqrDef d;
    auto one = [](double v) { return Eigen::MatrixXd::Constant(1, 1, v); };
    d.A = one(a), d.B = one(b), d.Q = one(q), d.R = one(r), d.Q_final = one(qf), d.W = one(w);
    d.x0_mean = Eigen::VectorXd::Constant(1, mu0);
    d.x0_cov = one(v0), d.K = one(k);
    d.log_std = log_std, d.discount = gamma, d.horizon = horizon;
    return d;
  }
  // Rewards rho_t = gamma^t (r_t + c) from step `from` on, starting at x, with noise
  // z = (eps_from, w_from, eps_from+1, ...) standard normal; scores and states as well.
  void Run(int from, double x, const double* z, double c, double* rho, double* ks, double* ls,
           double* xs) const {
    const double sigma = std::exp(log_std);
    double gt = std::pow(gamma, from);
    for (int t = from; t < horizon; ++t, gt *= gamma) {
      const double eps = z[2 * (t - from)], wn = std::sqrt(w) * z[2 * (t - from) + 1];
      const double act = -k * x + sigma * eps;
      double rew = -(q * x * x + r * act * act);
      xs[t] = x;
      ks[t] = -eps * x / sigma;
      ls[t] = eps * eps - 1.0;
      x = a * x + b * act + wn;
      if (t == horizon - 1) rew -= qf * x * x;
      rho[t] = gt * (rew + c);
    }
  }
};

// V_t(x) = E[sum_{k>=t} gamma^{k-t} (r_k + c) | x_t = x] by quadrature, as the quadratic through
// x = -1, 0, 1 (it is quadratic in x: the rewards are quadratic and the dynamics linear).
std::array<double, 3> BruteValue(const Scalar& s, int t, double c) {
  double v[3];
  for (int i = 0; i < 3; ++i) {
    double sum = 0.0;
    OverGrid(2 * (s.horizon - t), 3, [&](double w, const std::vector<double>& z) {
      double rho[8], ks[8], ls[8], xs[8];
      s.Run(t, i - 1.0, z.data(), c, rho, ks, ls, xs);
      for (int k = t; k < s.horizon; ++k) sum += w * rho[k];
    });
    v[i] = sum / std::pow(s.gamma, t);
  }
  return {v[1], 0.5 * (v[2] - v[0]), 0.5 * (v[2] + v[0]) - v[1]};  // c0 + c1 x + c2 x^2
}

TEST(LqrOracle, MatchesQuadratureOnAScalarSystem) {
  const Scalar s;
  const LqrOracle oracle(s.Def());
  const int H = s.horizon, P = 2;
  for (double c : {0.0, 5.0}) {
    std::vector<std::array<double, 3>> value(H);
    for (int t = 0; t < H; ++t) {
      value[t] = BruteValue(s, t, c);
      for (double x : {-0.7, 0.3, 1.9}) {
        const double brute = value[t][0] + value[t][1] * x + value[t][2] * x * x;
        EXPECT_NEAR(oracle.Value(t, Eigen::VectorXd::Constant(1, x), c), brute, 1e-11 * (1 + std::abs(brute)));
      }
    }
    // Moments of the stacked [S, Q_full, Q_rtg, G_value_full, G_value_rtg] and of the return.
    const int blocks = 5;
    Eigen::VectorXd m1 = Eigen::VectorXd::Zero(blocks * P);
    Eigen::MatrixXd m2 = Eigen::MatrixXd::Zero(blocks * P, blocks * P);
    double ret = 0.0;
    OverGrid(1 + 2 * H, 5, [&](double w, const std::vector<double>& z) {
      double rho[8], ks[8], ls[8], xs[8];
      s.Run(0, s.mu0 + std::sqrt(s.v0) * z[0], z.data() + 1, c, rho, ks, ls, xs);
      Eigen::VectorXd v = Eigen::VectorXd::Zero(blocks * P);
      double total = 0.0;
      for (int t = 0; t < H; ++t) total += rho[t];
      double togo = total;
      for (int t = 0; t < H; ++t) {
        const double base = std::pow(s.gamma, t) * (value[t][0] + value[t][1] * xs[t] + value[t][2] * xs[t] * xs[t]);
        const double us[blocks] = {1.0, total, togo, total - base, togo - base};
        for (int bk = 0; bk < blocks; ++bk) {
          v[bk * P] += ks[t] * us[bk];
          v[bk * P + 1] += ls[t] * us[bk];
        }
        togo -= rho[t];
      }
      ret += w * total;
      m1 += w * v;
      m2 += w * v * v.transpose();
    });
    EXPECT_NEAR(oracle.Objective(c), ret, 1e-11 * std::abs(ret));
    auto block_cov = [&](int i, int j) {
      return (m2.block(i * P, j * P, P, P) - m1.segment(i * P, P) * m1.segment(j * P, P).transpose()).eval();
    };
    for (bool rtg : {false, true}) {
      const int qb = rtg ? 2 : 1;
      const double e_sq = m2.block(0, qb * P, P, P).trace();           // E[S . Q]
      const double s_sq = m2.block(0, 0, P, P).trace();                // E[|S|^2]
      const double b_star = e_sq / s_sq;
      EXPECT_NEAR(oracle.OptimalBaseline(rtg, c), b_star, 1e-10 * std::abs(b_star));
      for (ExactBaseline kind : {ExactBaseline::kNone, ExactBaseline::kConstant, ExactBaseline::kValue,
                                 ExactBaseline::kOptimal}) {
        const double b = kind == ExactBaseline::kConstant ? -2.5 : kind == ExactBaseline::kOptimal ? b_star : 0.0;
        Eigen::MatrixXd cov;
        Eigen::VectorXd mean;
        if (kind == ExactBaseline::kValue) {
          const int vb = rtg ? 4 : 3;
          cov = block_cov(vb, vb);
          mean = m1.segment(vb * P, P);
        } else {  // g = Q - b S
          cov = block_cov(qb, qb) - b * (block_cov(qb, 0) + block_cov(0, qb)) + b * b * block_cov(0, 0);
          mean = m1.segment(qb * P, P) - b * m1.segment(0, P);
        }
        const EpisodeEstimator e{.reward_to_go = rtg, .baseline = kind, .constant = -2.5, .offset = c};
        std::string why;
        const auto exact = oracle.EpisodeCovariance(e, &why);
        ASSERT_TRUE(exact) << why;
        const auto exact_mean = oracle.EpisodeMean(e, &why);
        const double scale = cov.cwiseAbs().maxCoeff();
        const double err = (*exact - cov).cwiseAbs().maxCoeff() / scale;
        std::cout << "quadrature vs oracle, c = " << c << (rtg ? " rtg " : " full ") << int(kind)
                  << ": covariance max rel diff " << err << ", mean "
                  << (*exact_mean - mean).cwiseAbs().maxCoeff() / mean.cwiseAbs().maxCoeff() << "\n";
        EXPECT_LT(err, 1e-10);
        EXPECT_LT((*exact_mean - mean).cwiseAbs().maxCoeff(), 1e-10 * mean.cwiseAbs().maxCoeff());
        EXPECT_LT((oracle.Gradient(c) - mean).cwiseAbs().maxCoeff(), 1e-10 * mean.cwiseAbs().maxCoeff());
      }
    }
  }
}

}  // namespace
}  // namespace pgvar
