// The LQR oracle against finite differences of its own J, Monte Carlo from a simulator written
// here (independent of the oracle's formulas), and a brute-force numerical integration of a
// scalar system. Fixed seeds; every Monte Carlo tolerance is 4 standard errors of the same run.
#include "envs/lqr/lqr_oracle.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <array>
#include <cmath>
#include <iostream>
#include <random>
#include <string>
#include <vector>

namespace pgvar {
namespace {

constexpr double kZ = 4.0;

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
                       LqrOracle(WithTheta(def, dn)).Objective(offset)) /
                      (2 * h);
    worst = std::max(
        worst, std::abs(fd - g[p]) / std::max(std::abs(g[p]), 1e-3 * g.lpNorm<Eigen::Infinity>()));
  }
  return worst;
}

TEST(LqrOracle, GradientMatchesFiniteDifferences) {
  for (double c : {0.0, 5.0}) {
    const double e1 = FiniteDifferenceError(DoubleIntegratorDef(), c);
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
        EXPECT_NEAR(oracle.Value(t, Eigen::VectorXd::Constant(1, x), c), brute,
                    1e-11 * (1 + std::abs(brute)));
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
        const double base = std::pow(s.gamma, t) *
                            (value[t][0] + value[t][1] * xs[t] + value[t][2] * xs[t] * xs[t]);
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
      return (m2.block(i * P, j * P, P, P) -
              m1.segment(i * P, P) * m1.segment(j * P, P).transpose())
          .eval();
    };
    for (bool rtg : {false, true}) {
      const int qb = rtg ? 2 : 1;
      const double e_sq = m2.block(0, qb * P, P, P).trace();  // E[S . Q]
      const double s_sq = m2.block(0, 0, P, P).trace();       // E[|S|^2]
      const double b_star = e_sq / s_sq;
      EXPECT_NEAR(oracle.OptimalBaseline(rtg, c), b_star, 1e-10 * std::abs(b_star));
      for (ExactBaseline kind : {ExactBaseline::kNone, ExactBaseline::kConstant,
                                 ExactBaseline::kValue, ExactBaseline::kOptimal}) {
        const double b = kind == ExactBaseline::kConstant  ? -2.5
                         : kind == ExactBaseline::kOptimal ? b_star
                                                           : 0.0;
        Eigen::MatrixXd cov;
        Eigen::VectorXd mean;
        if (kind == ExactBaseline::kValue) {
          const int vb = rtg ? 4 : 3;
          cov = block_cov(vb, vb);
          mean = m1.segment(vb * P, P);
        } else {  // g = Q - b S
          cov = block_cov(qb, qb) - b * (block_cov(qb, 0) + block_cov(0, qb)) +
                b * b * block_cov(0, 0);
          mean = m1.segment(qb * P, P) - b * m1.segment(0, P);
        }
        const EpisodeEstimator e{
            .reward_to_go = rtg, .baseline = kind, .constant = -2.5, .offset = c};
        const auto exact = oracle.EpisodeCovariance(e);
        ASSERT_TRUE(exact) << exact.error();
        const auto exact_mean = oracle.EpisodeMean(e);
        const double scale = cov.cwiseAbs().maxCoeff();
        const double err = (*exact - cov).cwiseAbs().maxCoeff() / scale;
        std::cout << "quadrature vs oracle, c = " << c << (rtg ? " rtg " : " full ") << int(kind)
                  << ": covariance max rel diff " << err << ", mean "
                  << (*exact_mean - mean).cwiseAbs().maxCoeff() / mean.cwiseAbs().maxCoeff()
                  << "\n";
        EXPECT_LT(err, 1e-10);
        EXPECT_LT((*exact_mean - mean).cwiseAbs().maxCoeff(), 1e-10 * mean.cwiseAbs().maxCoeff());
        EXPECT_LT((oracle.Gradient(c) - mean).cwiseAbs().maxCoeff(),
                  1e-10 * mean.cwiseAbs().maxCoeff());
      }
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Brute force in more dimensions (n = 2, m = 2, H = 2, rank-1 W, rank-1 x0_cov): the same
// quadrature over every noise coordinate, with an episode written out from the definition.

// The columns of a PSD matrix's square root that are not zero.
Eigen::MatrixXd NonzeroFactor(const Eigen::MatrixXd& S) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  std::vector<Eigen::VectorXd> cols;
  for (int i = 0; i < S.rows(); ++i)
    if (es.eigenvalues()[i] > 1e-12 * es.eigenvalues().cwiseAbs().maxCoeff())
      cols.push_back(es.eigenvectors().col(i) * std::sqrt(es.eigenvalues()[i]));
  Eigen::MatrixXd L(S.rows(), static_cast<Eigen::Index>(cols.size()));
  for (size_t k = 0; k < cols.size(); ++k) L.col(k) = cols[k];
  return L;
}

struct Brute {
  LqrDef d;
  Eigen::MatrixXd l0, lw;
  int n, m, H, P;
  explicit Brute(const LqrDef& def)
      : d(WithLqrDefaults(def)),
        l0(NonzeroFactor(d.x0_cov)),
        lw(NonzeroFactor(d.W)),
        n(d.StateDim()),
        m(d.ActionDim()),
        H(d.horizon),
        P(d.NumParams()) {}
  int StepDims() const { return m + static_cast<int>(lw.cols()); }
  // Steps from..H-1 from x with noise z (per step: eps (m), then W's factor coordinates).
  void Run(int from, Eigen::VectorXd x, const double* z, double c, std::vector<double>& rho,
           Eigen::MatrixXd& sc, std::vector<Eigen::VectorXd>& xs) const {
    const double sigma = std::exp(d.log_std);
    rho.assign(H, 0.0);
    sc.setZero(P, H);
    xs.assign(H, Eigen::VectorXd());
    for (int t = from; t < H; ++t) {
      const double* zt = z + (t - from) * StepDims();
      const Eigen::VectorXd eps = Eigen::Map<const Eigen::VectorXd>(zt, m);
      const Eigen::VectorXd om = Eigen::Map<const Eigen::VectorXd>(zt + m, lw.cols());
      const Eigen::VectorXd a = -d.K * x + sigma * eps;
      double r = -(x.dot(d.Q * x) + a.dot(d.R * a));
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < n; ++j) sc(i * n + j, t) = -eps[i] * x[j] / sigma;
      sc(m * n, t) = eps.squaredNorm() - m;
      xs[t] = x;
      x = d.A * x + d.B * a + lw * om;
      if (t == H - 1) r -= x.dot(d.Q_final * x);
      rho[t] = std::pow(d.discount, t) * (r + c);
    }
  }
  // V_t at x by quadrature over the remaining steps (degree 2: 3 nodes suffice).
  double ValueAt(int t, const Eigen::VectorXd& x, double c) const {
    double sum = 0.0;
    std::vector<double> rho;
    Eigen::MatrixXd sc;
    std::vector<Eigen::VectorXd> xs;
    OverGrid((H - t) * StepDims(), 3, [&](double w, const std::vector<double>& z) {
      Run(t, x, z.data(), c, rho, sc, xs);
      for (int k = t; k < H; ++k) sum += w * rho[k];
    });
    return sum / std::pow(d.discount, t);
  }
};

