// The optimal state-dependent baseline of a finite MDP, exactly, and Greensmith et al.'s
// per-step form (tabular_oracle.h).
//
// With g_0 = sum_k psi_k u_k (u_k the full return R or the reward-to-go w_k, at offset c) and
// psi_t . psi_k zero unless s_k = s_t, N(t, x) = E[1{s_t = x} psi_t . g_0] has three parts:
//   k = t:  d_t(x) sum_a pi_a |psi_a|^2 (gamma^t Q^c_t(x, a) + f E[Rb_t | x]), Rb_t the return
//           gathered before t, f = 1 for the full return (E[psi_t | past] = 0 leaves the rest);
//   k < t:  e_t(x) . m_t(x), with e_t(x) = E[1{s_t = x} sum_{k<t, s_k = x} psi_k] (the block x of
//           the running score S_t) and m_t(x) = E[psi_t u_t | s_t = x] = sum_a pi_a psi_a
//           gamma^t Q^c_t(x, a): the part of u_k before t is known once s_t is, and averages out;
//   k > t:  d_t(x) sum_a pi_a psi_a . Y_t(x, a), Y_t(x, a) = E[sum_{k>t} 1{s_k = x} m_k(x) |
//           s_t = x, a_t = a], from a backward pass over every target state at once (block x of
//           the vector F_t(y) = E[sum_{k>=t} 1{s_k = x} m_k(x) | s_t = y] for all x).
// The first part alone, divided by D, is the per-step form. O(H * branches * P) each way.
#include <cmath>
#include <vector>

#include "envs/tabular/tabular_oracle.h"

namespace pgvar {

Eigen::MatrixXd TabularOracle::PerStepOptimalBaseline(bool reward_to_go, double offset) const {
  const double f = reward_to_go ? 0.0 : 1.0;
  const int A = na_;
  // E[1{s_t = x} Rb_t] at offset c, forward over the alive mass.
  Eigen::VectorXd r1 = Eigen::VectorXd::Zero(n_), next(n_);
  Eigen::MatrixXd beta = Eigen::MatrixXd::Zero(horizon_, n_);
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    next.setZero();
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      const double pi2 = pi_.row(x).squaredNorm();
      double num = 0, den = 0;
      for (int a = 0; a < A; ++a) {
        const double s2 = 1.0 - 2.0 * pi_(x, a) + pi2;  // |psi_a|^2
        num += pi_(x, a) * s2 * (gt * ActionValue(t, x, a, offset) + f * r1[x] / p);
        den += pi_(x, a) * s2;
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          if (!b.terminated)
            next[b.next] += pi_(x, a) * b.prob * (r1[x] + gt * (b.reward + offset) * p);
        }
      }
      beta(t, x) = den > 0 ? num / den : 0.0;
    }
    std::swap(r1, next);
  }
  return beta;
}

Result<Eigen::MatrixXd> TabularOracle::OptimalStateBaseline(bool reward_to_go,
                                                            double offset) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  const int A = na_, P = NumParams();
  std::vector<double> gamma_t(horizon_ + 1, 1.0);
  for (int t = 1; t <= horizon_; ++t) gamma_t[t] = gamma_t[t - 1] * gamma_;
  // m_t(x) = sum_a pi_a psi_a gamma^t Q^c_t(x, a), in the block of x of a P-vector.
  auto m_of = [&](int t, int x, Eigen::Ref<Eigen::VectorXd> out) {
    out.setZero();
    for (int a = 0; a < A; ++a) {
      const double q = gamma_t[t] * ActionValue(t, x, a, offset);
      for (int j = 0; j < A; ++j) out[j] += pi_(x, a) * ((j == a ? 1.0 : 0.0) - pi_(x, j)) * q;
    }
  };

  // Backward: F_t(y), one P-vector per state, F_H = 0.
  std::vector<Eigen::VectorXd> f_next(n_, Eigen::VectorXd::Zero(P)), f_cur(n_);
  // Y-part of N per (t, x), filled on the way back.
  Eigen::MatrixXd later = Eigen::MatrixXd::Zero(horizon_, n_);
  Eigen::VectorXd y(A), m(A);
  for (int t = horizon_ - 1; t >= 0; --t) {
    for (int x = 0; x < n_; ++x) {
      f_cur[x].setZero(P);
      double part = 0;
      for (int a = 0; a < A; ++a) {
        y.setZero();
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          if (b.terminated || b.prob == 0.0) continue;
          f_cur[x] += (pi_(x, a) * b.prob) * f_next[b.next];
          y += b.prob * f_next[b.next].segment(x * A, A);
        }
        for (int j = 0; j < A; ++j) part += pi_(x, a) * ((j == a ? 1.0 : 0.0) - pi_(x, j)) * y[j];
      }
      later(t, x) = part;
      m_of(t, x, m);
      f_cur[x].segment(x * A, A) += m;
    }
    std::swap(f_cur, f_next);
  }

  // Forward: e_t(x), the block x of E[1{s_t = x} S_t] (S_t the score summed before t), from the
  // P-vectors s1_t(y) = E[1{s_t = y} S_t].
  const Eigen::MatrixXd per_step = PerStepOptimalBaseline(reward_to_go, offset);
  std::vector<Eigen::VectorXd> s1(n_, Eigen::VectorXd::Zero(P)), s1_next(n_);
  Eigen::MatrixXd beta = Eigen::MatrixXd::Zero(horizon_, n_);
  Eigen::VectorXd psi(A);
  for (int t = 0; t < horizon_; ++t) {
    for (auto& v : s1_next) v.setZero(P);
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      const double pi2 = pi_.row(x).squaredNorm();
      double den = 0;
      for (int a = 0; a < A; ++a) den += pi_(x, a) * (1.0 - 2.0 * pi_(x, a) + pi2);
      m_of(t, x, m);
      const double earlier = s1[x].segment(x * A, A).dot(m);
      // N = d D_bar beta_G + e . m + d later; beta* = N / (d D_bar).
      if (den > 0) beta(t, x) = per_step(t, x) + (earlier / p + later(t, x)) / den;
      for (int a = 0; a < A; ++a) {
        for (int j = 0; j < A; ++j) psi[j] = (j == a ? 1.0 : 0.0) - pi_(x, j);
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          if (b.terminated || b.prob == 0.0) continue;
          const double w = pi_(x, a) * b.prob;
          s1_next[b.next] += w * s1[x];
          s1_next[b.next].segment(x * A, A) += (w * p) * psi;
        }
      }
    }
    std::swap(s1, s1_next);
  }
  return beta;
}

}  // namespace pgvar
