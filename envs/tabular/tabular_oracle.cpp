// The exact oracle of a finite MDP (tabular_oracle.h).
//
// Second moments. Write rho_t = gamma^t (r_t + c), psi_t = grad log pi(a_t | s_t), and the
// baseline as a table beta(t, s) (none: 0, constant: b, optimal: b*, value: gamma^t V^c_t(s)).
// Before step t, carry the running accumulators
//   S_t = sum_{k<t} psi_k,   R_t = sum_{k<t} rho_k,   G_t = the estimator so far,
// with G_{t+1} = G_t + rho_t S_t + psi_t (rho_t - beta(t, s_t) + f R_t), where f = 1 for the
// full return and f = 0 for reward-to-go. Then G_T = g exactly, T the episode's length: for the
// full return G_t = S_t R_t - sum_{k<t} psi_k beta_k; for reward-to-go sum_t psi_t w_t =
// sum_k rho_k S_{k+1}, which the rho_t (S_t + psi_t) terms build up.
//
// Each update is affine in (S, R, G) with coefficients fixed by (t, s_t, a_t, branch), so the
// moments
//   E[1{s_t = x, t < T} m]  for m in {1, R, R^2, S, G, S R, S S^T, G S^T}
// at t + 1 are linear in those at t. A branch that terminates sends its moments to `done`, which
// is never updated again: the episode's G is final. G G^T is only ever carried forward, so it is
// kept as one total (its increments at every step of every running episode); it would also call
// for E[1 G R], but only through E[G_t R_t psi_t^T], which is zero because E[psi_t | past] = 0.
// The score psi_t is zero outside the A entries of state s_t, so only the psi-free terms are
// dense, and those depend on a branch only through its destination (next, reward, terminated):
// O(P^2) work per state and destination, O(P A) per branch.
#include "envs/tabular/tabular_oracle.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

#include "core/softmax.h"

namespace pgvar {

void ValidateTabularDef(const TabularDef& def) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("tabular: " + what); };
  if (def.states < 1) bad(fmt::format("states must be >= 1, got {}", def.states));
  if (def.actions < 2) bad(fmt::format("actions must be >= 2, got {}", def.actions));
  const int cells = def.states * def.actions;
  if (static_cast<int>(def.first.size()) != cells + 1 || def.first.front() != 0 ||
      def.first.back() != static_cast<int>(def.branches.size()))
    bad("branch offsets do not match states * actions");
  for (int s = 0; s < def.states; ++s)
    for (int a = 0; a < def.actions; ++a) {
      if (def.BranchEnd(s, a) <= def.BranchBegin(s, a))
        bad(fmt::format("state {} action {} has no transition", s, a));
      double sum = 0;
      for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
        const TabularBranch& b = def.branches[k];
        if (!(b.prob >= 0 && b.prob <= 1))
          bad(fmt::format("state {} action {}: probability {} outside [0, 1]", s, a, b.prob));
        if (b.next < 0 || b.next >= def.states)
          bad(fmt::format("state {} action {}: next state {} outside 0..{}", s, a, b.next,
                          def.states - 1));
        if (!std::isfinite(b.reward))
          bad(fmt::format("state {} action {}: reward not finite", s, a));
        sum += b.prob;
      }
      if (std::abs(sum - 1) > 1e-9)
        bad(fmt::format("state {} action {}: probabilities sum to {:.17g}, not 1 (within 1e-9)", s,
                        a, sum));
    }
  if (def.initial.size() != def.states)
    bad(fmt::format("initial has {} entries for {} states", def.initial.size(), def.states));
  if ((def.initial.array() < 0).any() || std::abs(def.initial.sum() - 1) > 1e-9)
    bad(fmt::format("initial must be a distribution (sums to {:.17g})", def.initial.sum()));
  if (def.horizon < 1) bad(fmt::format("horizon must be >= 1, got {}", def.horizon));
  if (!(def.discount > 0 && def.discount <= 1))
    bad(fmt::format("discount must be in (0, 1], got {}", def.discount));
  if (def.logits.size() != 0 && (def.logits.rows() != def.states ||
                                 def.logits.cols() != def.actions || !def.logits.allFinite()))
    bad(fmt::format("logits must be finite, states x actions ({} x {})", def.states, def.actions));
}

