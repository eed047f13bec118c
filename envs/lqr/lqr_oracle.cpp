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

namespace pgvar {
namespace {

void SetWhy(std::string* why, const std::string& text) {
  if (why != nullptr) *why = text;
}

}  // namespace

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
// a moment of four quadratic forms. It is the sum over the 15 set partitions of the four of the
// products of joint cumulants, each from the cyclic-trace formula (for symmetric forms)
//   kappa(A_1..A_r) = 2^{r-1} [ sum_{sigma in S_{r-1}} tr(A_1 J A_s2 J .. A_sr J)
//                               + sum_{pi in S_r} mu' A_p1 J A_p2 J .. J A_pr mu ].
// With X = alpha (a b' + b a') / 2 every trace and chain through an X breaks at its two vectors
// into "segments" u' [J] Y [J Y'] [J] v between two end vectors, passing at most two dense forms;
// and the traces without an X are tr(Y J) and tr(Y J Y' J). The expansion is done once,
// symbolically, into a list of monomials in these segments (a Program); evaluating it for one pair
// of steps (t, t') needs only small tables of segments between the end vectors of steps t and t',
// built from G_t = Y_t V, V the matrix of every end vector (J applied): O(k^2 d) per pair, k =
// 2(m+n)+2.
namespace {

// Segment end codes: 2 s + o is vector a (o = 0) or b (o = 1) of the low-rank form in slot s;
// kMuCode is mu at a chain's end.
constexpr int kMuCode = 8;
// What a factor reads: a segment through no dense form, through dense form a or b, through a then
// b (b then a is the same segment read backwards), or a dense-only trace.
enum FactorTable : uint8_t { kT0, kT1a, kT1b, kT2ab, kC1a, kC1b, kC2 };

struct Factor {
  uint8_t table = kT0, u = 0, v = 0;
  auto Key() const { return (table << 16) | (u << 8) | v; }
};

struct Monomial {
  double coef = 1.0;
  std::vector<Factor> factors;
};
using Poly = std::vector<Monomial>;

// A moment of a product of forms, expanded into monomials in segment values.
struct Program {
  std::vector<double> coef;
  std::vector<int> begin;  // factors of monomial i are factors[begin[i] .. begin[i + 1])
  std::vector<Factor> factors;
};

// Slot kinds: 'L' a low-rank form (score), 'D' a dense form (the first D is a, the second b).
class ProgramBuilder {
 public:
  explicit ProgramBuilder(std::string kinds) : kinds_(std::move(kinds)) {
    int dense = 0;
    dense_id_.assign(kinds_.size(), -1);
    for (size_t s = 0; s < kinds_.size(); ++s)
      if (kinds_[s] == 'D') dense_id_[s] = dense++;
  }

  Program Build() const {
    std::vector<int> all(kinds_.size());
    for (size_t s = 0; s < all.size(); ++s) all[s] = static_cast<int>(s);
    Poly moment;
    ForEachPartition(all, [&](const std::vector<std::vector<int>>& blocks) {
      Poly prod{Monomial{}};
      for (const auto& block : blocks) prod = Multiply(prod, Cumulant(block));
      moment.insert(moment.end(), prod.begin(), prod.end());
    });
    // Merge equal monomials (factors put in a canonical order).
    std::map<std::vector<int>, double> merged;
    for (Monomial& mono : moment) {
      std::vector<int> key;
      for (Factor f : mono.factors) key.push_back(Canonical(f).Key());
      std::sort(key.begin(), key.end());
      merged[key] += mono.coef;
    }
    Program p;
    for (const auto& [key, coef] : merged) {
      if (coef == 0.0) continue;
      p.coef.push_back(coef);
      p.begin.push_back(static_cast<int>(p.factors.size()));
      for (int k : key)
        p.factors.push_back(Factor{static_cast<uint8_t>(k >> 16),
                                   static_cast<uint8_t>((k >> 8) & 255),
                                   static_cast<uint8_t>(k & 255)});
    }
    p.begin.push_back(static_cast<int>(p.factors.size()));
    return p;
  }

 private:
  static Factor Canonical(Factor f) {
    if (f.table == kT0 || f.table == kT1a || f.table == kT1b)
      if (f.u > f.v) std::swap(f.u, f.v);
    return f;
  }

