// The exact oracle of the chain environment.
//
// Second moments. Write rho_t = gamma^t (r_t + c), psi_t = grad log pi(a_t | s_t), and the
// baseline as a table beta(t, s) (none: 0, constant: b, optimal: b*, value: gamma^t V_t(s)).
// Before step t, carry the running accumulators
//   S_t = sum_{k<t} psi_k,   R_t = sum_{k<t} rho_k,   G_t = the estimator so far,
// with G_{t+1} = G_t + rho_t S_t + psi_t (rho_t - beta(t, s_t) + f R_t), where f = 1 for the
// full return and f = 0 for reward-to-go. Then G_H = g exactly: for the full return
// G_t = S_t R_t - sum_{k<t} psi_k beta_k, so G_H = S R - sum_t psi_t beta_t; for reward-to-go
// sum_t psi_t w_t = sum_k rho_k S_{k+1}, which the rho_t (S_t + psi_t) terms build up.
//
// Each update is affine in (S, R, G) with coefficients fixed by (t, s_t, a_t, applied action), so
// the moments
//   E[1{s_t = x} m]  for m in {1, R, R^2, S, G, S R, S S^T, G S^T, G G^T}
// at time t + 1 are linear in those at time t. G G^T is never multiplied by anything
// state-dependent afterwards, so it is kept as one total rather than per state; and it would also
// call for E[1 G R], but only through E[G_t R_t psi_t^T], which is zero because
// E[psi_t | past] = 0, so that term is dropped. Propagating the moments over the 4 branches
// (chosen action, slip) of each state gives E[g] and E[g g^T] exactly. The score psi_t is zero
// outside the two entries of state s_t, so only the psi-free terms are dense: about 9 P^2
// multiply-adds per state and step, O(H * n * P^2) time in all and O(n * P^2) memory, P = 2n.
#include "envs/chain/chain_oracle.h"

#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/softmax.h"

namespace pgvar {
namespace {

// Probability that chosen action a is applied as `applied`.
double ApplyProb(double slip, int a, int applied) { return applied == a ? 1.0 - slip : slip; }

}  // namespace

ChainOracle::ChainOracle(const ChainDef& def)
    : def_(def), n_(def.states), horizon_(def.horizon), gamma_(def.discount) {
  ValidateChainDef(def_);
  if (static_cast<double>(n_) * horizon_ > kMaxTableCells) {
    char text[160];
    std::snprintf(text, sizeof text,
                  "ChainOracle: states * horizon = %d * %d is past kMaxTableCells = %g", n_,
                  horizon_, kMaxTableCells);
    throw std::length_error(text);
  }
  const TabularSoftmax policy(ChainLogits(def_));
  pi_.resize(n_, kChainActions);
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < kChainActions; ++a) pi_(s, a) = policy.Prob(s, a);

  tail_.resize(horizon_ + 1);
  tail_[0] = 0.0;
  double gk = 1.0;
  for (int m = 1; m <= horizon_; ++m, gk *= gamma_) tail_[m] = tail_[m - 1] + gk;

  // Backward: Q_t(s, a) = sum_applied p(applied | a) [r(s, applied) + gamma V_{t+1}(next)].
  v0_ = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  q0_ = Eigen::MatrixXd::Zero(horizon_, n_ * kChainActions);
  for (int t = horizon_ - 1; t >= 0; --t) {
    for (int s = 0; s < n_; ++s) {
      double v = 0.0;
      for (int a = 0; a < kChainActions; ++a) {
        double q = 0.0;
        for (int applied = 0; applied < kChainActions; ++applied) {
          const ChainMove m = ChainApply(def_, s, applied);
          q += ApplyProb(def_.slip, a, applied) * (m.reward + gamma_ * v0_(t + 1, m.next));
        }
        q0_(t, s * kChainActions + a) = q;
        v += pi_(s, a) * q;
      }
      v0_(t, s) = v;
    }
  }

  // Forward: d_{t+1}(next) += d_t(s) pi(a | s) p(applied | a).
  d_ = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  d_(0, 0) = 1.0;
  for (int t = 0; t < horizon_; ++t)
    for (int s = 0; s < n_; ++s)
      for (int a = 0; a < kChainActions; ++a)
        for (int applied = 0; applied < kChainActions; ++applied)
          d_(t + 1, ChainApply(def_, s, applied).next) +=
              d_(t, s) * pi_(s, a) * ApplyProb(def_.slip, a, applied);
}

double ChainOracle::Objective(double offset) const { return v0_(0, 0) + offset * Tail(horizon_); }

