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
// dense, and those carry gs and ss forward with scalar weights: a backward pass of adjoints
// (RunMoments) turns them into weights on the sparse injections, and no P x P matrix per state is
// ever formed. O(P A) work per branch and step.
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
        if (!(b.prob >= 0 && b.prob <= 1 + 1e-9))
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
  double branches = 0;
  for (const TabularBranch& b : def_.branches) branches += b.prob > 0 ? 1.0 : 0.0;
  return horizon_ * branches * (na_ + 3.0) * NumParams();
}

double TabularOracle::Memory() const {
  const double p = NumParams();
  return 2.0 * p * p + 6.0 * n_ * p;  // the columns and E[G G^T]; three vectors per state, twice
}

Result<void> TabularOracle::WithinLimits() const {
  const double work = Work(), memory = Memory();
  if (work <= limits_.work && memory <= limits_.memory) return {};
  // What would fit: memory about 2 (n A)^2 and work about H (3 n A) (A + 3) (n A) (three branches
  // a state and action).
  const double fits =
      std::floor(std::min(std::sqrt(limits_.memory / 2) / na_,
                          std::sqrt(limits_.work / (3.0 * horizon_ * (na_ + 3.0))) / na_));
  return Missing(fmt::format(
      "a table of {} states x {} actions at horizon {} exceeds the exact second-moment limits: "
      "horizon * branches * (actions + 3) * parameters = {:.3g} (limit {:g}), 2 parameters^2 + 6 "
      "states * parameters = {:.3g} doubles (limit {:g}); about {} states with {} actions fit at "
      "this horizon",
      n_, na_, horizon_, work, limits_.work, memory, limits_.memory, static_cast<int>(fits), na_));
}

