// The exact oracle of the LQR environment. The maths is in envs/lqr/LQR_NOTES.md.
//
// First moments. With F = A - B K, the closed loop x_{t+1} = F x_t + sigma B eps_t + w_t, and
// N_t the weight of the next state's cost seen from step t (N_{H-1} = Q_final, which the last
// reward pays undiscounted; N_t = discount P_{t+1} before that), the value matrices are
//   P_t = Q + K'RK + F' N_t F,   v_t(0) = -sigma^2 tr R - tr(N_t (sigma^2 BB' + W)) + n_t,
// with n_{H-1} = 0 and n_t = discount v_{t+1}(0) before, and P_H = Q_final (V_H = -x'Q_final x).
// The second moments M_t = E[x_t x_t'] run forward: M_{t+1} = F M_t F' + sigma^2 BB' + W.
// Then J(c) = -tr(P_0 M_0) + v_0(0) + c sum_{t<H} discount^t, and the policy-gradient theorem
// with the Q-function held fixed gives
//   dJ/dK       = -2 sum_t discount^t ((R + B'N_t B) K - B'N_t A) M_t,
//   dJ/dlog_std = -2 sigma^2 sum_t discount^t (tr R + tr(B'N_t B)).
#include "envs/lqr/lqr_oracle.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "stats/gaussian_moments.h"

namespace pgvar {
LqrOracle::LqrOracle(const LqrDef& def) : def_(WithLqrDefaults(def)) {
  ValidateLqrDef(def_);
  def_ = Symmetrized(std::move(def_));
  n_ = def_.StateDim();
  m_ = def_.ActionDim();
  horizon_ = def_.horizon;
  gamma_ = def_.discount;
  sigma_ = std::exp(def_.log_std);
  const Eigen::MatrixXd& A = def_.A;
  const Eigen::MatrixXd& B = def_.B;
  const Eigen::MatrixXd& K = def_.K;
  const Eigen::MatrixXd& R = def_.R;
  F_ = A - B * K;
  noise_ = sigma_ * sigma_ * B * B.transpose() + def_.W;
  const Eigen::MatrixXd stage = def_.Q + K.transpose() * R * K;

  tail_.resize(horizon_ + 1);
  tail_[0] = 0.0;
  double gk = 1.0;
  for (int k = 1; k <= horizon_; ++k, gk *= gamma_) tail_[k] = tail_[k - 1] + gk;

  P_.assign(horizon_ + 1, Eigen::MatrixXd());
  N_.assign(horizon_, Eigen::MatrixXd());
  v0_.assign(horizon_ + 1, 0.0);
  P_[horizon_] = def_.Q_final;
  for (int t = horizon_ - 1; t >= 0; --t) {
    const bool last = t == horizon_ - 1;
    N_[t] = last ? def_.Q_final : (gamma_ * P_[t + 1]).eval();
    const Eigen::MatrixXd p = stage + F_.transpose() * N_[t] * F_;
    P_[t] = 0.5 * (p + p.transpose());
    v0_[t] = -sigma_ * sigma_ * R.trace() - (N_[t] * noise_).trace() +
             (last ? 0.0 : gamma_ * v0_[t + 1]);
  }

  M_.assign(horizon_ + 1, Eigen::MatrixXd());
  M_[0] = def_.x0_cov + def_.x0_mean * def_.x0_mean.transpose();
  for (int t = 0; t < horizon_; ++t) {
    const Eigen::MatrixXd m = F_ * M_[t] * F_.transpose() + noise_;
    M_[t + 1] = 0.5 * (m + m.transpose());
  }

  grad_ = Eigen::VectorXd::Zero(def_.NumParams());
  Eigen::MatrixXd gk_mat = Eigen::MatrixXd::Zero(m_, n_);
  double glog = 0.0;
  double gt = 1.0;
  for (int t = 0; t < horizon_; ++t, gt *= gamma_) {
    const Eigen::MatrixXd btn = B.transpose() * N_[t];
    gk_mat -= 2.0 * gt * (((R + btn * B) * K - btn * A) * M_[t]);
    glog -= 2.0 * sigma_ * sigma_ * gt * (R.trace() + (btn * B).trace());
  }
  for (int i = 0; i < m_; ++i)
    for (int j = 0; j < n_; ++j) grad_[i * n_ + j] = gk_mat(i, j);
  grad_[m_ * n_] = glog;
}

double LqrOracle::Objective(double offset) const {
  return -(P_[0] * M_[0]).trace() + v0_[0] + offset * tail_[horizon_];
}

Eigen::VectorXd LqrOracle::Gradient(double /*offset*/) const { return grad_; }

double LqrOracle::StateValue(int /*t*/, int /*state*/, double /*offset*/) const {
  throw std::logic_error("LqrOracle::StateValue: the LQR state is continuous; use Value()");
}

double LqrOracle::Value(int t, const Eigen::VectorXd& x, double offset) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::Value: t out of range");
  if (x.size() != n_) throw std::out_of_range("LqrOracle::Value: x has the wrong size");
  return -x.dot(P_[t] * x) + ValueConstant(t, offset);
}