// V as a quadratic: V(x) = k0 + p'x + x'Mx, fitted exactly from 0, +-e_i and e_i + e_j.
struct Quadratic {
  double k0 = 0;
  Eigen::VectorXd p;
  Eigen::MatrixXd M;
  double operator()(const Eigen::VectorXd& x) const { return k0 + p.dot(x) + x.dot(M * x); }
};
Quadratic FitValue(const Brute& b, int t, double c) {
  const int n = b.n;
  Quadratic q;
  q.p.resize(n);
  q.M.resize(n, n);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  q.k0 = b.ValueAt(t, zero, c);
  for (int i = 0; i < n; ++i) {
    const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, i);
    const double up = b.ValueAt(t, e, c), dn = b.ValueAt(t, -e, c);
    q.p[i] = 0.5 * (up - dn);
    q.M(i, i) = 0.5 * (up + dn) - q.k0;
  }
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      const Eigen::VectorXd e = Eigen::VectorXd::Unit(n, i) + Eigen::VectorXd::Unit(n, j);
      const double v = b.ValueAt(t, e, c);
      q.M(i, j) = q.M(j, i) = 0.5 * (v - q.k0 - q.p[i] - q.p[j] - q.M(i, i) - q.M(j, j));
    }
  return q;
}

LqrDef TwoByTwo() {
  LqrDef def;
  def.A = (Eigen::MatrixXd(2, 2) << 0.9, 0.3, -0.2, 0.8).finished();
  def.B = (Eigen::MatrixXd(2, 2) << 0.5, 0.1, -0.3, 0.7).finished();
  def.Q = (Eigen::MatrixXd(2, 2) << 1.0, 0.2, 0.2, 0.5).finished();
  def.R = (Eigen::MatrixXd(2, 2) << 0.3, -0.1, -0.1, 0.2).finished();
  def.Q_final = (Eigen::MatrixXd(2, 2) << 0.6, 0.1, 0.1, 0.4).finished();
  def.W = (Eigen::MatrixXd(2, 2) << 0.04, 0.02, 0.02, 0.01).finished();  // rank 1
  def.x0_mean = (Eigen::VectorXd(2) << 0.5, -0.3).finished();
  def.x0_cov = (Eigen::MatrixXd(2, 2) << 0.09, -0.03, -0.03, 0.01).finished();  // rank 1
  def.K = (Eigen::MatrixXd(2, 2) << 0.4, -0.2, 0.1, 0.3).finished();
  def.log_std = -0.4;
  def.discount = 0.9;
  def.horizon = 2;
  return def;
}

