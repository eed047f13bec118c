// The exact variance decomposition on a finite MDP (src/stats/decomposition.h; the derivation in
// src/stats/DECOMPOSITION_NOTES.md), early termination included.
//
// Write q_t(x, a) = gamma^t Q^c_t(x, a), beta_t(x) the baseline table, psi_a = e_a - pi(.|x) (in
// row x) and |psi_a|^2 = 1 - 2 pi_a + |pi|^2. Rb_t = sum_{k<t} gamma^k (r_k + c) is the return
// gathered before t; f = 1 for the full return and 0 for reward-to-go. The step term g_t is zero
// once the episode has ended, so with d_t the alive mass
//   E[g_t | x, a] = psi_a k_a,  k_a = f E[Rb_t | x] + q_t(x, a) - beta_t(x),
//   m(x) = sum_a pi_a psi_a k_a,
//   state_t      = sum_x d_t(x) |m(x)|^2 - |sum_x d_t(x) m(x)|^2,
//   action_t     = sum_x d_t(x) (sum_a pi_a |psi_a|^2 k_a^2 - |m(x)|^2),
//   trajectory_t = sum_x d_t(x) sum_a pi_a |psi_a|^2 (gamma^2t VarQ^c_t(x, a) + f Var(Rb_t | x)).
// VarQ^c is the variance of the return from (t, x, a) on at offset c: with early termination the
// offset changes the number of steps still to come, so it moves the variance, not only the mean.
// An episode alive at t has taken exactly t steps, so Rb_t = Rb0_t + c sum_{k<t} gamma^k. The
// history conditioning moves f Var(Rb_t | x) E|psi|^2 from trajectory to action. cross_time =
// tr Cov(g) - sum_t (the three terms).
#include <algorithm>
#include <cmath>

#include "envs/tabular/tabular_oracle.h"

namespace pgvar {

Result<VarianceDecomposition> TabularOracle::Decomposition(const EpisodeEstimator& e,
                                                           Conditioning conditioning) const {
  const Result<Eigen::MatrixXd> cov = EpisodeCovariance(e);
  if (!cov) return Missing(cov.error());
  const double c = e.offset;
  const double f = e.reward_to_go ? 0.0 : 1.0;
  const Eigen::MatrixXd beta = BaselineTable(e);
  const int A = na_;

  // Backward, at offset c: VarQ_t(x, a) = sum_branches p [(r + c + gamma' V_{t+1}(next) -
  // Q_t(x, a))^2 + gamma'^2 VarV_{t+1}(next)], gamma' = gamma or 0 for a terminal branch;
  // VarV_t(x) = sum_a pi_a (VarQ_t(x, a) + (Q_t(x, a) - V_t(x))^2).
  Eigen::MatrixXd var_q = Eigen::MatrixXd::Zero(horizon_, n_ * A);
  Eigen::MatrixXd var_v = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  for (int t = horizon_ - 1; t >= 0; --t)
    for (int x = 0; x < n_; ++x) {
      double vv = 0.0;
      const double v = StateValue(t, x, c);
      for (int a = 0; a < A; ++a) {
        const double q = ActionValue(t, x, a, c);
        double var = 0.0;
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          const double go_on = b.terminated ? 0.0 : gamma_;
          const double dev = b.reward + c + go_on * StateValue(t + 1, b.next, c) - q;
          var += b.prob * (dev * dev + go_on * go_on * var_v(t + 1, b.next));
        }
        var_q(t, x * A + a) = var;
        vv += pi_(x, a) * (var + (q - v) * (q - v));
      }
      var_v(t, x) = vv;
    }

  // Forward: E[1{s_t = x, t < T} Rb0_t] and E[1{...} Rb0_t^2], Rb0 the past return at offset 0.
  Eigen::VectorXd e1 = Eigen::VectorXd::Zero(n_), e2 = Eigen::VectorXd::Zero(n_);
  Eigen::VectorXd n1(n_), n2(n_), m(A), psi(A);
  VarianceDecomposition d;
  d.method = "exact";
  d.conditioning = conditioning;
  double gt = 1.0, db = 0.0;
  for (int t = 0; t < horizon_; ++t) {
    double mean_sq = 0.0;  // |sum_x d_t(x) m(x)|^2: the m(x) sit in disjoint rows
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      const double past = e1[x] / p + c * db;
      const double past_var = std::max(0.0, e2[x] / p - (e1[x] / p) * (e1[x] / p));
      const double pi2 = pi_.row(x).squaredNorm();
      m.setZero();
      double second = 0.0, future_var = 0.0, norm = 0.0;
      for (int a = 0; a < A; ++a) {
        psi = -pi_.row(x).transpose();
        psi[a] += 1.0;
        const double s2 = 1.0 - 2.0 * pi_(x, a) + pi2;
        const double k = f * past + gt * ActionValue(t, x, a, c) - beta(t, x);
        m += pi_(x, a) * k * psi;
        second += pi_(x, a) * s2 * k * k;
        future_var += pi_(x, a) * s2 * gt * gt * var_q(t, x * A + a);
        norm += pi_(x, a) * s2;
      }
      d.state += p * m.squaredNorm();
      mean_sq += p * p * m.squaredNorm();
      d.action += p * (second - m.squaredNorm());
      d.trajectory += p * future_var;
      const double moved = p * f * past_var * norm;  // the past's noise
      if (conditioning == Conditioning::kState)
        d.trajectory += moved;
      else
        d.action += moved;
    }
    d.state -= mean_sq;
    n1.setZero();
    n2.setZero();
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      for (int a = 0; a < A; ++a)
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          if (b.terminated) continue;
          const double w = pi_(x, a) * b.prob, rho = gt * b.reward;
          n1[b.next] += w * (e1[x] + rho * p);
          n2[b.next] += w * (e2[x] + 2 * rho * e1[x] + rho * rho * p);
        }
    }
    std::swap(e1, n1);
    std::swap(e2, n2);
    db += gt;
    gt *= gamma_;
  }
  d.cross_time = cov->trace() - (d.state + d.action + d.trajectory);
  return d;
}

}  // namespace pgvar