const Eigen::MatrixXd& LqrOracle::ValueMatrix(int t) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::ValueMatrix: t out of range");
  return P_[t];
}

double LqrOracle::ValueConstant(int t, double offset) const {
  if (t < 0 || t > horizon_) throw std::out_of_range("LqrOracle::ValueConstant: t out of range");
  return v0_[t] + offset * tail_[horizon_ - t];
}

// ---------------------------------------------------------------------------------------------
// Second moments. The Gaussian vector is y = (xi, 1) with xi ~ N(0, I): xi stacks the factors of
// x_0 (x_0 = x0_mean + L_0 xi_0) and, per step, eps_t and the factor of w_t (w_t = L_W omega_t),
// with L L' = the covariance from an eigen-decomposition that keeps only positive eigenvalues
// (so singular x0_cov or W simply contribute fewer coordinates). Then y has mean mu = e_last and
// covariance J = diag(I, 0), every x_t and a_t is a linear form in y, every reward and every
// u_t - b_t a quadratic form y'Y_t y, and every score is low rank:
//   d log pi / d K_ij = -(1/sigma) (e_{eps_t,i}' y)(x_{t,j}' y),
//   d log pi / d log_std = sum_i (e_{eps_t,i}' y)^2 - m (e_last' y)^2.
// So g_p = sum_t X_tp Y_t with X_tp = sum_r alpha_r (a_r'y)(b_r'y), and
//   E[g_p g_q] = sum_{t,t'} E[X_tp Y_t X_t'q Y_t'],
// a moment of four quadratic forms in one Gaussian vector: stats/gaussian_moments.h expands it
// once, symbolically, into monomials in "segments" between the vectors of the low-rank forms
// (a MomentProgram). Evaluating it for one pair of steps (t, t') needs only small tables of
// segments between the end vectors of steps t and t', built here from G_t = Y_t V, V the matrix of
// every end vector (J applied): O(k^2 d) per pair, k = 2(m+n)+2.
namespace {

const MomentProgram& CovarianceProgram() {  // E[X Y X' Y']
  static const MomentProgram p = MomentProgram::Build("LDLD");
  return p;
}
const MomentProgram& MeanProgram() {  // E[X Y]
  static const MomentProgram p = MomentProgram::Build("LD");
  return p;
}
const MomentProgram& ScoreReturnProgram() {  // E[X X' Y]
  static const MomentProgram p = MomentProgram::Build("LLD");
  return p;
}
const MomentProgram& ScoreScoreProgram() {  // E[X X']
  static const MomentProgram p = MomentProgram::Build("LL");
  return p;
}

// The Gaussian vector y and the linear forms of the episode in it.
struct GaussianSpace {
  int n = 0, m = 0, horizon = 0, r0 = 0, rw = 0, d = 0;
  Eigen::MatrixXd L0, LW;          // factors of x0_cov and W (n x r0, n x rw)
  std::vector<Eigen::MatrixXd> X;  // horizon + 1 maps y -> x_t (n x d)
  int EpsCol(int t) const { return r0 + t * (m + rw); }
  int OmegaCol(int t) const { return EpsCol(t) + m; }
  // End vectors, numbered globally: eps_{t,i}, x_{t,j} per step, then e_last ("one") and mu.
  int NumEnds() const { return horizon * (m + n) + 2; }
  int EpsEnd(int t, int i) const { return t * (m + n) + i; }
  int XEnd(int t, int j) const { return t * (m + n) + m + j; }
  int OneEnd() const { return horizon * (m + n); }
  int MuEnd() const { return horizon * (m + n) + 1; }
};

// L with L L' = S, keeping the eigenvalues above a relative 1e-12 (S is PSD by validation): the
// cut of PsdFactor (lqr_env.h), so that the oracle integrates exactly the noise the env draws.
Eigen::MatrixXd Factorize(const Eigen::MatrixXd& S) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(S);
  const double top = std::max(es.eigenvalues().cwiseAbs().maxCoeff(), 0.0);
  std::vector<int> keep;
  for (int i = 0; i < S.rows(); ++i)
    if (es.eigenvalues()[i] > 1e-12 * top && es.eigenvalues()[i] > 0.0) keep.push_back(i);
  Eigen::MatrixXd L(S.rows(), static_cast<Eigen::Index>(keep.size()));
  for (size_t k = 0; k < keep.size(); ++k)
    L.col(k) = es.eigenvectors().col(keep[k]) * std::sqrt(es.eigenvalues()[keep[k]]);
  return L;
}