// 3 states, 2 actions (n != m, so K's row-major order is exercised), rank-1 W and x0_cov.
LqrDef ThreeByTwo() {
  LqrDef def = RandomSystem();
  def.horizon = 2;
  def.x0_cov = (Eigen::VectorXd(3) << 0.3, -0.1, 0.2).finished() *
               (Eigen::VectorXd(3) << 0.3, -0.1, 0.2).finished().transpose();
  return def;
}

void CheckAgainstQuadrature(const LqrDef& def, const std::string& name) {
  const Brute b(def);
  const LqrOracle oracle(def);
  const int P = b.P, H = b.H;
  ASSERT_EQ(b.l0.cols(), 1);
  ASSERT_EQ(b.lw.cols(), 1);
  for (double c : {0.0, 5.0}) {
    std::vector<Quadratic> value;
    for (int t = 0; t < H; ++t) value.push_back(FitValue(b, t, c));
    const int blocks = 5;  // [S, Q_full, Q_rtg, G_value_full, G_value_rtg]
    Eigen::VectorXd m1 = Eigen::VectorXd::Zero(blocks * P);
    Eigen::MatrixXd m2 = Eigen::MatrixXd::Zero(blocks * P, blocks * P);
    std::vector<double> rho;
    Eigen::MatrixXd sc;
    std::vector<Eigen::VectorXd> xs;
    OverGrid(1 + H * b.StepDims(), 5, [&](double w, const std::vector<double>& z) {
      b.Run(0, b.d.x0_mean + b.l0.col(0) * z[0], z.data() + 1, c, rho, sc, xs);
      double total = 0.0;
      for (double r : rho) total += r;
      double togo = total;
      Eigen::VectorXd v = Eigen::VectorXd::Zero(blocks * P);
      for (int t = 0; t < H; ++t) {
        const double base = std::pow(b.d.discount, t) * value[t](xs[t]);
        const double us[blocks] = {1.0, total, togo, total - base, togo - base};
        for (int bk = 0; bk < blocks; ++bk) v.segment(bk * P, P) += sc.col(t) * us[bk];
        togo -= rho[t];
      }
      m1 += w * v;
      m2.selfadjointView<Eigen::Lower>().rankUpdate(v, w);
    });
    m2 = m2.selfadjointView<Eigen::Lower>();
    auto block_cov = [&](int i, int j) {
      return (m2.block(i * P, j * P, P, P) -
              m1.segment(i * P, P) * m1.segment(j * P, P).transpose())
          .eval();
    };
    for (bool rtg : {false, true}) {
      const int qb = rtg ? 2 : 1;
      const double b_star = m2.block(0, qb * P, P, P).trace() / m2.block(0, 0, P, P).trace();
      EXPECT_NEAR(oracle.OptimalBaseline(rtg, c), b_star, 1e-10 * std::abs(b_star));
      for (ExactBaseline kind : {ExactBaseline::kNone, ExactBaseline::kConstant,
                                 ExactBaseline::kValue, ExactBaseline::kOptimal}) {
        const double bb = kind == ExactBaseline::kConstant  ? 1.5
                          : kind == ExactBaseline::kOptimal ? b_star
                                                            : 0.0;
        Eigen::MatrixXd cov;
        if (kind == ExactBaseline::kValue)
          cov = block_cov(rtg ? 4 : 3, rtg ? 4 : 3);
        else
          cov = block_cov(qb, qb) - bb * (block_cov(qb, 0) + block_cov(0, qb)) +
                bb * bb * block_cov(0, 0);
        const auto exact = oracle.EpisodeCovariance(
            {.reward_to_go = rtg, .baseline = kind, .constant = 1.5, .offset = c});
        ASSERT_TRUE(exact) << exact.error();
        const double err = (*exact - cov).cwiseAbs().maxCoeff() / cov.cwiseAbs().maxCoeff();
        std::cout << name << " quadrature vs oracle, c = " << c << (rtg ? " rtg " : " full ")
                  << int(kind) << ": covariance max rel diff " << err << "\n";
        EXPECT_LT(err, 1e-10);
      }
      EXPECT_LT((oracle.Gradient(c) - m1.segment(qb * P, P)).cwiseAbs().maxCoeff(),
                1e-10 * m1.segment(qb * P, P).cwiseAbs().maxCoeff());
    }
  }
}