  template <class Fn>
  static void ForEachPartition(const std::vector<int>& items, Fn&& fn) {
    std::vector<std::vector<int>> blocks;
    std::function<void(size_t)> rec = [&](size_t i) {
      if (i == items.size()) return fn(blocks);
      for (size_t b = 0; b < blocks.size(); ++b) {
        blocks[b].push_back(items[i]);
        rec(i + 1);
        blocks[b].pop_back();
      }
      blocks.push_back({items[i]});
      rec(i + 1);
      blocks.pop_back();
    };
    rec(0);
  }

  static Poly Multiply(const Poly& x, const Poly& y) {
    Poly out;
    for (const Monomial& a : x)
      for (const Monomial& b : y) {
        Monomial c{a.coef * b.coef, a.factors};
        c.factors.insert(c.factors.end(), b.factors.begin(), b.factors.end());
        out.push_back(std::move(c));
      }
    return out;
  }

  Poly Cumulant(const std::vector<int>& block) const {
    Poly out;
    const int r = static_cast<int>(block.size());
    if (r == 1) {
      Expand(block, true, 1.0, out);
      Expand(block, false, 1.0, out);
      return out;
    }
    const double scale = std::ldexp(1.0, r - 1);
    std::vector<int> rest(block.begin() + 1, block.end());
    std::sort(rest.begin(), rest.end());
    do {
      std::vector<int> seq{block[0]};
      seq.insert(seq.end(), rest.begin(), rest.end());
      Expand(seq, true, scale, out);
    } while (std::next_permutation(rest.begin(), rest.end()));
    std::vector<int> perm = block;
    std::sort(perm.begin(), perm.end());
    do Expand(perm, false, scale, out);
    while (std::next_permutation(perm.begin(), perm.end()));
    return out;
  }

  Factor Segment(int u, const std::vector<int>& dense, int v) const {
    if (dense.empty()) return {kT0, static_cast<uint8_t>(u), static_cast<uint8_t>(v)};
    if (dense.size() == 1)
      return {dense_id_[dense[0]] == 0 ? kT1a : kT1b, static_cast<uint8_t>(u),
              static_cast<uint8_t>(v)};
    if (dense_id_[dense[0]] == 0) return {kT2ab, static_cast<uint8_t>(u), static_cast<uint8_t>(v)};
    return {kT2ab, static_cast<uint8_t>(v), static_cast<uint8_t>(u)};  // u' b J a v = v' a J b u
  }

  // Appends the monomials of tr(F_1 J .. F_r J) (cycle) or mu' F_1 J .. J F_r mu (chain) over
  // the slots `seq`, each low-rank form split as (a b' + b a') / 2 (its alpha is applied later).
  void Expand(std::vector<int> seq, bool cycle, double coef, Poly& out) const {
    if (cycle) {
      auto low = std::find_if(seq.begin(), seq.end(), [&](int s) { return kinds_[s] == 'L'; });
      if (low == seq.end()) {  // only dense forms
        Factor f{};
        if (seq.size() == 1)
          f.table = dense_id_[seq[0]] == 0 ? kC1a : kC1b;
        else
          f.table = kC2;
        out.push_back(Monomial{coef, {f}});
        return;
      }
      std::rotate(seq.begin(), low, seq.end());
    }
    // Walk the slots; at each low-rank slot choose which vector meets the segment from the left.
    struct State {
      int left;
      std::vector<int> dense;
      Monomial mono;
    };
    std::vector<State> states;
    size_t start = 0;
    if (cycle) {
      const int s = seq[0];
      for (int o = 0; o < 2; ++o) states.push_back({2 * s + 1 - o, {}, Monomial{coef * 0.5, {}}});
      start = 1;
    } else {
      states.push_back({kMuCode, {}, Monomial{coef, {}}});
    }
    std::vector<int> first_in(states.size());
    for (size_t i = 0; i < states.size(); ++i)
      first_in[i] = cycle ? 2 * seq[0] + static_cast<int>(i) : kMuCode;
    std::vector<int> origin(states.size());
    for (size_t i = 0; i < states.size(); ++i) origin[i] = static_cast<int>(i);
    for (size_t k = start; k < seq.size(); ++k) {
      const int s = seq[k];
      if (kinds_[s] == 'D') {
        for (State& st : states) st.dense.push_back(s);
        continue;
      }
      std::vector<State> next;
      std::vector<int> next_origin;
      for (size_t i = 0; i < states.size(); ++i)
        for (int o = 0; o < 2; ++o) {
          State st = states[i];
          st.mono.factors.push_back(Segment(st.left, st.dense, 2 * s + o));
          st.mono.coef *= 0.5;
          st.left = 2 * s + 1 - o;
          st.dense.clear();
          next.push_back(std::move(st));
          next_origin.push_back(origin[i]);
        }
      states = std::move(next);
      origin = std::move(next_origin);
    }
    for (size_t i = 0; i < states.size(); ++i) {
      State& st = states[i];
      st.mono.factors.push_back(Segment(st.left, st.dense, first_in[origin[i]]));
      out.push_back(std::move(st.mono));
    }
  }