GaussianSpace MakeSpace(const LqrDef& def) {
  GaussianSpace g;
  g.n = def.StateDim();
  g.m = def.ActionDim();
  g.horizon = def.horizon;
  g.L0 = Factorize(def.x0_cov);
  g.LW = Factorize(def.W);
  g.r0 = static_cast<int>(g.L0.cols());
  g.rw = static_cast<int>(g.LW.cols());
  g.d = g.r0 + g.horizon * (g.m + g.rw) + 1;
  const double sigma = std::exp(def.log_std);
  const Eigen::MatrixXd F = def.A - def.B * def.K;
  g.X.assign(g.horizon + 1, Eigen::MatrixXd::Zero(g.n, g.d));
  g.X[0].leftCols(g.r0) = g.L0;
  g.X[0].col(g.d - 1) = def.x0_mean;
  for (int t = 0; t < g.horizon; ++t) {
    g.X[t + 1] = F * g.X[t];
    g.X[t + 1].middleCols(g.EpsCol(t), g.m) += sigma * def.B;
    g.X[t + 1].middleCols(g.OmegaCol(t), g.rw) += g.LW;
  }
  return g;
}

// One quadratic form kept factored: y' M' S M y + constant (y'Ey, E = e_last e_last', is 1).
struct FactoredForm {
  Eigen::MatrixXd M;  // r x d
  Eigen::MatrixXd S;  // r x r, symmetric
  double constant = 0.0;
};

// The dense forms of an estimator: Y_t = sum_{k in K(t)} reward[k] + base[t], with K(t) the
// steps k >= t for reward-to-go and every step for the full return; base[t] = -b_t.
struct FormSet {
  std::vector<FactoredForm> reward, base;
  bool reward_to_go = false;
};

// What the programs read: G_t = Y_t V for every dense form, and their dense-only traces.
struct DenseForms {
  std::vector<Eigen::MatrixXd> G;  // d x NumEnds
  Eigen::VectorXd c1;              // tr(Y_t J)
  Eigen::MatrixXd c2;              // tr(Y_t J Y_s J)
};