TEST(LqrOracle, MatchesQuadratureInTwoDimensions) { CheckAgainstQuadrature(TwoByTwo(), "2x2"); }
TEST(LqrOracle, MatchesQuadratureWithThreeStatesAndTwoActions) {
  CheckAgainstQuadrature(ThreeByTwo(), "3x2");
}

// ---------------------------------------------------------------------------------------------
// Monte Carlo from a simulator written here.

// L with L L' = S for a PSD S (eigenvalues below zero from rounding clamped).
Eigen::MatrixXd SqrtFactor(const Eigen::MatrixXd& S) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  return es.eigenvectors() * es.eigenvalues().cwiseMax(0.0).cwiseSqrt().asDiagonal();
}

class Simulator {
 public:
  Simulator(const LqrDef& def, uint64_t seed)
      : d_(WithLqrDefaults(def)), rng_(seed), l0_(SqrtFactor(d_.x0_cov)), lw_(SqrtFactor(d_.W)) {}

  Eigen::VectorXd Normal(int k) {
    Eigen::VectorXd z(k);
    for (int i = 0; i < k; ++i) z[i] = normal_(rng_);
    return z;
  }

  // One episode from step `from` at state x; fills the discounted shifted rewards rho_t, the
  // scores s_t (columns) and the states.
  void Episode(int from, Eigen::VectorXd x, double c) {
    const int n = d_.StateDim(), m = d_.ActionDim(), H = d_.horizon;
    const double sigma = std::exp(d_.log_std);
    rho_.assign(H, 0.0);
    scores_.setZero(m * n + 1, H);
    xs_.assign(H, Eigen::VectorXd());
    double gt = std::pow(d_.discount, from);
    for (int t = from; t < H; ++t, gt *= d_.discount) {
      const Eigen::VectorXd eps = Normal(m);
      const Eigen::VectorXd a = -d_.K * x + sigma * eps;
      double r = -(x.dot(d_.Q * x) + a.dot(d_.R * a));
      for (int i = 0; i < m; ++i)
        for (int j = 0; j < n; ++j) scores_(i * n + j, t) = -eps[i] * x[j] / sigma;
      scores_(m * n, t) = eps.squaredNorm() - m;
      xs_[t] = x;
      x = d_.A * x + d_.B * a + lw_ * Normal(n);
      if (t == H - 1) r -= x.dot(d_.Q_final * x);
      rho_[t] = gt * (r + c);
    }
  }
  void Episode(double c) { Episode(0, d_.x0_mean + l0_ * Normal(d_.StateDim()), c); }

