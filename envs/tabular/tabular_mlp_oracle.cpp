#include "envs/tabular/tabular_mlp_oracle.h"

#include <fmt/format.h>

#include <cmath>
#include <stdexcept>

namespace pgvar {

Result<void> TabularMlpOracle::FitsInMemory() const {
  const double p = static_cast<double>(m_.rows());
  if (3 * p * p > TabularOracle::kMaxMemory)
    return Missing(fmt::format(
        "the network's {} parameters make a {} x {} covariance, past the oracle's memory limit of "
        "{:.0e} doubles",
        m_.rows(), m_.rows(), m_.rows(), TabularOracle::kMaxMemory));
  return {};
}

Result<void> TabularMlpOracle::HasOptimalBaseline() const { return logits_.HasOptimalBaseline(); }

double TabularMlpOracle::OptimalBaseline(bool reward_to_go, double offset) const {
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (auto it = optimal_.find({reward_to_go, offset}); it != optimal_.end()) return it->second;
  }
  // Probes at 0 and +-s, s the logits' own b* (near the network's, so that the differences keep
  // their digits).
  double s = std::abs(logits_.OptimalBaseline(reward_to_go, offset));
  if (!(s > 0)) s = 1.0;
  auto cov = [&](double b) {
    Result<Eigen::MatrixXd> c = logits_.EpisodeCovariance({.reward_to_go = reward_to_go,
                                                           .baseline = ExactBaseline::kConstant,
                                                           .constant = b,
                                                           .offset = offset});
    if (!c) throw std::length_error("TabularMlpOracle::OptimalBaseline: " + c.error());
    return std::move(*c);
  };
  const Eigen::MatrixXd c0 = cov(0.0), cp = cov(s), cm = cov(-s);
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (metric_.size() == 0) metric_ = m_.transpose() * m_;
  }
  const double b_term = (metric_.array() * (cm - cp).array()).sum();             // 2 s tr(G B)
  const double d_term = (metric_.array() * (cp + cm - 2.0 * c0).array()).sum();  // 2 s^2 tr(G D)
  const double b = d_term > 0 ? s * b_term / (2.0 * d_term) : 0.0;
  std::lock_guard<std::mutex> lock(mu_);
  optimal_[{reward_to_go, offset}] = b;
  return b;
}

// The same estimator for the logits' oracle: b* is the network's, given as a constant.
EpisodeEstimator TabularMlpOracle::InLogits(const EpisodeEstimator& e) const {
  EpisodeEstimator out = e;
  if (e.baseline == ExactBaseline::kOptimal) {
    out.baseline = ExactBaseline::kConstant;
    out.constant = OptimalBaseline(e.reward_to_go, e.offset);
  }
  return out;
}

Result<Eigen::MatrixXd> TabularMlpOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  if (Result<void> ok = FitsInMemory(); !ok) return Missing(ok.error());
  const EpisodeEstimator in_logits = InLogits(e);
  Result<Eigen::MatrixXd> c = logits_.EpisodeCovariance(in_logits);
  if (!c) return c;
  Eigen::MatrixXd out = m_ * *c * m_.transpose();
  return Eigen::MatrixXd(0.5 * (out + out.transpose()));
}

Result<Eigen::VectorXd> TabularMlpOracle::EpisodeMean(const EpisodeEstimator& e) const {
  const EpisodeEstimator in_logits = InLogits(e);
  Result<Eigen::VectorXd> g = logits_.EpisodeMean(in_logits);
  if (!g) return g;
  return Eigen::VectorXd(m_ * *g);
}

}  // namespace pgvar