class SecondMoments {
 public:
  SecondMoments(const LqrOracle& oracle)
      : def_(oracle.Def()), oracle_(oracle), g_(MakeSpace(def_)) {
    sigma_ = std::exp(def_.log_std);
    const int N = g_.NumEnds(), d = g_.d;
    V_ = Eigen::MatrixXd::Zero(d, N);
    raw_last_ = Eigen::VectorXd::Zero(N);
    for (int t = 0; t < g_.horizon; ++t) {
      for (int i = 0; i < g_.m; ++i) V_(g_.EpsCol(t) + i, g_.EpsEnd(t, i)) = 1.0;
      for (int j = 0; j < g_.n; ++j) {
        V_.col(g_.XEnd(t, j)).head(d - 1) = g_.X[t].row(j).head(d - 1).transpose();
        raw_last_[g_.XEnd(t, j)] = g_.X[t](j, d - 1);
      }
    }
    V_(d - 1, g_.MuEnd()) = 1.0;
    raw_last_[g_.OneEnd()] = 1.0;
    raw_last_[g_.MuEnd()] = 1.0;
    T0_ = V_.transpose() * V_;
    T0_.col(g_.MuEnd()) = raw_last_;
    T0_.row(g_.MuEnd()) = raw_last_.transpose();
  }

  // The rewards rho_k = discount^k (r_k + c) and the baseline -b_t as factored forms.
  FormSet Forms(bool reward_to_go, double offset, ExactBaseline kind, double b) const {
    const int H = g_.horizon, n = g_.n, m = g_.m;
    FormSet fs;
    fs.reward_to_go = reward_to_go;
    fs.reward.resize(H);
    fs.base.resize(H);
    double gt = 1.0;
    for (int t = 0; t < H; ++t, gt *= def_.discount) {
      const bool last = t == H - 1;
      const int r = n + m + n * last;  // x_t, a_t and, on the last step, x_H
      FactoredForm& g = fs.reward[t];
      g.M.resize(r, g_.d);
      g.S = Eigen::MatrixXd::Zero(r, r);
      g.M.topRows(n) = g_.X[t];
      g.M.middleRows(n, m) = -def_.K * g_.X[t];  // the action a_t
      g.M.middleRows(n, m).middleCols(g_.EpsCol(t), m) += sigma_ * Eigen::MatrixXd::Identity(m, m);
      g.S.topLeftCorner(n, n) = -gt * def_.Q;
      g.S.block(n, n, m, m) = -gt * def_.R;
      if (last) {
        g.M.bottomRows(n) = g_.X[H];
        g.S.bottomRightCorner(n, n) = -gt * def_.Q_final;
      }
      g.constant = gt * offset;
      FactoredForm& bg = fs.base[t];
      bg.M.resize(0, g_.d);
      bg.S.resize(0, 0);
      switch (kind) {
        case ExactBaseline::kNone:
          break;
        case ExactBaseline::kConstant:
        case ExactBaseline::kOptimal:
          bg.constant = -b;
          break;
        case ExactBaseline::kValue:  // -gamma^t V_t(x_t) = gamma^t (x_t' P_t x_t - v_t(c))
          bg.M = g_.X[t];
          bg.S = gt * oracle_.ValueMatrix(t);
          bg.constant = -gt * oracle_.ValueConstant(t, offset);
          break;
      }
    }
    return fs;
  }