TabularOracle::TabularOracle(const TabularDef& def, Limits limits)
    : def_(def),
      limits_(limits),
      n_(def.states),
      na_(def.actions),
      horizon_(def.horizon),
      gamma_(def.discount) {
  ValidateTabularDef(def_);
  const double cells = static_cast<double>(n_) * na_ * horizon_;
  if (cells > kMaxTableCells)
    throw std::length_error(fmt::format(
        "TabularOracle: states * actions * horizon = {} * {} * {} is past kMaxTableCells = {:g}",
        n_, na_, horizon_, kMaxTableCells));
  const TabularSoftmax policy(TabularLogits(def_));
  pi_.resize(n_, na_);
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < na_; ++a) pi_(s, a) = policy.Prob(s, a);

  // Backward: Q_t(s, a) = sum_branches p [r + gamma (1 - terminated) V_{t+1}(next)], and the
  // offset's coefficient the same with r = 1.
  v0_ = v1_ = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  q0_ = q1_ = Eigen::MatrixXd::Zero(horizon_, n_ * na_);
  for (int t = horizon_ - 1; t >= 0; --t)
    for (int s = 0; s < n_; ++s)
      for (int a = 0; a < na_; ++a) {
        double q0 = 0, q1 = 0;
        for (int k = def_.BranchBegin(s, a); k < def_.BranchEnd(s, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          const double go_on = b.terminated ? 0.0 : gamma_;
          q0 += b.prob * (b.reward + go_on * v0_(t + 1, b.next));
          q1 += b.prob * (1.0 + go_on * v1_(t + 1, b.next));
        }
        q0_(t, s * na_ + a) = q0;
        q1_(t, s * na_ + a) = q1;
        v0_(t, s) += pi_(s, a) * q0;
        v1_(t, s) += pi_(s, a) * q1;
      }

  // Forward: the alive mass, d_{t+1}(next) += d_t(s) pi(a|s) p for branches that go on.
  d_ = Eigen::MatrixXd::Zero(horizon_ + 1, n_);
  d_.row(0) = def_.initial.transpose();
  for (int t = 0; t < horizon_; ++t)
    for (int s = 0; s < n_; ++s)
      for (int a = 0; a < na_; ++a)
        for (int k = def_.BranchBegin(s, a); k < def_.BranchEnd(s, a); ++k) {
          const TabularBranch& b = def_.branches[k];
          if (!b.terminated) d_(t + 1, b.next) += d_(t, s) * pi_(s, a) * b.prob;
        }

  destinations_.resize(n_);
  for (int s = 0; s < n_; ++s)
    for (int a = 0; a < na_; ++a)
      for (int k = def_.BranchBegin(s, a); k < def_.BranchEnd(s, a); ++k) {
        const TabularBranch& b = def_.branches[k];
        const double w = pi_(s, a) * b.prob;
        if (w == 0.0) continue;
        auto& list = destinations_[s];
        auto same = [&](const Destination& d) {
          return d.next == b.next && d.reward == b.reward && d.terminated == b.terminated;
        };
        auto it = std::find_if(list.begin(), list.end(), same);
        if (it == list.end())
          list.push_back({b.next, b.reward, b.terminated, w});
        else
          it->weight += w;
      }
}

double TabularOracle::Objective(double offset) const {
  return def_.initial.dot(v0_.row(0).transpose() + offset * v1_.row(0).transpose());
}

double TabularOracle::ExpectedSteps() const { return def_.initial.dot(v1_.row(0).transpose()); }

