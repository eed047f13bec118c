// The exact oracle of the chain environment under its tabular softmax policy.
//
// First moments come from forward state distributions d_t and backward values V_t / Q_t.
// Second moments of the single-episode estimator g come from a forward dynamic program over
// the Markov chain that carries, per state, the joint moments (up to order two) of the running
// accumulators S (score sum), R (return so far) and G (the estimator so far); see the .cpp.
// Everything is exact up to floating-point rounding; cost O(H * n * P^2) with P = 2n.
#pragma once

#include <Eigen/Core>
#include <string>

#include "envs/chain/chain.h"
#include "model/oracle.h"

namespace pgvar {

class ChainOracle : public ExactOracle {
 public:
  // Validates `def` (ValidateChainDef) and precomputes d_t, V_t and Q_t at offset 0. Throws
  // std::length_error, before allocating, past kMaxTableCells.
  explicit ChainOracle(const ChainDef& def);

  // J(c) = E[R] at reward offset c.
  double Objective(double offset) const override;
  // grad J(c), from d_t and Q_t (the policy-gradient theorem); independent of c here.
  Eigen::VectorXd Gradient(double offset) const override;
  // V_t(s) at offset c, for 0 <= t <= horizon (V_horizon = 0); throws std::out_of_range.
  double StateValue(int t, int state, double offset) const override;
  // b* = E[S . Q] / E[|S|^2] at offset c (0 if E[|S|^2] = 0). Throws std::length_error past
  // the work limit (where EpisodeCovariance returns nullopt).
  double OptimalBaseline(bool reward_to_go, double offset) const override;
  // Whether the problem is within the work limits of the second-moment program.
  Result<void> HasOptimalBaseline() const override { return WithinLimits(); }
  // Exact Cov(g), or the reason when the problem exceeds the work limit (kMaxWork).
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const override;

  // Exact E[g] from the same dynamic program as the covariance (equals Gradient() for every
  // baseline here, all being unbiased), or the reason as for EpisodeCovariance.
  Result<Eigen::VectorXd> EpisodeMean(const EpisodeEstimator& e) const;
  // The exact variance decomposition (envs/chain/chain_decomposition.cpp), conditioning on the
  // state.
  Result<VarianceDecomposition> EpisodeDecomposition(const EpisodeEstimator& e) const override {
    return Decomposition(e, Conditioning::kState);
  }
  // The same conditioning on the state or on the whole history up to s_t (decomposition.h);
  // the reason past the work limit, as EpisodeCovariance.
  Result<VarianceDecomposition> Decomposition(const EpisodeEstimator& e,
                                              Conditioning conditioning) const;
  // d_t(s) = P(s_t = s) for 0 <= t <= horizon; throws std::out_of_range.
  double StateProb(int t, int state) const;
  // The policy's parameter count, 2 * states.
  int NumParams() const { return 2 * n_; }
  // The definition this oracle was built from.
  const ChainDef& Def() const { return def_; }

  // Limit on horizon * states * NumParams()^2 for the second-moment program (~1 s of work;
  // the default chain uses 1e4) and on states * NumParams()^2 (memory: ~3 such matrices x 2).
  static constexpr double kMaxWork = 5e7;
  static constexpr double kMaxMemory = 2e6;
  // Limit on states * horizon, checked before anything is allocated: d_t, V_t and Q_t take
  // 32 bytes per (state, step), 32 MB here (the largest chain the config allows, 1000 states
  // and horizon 100000, would take 3.2 GB), and the sweep's value table and one-hot fits about
  // as much again. The config (ParseChain) rejects a chain past it.
  static constexpr double kMaxTableCells = 1e6;

 private:
  struct Moments {
    Eigen::VectorXd mean;    // E[g]
    Eigen::MatrixXd second;  // E[g g^T]
    double s_dot_g;          // E[S . g]
    double s_norm2;          // E[|S|^2]
  };
  // The forward moment program for g = sum_t s_t (u_t - beta(t, s_t)) with beta given as an
  // (horizon x n) table; the reason past the work limit.
  Result<Moments> RunMoments(bool reward_to_go, double offset, const Eigen::MatrixXd& beta) const;
  // Whether the second-moment program fits kMaxWork and kMaxMemory, or the reason not.
  Result<void> WithinLimits() const;
  // The baseline table beta(t, s) of estimator `e`.
  Eigen::MatrixXd BaselineTable(const EpisodeEstimator& e) const;
  // Sum_{j < m} gamma^j: what offset c adds to a value with m steps to go.
  double Tail(int m) const { return tail_[m]; }

  ChainDef def_;
  int n_;
  int horizon_;
  double gamma_;
  Eigen::MatrixXd pi_;    // n x 2, pi(a | s)
  Eigen::MatrixXd d_;     // (horizon + 1) x n, d_t(s)
  Eigen::MatrixXd v0_;    // (horizon + 1) x n, V_t(s) at offset 0
  Eigen::MatrixXd q0_;    // horizon x 2n, Q_t(s, a) at offset 0, column s * 2 + a
  Eigen::VectorXd tail_;  // horizon + 1
};

}  // namespace pgvar