  DenseForms Prepare(const FormSet& fs) const {
    const int H = g_.horizon, d = g_.d, N = g_.NumEnds();
    // Forms 0..H-1 are the rewards, H..2H-1 the baselines; Y_t sums the forms in its row of mem.
    std::vector<const FactoredForm*> forms;
    for (const FactoredForm& g : fs.reward) forms.push_back(&g);
    for (const FactoredForm& g : fs.base) forms.push_back(&g);
    const int ng = static_cast<int>(forms.size());
    Eigen::MatrixXd mem = Eigen::MatrixXd::Zero(H, ng);
    for (int t = 0; t < H; ++t) {
      for (int k = fs.reward_to_go ? t : 0; k < H; ++k) mem(t, k) = 1.0;
      mem(t, H + t) = 1.0;
    }
    // Traces: tr(Y_t J Y_s J) = sum over group pairs of tr(S_g Pi_gh S_h Pi_hg), Pi_gh = M_g J M_h'
    // (E drops out: J e_last = 0).
    std::vector<int> off(ng + 1, 0);
    for (int g = 0; g < ng; ++g) off[g + 1] = off[g] + static_cast<int>(forms[g]->M.rows());
    const int R = off[ng];
    Eigen::MatrixXd mj(R, d), sall = Eigen::MatrixXd::Zero(R, R);
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      mj.middleRows(off[g], r) = forms[g]->M;
      sall.block(off[g], off[g], r, r) = forms[g]->S;
    }
    mj.col(d - 1).setZero();
    const Eigen::MatrixXd pi = mj * mj.transpose();
    Eigen::MatrixXd sps = pi;  // S Pi S, S block diagonal
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      if (r == 0) continue;
      sps.middleRows(off[g], r) = forms[g]->S * sps.middleRows(off[g], r);
    }
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      if (r == 0) continue;
      sps.middleCols(off[g], r) = sps.middleCols(off[g], r) * forms[g]->S;
    }
    const Eigen::MatrixXd prod = sps.cwiseProduct(pi), diag = sall.cwiseProduct(pi);
    Eigen::MatrixXd tr2(ng, ng);
    Eigen::VectorXd tr1(ng);
    for (int g = 0; g < ng; ++g) {
      tr1[g] = diag.block(off[g], off[g], off[g + 1] - off[g], off[g + 1] - off[g]).sum();
      for (int h = 0; h < ng; ++h)
        tr2(g, h) = prod.block(off[g], off[h], off[g + 1] - off[g], off[h + 1] - off[h]).sum();
    }
    DenseForms f;
    f.c1 = mem * tr1;
    f.c2 = mem * tr2 * mem.transpose();
    // G_t = Y_t V, from M_g' S_g (M_g V) (no d x d matrix is formed); the constants only touch
    // E V = e_last e_mu'.
    auto add = [&](const FactoredForm& g, Eigen::MatrixXd& out) {
      if (g.M.rows() > 0) out.noalias() += g.M.transpose() * (g.S * (g.M * V_));
    };
    Eigen::MatrixXd acc = Eigen::MatrixXd::Zero(d, N);
    double acc_const = 0.0;
    if (!fs.reward_to_go)
      for (int k = 0; k < H; ++k) add(fs.reward[k], acc), acc_const += fs.reward[k].constant;
    f.G.resize(H);
    for (int t = H - 1; t >= 0; --t) {
      if (fs.reward_to_go) add(fs.reward[t], acc), acc_const += fs.reward[t].constant;
      f.G[t] = acc;
      add(fs.base[t], f.G[t]);
      f.G[t](d - 1, g_.MuEnd()) += acc_const + fs.base[t].constant;
    }
    return f;
  }

  // E[S . Q] and E[|S|^2] for the baseline-free u_t.
  std::pair<double, double> OptimalParts(bool reward_to_go, double offset) const {
    const DenseForms f = Prepare(Forms(reward_to_go, offset, ExactBaseline::kNone, 0.0));
    const int H = g_.horizon, P = def_.NumParams();
    double num = 0.0, den = 0.0;
    for (int t1 = 0; t1 < H; ++t1)
      for (int t2 = 0; t2 < H; ++t2) {
        Tables tab = MakeTables(f, t1, t2, t2, t2, false);
        for (int p = 0; p < P; ++p) {
          num += PairSum(ScoreReturnProgram(), tab, p, 0, 0, p, 1, 1);
          den += PairSum(ScoreScoreProgram(), tab, p, 0, 0, p, 1, 1);
        }
      }
    return {num, den};
  }

  double OptimalBaseline(bool reward_to_go, double offset) const {
    const auto [num, den] = OptimalParts(reward_to_go, offset);
    return den > 0.0 ? num / den : 0.0;
  }

  // E[g] and E[g g'].
  std::pair<Eigen::VectorXd, Eigen::MatrixXd> Moments(const EpisodeEstimator& e,
                                                      bool second) const {
    const double b_star =
        e.baseline == ExactBaseline::kOptimal ? OptimalBaseline(e.reward_to_go, e.offset) : 0.0;
    const double b = e.baseline == ExactBaseline::kConstant ? e.constant : b_star;
    const DenseForms f = Prepare(Forms(e.reward_to_go, e.offset, e.baseline, b));
    const int H = g_.horizon, P = def_.NumParams();
    Eigen::VectorXd mean = Eigen::VectorXd::Zero(P);
    Eigen::MatrixXd sec = Eigen::MatrixXd::Zero(P, P);
    for (int t = 0; t < H; ++t) {
      const Tables tab = MakeTables(f, t, t, t, t, false);
      for (int p = 0; p < P; ++p) mean[p] += PairSum(MeanProgram(), tab, p, 0, 0, -1, -1, -1);
    }
    if (second)
      for (int t1 = 0; t1 < H; ++t1)
        for (int t2 = t1; t2 < H; ++t2) {
          const Tables tab = MakeTables(f, t1, t2, t1, t2, true);
          for (int p = 0; p < P; ++p)
            for (int q = 0; q < P; ++q) {
              const double v = PairSum(CovarianceProgram(), tab, p, 0, 0, q, 2, 1);
              sec(p, q) += v;
              if (t1 != t2) sec(q, p) += v;
            }
        }
    return {mean, sec};
  }

 private:
  // Segment tables (stats/gaussian_moments.h) between the k = 2 (m + n) + 2 end vectors of steps
  // t1 and t2: [eps_t1, x_t1, eps_t2, x_t2, one, mu].
  struct Tables {
    int k = 0;
    SegmentTables seg;
  };

  Tables MakeTables(const DenseForms& f, int t1, int t2, int ta, int tb, bool two) const {
    const int m = g_.m, n = g_.n, D = g_.d - 1;
    Tables tab;
    tab.k = 2 * (m + n) + 2;
    std::vector<int> ends;
    for (int t : {t1, t2}) {
      for (int i = 0; i < m; ++i) ends.push_back(g_.EpsEnd(t, i));
      for (int j = 0; j < n; ++j) ends.push_back(g_.XEnd(t, j));
    }
    ends.push_back(g_.OneEnd());
    ends.push_back(g_.MuEnd());
    const int k = tab.k;
    Eigen::MatrixXd v(g_.d, k), ga(g_.d, k), gb(g_.d, k);
    tab.seg.direct.resize(k, k);
    for (int i = 0; i < k; ++i) {
      v.col(i) = V_.col(ends[i]);
      ga.col(i) = f.G[ta].col(ends[i]);
      gb.col(i) = f.G[tb].col(ends[i]);
      for (int j = 0; j < k; ++j) tab.seg.direct(i, j) = T0_(ends[i], ends[j]);
    }
    tab.seg.through_a.noalias() = v.transpose() * ga;
    tab.seg.through_b.noalias() = v.transpose() * gb;
    if (two) tab.seg.through_ab.noalias() = ga.topRows(D).transpose() * gb.topRows(D);
    tab.seg.trace_a = f.c1[ta];
    tab.seg.trace_b = f.c1[tb];
    tab.seg.trace_ab = f.c2(ta, tb);
    return tab;
  }

  // One score term: alpha (a'y)(b'y), a and b as indices into the pair's end list.
  struct Term {
    double alpha;
    int a, b;
  };

  void ScoreTerms(int p, int base, int k, std::vector<Term>& out) const {
    out.clear();
    const int n = g_.n, m = g_.m;
    if (p < m * n) {
      out.push_back({-1.0 / sigma_, base + p / n, base + m + p % n});
    } else {
      for (int i = 0; i < m; ++i) out.push_back({1.0, base + i, base + i});
      out.push_back({-static_cast<double>(m), k - 2, k - 2});
    }
  }

  // Sum over the score terms of parameter p (in slot s1, at the pair's first step, end block b1)
  // and parameter q (slot s2, end block b2; q < 0 for a single score) of alpha alpha' Program.
  double PairSum(const MomentProgram& prog, const Tables& tab, int p, int s1, int b1, int q, int s2,
                 int b2) const {
    const int block = g_.m + g_.n;
    std::vector<Term> tp, tq;
    ScoreTerms(p, b1 * block, tab.k, tp);
    if (q >= 0)
      ScoreTerms(q, b2 * block, tab.k, tq);
    else
      tq.push_back({1.0, 0, 0});
    int map[kMuEnd + 1] = {0};
    map[kMuEnd] = tab.k - 1;
    double sum = 0.0;
    for (const Term& x : tp)
      for (const Term& z : tq) {
        map[2 * s1] = x.a;
        map[2 * s1 + 1] = x.b;
        if (q >= 0) {
          map[2 * s2] = z.a;
          map[2 * s2 + 1] = z.b;
        }
        sum += x.alpha * z.alpha * EvaluateMoment(prog, tab.seg, map);
      }
    return sum;
  }

  const LqrDef& def_;
  const LqrOracle& oracle_;
  GaussianSpace g_;
  double sigma_ = 1.0;
  Eigen::MatrixXd V_;         // d x NumEnds: every end vector with J applied (mu as is)
  Eigen::VectorXd raw_last_;  // each end vector's last entry before J (its constant part)
  Eigen::MatrixXd T0_;        // segments through no dense form, between any two end vectors
};

}  // namespace