  // g = sum_t s_t (u_t - b_t) for the last episode.
  Eigen::VectorXd Estimate(const EpisodeEstimator& e, const LqrOracle& oracle,
                           double b_star) const {
    const int H = d_.horizon;
    double total = 0.0;
    for (double r : rho_) total += r;
    double togo = total, gt = 1.0;
    Eigen::VectorXd g = Eigen::VectorXd::Zero(scores_.rows());
    for (int t = 0; t < H; ++t, gt *= d_.discount) {
      double b = 0.0;
      if (e.baseline == ExactBaseline::kConstant) b = e.constant;
      if (e.baseline == ExactBaseline::kOptimal) b = b_star;
      if (e.baseline == ExactBaseline::kValue) b = gt * oracle.Value(t, xs_[t], e.offset);
      g += scores_.col(t) * ((e.reward_to_go ? togo : total) - b);
      togo -= rho_[t];
    }
    return g;
  }
  double Return(int from) const {
    double total = 0.0;
    for (int t = from; t < d_.horizon; ++t) total += rho_[t];
    return total;
  }

 private:
  LqrDef d_;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_;
  Eigen::MatrixXd l0_, lw_;
  std::vector<double> rho_;
  Eigen::MatrixXd scores_;
  std::vector<Eigen::VectorXd> xs_;
};

// Mean and total variance of i.i.d. samples (rows), with the standard errors of both.
struct SampleStats {
  Eigen::VectorXd mean, mean_se;
  double total = 0, total_se = 0;
  explicit SampleStats(const Eigen::MatrixXd& x) {
    const double n = static_cast<double>(x.rows());
    mean = x.colwise().mean().transpose();
    const Eigen::MatrixXd c = x.rowwise() - mean.transpose();
    mean_se = (c.array().square().colwise().sum() / (n - 1)).sqrt().transpose() / std::sqrt(n);
    const Eigen::ArrayXd sq = c.rowwise().squaredNorm().array() * (n / (n - 1));
    total = sq.mean();
    total_se = std::sqrt((sq - total).square().sum() / (n - 1) / n);
  }
};

