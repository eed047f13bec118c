// The LQR environment and its linear Gaussian policy (the model: envs/lqr/lqr.h; the oracle:
// envs/lqr/lqr_oracle.h; the config and how it runs: LQR_NOTES.md, "The env").
//
// Both are templates over the state and action dimensions N and M: fixed sizes for the shapes
// that have an instantiation of their own (lqr_groups.h), Eigen::Dynamic for any other, with
// storage on the stack up to kLqrMaxDim so that nothing allocates per step either way.
//
// Random numbers, from the episode's stream, in this order:
//   Reset   x_0 = x0_mean + L_0 z,  z ~ N(0, I_r0),  L_0 L_0' = x0_cov  (r0 = rank of x0_cov);
//   Sample  eps_t ~ N(0, I_m)                                   (the policy, before the step);
//   Step    w_t = L_W v,  v ~ N(0, I_rW),  L_W L_W' = W          (rW = rank of W).
// The factors come from the eigen-decomposition (a covariance may be singular, so Cholesky is
// not used), keeping the eigenvalues above 1e-12 of the largest: a zero covariance draws
// nothing. On the last step, x_H is computed (and w_{H-1} drawn) only when Q_final is non-zero:
// otherwise nothing reads it, and the observation returned is x_{H-1}.
#pragma once

#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <stdexcept>
#include <string>

#include "core/concepts.h"
#include "core/rng.h"
#include "envs/lqr/lqr.h"

namespace pgvar {

// The largest state or action dimension of an lqr env (the config rejects larger ones).
inline constexpr int kLqrMaxDim = 16;

template <int Rows, int Cols>
using LqrMatrix =
    Eigen::Matrix<double, Rows, Cols, (Rows == 1 && Cols != 1) ? Eigen::RowMajor : Eigen::ColMajor,
                  Rows == Eigen::Dynamic ? kLqrMaxDim : Rows,
                  Cols == Eigen::Dynamic ? kLqrMaxDim : Cols>;
template <int Rows>
using LqrVector = LqrMatrix<Rows, 1>;

// What an action is: u = -K x + sigma eps, and the standard normal eps it was drawn with (the
// score is a function of eps, so the policy keeps it rather than recompute (u + K x) / sigma).
template <int M>
struct LqrAction {
  LqrVector<M> u, eps;
};

// A PSD factor L (rows x rank) with L L' = S, from the eigen-decomposition of S; eigenvalues at
// or below 1e-12 of the largest are dropped (rank 0 for S = 0). REQUIRES: S symmetric PSD.
inline Eigen::MatrixXd PsdFactor(const Eigen::MatrixXd& s) {
  const Eigen::Index n = s.rows();
  if (n == 0 || s.cwiseAbs().maxCoeff() == 0.0) return Eigen::MatrixXd::Zero(n, 0);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(s);
  const Eigen::VectorXd lambda = eig.eigenvalues();
  const double tol = 1e-12 * lambda.cwiseAbs().maxCoeff();
  int rank = 0;
  for (Eigen::Index k = 0; k < n; ++k) rank += lambda[k] > tol;
  Eigen::MatrixXd l(n, rank);
  int c = 0;
  for (Eigen::Index k = 0; k < n; ++k)
    if (lambda[k] > tol) l.col(c++) = eig.eigenvectors().col(k) * std::sqrt(lambda[k]);
  return l;
}

// The linear Gaussian policy a = -K x + sigma eps, theta = [K row-major (M x N), log_std].
//   d log pi / d K_ij = -eps_i x_j / sigma,   d log pi / d log_std = |eps|^2 - m.
template <int N, int M>
class LqrPolicy {
 public:
  using Observation = LqrVector<N>;
  using Action = LqrAction<M>;

  // REQUIRES: params.size() == m n + 1, 1 <= n, m <= kLqrMaxDim (fixed N, M: n == N, m == M).
  LqrPolicy(int n, int m, const Eigen::VectorXd& params) : n_(n), m_(m) {
    if (n < 1 || m < 1 || n > kLqrMaxDim || m > kLqrMaxDim || (N != Eigen::Dynamic && n != N) ||
        (M != Eigen::Dynamic && m != M))
      throw std::invalid_argument("LqrPolicy: dimensions do not fit this instantiation");
    SetParams(params);
  }

  int NumParams() const { return m_ * n_ + 1; }
  int StateDim() const { return n_; }
  int ActionDim() const { return m_; }
  double Std() const { return std_; }
  const LqrMatrix<M, N>& K() const { return k_; }

  void SetParams(const Eigen::VectorXd& params) {
    if (params.size() != NumParams())
      throw std::invalid_argument("LqrPolicy: expected " + std::to_string(NumParams()) + " params");
    k_.resize(m_, n_);
    for (int i = 0; i < m_; ++i)
      for (int j = 0; j < n_; ++j) k_(i, j) = params[i * n_ + j];
    log_std_ = params[m_ * n_];
    std_ = std::exp(log_std_);
    inv_std_ = std::exp(-log_std_);
  }

