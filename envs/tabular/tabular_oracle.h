// The exact oracle of any finite MDP given as a table (tabular_def.h) under its tabular softmax
// policy, early termination included.
//
// First moments come from forward alive-state distributions d_t and backward values V_t, Q_t.
// The offset enters linearly, V^c = V + c L with L the expected discounted number of steps still
// to be taken: with early termination that depends on the policy, so c moves J and grad J.
// Second moments of the single-episode estimator g come from a forward dynamic program over the
// Markov chain that carries, per state, the joint moments (up to order two) of the running
// accumulators S (score sum), R (return so far) and G (the estimator so far); an episode that
// terminates moves its moments to an absorbing "done" set that nothing updates again (see the
// .cpp), and the second moments of S and G reach the outputs through backward adjoints, so
// that no P x P matrix per state is formed. Everything is exact up to floating-point rounding;
// cost O(H * B * A * P) with P = S * A parameters and B the branches, memory O(P^2 + S * P).
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "envs/tabular/tabular_def.h"
#include "model/oracle.h"

namespace pgvar {

// Throws std::invalid_argument naming the first inconsistency of `def` (sizes, probabilities,
// next states, the initial distribution, horizon, discount, logits). The config parser names
// JSON paths itself; this guards every other caller.
void ValidateTabularDef(const TabularDef& def);

// Past these the second moments are not computed (EpisodeCovariance returns the reason); the
// defaults are TabularOracle::kMaxWork and kMaxMemory.
struct TabularOracleLimits {
  double work = 2e10;   // about 5 s
  double memory = 6e7;  // doubles: 480 MB, P up to about 5,000
};

class TabularOracle : public ExactOracle {
 public:
  // Work limit of the second-moment program: horizon * branches * (A + 3) * P (about 4e9 a
  // second here). FrozenLake 8x8 at horizon 200 is 200 * 680 * 7 * 256 = 2.4e8: 0.07 s.
  static constexpr double kMaxWork = TabularOracleLimits{}.work;
  // Memory limit, in doubles: 2 P^2 + 6 S P for the program (EpisodeCovariance holds one or two
  // more P x P matrices while it subtracts the mean and symmetrises).
  static constexpr double kMaxMemory = TabularOracleLimits{}.memory;
  // Limit on states * actions * horizon for the first-moment tables (32 bytes each), checked
  // before anything is allocated.
  static constexpr double kMaxTableCells = 1e7;
  using Limits = TabularOracleLimits;

  // Validates `def` and precomputes d_t, V_t, Q_t and their offset coefficients. Throws
  // std::length_error, before allocating, past kMaxTableCells.
  explicit TabularOracle(const TabularDef& def, Limits limits = {});

  double Objective(double offset) const override;
  // grad J(c) = sum_t gamma^t sum_s d_t(s) sum_b grad pi(b|s) Q^c_t(s, b).
  Eigen::VectorXd Gradient(double offset) const override;
  // V^c_t(s) for 0 <= t <= horizon (V_horizon = 0); throws std::out_of_range.
  double StateValue(int t, int state, double offset) const override;
  // Q^c_t(s, a) for 0 <= t < horizon; throws std::out_of_range.
  double ActionValue(int t, int state, int action, double offset) const;
  // E[sum_{t<T} gamma^t]: what the offset c adds to J per unit (J_c = J_0 + c ExpectedSteps()).
  double ExpectedSteps() const;
  double OptimalBaseline(bool reward_to_go, double offset) const override;
  Result<void> HasOptimalBaseline() const override { return WithinLimits(); }
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const override;
  // The covariance of g = sum_t s_t (u_t - beta(t, s_t)) for any (horizon x states) table beta,
  // in the per-step baseline's units (the value baseline is gamma^t V^c_t(s)).
  Result<Eigen::MatrixXd> TableCovariance(bool reward_to_go, double offset,
                                          const Eigen::MatrixXd& beta) const;
  // State-dependent baselines (tabular_optimal_state.cpp), horizon x states tables:
  //   the exact minimiser of tr Cov over every table beta(t, s), beta* = N / D with
  //   N(t, x) = E[1{s_t = x} psi_t . g_0] and D(t, x) = E[1{s_t = x} |psi_t|^2] (g_0 the estimator
  //   with no baseline): tr Cov is separable in the table, the cross terms between steps being
  //   zero since E[psi_k | s_k, past] = 0;
  //   Greensmith, Bartlett & Baxter's (2004) per-step form E[|psi_t|^2 u_t | s_t] / E[|psi_t|^2 |
  //   s_t], which leaves out the covariances of psi_t with the other steps' scores.
  // Both 0 where the state is not reached at t.
  Result<Eigen::MatrixXd> OptimalStateBaseline(bool reward_to_go, double offset) const;
  Eigen::MatrixXd PerStepOptimalBaseline(bool reward_to_go, double offset) const;
  // Exact E[g] from the same program as the covariance (equals Gradient() for every baseline
  // here, all being unbiased), or the reason as for EpisodeCovariance.
  Result<Eigen::VectorXd> EpisodeMean(const EpisodeEstimator& e) const;
  Result<VarianceDecomposition> EpisodeDecomposition(const EpisodeEstimator& e) const override {
    return Decomposition(e, Conditioning::kState);
  }
  // The exact decomposition (tabular_decomposition.cpp), conditioning on the state or on the
  // whole history up to s_t; the reason past the work limit, as EpisodeCovariance.
  Result<VarianceDecomposition> Decomposition(const EpisodeEstimator& e,
                                              Conditioning conditioning) const;
  // d_t(s) = P(s_t = s, the episode still running) for 0 <= t <= horizon.
  double StateProb(int t, int state) const;
  double PolicyProb(int state, int action) const { return pi_(state, action); }
  int NumParams() const { return n_ * na_; }
  const TabularDef& Def() const { return def_; }

 private:
  struct Moments {
    Eigen::VectorXd mean;    // E[g]
    Eigen::MatrixXd second;  // E[g g^T]
    double s_dot_g;          // E[S . g]
    double s_norm2;          // E[|S|^2]
  };
  // Where the probability mass of state x goes, whatever the action: one entry per distinct
  // (next, reward, terminated), weight sum_a pi(a|x) p.
  struct Destination {
    int next;
    double reward;
    bool terminated;
    double weight;
  };
  Result<Moments> RunMoments(bool reward_to_go, double offset, const Eigen::MatrixXd& beta) const;
  Result<void> WithinLimits() const;
  Eigen::MatrixXd BaselineTable(const EpisodeEstimator& e) const;
  double Work() const;
  double Memory() const;

  TabularDef def_;
  Limits limits_;
  int n_, na_, horizon_;
  double gamma_;
  Eigen::MatrixXd pi_;       // n x A
  Eigen::MatrixXd d_;        // (horizon + 1) x n
  Eigen::MatrixXd v0_, v1_;  // (horizon + 1) x n: V_t(s) at offset 0, its offset coefficient
  Eigen::MatrixXd q0_, q1_;  // horizon x (n A), column s * A + a
  std::vector<std::vector<Destination>> destinations_;  // per state
};

}  // namespace pgvar