// The cost model behind the limits, with d the Gaussian vector's length, N = H (m + n) + 2 end
// vectors, k = 2 (m + n) + 2 ends per pair of steps, T = m n + m + 1 score terms per step and
// R = H (2n + m) + 2n rows of factored forms:
//   memory  H d N doubles (G_t = Y_t V for every step) + 5 R^2 (Prepare's dense traces);
//   work    H^2 / 2 (T^2 |program| + 3 k^2 d)  (the pairs of steps)
//           + 4 H (n + m) d N + R^2 d           (G_t and the dense-only traces),
// with |program| the covariance program's monomials plus factors (282 + 1040). Measured (one core
// of a loaded 2-core machine, Release): about 1.1 to 1.5 ns per unit of work.
LqrOracle::Cost LqrOracle::SecondMomentCost() const {
  const double H = horizon_, n = n_, m = m_;
  const double r0 = static_cast<double>(Factorize(def_.x0_cov).cols());
  const double rw = static_cast<double>(Factorize(def_.W).cols());
  const double d = r0 + H * (m + rw) + 1;  // as MakeSpace, without building it
  const double N = H * (m + n) + 2, k = 2 * (m + n) + 2, T = m * n + m + 1,
               R = H * (2 * n + m) + 2 * n;
  const double size = static_cast<double>(CovarianceProgram().Size());
  return {
      .work = 0.5 * H * H * (T * T * size + 3 * k * k * d) + 4 * H * (n + m) * d * N + R * R * d,
      .memory = H * d * N + 5 * R * R};
}