Eigen::VectorXd TabularOracle::Gradient(double offset) const {
  Eigen::VectorXd grad = Eigen::VectorXd::Zero(NumParams());
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_)
    for (int s = 0; s < n_; ++s) {
      if (d_(t, s) == 0.0) continue;
      const double v = v0_(t, s) + offset * v1_(t, s);
      for (int b = 0; b < na_; ++b) {
        const double q = q0_(t, s * na_ + b) + offset * q1_(t, s * na_ + b);
        grad[s * na_ + b] += gt * d_(t, s) * pi_(s, b) * (q - v);
      }
    }
  return grad;
}

double TabularOracle::StateValue(int t, int state, double offset) const {
  if (t < 0 || t > horizon_ || state < 0 || state >= n_)
    throw std::out_of_range("TabularOracle::StateValue: t or state out of range");
  return v0_(t, state) + offset * v1_(t, state);
}

double TabularOracle::ActionValue(int t, int state, int action, double offset) const {
  if (t < 0 || t >= horizon_ || state < 0 || state >= n_ || action < 0 || action >= na_)
    throw std::out_of_range("TabularOracle::ActionValue: t, state or action out of range");
  return q0_(t, state * na_ + action) + offset * q1_(t, state * na_ + action);
}

double TabularOracle::StateProb(int t, int state) const {
  if (t < 0 || t > horizon_ || state < 0 || state >= n_)
    throw std::out_of_range("TabularOracle::StateProb: t or state out of range");
  return d_(t, state);
}

double TabularOracle::OptimalBaseline(bool reward_to_go, double offset) const {
  const Result<Moments> m = RunMoments(reward_to_go, offset, Eigen::MatrixXd::Zero(horizon_, n_));
  if (!m) throw std::length_error("TabularOracle::OptimalBaseline: " + m.error());
  return m->s_norm2 > 0.0 ? m->s_dot_g / m->s_norm2 : 0.0;
}