TEST(LqrOracle, MonteCarloMeanAndTotalVariance) {
  const LqrDef def = DoubleIntegratorDef();
  const LqrOracle oracle(def);
  const int P = def.NumParams();
  double worst = 0.0;
  for (int batch : {1, 8}) {
    for (double c : {0.0, 5.0}) {
      std::vector<EpisodeEstimator> es;
      for (bool rtg : {false, true})
        for (ExactBaseline kind : {ExactBaseline::kNone, ExactBaseline::kConstant,
                                   ExactBaseline::kValue, ExactBaseline::kOptimal})
          es.push_back({.reward_to_go = rtg, .baseline = kind, .constant = -3.0, .offset = c});
      std::vector<double> b_star;
      std::vector<Eigen::MatrixXd> cov;
      for (const auto& e : es) {
        b_star.push_back(oracle.OptimalBaseline(e.reward_to_go, c));
        cov.push_back(oracle.EpisodeCovariance(e).value());
      }
      const int reps = 40000;
      Simulator sim(def, 1000 + batch * 10 + static_cast<uint64_t>(c));
      std::vector<Eigen::MatrixXd> samples(es.size(), Eigen::MatrixXd::Zero(reps, P));
      Eigen::VectorXd returns(reps);
      for (int i = 0; i < reps; ++i) {
        returns[i] = 0.0;
        for (int k = 0; k < batch; ++k) {
          sim.Episode(c);
          returns[i] += sim.Return(0) / batch;
          for (size_t v = 0; v < es.size(); ++v)
            samples[v].row(i) += sim.Estimate(es[v], oracle, b_star[v]).transpose() / batch;
        }
      }
      const SampleStats r(returns);
      EXPECT_LT(std::abs(r.mean[0] - oracle.Objective(c)), kZ * r.mean_se[0]);
      for (size_t v = 0; v < es.size(); ++v) {
        const SampleStats st(samples[v]);
        const Eigen::VectorXd z = (st.mean - oracle.Gradient(c)).cwiseQuotient(st.mean_se);
        const double exact_total = cov[v].trace() / batch;
        const double zt = (st.total - exact_total) / st.total_se;
        std::cout << "N = " << batch << " c = " << c << (es[v].reward_to_go ? " rtg" : " full")
                  << " baseline " << int(es[v].baseline) << ": mean z " << z.transpose()
                  << ", total variance " << st.total << " vs exact " << exact_total << " (z " << zt
                  << ")\n";
        worst = std::max({worst, z.cwiseAbs().maxCoeff(), std::abs(zt)});
        EXPECT_LT(z.cwiseAbs().maxCoeff(), kZ);
        EXPECT_LT(std::abs(zt), kZ);
      }
    }
  }
  std::cout << "worst |z| " << worst << "\n";
}

TEST(LqrOracle, ValueMatchesMonteCarloFromAFixedState) {
  for (const LqrDef& def : {DoubleIntegratorDef(), RandomSystem()}) {
    const LqrOracle oracle(def);
    Simulator sim(def, 77);
    const int n = def.StateDim();
    for (int t : {0, 5}) {
      Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(n, 1.0, -0.5);
      const int reps = 20000;
      Eigen::VectorXd ret(reps);
      for (int i = 0; i < reps; ++i) {
        sim.Episode(t, x, 2.0);
        ret[i] = sim.Return(t) / std::pow(def.discount, t);
      }
      const SampleStats st(ret);
      const double exact = oracle.Value(t, x, 2.0);
      std::cout << "V_" << t << ": Monte Carlo " << st.mean[0] << " +- " << st.mean_se[0]
                << ", exact " << exact << "\n";
      EXPECT_LT(std::abs(st.mean[0] - exact), kZ * st.mean_se[0]);
    }
  }
}

TEST(LqrOracle, PastTheWorkLimitTheCovarianceIsNullWithAReason) {
  LqrDef def = DoubleIntegratorDef();
  def.horizon = 100000;
  const LqrOracle oracle(def);
  const Result<Eigen::MatrixXd> cov = oracle.EpisodeCovariance({.reward_to_go = true});
  ASSERT_FALSE(cov);
  EXPECT_NE(cov.error().find("exceeds the exact second-moment limits"), std::string::npos)
      << cov.error();
  const Result<void> b = oracle.HasOptimalBaseline();
  ASSERT_FALSE(b);
  EXPECT_EQ(b.error(), cov.error());
  EXPECT_THROW(oracle.OptimalBaseline(false, 0.0), std::length_error);
  def.horizon = 80;
  const Result<void> ok = LqrOracle(def).HasOptimalBaseline();
  EXPECT_TRUE(ok) << ok.error();
}

}  // namespace
}  // namespace pgvar
