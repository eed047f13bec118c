// The chain's exact variance decomposition (src/stats/decomposition.h; the derivation in
// src/stats/DECOMPOSITION_NOTES.md).
//
// Write q_t(x, a) = gamma^t Q^c_t(x, a) and beta_t(x) the baseline table, psi_a = e_a - pi(.|x)
// (in row x) and |psi_a|^2 = 1 - 2 pi_a + |pi|^2. Rb_t = sum_{k<t} gamma^k (r_k + c) is the
// return gathered before t; with f = 1 for the full return and 0 for reward-to-go,
//   E[g_t | x, a] = psi_a k_a,  k_a = f E[Rb_t | x] + q_t(x, a) - beta_t(x),
//   E[g_t | x]    = m(x) = sum_a pi_a psi_a k_a,
//   state_t       = sum_x d_t(x) |m(x)|^2 - |sum_x d_t(x) m(x)|^2,
//   action_t      = sum_x d_t(x) (sum_a pi_a |psi_a|^2 k_a^2 - |m(x)|^2),
//   trajectory_t  = sum_x d_t(x) sum_a pi_a |psi_a|^2 (gamma^2t VarQ_t(x, a) + f Var(Rb_t | x)),
// VarQ_t(x, a) the variance of the discounted return from (t, x, a) on, by a backward recursion,
// and E[Rb_t | x], Var(Rb_t | x) from a forward one (the offset moves the means only: every
// episode has H steps). Conditioning on the history instead moves f Var(Rb_t | x) E|psi|^2 from
// trajectory to action. cross_time = tr Cov(g) (EpisodeCovariance) - sum_t (the three terms).
// O(H n) besides the covariance.
#include <cmath>

#include "envs/chain/chain_oracle.h"

namespace pgvar {

Result<VarianceDecomposition> ChainOracle::Decomposition(const EpisodeEstimator& e,
                                                         Conditioning conditioning) const {
  const Result<Eigen::MatrixXd> cov = EpisodeCovariance(e);
  if (!cov) return Missing(cov.error());
  const double c = e.offset;
  const double f = e.reward_to_go ? 0.0 : 1.0;
  const Eigen::MatrixXd beta = BaselineTable(e);
  const int A = kChainActions;

  // Backward: the variance of the return from (t, x, a) on, undiscounted from t (offset-free),
  //   VarQ_t(x, a) = sum_applied p (r + gamma V_{t+1}(next) - Q_t(x, a))^2 + gamma^2
  //   VarV_{t+1}(next), VarV_t(x)    = sum_a pi_a (VarQ_t(x, a) + (Q_t(x, a) - V_t(x))^2).
  Eigen::MatrixXd var_q = Eigen::MatrixXd::Zero(horizon_, n_ * A);
  Eigen::MatrixXd var_v = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  for (int t = horizon_ - 1; t >= 0; --t)
    for (int x = 0; x < n_; ++x) {
      double vv = 0.0;
      for (int a = 0; a < A; ++a) {
        const double q = q0_(t, x * A + a);
        double var = 0.0;
        for (int applied = 0; applied < A; ++applied) {
          const double p = applied == a ? 1.0 - def_.slip : def_.slip;
          const ChainMove mv = ChainApply(def_, x, applied);
          const double dev = mv.reward + gamma_ * v0_(t + 1, mv.next) - q;
          var += p * (dev * dev + gamma_ * gamma_ * var_v(t + 1, mv.next));
        }
        var_q(t, x * A + a) = var;
        vv += pi_(x, a) * (var + (q - v0_(t, x)) * (q - v0_(t, x)));
      }
      var_v(t, x) = vv;
    }

  // Forward: E[1{s_t = x} Rb0_t] and E[1{s_t = x} Rb0_t^2], Rb0 the past return at offset 0;
  // at offset c, Rb_t = Rb0_t + c Db_t with Db_t = sum_{k<t} gamma^k, the same on every path.
  Eigen::VectorXd e1 = Eigen::VectorXd::Zero(n_), e2 = Eigen::VectorXd::Zero(n_);
  Eigen::VectorXd n1(n_), n2(n_);
  VarianceDecomposition d;
  d.method = "exact";
  d.conditioning = conditioning;
  double gt = 1.0, db = 0.0, per_step = 0.0;
  for (int t = 0; t < horizon_; ++t) {
    const double tail = c * Tail(horizon_ - t);
    double mean_sq = 0.0;  // |sum_x d_t(x) m(x)|^2: the m(x) sit in disjoint rows
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      const double past = e1[x] / p + c * db;
      const double past_var = std::max(0.0, e2[x] / p - (e1[x] / p) * (e1[x] / p));
      const double pi2 = pi_.row(x).squaredNorm();
      Eigen::Vector2d m = Eigen::Vector2d::Zero();
      double second = 0.0, future_var = 0.0, norm = 0.0;
      for (int a = 0; a < A; ++a) {
        Eigen::Vector2d psi = -pi_.row(x).transpose();
        psi[a] += 1.0;
        const double s2 = 1.0 - 2.0 * pi_(x, a) + pi2;
        const double k = f * past + gt * (q0_(t, x * A + a) + tail) - beta(t, x);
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
    // Propagate the past return to t + 1.
    n1.setZero();
    n2.setZero();
    for (int x = 0; x < n_; ++x) {
      const double p = d_(t, x);
      if (p == 0.0) continue;
      for (int a = 0; a < A; ++a)
        for (int applied = 0; applied < A; ++applied) {
          const double w = pi_(x, a) * (applied == a ? 1.0 - def_.slip : def_.slip);
          const ChainMove mv = ChainApply(def_, x, applied);
          const double rho = gt * mv.reward;
          n1[mv.next] += w * (e1[x] + rho * p);
          n2[mv.next] += w * (e2[x] + 2 * rho * e1[x] + rho * rho * p);
        }
    }
    std::swap(e1, n1);
    std::swap(e2, n2);
    db += gt;
    gt *= gamma_;
  }
  per_step = d.state + d.action + d.trajectory;
  d.cross_time = cov->trace() - per_step;
  return d;
}

}  // namespace pgvar