  std::string kinds_;
  std::vector<int> dense_id_;
};

const Program& CovarianceProgram() {  // E[X Y X' Y']
  static const Program p = ProgramBuilder("LDLD").Build();
  return p;
}
const Program& MeanProgram() {  // E[X Y]
  static const Program p = ProgramBuilder("LD").Build();
  return p;
}
const Program& ScoreReturnProgram() {  // E[X X' Y]
  static const Program p = ProgramBuilder("LLD").Build();
  return p;
}
const Program& ScoreScoreProgram() {  // E[X X']
  static const Program p = ProgramBuilder("LL").Build();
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

// One quadratic form kept as a factor: y' M' S M y + constant (y'Ey, E = e_last e_last', is 1).
struct Group {
  Eigen::MatrixXd M;  // r x d
  Eigen::MatrixXd S;  // r x r, symmetric
  double constant = 0.0;
};

// The dense forms of an estimator: Y_t = sum_{k in K(t)} reward[k] + base[t], with K(t) the
// steps k >= t for reward-to-go and every step for the full return; base[t] = -b_t.
struct FormSet {
  std::vector<Group> reward, base;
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
      Group& g = fs.reward[t];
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
      Group& bg = fs.base[t];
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
    // Groups 0..H-1 are the rewards, H..2H-1 the baselines; Y_t sums the groups in its row of mem.
    std::vector<const Group*> groups;
    for (const Group& g : fs.reward) groups.push_back(&g);
    for (const Group& g : fs.base) groups.push_back(&g);
    const int ng = static_cast<int>(groups.size());
    Eigen::MatrixXd mem = Eigen::MatrixXd::Zero(H, ng);
    for (int t = 0; t < H; ++t) {
      for (int k = fs.reward_to_go ? t : 0; k < H; ++k) mem(t, k) = 1.0;
      mem(t, H + t) = 1.0;
    }
    // Traces: tr(Y_t J Y_s J) = sum over group pairs of tr(S_g Pi_gh S_h Pi_hg), Pi_gh = M_g J M_h'
    // (E drops out: J e_last = 0).
    std::vector<int> off(ng + 1, 0);
    for (int g = 0; g < ng; ++g) off[g + 1] = off[g] + static_cast<int>(groups[g]->M.rows());
    const int R = off[ng];
    Eigen::MatrixXd mj(R, d), sall = Eigen::MatrixXd::Zero(R, R);
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      mj.middleRows(off[g], r) = groups[g]->M;
      sall.block(off[g], off[g], r, r) = groups[g]->S;
    }
    mj.col(d - 1).setZero();
    const Eigen::MatrixXd pi = mj * mj.transpose();
    Eigen::MatrixXd sps = pi;  // S Pi S, S block diagonal
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      if (r == 0) continue;
      sps.middleRows(off[g], r) = groups[g]->S * sps.middleRows(off[g], r);
    }
    for (int g = 0; g < ng; ++g) {
      const int r = off[g + 1] - off[g];
      if (r == 0) continue;
      sps.middleCols(off[g], r) = sps.middleCols(off[g], r) * groups[g]->S;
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
    auto add = [&](const Group& g, Eigen::MatrixXd& out) {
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
  // Segment tables between the k = 2 (m + n) + 2 end vectors of steps t1 and t2:
  // [eps_t1, x_t1, eps_t2, x_t2, one, mu].
  struct Tables {
    int k = 0;
    Eigen::MatrixXd t0, t1a, t1b, t2ab;
    double c1a = 0, c1b = 0, c2 = 0;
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
    tab.t0.resize(k, k);
    for (int i = 0; i < k; ++i) {
      v.col(i) = V_.col(ends[i]);
      ga.col(i) = f.G[ta].col(ends[i]);
      gb.col(i) = f.G[tb].col(ends[i]);
      for (int j = 0; j < k; ++j) tab.t0(i, j) = T0_(ends[i], ends[j]);
    }
    tab.t1a.noalias() = v.transpose() * ga;
    tab.t1b.noalias() = v.transpose() * gb;
    if (two) tab.t2ab.noalias() = ga.topRows(D).transpose() * gb.topRows(D);
    tab.c1a = f.c1[ta];
    tab.c1b = f.c1[tb];
    tab.c2 = f.c2(ta, tb);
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
  double PairSum(const Program& prog, const Tables& tab, int p, int s1, int b1, int q, int s2,
                 int b2) const {
    const int block = g_.m + g_.n;
    std::vector<Term> tp, tq;
    ScoreTerms(p, b1 * block, tab.k, tp);
    if (q >= 0)
      ScoreTerms(q, b2 * block, tab.k, tq);
    else
      tq.push_back({1.0, 0, 0});
    int map[kMuCode + 1] = {0};
    map[kMuCode] = tab.k - 1;
    double sum = 0.0;
    for (const Term& x : tp)
      for (const Term& z : tq) {
        map[2 * s1] = x.a;
        map[2 * s1 + 1] = x.b;
        if (q >= 0) {
          map[2 * s2] = z.a;
          map[2 * s2 + 1] = z.b;
        }
        sum += x.alpha * z.alpha * Evaluate(prog, tab, map);
      }
    return sum;
  }

  static double Evaluate(const Program& prog, const Tables& tab, const int* map) {
    double total = 0.0;
    const int count = static_cast<int>(prog.coef.size());
    for (int i = 0; i < count; ++i) {
      double v = prog.coef[i];
      for (int f = prog.begin[i]; f < prog.begin[i + 1]; ++f) {
        const Factor& x = prog.factors[f];
        switch (x.table) {
          case kT0:
            v *= tab.t0(map[x.u], map[x.v]);
            break;
          case kT1a:
            v *= tab.t1a(map[x.u], map[x.v]);
            break;
          case kT1b:
            v *= tab.t1b(map[x.u], map[x.v]);
            break;
          case kT2ab:
            v *= tab.t2ab(map[x.u], map[x.v]);
            break;
          case kC1a:
            v *= tab.c1a;
            break;
          case kC1b:
            v *= tab.c1b;
            break;
          case kC2:
            v *= tab.c2;
            break;
        }
      }
      total += v;
    }
    return total;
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
  const Program& prog = CovarianceProgram();
  const double size = static_cast<double>(prog.coef.size() + prog.factors.size());
  return {
      .work = 0.5 * H * H * (T * T * size + 3 * k * k * d) + 4 * H * (n + m) * d * N + R * R * d,
      .memory = H * d * N + 5 * R * R};
}

bool LqrOracle::WithinLimits(std::string* why) const {
  const Cost c = SecondMomentCost();
  if (c.memory <= kMaxMemory && c.work <= kMaxWork) return true;
  char text[320];
  std::snprintf(text, sizeof text,
                "lqr with %d states, %d actions and horizon %d exceeds the exact second-moment "
                "limits (estimated work %.3g of at most %.3g, memory %.3g of at most %.3g doubles)",
                n_, m_, horizon_, c.work, kMaxWork, c.memory, kMaxMemory);
  SetWhy(why, text);
  return false;
}

bool LqrOracle::HasOptimalBaseline(std::string* why) const { return WithinLimits(why); }

double LqrOracle::OptimalBaseline(bool reward_to_go, double offset) const {
  std::string why;
  if (!WithinLimits(&why)) throw std::length_error("LqrOracle::OptimalBaseline: " + why);
  return SecondMoments(*this).OptimalBaseline(reward_to_go, offset);
}

std::optional<Eigen::VectorXd> LqrOracle::EpisodeMean(const EpisodeEstimator& e,
                                                      std::string* why) const {
  if (!WithinLimits(why)) return std::nullopt;
  return SecondMoments(*this).Moments(e, false).first;
}

std::optional<Eigen::MatrixXd> LqrOracle::EpisodeCovariance(const EpisodeEstimator& e,
                                                            std::string* why) const {
  if (!WithinLimits(why)) return std::nullopt;
  const auto [mean, second] = SecondMoments(*this).Moments(e, true);
  Eigen::MatrixXd cov = second - mean * mean.transpose();
  return (0.5 * (cov + cov.transpose())).eval();
}
}  // namespace pgvar
