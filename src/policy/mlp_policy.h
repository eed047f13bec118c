// Policies whose logits (softmax head) or mean (Gaussian head) an MLP computes (mlp.h) from an
// observation. Both model pgvar::Policy and add MultiScore (concepts.h): the rollout asks for
// the score of one step under several weights at once, one backward pass for all of them.
//
// The policy is shared, const, by every thread of a sweep, so the forward pass's activations live
// in a per-thread scratch (ThreadMlpScratch), made once per network and thread. The rollout calls
// Sample(o) and then AddScores(o, a, ...) on the same observation: the scratch remembers the input
// of its last forward pass and the second call reuses it. A step costs one forward and one
// backward pass, and no call allocates once the scratch is made.
#pragma once

#include <Eigen/Core>
#include <array>
#include <atomic>
#include <cmath>
#include <cstring>
#include <memory>
#include <numbers>
#include <stdexcept>

#include "core/rng.h"
#include "policy/mlp.h"

namespace pgvar {

// What a network needs from an observation: its input vector. An observation type specialises
// it (the cart-pole's std::array here).
template <class Obs>
struct MlpInputOf;

template <class T, size_t N>
struct MlpInputOf<std::array<T, N>> {
  static constexpr int kSize = static_cast<int>(N);
  static void Fill(const std::array<T, N>& o, Eigen::VectorXd& in) {
    for (size_t k = 0; k < N; ++k) in[static_cast<Eigen::Index>(k)] = o[k];
  }
};

namespace detail {

inline uint64_t NextMlpPolicyId() {
  static std::atomic<uint64_t> next{1};
  return next.fetch_add(1, std::memory_order_relaxed);
}

// One thread's forward pass of one policy's network.
struct MlpScratch {
  uint64_t owner = 0;  // the policy whose workspace this is; 0 none
  bool forward_valid = false;
  Mlp::Workspace ws;
  Eigen::VectorXd candidate;  // the next input, compared with the cached one
  Eigen::VectorXd head;       // softmax: the probabilities; Gaussian: (a - mu) / sigma
};

inline MlpScratch& ThreadMlpScratch() {
  thread_local MlpScratch scratch;
  return scratch;
}

}  // namespace detail

// The base of both heads: the network, its id, and the cached forward pass.
template <class Obs>
class MlpPolicyBase {
 public:
  explicit MlpPolicyBase(std::shared_ptr<const Mlp> net)
      : net_(std::move(net)), id_(detail::NextMlpPolicyId()) {}
  const Mlp& Net() const { return *net_; }

 protected:
  // The scratch holding the forward pass at `o`, run only if the last one was at another input.
  detail::MlpScratch& ForwardAt(const Obs& o) const {
    detail::MlpScratch& s = detail::ThreadMlpScratch();
    if (s.owner != id_) {
      if (net_->Shape().inputs != MlpInputOf<Obs>::kSize)
        throw std::invalid_argument("MlpPolicy: the network's inputs are not the observation's");
      s.ws = net_->MakeWorkspace();
      s.candidate.setZero(net_->Shape().inputs);
      s.head.setZero(net_->Shape().outputs);
      s.owner = id_;
      s.forward_valid = false;
    }
    MlpInputOf<Obs>::Fill(o, s.candidate);
    if (!s.forward_valid || s.candidate != s.ws.Input()) {
      s.ws.Input().swap(s.candidate);
      net_->Forward(s.ws);
      s.forward_valid = true;
    }
    return s;
  }

  std::shared_ptr<const Mlp> net_;
  uint64_t id_;
};

// pi(a | o) = softmax(z(o))_a over `outputs` actions. Parameters: the network's.
template <class Obs>
class MlpSoftmaxPolicy : public MlpPolicyBase<Obs> {
  using Base = MlpPolicyBase<Obs>;

 public:
  using Observation = Obs;
  using Action = int;
  using Base::Base;

  int NumParams() const { return this->net_->NumParams(); }
  int Actions() const { return this->net_->Shape().outputs; }

  // a = the first action whose cumulative probability reaches u, u uniform in (0, 1]: with two
  // actions a = 1 iff u > pi(0), as the linear softmax draws it.
  Action Sample(const Obs& o, Stream& rng) const {
    const detail::MlpScratch& s = Probabilities(o);
    const double u = rng.Uniform();
    const int last = Actions() - 1;
    double cumulative = s.head[0];
    int a = 0;
    while (a < last && u > cumulative) cumulative += s.head[++a];
    return a;
  }

