// Linear policies over the cart-pole observation, with features phi = [x, x_dot, theta,
// theta_dot, 1]. Both model pgvar::Policy; no call allocates (fixed-size Eigen types only).
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cassert>
#include <cmath>
#include <numbers>
#include <stdexcept>

#include "core/concepts.h"
#include "core/rng.h"
#include "envs/cartpole/cartpole_task.h"

namespace pgvar {

inline constexpr int kCartpoleFeatures = 5;
using CartpoleFeatures = Eigen::Matrix<double, kCartpoleFeatures, 1>;

inline CartpoleFeatures Features(const CartpoleObs& o) {
  CartpoleFeatures phi;
  phi << o[0], o[1], o[2], o[3], 1.0;
  return phi;
}

// Two actions (0 = left, 1 = right), logits z = W phi. The parameter vector is W flattened row
// by row: parameter 5 a + j is W(a, j). With d = z_1 - z_0, pi(1) = sigmoid(d), and
// grad_W log pi(a) = (e_a - pi) phi^T, i.e. row 1 gets (a - pi(1)) phi and row 0 the negative.
class LinearSoftmaxPolicy {
 public:
  using Observation = CartpoleObs;
  using Action = int;
  using Weights = Eigen::Matrix<double, 2, kCartpoleFeatures, Eigen::RowMajor>;
  static constexpr int kNumParams = 2 * kCartpoleFeatures;

  // W = 0: the uniform random policy.
  LinearSoftmaxPolicy() : w_(Weights::Zero()) {}
  explicit LinearSoftmaxPolicy(const Weights& w) : w_(w) {}
  // REQUIRES: params.size() == 10.
  explicit LinearSoftmaxPolicy(const Eigen::VectorXd& params) { SetParams(params); }

  int NumParams() const { return kNumParams; }
  const Weights& W() const { return w_; }
  Eigen::VectorXd Params() const {
    return Eigen::Map<const Eigen::VectorXd>(w_.data(), kNumParams);
  }
  void SetParams(const Eigen::VectorXd& params) {
    if (params.size() != kNumParams) throw std::invalid_argument("LinearSoftmaxPolicy: 10 params");
    w_ = Eigen::Map<const Weights>(params.data());
  }

  // z_1 - z_0.
  double LogitGap(const Observation& o) const {
    return (w_.row(1) - w_.row(0)).dot(Features(o).transpose());
  }

  // pi(1 | o), accurate in both tails.
  double ProbRight(const Observation& o) const { return Sigmoid(LogitGap(o)); }

  // log pi(a | o) = -softplus(-d) for a = 1 and -softplus(d) for a = 0: finite for any logits.
  double LogProb(const Observation& o, Action a) const {
    const double d = LogitGap(o);
    return -Softplus(a == 1 ? -d : d);
  }

  // a = 1 iff u > pi(0), u uniform in (0, 1]: P(a = 1) = 1 - pi(0) = pi(1).
  Action Sample(const Observation& o, Stream& rng) const {
    const double p_left = Sigmoid(-LogitGap(o));
    return rng.Uniform() > p_left ? 1 : 0;
  }

  // out += weight * grad log pi(a | o).
  void AddScore(const Observation& o, Action a, double weight, Eigen::VectorXd& out) const {
    assert(out.size() == kNumParams);
    const CartpoleFeatures phi = Features(o);
    const double d = (w_.row(1) - w_.row(0)).dot(phi.transpose());
    // a - pi(1): pi(0) = sigmoid(-d) for a = 1, -pi(1) = -sigmoid(d) for a = 0.
    const double c = weight * (a == 1 ? Sigmoid(-d) : -Sigmoid(d));
    out.segment<kCartpoleFeatures>(0) -= c * phi;
    out.segment<kCartpoleFeatures>(kCartpoleFeatures) += c * phi;
  }

  static double Sigmoid(double d) {
    if (d >= 0.0) return 1.0 / (1.0 + std::exp(-d));
    const double e = std::exp(d);
    return e / (1.0 + e);
  }
  // log(1 + e^x), no overflow.
  static double Softplus(double x) { return std::max(x, 0.0) + std::log1p(std::exp(-std::abs(x))); }

 private:
  Weights w_;
};

// a ~ N(w . phi, exp(log_std)^2), the force in N (the env clips it; the score is of the
// unclipped sample). Parameter vector [w (5), log_std].
class GaussianLinearPolicy {
 public:
  using Observation = CartpoleObs;
  using Action = double;
  static constexpr int kNumParams = kCartpoleFeatures + 1;

  // w = 0, log_std = 0.
  GaussianLinearPolicy() { SetParams(Eigen::VectorXd::Zero(kNumParams)); }
  GaussianLinearPolicy(const CartpoleFeatures& w, double log_std) { Set(w, log_std); }
  // REQUIRES: params.size() == 6.
  explicit GaussianLinearPolicy(const Eigen::VectorXd& params) { SetParams(params); }

  int NumParams() const { return kNumParams; }
  const CartpoleFeatures& w() const { return w_; }
  double LogStd() const { return log_std_; }
  double Std() const { return std_; }
  Eigen::VectorXd Params() const {
    Eigen::VectorXd p(kNumParams);
    p << w_, log_std_;
    return p;
  }
  void SetParams(const Eigen::VectorXd& params) {
    if (params.size() != kNumParams) throw std::invalid_argument("GaussianLinearPolicy: 6 params");
    Set(params.head<kCartpoleFeatures>(), params[kCartpoleFeatures]);
  }

  double Mean(const Observation& o) const { return w_.dot(Features(o)); }

  Action Sample(const Observation& o, Stream& rng) const { return Mean(o) + std_ * rng.Normal(); }

  double LogProb(const Observation& o, Action a) const {
    const double z = (a - Mean(o)) * inv_std_;
    return -0.5 * z * z - log_std_ - 0.5 * std::log(2.0 * std::numbers::pi);
  }

  // d/dw = (a - mu) / sigma^2 phi; d/dlog_std = z^2 - 1.
  void AddScore(const Observation& o, Action a, double weight, Eigen::VectorXd& out) const {
    assert(out.size() == kNumParams);
    const CartpoleFeatures phi = Features(o);
    const double z = (a - w_.dot(phi)) * inv_std_;
    out.head<kCartpoleFeatures>() += (weight * z * inv_std_) * phi;
    out[kCartpoleFeatures] += weight * (z * z - 1.0);
  }

 private:
  void Set(const CartpoleFeatures& w, double log_std) {
    w_ = w;
    log_std_ = log_std;
    std_ = std::exp(log_std);
    inv_std_ = std::exp(-log_std);
  }

  CartpoleFeatures w_;
  double log_std_ = 0.0;
  double std_ = 1.0;
  double inv_std_ = 1.0;
};

static_assert(Policy<LinearSoftmaxPolicy, CartpoleObs, int>);
static_assert(Policy<GaussianLinearPolicy, CartpoleObs, double>);

}  // namespace pgvar