Eigen::MatrixXd TabularOracle::BaselineTable(const EpisodeEstimator& e) const {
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

double TabularOracle::Work() const {
  double destinations = 0;
  for (const auto& list : destinations_) destinations += static_cast<double>(list.size());
  const double p2 = static_cast<double>(NumParams()) * NumParams();
  return horizon_ * destinations * p2;
}

Result<void> TabularOracle::WithinLimits() const {
  const double p2 = static_cast<double>(NumParams()) * NumParams();
  const double work = Work(), memory = n_ * p2;
  if (work <= limits_.work && memory <= limits_.memory) return {};
  // What would fit: memory n (n A)^2 and work about H (3 n) (n A)^2 (three destinations a state).
  const double fits = std::floor(std::min(std::cbrt(limits_.memory / (na_ * na_)),
                                          std::cbrt(limits_.work / (3.0 * horizon_ * na_ * na_))));
  return Missing(fmt::format(
      "a table of {} states x {} actions at horizon {} exceeds the exact second-moment limits: "
      "horizon * destinations * parameters^2 = {:.3g} (limit {:g}), states * parameters^2 = "
      "{:.3g} (limit {:g}); about {} states with {} actions fit at this horizon",
      n_, na_, horizon_, work, limits_.work, memory, limits_.memory, static_cast<int>(fits), na_));
}

Result<TabularOracle::Moments> TabularOracle::RunMoments(bool reward_to_go, double offset,
                                                         const Eigen::MatrixXd& beta) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  const int P = NumParams(), A = na_;
  const double f = reward_to_go ? 0.0 : 1.0;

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
  Acc done;
  for (auto& a : cur) a.Zero(P);
  for (auto& a : next) a.Zero(P);
  done.Zero(P);
  for (int x = 0; x < n_; ++x) cur[x].p = def_.initial[x];
  Eigen::MatrixXd gg = Eigen::MatrixXd::Zero(P, P);  // E[G G^T]

  Eigen::VectorXd u(P), z(P), psi(A);
  Eigen::MatrixXd pp(A, A);
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    for (auto& a : next) a.Zero(P);
    for (int x = 0; x < n_; ++x) {
      const Acc& M = cur[x];
      if (M.p == 0.0) continue;  // every moment of an unreachable state is zero
      const double b = beta(t, x);
      const int i0 = x * A;

      // Dense parts, per destination (weight W, the same rho whatever the action).
      double m1 = 0.0, m2 = 0.0;  // sum W rho, sum W rho^2
      for (const Destination& dest : destinations_[x]) {
        const double W = dest.weight, rho = gt * (dest.reward + offset);
        m1 += W * rho;
        m2 += W * rho * rho;
        Acc& N = dest.terminated ? done : next[dest.next];
        N.gs.noalias() += W * M.gs + (W * rho) * M.ss;
        N.ss.noalias() += W * M.ss;
      }
      gg.noalias() += m1 * (M.gs + M.gs.transpose()) + m2 * M.ss;

      // Everything else, per branch (chosen action a, branch k).
      for (int a = 0; a < A; ++a) {
        for (int j = 0; j < A; ++j) psi[j] = (j == a ? 1.0 : 0.0) - pi_(x, j);
        pp.noalias() = psi * psi.transpose();
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& br = def_.branches[k];
          const double w = pi_(x, a) * br.prob;
          if (w == 0.0) continue;
          const double rho = gt * (br.reward + offset);
          const double al = rho - b;  // c = al + f R is the coefficient of psi in G's update
          Acc& N = br.terminated ? done : next[br.next];
          const double c1 = al * M.p + f * M.r1;                           // E[1 c]
          const double c2 = al * al * M.p + 2 * al * f * M.r1 + f * M.r2;  // E[1 c^2]

          // gg += w (v psi^T + psi v^T + c2 psi psi^T), v = E[1 c (G + rho S)] less the
          // f E[1 G R] part, whose psi terms average to zero over the chosen action.
          u = al * (M.g1 + rho * M.s1) + f * rho * M.sr;
          for (int j = 0; j < A; ++j) {
            gg.col(i0 + j) += (w * psi[j]) * u;
            gg.row(i0 + j) += (w * psi[j]) * u.transpose();
          }
          gg.block(i0, i0, A, A) += (w * c2) * pp;
          // gs += w ((G + rho S) psi^T + psi (al S + f S R)^T + c1 psi psi^T), in expectation.
          u = M.g1 + rho * M.s1;
          z = al * M.s1 + f * M.sr;
          for (int j = 0; j < A; ++j) {
            N.gs.col(i0 + j) += (w * psi[j]) * u;
            N.gs.row(i0 + j) += (w * psi[j]) * z.transpose();
            N.ss.col(i0 + j) += (w * psi[j]) * M.s1;
            N.ss.row(i0 + j) += (w * psi[j]) * M.s1.transpose();
          }
          N.gs.block(i0, i0, A, A) += (w * c1) * pp;
          N.ss.block(i0, i0, A, A) += (w * M.p) * pp;

          N.g1 += w * (M.g1 + rho * M.s1);
          N.g1.segment(i0, A) += (w * c1) * psi;
          N.sr += w * (M.sr + rho * M.s1);
          N.sr.segment(i0, A) += (w * (M.r1 + rho * M.p)) * psi;
          N.s1 += w * M.s1;
          N.s1.segment(i0, A) += (w * M.p) * psi;
          N.r2 += w * (M.r2 + 2 * rho * M.r1 + rho * rho * M.p);
          N.r1 += w * (M.r1 + rho * M.p);
          N.p += w * M.p;
        }
      }
    }
    std::swap(cur, next);
  }

  Moments m{.mean = done.g1, .second = gg, .s_dot_g = done.gs.trace(), .s_norm2 = done.ss.trace()};
  for (const Acc& M : cur) {
    m.mean += M.g1;
    m.s_dot_g += M.gs.trace();
    m.s_norm2 += M.ss.trace();
  }
  return m;
}

Result<Eigen::VectorXd> TabularOracle::EpisodeMean(const EpisodeEstimator& e) const {
  // Before BaselineTable, which may need b*.
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  return m->mean;
}

Result<Eigen::MatrixXd> TabularOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  Eigen::MatrixXd cov = m->second - m->mean * m->mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}

}  // namespace pgvar
