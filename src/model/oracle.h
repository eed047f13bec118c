// What an environment can tell exactly about its own policy gradient.
//
// Conventions shared by every oracle and by the Monte Carlo estimators (src/core/estimator.h):
//   offset c is added to every reward; gamma is the discount;
//   R   = sum_{k<T} gamma^k (r_k + c)                      full (discounted) return;
//   w_t = sum_{k>=t} gamma^k (r_k + c)                      reward-to-go, discounted from t = 0;
//   s_t = grad log pi(a_t | s_t),  S = sum_t s_t;
//   single-episode estimator  g = sum_t s_t (u_t - b_t),  u_t = R (full) or w_t (reward-to-go);
//   baselines: none b_t = 0; constant b_t = b; value b_t = gamma^t V_t(s_t);
//   optimal b_t = b* = E[S . Q] / E[|S|^2] with Q = sum_t s_t u_t (for full return that is
//   E[|S|^2 R] / E[|S|^2]), the constant that minimises the trace of the covariance.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>

#include "model/result.h"
#include "stats/decomposition.h"

namespace pgvar {

// A baseline with a closed-form single-episode covariance.
enum class ExactBaseline { kNone, kConstant, kValue, kOptimal };

struct EpisodeEstimator {
  bool reward_to_go = false;
  ExactBaseline baseline = ExactBaseline::kNone;
  double constant = 0.0;  // b, for kConstant
  double offset = 0.0;    // c
  bool operator==(const EpisodeEstimator&) const = default;
};

class ExactOracle {
 public:
  virtual ~ExactOracle() = default;

  // J(c) = E[R] at reward offset c.
  virtual double Objective(double offset) const = 0;
  // grad J(c).
  virtual Eigen::VectorXd Gradient(double offset) const = 0;
  // V_t(s) at offset c: E[sum_{k>=t} gamma^{k-t} (r_k + c) | s_t = s].
  virtual double StateValue(int t, int state, double offset) const = 0;
  // b* for the full return or reward-to-go estimator at offset c.
  // REQUIRES: HasOptimalBaseline().
  virtual double OptimalBaseline(bool reward_to_go, double offset) const = 0;
  // Whether OptimalBaseline can be computed (within the oracle's work limits), or the reason
  // not. The config asks, so that `optimal` past a limit is a config error, not a mid-sweep one.
  virtual Result<void> HasOptimalBaseline() const { return {}; }
  // The exact covariance of the single-episode estimator g (so a batch of N independent
  // episodes has covariance Cov / N), or the reason there is none (no closed form done).
  virtual Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const = 0;
  // The exact variance decomposition of g (decomposition.h): state, action, trajectory and
  // cross-time terms of tr Cov(g), or the reason there is none (none derived).
  virtual Result<VarianceDecomposition> EpisodeDecomposition(const EpisodeEstimator& /*e*/) const {
    return Missing("no closed form of the variance decomposition is derived for this env");
  }
};

}  // namespace pgvar