  // Draws eps (m normals) and returns u = -K x + sigma eps.
  Action Sample(const Observation& x, Stream& rng) const {
    Action a;
    a.eps.resize(m_);
    for (int i = 0; i < m_; ++i) a.eps[i] = rng.Normal();
    a.u.noalias() = -(k_.lazyProduct(x));
    a.u += std_ * a.eps;
    return a;
  }

  // out += weight * grad log pi(a | x). Inlined, with the loop bounds known at compile time for
  // fixed N and M: out of line, its three calls a step (S_i, X_i, Y_i) were 30% of the double
  // integrator's sweep (perf).
  [[gnu::always_inline]] void AddScore(const Observation& x, const Action& a, double weight,
                                       Eigen::VectorXd& out) const {
    assert(out.size() == NumParams());
    const int n = N != Eigen::Dynamic ? N : n_, m = M != Eigen::Dynamic ? M : m_;
    const double w = -weight * inv_std_;
    for (int i = 0; i < m; ++i) {
      const double c = w * a.eps[i];
      for (int j = 0; j < n; ++j) out[i * n + j] += c * x[j];
    }
    out[m * n] += weight * (a.eps.squaredNorm() - m);
  }

 private:
  int n_, m_;
  LqrMatrix<M, N> k_;
  double log_std_ = 0.0, std_ = 1.0, inv_std_ = 1.0;
};

// The environment: x_{t+1} = A x_t + B u_t + w_t, reward -(x' Q x + u' R u), and at the last
// step also -x_H' Q_final x_H; fixed horizon, no early termination. Made from a validated def
// (ValidateLqrDef after WithLqrDefaults).
template <int N, int M>
class LqrEnv {
 public:
  using Observation = LqrVector<N>;
  using Action = LqrAction<M>;

  explicit LqrEnv(const LqrDef& def)
      : n_(def.StateDim()), m_(def.ActionDim()), horizon_(def.horizon), discount_(def.discount) {
    if (n_ < 1 || m_ < 1 || n_ > kLqrMaxDim || m_ > kLqrMaxDim ||
        (N != Eigen::Dynamic && n_ != N) || (M != Eigen::Dynamic && m_ != M))
      throw std::invalid_argument("LqrEnv: dimensions do not fit this instantiation");
    a_ = def.A;
    b_ = def.B;
    q_ = def.Q;
    r_ = def.R;
    q_final_ = def.Q_final;
    x0_mean_ = def.x0_mean;
    const Eigen::MatrixXd l0 = PsdFactor(def.x0_cov), lw = PsdFactor(def.W);
    rank0_ = static_cast<int>(l0.cols());
    rank_w_ = static_cast<int>(lw.cols());
    l0_.setZero(n_, n_);
    lw_.setZero(n_, n_);
    l0_.leftCols(rank0_) = l0;
    lw_.leftCols(rank_w_) = lw;
    pay_final_ = def.Q_final.cwiseAbs().maxCoeff() > 0.0;
    x_.setZero(n_);
  }

  Observation Reset(Stream& rng) {
    t_ = 0;
    x_ = x0_mean_;
    for (int k = 0; k < rank0_; ++k) x_ += rng.Normal() * l0_.col(k);
    return x_;
  }

  StepResult<Observation> Step(const Action& a, Stream& rng) {
    double reward = -(x_.dot(q_.lazyProduct(x_)) + a.u.dot(r_.lazyProduct(a.u)));
    ++t_;
    if (t_ < horizon_ || pay_final_) {
      Observation next = a_.lazyProduct(x_);
      next.noalias() += b_.lazyProduct(a.u);
      for (int k = 0; k < rank_w_; ++k) next += rng.Normal() * lw_.col(k);
      x_ = next;
      if (t_ == horizon_) reward -= x_.dot(q_final_.lazyProduct(x_));
    }
    return {x_, reward, false};
  }

  int MaxSteps() const { return horizon_; }
  double Discount() const { return discount_; }
  int StateDim() const { return n_; }
  int ActionDim() const { return m_; }
  // Normals drawn by Reset, and by Step besides the policy's m (the last step: 0 unless Q_final
  // is non-zero).
  int ResetNormals() const { return rank0_; }
  int StepNormals() const { return rank_w_; }
  bool PaysFinal() const { return pay_final_; }
  // Snapshot and restore (src/stats/nested_mc.h): the state and the step count.
  struct Saved {
    Observation x;
    int t;
  };
  Saved Snapshot() const { return {x_, t_}; }
  void Restore(const Saved& s) {
    x_ = s.x;
    t_ = s.t;
  }

 private:
  int n_, m_, horizon_;
  double discount_;
  LqrMatrix<N, N> a_, q_, q_final_;
  LqrMatrix<N, M> b_;
  LqrMatrix<M, M> r_;
  LqrVector<N> x0_mean_;
  LqrMatrix<N, N> l0_, lw_;  // the factors in their first rank0_, rank_w_ columns
  int rank0_ = 0, rank_w_ = 0;
  bool pay_final_ = false;
  Observation x_;
  int t_ = 0;
};

}  // namespace pgvar