Eigen::VectorXd ChainOracle::Gradient(double offset) const {
  // grad[s, b] = sum_t gamma^t d_t(s) pi(b | s) (Q_t(s, b) - V_t(s)), both at offset c.
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(NumParams());
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    const double shift = offset * Tail(horizon_ - t);
    for (int s = 0; s < n_; ++s) {
      const double v = v0_(t, s) + shift;
      for (int b = 0; b < kChainActions; ++b) {
        const double q = q0_(t, s * kChainActions + b) + shift;
        grad[s * kChainActions + b] += gt * d_(t, s) * pi_(s, b) * (q - v);
      }
    }
  }
  return grad;
}

double ChainOracle::StateValue(int t, int state, double offset) const {
  if (t < 0 || t > horizon_ || state < 0 || state >= n_)
    throw std::out_of_range("ChainOracle::StateValue: t or state out of range");
  return v0_(t, state) + offset * Tail(horizon_ - t);
}

double ChainOracle::StateProb(int t, int state) const {
  if (t < 0 || t > horizon_ || state < 0 || state >= n_)
    throw std::out_of_range("ChainOracle::StateProb: t or state out of range");
  return d_(t, state);
}

double ChainOracle::OptimalBaseline(bool reward_to_go, double offset) const {
  const Result<Moments> m = RunMoments(reward_to_go, offset, Eigen::MatrixXd::Zero(horizon_, n_));
  if (!m) throw std::length_error("ChainOracle::OptimalBaseline: " + m.error());
  return m->s_norm2 > 0.0 ? m->s_dot_g / m->s_norm2 : 0.0;
}

Eigen::MatrixXd ChainOracle::BaselineTable(const EpisodeEstimator& e) const {
  Eigen::MatrixXd beta = Eigen::MatrixXd::Zero(horizon_, n_);
  switch (e.baseline) {
    case ExactBaseline::kNone:
      break;
    case ExactBaseline::kConstant:
      beta.setConstant(e.constant);
      break;
    case ExactBaseline::kOptimal:
      beta.setConstant(OptimalBaseline(e.reward_to_go, e.offset));
      break;
    case ExactBaseline::kValue: {
      double gt = 1.0;
      for (int t = 0; t < horizon_; ++t, gt *= gamma_)
        for (int s = 0; s < n_; ++s) beta(t, s) = gt * StateValue(t, s, e.offset);
      break;
    }
  }
  return beta;
}

Result<void> ChainOracle::WithinLimits() const {
  const double p2 = static_cast<double>(NumParams()) * NumParams();
  if (static_cast<double>(horizon_) * n_ * p2 <= kMaxWork && n_ * p2 <= kMaxMemory) return {};
  char text[256];
  std::snprintf(text, sizeof text,
                "chain with %d states and horizon %d exceeds the exact second-moment limits "
                "(horizon * states * (2 states)^2 <= %g, states * (2 states)^2 <= %g)",
                n_, horizon_, kMaxWork, kMaxMemory);
  return Missing(text);
}