  // log pi(a | o) = z_a - logsumexp(z), stable for any logits.
  double LogProb(const Obs& o, Action a) const {
    const Eigen::VectorXd& z = this->ForwardAt(o).ws.Output();
    const double m = z.maxCoeff();
    return z[a] - m - std::log((z.array() - m).exp().sum());
  }
  double Prob(const Obs& o, Action a) const { return Probabilities(o).head[a]; }

  // outs[k] += weights[k] * grad log pi(a | o) for k < count; d log pi / dz = e_a - pi.
  void AddScores(const Obs& o, Action a, const double* weights, Eigen::VectorXd* const* outs,
                 int count) const {
    detail::MlpScratch& s = Probabilities(o);
    Eigen::VectorXd& dz = s.ws.delta.back();
    dz = -s.head;
    dz[a] += 1.0;
    this->net_->Backward(s.ws, weights, outs, count);
  }
  void AddScore(const Obs& o, Action a, double weight, Eigen::VectorXd& out) const {
    Eigen::VectorXd* outs[1] = {&out};
    AddScores(o, a, &weight, outs, 1);
  }

 private:
  detail::MlpScratch& Probabilities(const Obs& o) const {
    detail::MlpScratch& s = this->ForwardAt(o);
    const Eigen::VectorXd& z = s.ws.Output();
    const double m = z.maxCoeff();
    s.head = (z.array() - m).exp();
    s.head /= s.head.sum();
    return s;
  }
};

// a ~ N(z(o), diag(exp(log_std))^2), one action dimension per output; the parameters are the
// network's followed by log_std. The action type is double for one dimension.
template <class Obs>
class MlpGaussianPolicy : public MlpPolicyBase<Obs> {
  using Base = MlpPolicyBase<Obs>;

 public:
  using Observation = Obs;
  using Action = double;

  // REQUIRES: the network has one output, log_std.size() == 1.
  MlpGaussianPolicy(std::shared_ptr<const Mlp> net, const Eigen::VectorXd& log_std)
      : Base(std::move(net)),
        log_std_(LogStd1(log_std)),
        std_(std::exp(log_std_)),
        inv_std_(std::exp(-log_std_)) {
    if (this->net_->Shape().outputs != 1)
      throw std::invalid_argument("MlpGaussianPolicy: one action dimension");
  }

  int NumParams() const { return this->net_->NumParams() + 1; }
  double Mean(const Obs& o) const { return this->ForwardAt(o).ws.Output()[0]; }
  double LogStd() const { return log_std_; }

  Action Sample(const Obs& o, Stream& rng) const { return Mean(o) + std_ * rng.Normal(); }

  double LogProb(const Obs& o, Action a) const {
    const double z = (a - Mean(o)) * inv_std_;
    return -0.5 * z * z - log_std_ - 0.5 * std::log(2.0 * std::numbers::pi);
  }

  // d log pi / d mu = (a - mu) / sigma^2 into the network; d / d log_std = z^2 - 1.
  void AddScores(const Obs& o, Action a, const double* weights, Eigen::VectorXd* const* outs,
                 int count) const {
    detail::MlpScratch& s = this->ForwardAt(o);
    const double z = (a - s.ws.Output()[0]) * inv_std_;
    s.ws.delta.back()[0] = z * inv_std_;
    this->net_->Backward(s.ws, weights, outs, count);
    const int last = this->net_->NumParams();
    for (int k = 0; k < count; ++k) (*outs[k])[last] += weights[k] * (z * z - 1.0);
  }
  void AddScore(const Obs& o, Action a, double weight, Eigen::VectorXd& out) const {
    Eigen::VectorXd* outs[1] = {&out};
    AddScores(o, a, &weight, outs, 1);
  }

 private:
  static double LogStd1(const Eigen::VectorXd& log_std) {
    if (log_std.size() != 1) throw std::invalid_argument("MlpGaussianPolicy: one log_std");
    return log_std[0];
  }

  double log_std_, std_, inv_std_;
};

}  // namespace pgvar