// Adjoints. The second moments gs = E[1 G S^T] and ss = E[1 S S^T] of a state are carried
// forward with scalar weights only (the dense part of the update: N.gs += W (gs + rho ss),
// N.ss += W ss per destination) and enter the outputs linearly:
//   gg  += m1 (gs + gs^T) + m2 ss at every step (m1 = sum W rho, m2 = sum W rho^2),
//   E[S . g] = sum of tr gs, E[|S|^2] = sum of tr ss over the episodes' ends.
// So instead of carrying a P x P matrix per state, a backward pass gives, per (t, x), what a unit
// of gs or ss there adds to each output (a = to gg from gs, b = to gg from ss, c = to E[S . g]
// from gs, d = to E[|S|^2] from ss, e = to E[S . g] from ss), and the forward pass adds each
// sparse injection (the psi terms, A rows and columns) times the adjoint where it lands:
//   a_t(x) = m1 + sum W a_{t+1}(N),          b_t(x) = m2 + sum W (2 rho a_{t+1}(N) + b_{t+1}(N)),
//   c_t(x) = sum W c_{t+1}(N),               d_t(x) = sum W d_{t+1}(N),
//   e_t(x) = sum W (rho c_{t+1}(N) + e_{t+1}(N)),
// with (a, b, c, d, e) = (0, 0, 1, 1, 0) at the horizon and for an ended episode (its G and S
// are final). O(H * branches * A * P) time and O(P^2 + n P) memory instead of O(H * D * P^2)
// and O(n P^2). FrozenLake 8x8 at H = 200: 0.07 s, against 9.3 s for the matrices per state.
Result<TabularOracle::Moments> TabularOracle::RunMoments(bool reward_to_go, double offset,
                                                         const Eigen::MatrixXd& beta) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  const int P = NumParams(), A = na_;
  const double f = reward_to_go ? 0.0 : 1.0;
  std::vector<double> gamma_t(horizon_ + 1, 1.0);
  for (int t = 1; t <= horizon_; ++t) gamma_t[t] = gamma_t[t - 1] * gamma_;

  struct Adjoint {
    double a = 0, b = 0, c = 1, d = 1, e = 0;  // the horizon's, and an ended episode's
  };
  const Adjoint ended;
  std::vector<Adjoint> adjoint(static_cast<size_t>(horizon_ + 1) * n_);
  auto at = [&](int t, int x) -> Adjoint& { return adjoint[static_cast<size_t>(t) * n_ + x]; };
  for (int t = horizon_ - 1; t >= 0; --t)
    for (int x = 0; x < n_; ++x) {
      Adjoint out{.a = 0, .b = 0, .c = 0, .d = 0, .e = 0};
      for (const Destination& dest : destinations_[x]) {
        const double W = dest.weight, rho = gamma_t[t] * (dest.reward + offset);
        const Adjoint& n = dest.terminated ? ended : at(t + 1, dest.next);
        out.a += W * (rho + n.a);
        out.b += W * (rho * rho + 2 * rho * n.a + n.b);
        out.c += W * n.c;
        out.d += W * n.d;
        out.e += W * (rho * n.c + n.e);
      }
      at(t, x) = out;
    }

  // Forward: the first moments E[1{s_t = x} m], m in {1, R, R^2, S, G, S R}, per state.
  struct Acc {
    double p = 0, r1 = 0, r2 = 0;
    Eigen::VectorXd s1, g1, sr;
    void Zero(int P) {
      p = r1 = r2 = 0.0;
      s1.setZero(P), g1.setZero(P), sr.setZero(P);
    }
  };
  std::vector<Acc> cur(n_), next(n_);
  Acc done;
  for (auto& a : cur) a.Zero(P);
  for (auto& a : next) a.Zero(P);
  done.Zero(P);
  for (int x = 0; x < n_; ++x) cur[x].p = def_.initial[x];
  // E[G G^T] = C + C^T + blocks: every injection adds a column and the matching row (its
  // transpose), so only the columns are accumulated (contiguous in Eigen's column-major order),
  // and the diagonal blocks, already symmetric, apart.
  Eigen::MatrixXd cols = Eigen::MatrixXd::Zero(P, P);
  std::vector<Eigen::MatrixXd> blocks(n_, Eigen::MatrixXd::Zero(A, A));
  double s_dot_g = 0, s_norm2 = 0;

  Eigen::VectorXd u(P), q(P), psi(A);
  Eigen::MatrixXd pp(A, A);
  for (int t = 0; t < horizon_; ++t) {
    for (auto& a : next) a.Zero(P);
    for (int x = 0; x < n_; ++x) {
      const Acc& M = cur[x];
      if (M.p == 0.0) continue;  // every moment of an unreachable state is zero
      const double b = beta(t, x);
      const int i0 = x * A;
      for (int a = 0; a < A; ++a) {
        for (int j = 0; j < A; ++j) psi[j] = (j == a ? 1.0 : 0.0) - pi_(x, j);
        pp.noalias() = psi * psi.transpose();
        const double psi2 = psi.squaredNorm();
        for (int k = def_.BranchBegin(x, a); k < def_.BranchEnd(x, a); ++k) {
          const TabularBranch& br = def_.branches[k];
          const double w = pi_(x, a) * br.prob;
          if (w == 0.0) continue;
          const double rho = gamma_t[t] * (br.reward + offset);
          const double al = rho - b;  // c = al + f R is the coefficient of psi in G's update
          Acc& N = br.terminated ? done : next[br.next];
          const Adjoint& adj = br.terminated ? ended : at(t + 1, br.next);
          const double c1 = al * M.p + f * M.r1;                           // E[1 c]
          const double c2 = al * al * M.p + 2 * al * f * M.r1 + f * M.r2;  // E[1 c^2]

          // What this branch injects, in expectation over the episodes in (t, x) taking it:
          //   into gg directly: w (v psi^T + psi v^T + c2 psi psi^T), v = E[1 c (G + rho S)]
          //     less the f E[1 G R] part, whose psi terms average to zero;
          //   into N.gs: w ((G + rho S) psi^T + psi (al S + f S R)^T + c1 psi psi^T);
          //   into N.ss: w (S psi^T + psi S^T + p psi psi^T);
          // the last two reach gg through the adjoints a (symmetrised) and b, and the traces.
          u = M.g1 + rho * M.s1;  // E[1 (G + rho S)]
          q = al * u + f * rho * M.sr;
          q += adj.a * (u + al * M.s1 + f * M.sr) + adj.b * M.s1;
          for (int j = 0; j < A; ++j) cols.col(i0 + j) += (w * psi[j]) * q;
          blocks[x] += (w * (c2 + 2 * adj.a * c1 + adj.b * M.p)) * pp;
          double tr_gs = w * c1 * psi2, tr_ss = w * M.p * psi2;
          for (int j = 0; j < A; ++j) {
            tr_gs += w * psi[j] * (u[i0 + j] + al * M.s1[i0 + j] + f * M.sr[i0 + j]);
            tr_ss += 2 * w * psi[j] * M.s1[i0 + j];
          }
          s_dot_g += adj.c * tr_gs + adj.e * tr_ss;
          s_norm2 += adj.d * tr_ss;

          N.g1 += w * u;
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

  Eigen::MatrixXd gg = cols + cols.transpose();
  cols.resize(0, 0);
  for (int x = 0; x < n_; ++x) gg.block(x * A, x * A, A, A) += blocks[x];
  Moments m{.mean = done.g1, .second = std::move(gg), .s_dot_g = s_dot_g, .s_norm2 = s_norm2};
  for (const Acc& M : cur) m.mean += M.g1;
  return m;
}

Result<Eigen::VectorXd> TabularOracle::EpisodeMean(const EpisodeEstimator& e) const {
  // Before BaselineTable, which may need b*.
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  return m->mean;
}

Result<Eigen::MatrixXd> TabularOracle::TableCovariance(bool reward_to_go, double offset,
                                                       const Eigen::MatrixXd& beta) const {
  auto m = RunMoments(reward_to_go, offset, beta);
  if (!m) return Missing(m.error());
  Eigen::MatrixXd cov = m->second - m->mean * m->mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}

Result<Eigen::MatrixXd> TabularOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  auto m = RunMoments(e.reward_to_go, e.offset, BaselineTable(e));
  if (!m) return Missing(m.error());
  Eigen::MatrixXd cov = m->second - m->mean * m->mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}

}  // namespace pgvar