Result<ChainOracle::Moments> ChainOracle::RunMoments(bool reward_to_go, double offset,
                                                     const Eigen::MatrixXd& beta) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  const int P = NumParams();
  const double f = reward_to_go ? 0.0 : 1.0;

  // Joint moments E[1{s_t = x} m] of the accumulators, one set per state x. G G^T is kept as a
  // single total: it is only ever carried forward unchanged, so where the mass sits is irrelevant.
  struct Acc {
    double p = 0, r1 = 0, r2 = 0;
    Eigen::VectorXd s1, g1, sr;
    Eigen::MatrixXd ss, gs;
    void Zero(int P) {
      p = r1 = r2 = 0.0;
      s1.setZero(P), g1.setZero(P), sr.setZero(P);
      ss.setZero(P, P), gs.setZero(P, P);
    }
  };
  std::vector<Acc> cur(n_), next(n_);
  for (auto& a : cur) a.Zero(P);
  for (auto& a : next) a.Zero(P);
  cur[0].p = 1.0;
  Eigen::MatrixXd gg = Eigen::MatrixXd::Zero(P, P);  // E[G G^T]

  // psi = e_a - pi(.|x) is zero outside rows 2x, 2x+1, so every term with a psi factor touches
  // two rows or columns: O(P) work. Only the terms without psi are dense (O(P^2)), and those
  // depend on the branch only through the applied action.
  Eigen::VectorXd u(P), z(P);
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    for (auto& a : next) a.Zero(P);
    for (int x = 0; x < n_; ++x) {
      const Acc& A = cur[x];
      if (A.p == 0.0) continue;  // every moment of an unreachable state is zero
      const double b = beta(t, x);
      const int i0 = x * kChainActions;

      // Dense parts, per applied action (weight W = P(applied | x), same rho for both choices).
      double m1 = 0.0, m2 = 0.0;  // sum_applied W rho, sum_applied W rho^2
      for (int applied = 0; applied < kChainActions; ++applied) {
        double W = 0.0;
        for (int a = 0; a < kChainActions; ++a) W += pi_(x, a) * ApplyProb(def_.slip, a, applied);
        if (W == 0.0) continue;
        const ChainMove mv = ChainApply(def_, x, applied);
        const double rho = gt * (mv.reward + offset);
        m1 += W * rho;
        m2 += W * rho * rho;
        Acc& N = next[mv.next];
        N.gs.noalias() += W * A.gs + (W * rho) * A.ss;
        N.ss.noalias() += W * A.ss;
      }
      gg.noalias() += m1 * (A.gs + A.gs.transpose()) + m2 * A.ss;

      // Everything else, per branch (chosen action a, applied action).
      for (int a = 0; a < kChainActions; ++a) {
        Eigen::Vector2d psi;
        for (int k = 0; k < kChainActions; ++k) psi[k] = (k == a ? 1.0 : 0.0) - pi_(x, k);
        const Eigen::Matrix2d pp = psi * psi.transpose();
        for (int applied = 0; applied < kChainActions; ++applied) {
          const double w = pi_(x, a) * ApplyProb(def_.slip, a, applied);
          if (w == 0.0) continue;
          const ChainMove mv = ChainApply(def_, x, applied);
          const double rho = gt * (mv.reward + offset);
          const double al = rho - b;  // c = al + f R is the coefficient of psi in G's update
          Acc& N = next[mv.next];
          const double c1 = al * A.p + f * A.r1;                           // E[1 c]
          const double c2 = al * al * A.p + 2 * al * f * A.r1 + f * A.r2;  // E[1 c^2]

          // gg += w (v psi^T + psi v^T + c2 psi psi^T), v = E[1 c (G + rho S)] less the
          // f E[1 G R] part, whose psi terms average to zero over the chosen action.
          u = al * (A.g1 + rho * A.s1) + f * rho * A.sr;
          for (int k = 0; k < kChainActions; ++k) {
            gg.col(i0 + k) += (w * psi[k]) * u;
            gg.row(i0 + k) += (w * psi[k]) * u.transpose();
          }
          gg.block<2, 2>(i0, i0) += (w * c2) * pp;
          // gs += w ((G + rho S) psi^T + psi (al S + f S R)^T + c1 psi psi^T), in expectation.
          u = A.g1 + rho * A.s1;
          z = al * A.s1 + f * A.sr;
          for (int k = 0; k < kChainActions; ++k) {
            N.gs.col(i0 + k) += (w * psi[k]) * u;
            N.gs.row(i0 + k) += (w * psi[k]) * z.transpose();
            N.ss.col(i0 + k) += (w * psi[k]) * A.s1;
            N.ss.row(i0 + k) += (w * psi[k]) * A.s1.transpose();
          }
          N.gs.block<2, 2>(i0, i0) += (w * c1) * pp;
          N.ss.block<2, 2>(i0, i0) += (w * A.p) * pp;

          N.g1 += w * (A.g1 + rho * A.s1);
          N.g1.segment<2>(i0) += (w * c1) * psi;
          N.sr += w * (A.sr + rho * A.s1);
          N.sr.segment<2>(i0) += (w * (A.r1 + rho * A.p)) * psi;
          N.s1 += w * A.s1;
          N.s1.segment<2>(i0) += (w * A.p) * psi;
          N.r2 += w * (A.r2 + 2 * rho * A.r1 + rho * rho * A.p);
          N.r1 += w * (A.r1 + rho * A.p);
          N.p += w * A.p;
        }
      }
    }
    std::swap(cur, next);
  }

  Moments m{.mean = Eigen::VectorXd::Zero(P), .second = gg, .s_dot_g = 0.0, .s_norm2 = 0.0};
  for (const Acc& A : cur) {
    m.mean += A.g1;
    m.s_dot_g += A.gs.trace();
    m.s_norm2 += A.ss.trace();
  }
  return m;
}

Result<Eigen::VectorXd> ChainOracle::EpisodeMean(const EpisodeEstimator& e) const {
  // Before BaselineTable, which may need b*.
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  return m->mean;
}

Result<Eigen::MatrixXd> ChainOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  // Before BaselineTable, which may need b*.
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  Eigen::MatrixXd cov = m->second - m->mean * m->mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}

}  // namespace pgvar
