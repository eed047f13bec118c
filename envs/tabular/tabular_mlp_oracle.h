// The exact oracle of a finite MDP under a network policy over one-hot states
// (policy/one_hot_mlp.h), from the tabular oracle of the same action probabilities.
//
// The network's score at (s, a) is M_s^T (e_a - pi(.|s)), M_s the Jacobian of the logits z(s), so
// every estimator g = sum_t s_t w_t in the network's parameters is M g_logits, g_logits the same
// estimator in the logits' coordinates on the same episode: E[g] = M E[g_logits] and
// Cov(g) = M Cov(g_logits) M^T, exactly. J, V and Q do not depend on the parametrisation. What
// does is every quantity that takes a norm in parameter space: b* = argmin tr Cov is computed in
// the network's metric G = M^T M (from three constant-baseline covariances, Cov(b) being
// quadratic in b), and the variance decomposition, whose terms are traces in the logits'
// coordinates, is not carried over (EpisodeDecomposition says so).
#pragma once

#include <Eigen/Core>
#include <map>
#include <mutex>
#include <utility>

#include "envs/tabular/tabular_oracle.h"

namespace pgvar {

class TabularMlpOracle : public ExactOracle {
 public:
  // `logits` is the tabular oracle of the network's action probabilities (its def's logits the
  // network's z(s)); `jacobian` is M, params x states * actions.
  TabularMlpOracle(const TabularOracle& logits, Eigen::MatrixXd jacobian)
      : logits_(logits), m_(std::move(jacobian)) {}

  double Objective(double offset) const override { return logits_.Objective(offset); }
  Eigen::VectorXd Gradient(double offset) const override { return m_ * logits_.Gradient(offset); }
  double StateValue(int t, int state, double offset) const override {
    return logits_.StateValue(t, state, offset);
  }
  Result<void> HasOptimalBaseline() const override;
  // b* in the network's metric: tr(G B) / (2 tr(G D)) for Cov(b) = A - b B + b^2 D.
  double OptimalBaseline(bool reward_to_go, double offset) const override;
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator& e) const override;
  Result<VarianceDecomposition> EpisodeDecomposition(const EpisodeEstimator&) const override {
    return Missing(
        "the exact decomposition is derived in the logits' coordinates (traces there); for a "
        "network policy it is not carried over to the network's parameters");
  }
  Result<Eigen::VectorXd> EpisodeMean(const EpisodeEstimator& e) const;
  const Eigen::MatrixXd& Jacobian() const { return m_; }

 private:
  Result<void> FitsInMemory() const;
  EpisodeEstimator InLogits(const EpisodeEstimator& e) const;

  const TabularOracle& logits_;
  Eigen::MatrixXd m_;               // params x states * actions
  mutable Eigen::MatrixXd metric_;  // G = M^T M, made by the first OptimalBaseline
  mutable std::mutex mu_;
  mutable std::map<std::pair<bool, double>, double> optimal_;
};

}  // namespace pgvar
