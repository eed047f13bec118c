// K-armed bandit: one step per episode, arm a pays N(means[a], stddev[a]^2) or Bernoulli(means[a]).
#pragma once

#include <Eigen/Core>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/concepts.h"
#include "core/rng.h"
#include "core/softmax.h"
#include "model/oracle.h"

namespace pgvar {

enum class BanditRewards { kGaussian, kBernoulli };

struct BanditDef {
  std::vector<double> means;   // one per arm; K = means.size()
  std::vector<double> stddev;  // one per arm (Gaussian rewards only)
  BanditRewards rewards = BanditRewards::kGaussian;
  std::vector<double> logits;  // one per arm; empty means all zero
};

class BanditEnv {
 public:
  using Observation = int;  // always 0: the bandit has one state
  using Action = int;

  explicit BanditEnv(const BanditDef& def)
      : means_(def.means),
        stddev_(def.stddev),
        bernoulli_(def.rewards == BanditRewards::kBernoulli) {}

  int Reset(Stream&) { return 0; }
  // Inlined: Stream::Normal keeps its rare slow path a cold call of its own, so the caller's loop
  // holds only the fast path (inlining the whole ziggurat made the loop slower; results/bench/).
  StepResult<int> Step(int arm, Stream& rng) {
    const double r = bernoulli_ ? (rng.Uniform() <= means_[arm] ? 1.0 : 0.0)
                                : means_[arm] + stddev_[arm] * rng.Normal();
    return {0, r, true};
  }
  int MaxSteps() const { return 1; }
  double Discount() const { return 1.0; }

  // Snapshot and restore (src/stats/nested_mc.h): the bandit keeps no state.
  struct Saved {};
  Saved Snapshot() const { return {}; }
  void Restore(const Saved&) {}

 private:
  std::vector<double> means_;
  std::vector<double> stddev_;
  bool bernoulli_;
};

// The policy of a bandit def: a softmax over its logits (one state).
TabularSoftmax BanditPolicy(const BanditDef& def);

// Closed forms for the softmax bandit. With pi the arm probabilities, s_a = e_a - pi the score
// of arm a and mu_a, sigma_a^2 the reward mean and variance:
//   J(c) = sum_a pi_a mu_a + c,  dJ/dtheta_k = pi_k (mu_k - J(0))  (an offset does not move it),
//   b*(c) = sum_a pi_a |s_a|^2 (mu_a + c) / sum_a pi_a |s_a|^2,
//   Cov_1(b) = sum_a pi_a ((mu_a + c - b)^2 + sigma_a^2) s_a s_a^T - grad J grad J^T.
// Episodes have one step, so reward-to-go is the full return.
class BanditOracle : public ExactOracle {
 public:
  explicit BanditOracle(const BanditDef& def);
  double Objective(double offset) const override;
  Eigen::VectorXd Gradient(double offset) const override;
  double StateValue(int t, int state, double offset) const override;
  double OptimalBaseline(bool reward_to_go, double offset) const override;
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const override;
  // One step, one state (envs/bandit/bandit_decomposition.cpp): state = 0, cross_time = 0,
  // trajectory = sum_a pi_a sigma_a^2 |s_a|^2, action = the rest of tr Cov.
  Result<VarianceDecomposition> EpisodeDecomposition(const EpisodeEstimator& e) const override;

 private:
  // The constant b of a one-step episode's estimator (value: J itself).
  double BaselineOf(const EpisodeEstimator& e) const;

  Eigen::VectorXd pi_, mu_, var_;
};

}  // namespace pgvar