Result<void> LqrOracle::WithinLimits() const {
  const Cost c = SecondMomentCost();
  if (c.memory <= kMaxMemory && c.work <= kMaxWork) return {};
  char text[320];
  std::snprintf(text, sizeof text,
                "lqr with %d states, %d actions and horizon %d exceeds the exact second-moment "
                "limits (estimated work %.3g of at most %.3g, memory %.3g of at most %.3g doubles)",
                n_, m_, horizon_, c.work, kMaxWork, c.memory, kMaxMemory);
  return Missing(text);
}

Result<void> LqrOracle::HasOptimalBaseline() const { return WithinLimits(); }

double LqrOracle::OptimalBaseline(bool reward_to_go, double offset) const {
  if (const Result<void> within = WithinLimits(); !within)
    throw std::length_error("LqrOracle::OptimalBaseline: " + within.error());
  return SecondMoments(*this).OptimalBaseline(reward_to_go, offset);
}

Result<Eigen::VectorXd> LqrOracle::EpisodeMean(const EpisodeEstimator& e) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  return SecondMoments(*this).Moments(e, false).first;
}

Result<Eigen::MatrixXd> LqrOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  if (const Result<void> within = WithinLimits(); !within) return Missing(within.error());
  const auto [mean, second] = SecondMoments(*this).Moments(e, true);
  Eigen::MatrixXd cov = second - mean * mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}
}  // namespace pgvar
