// The two concepts the hot loop is written against. Rollouts are templates over them, so
// the compiler can inline an environment's step and a policy's score: no virtual call per step.
#pragma once

#include <Eigen/Core>
#include <concepts>

#include "core/rng.h"

namespace pgvar {

// What one environment step returns. `terminal` ends the episode early (the step that
// terminates still pays its reward); truncation at MaxSteps() is the rollout's job.
template <class Obs>
struct StepResult {
  Obs obs;
  double reward;
  bool terminal;
};

// An episodic environment. It owns its state; Reset() starts an episode and draws whatever
// it needs from `rng`, the stream of that episode. An instance is used by one thread at a time.
template <class E>
concept Environment = requires(E& env, const E& cenv, Stream& rng, typename E::Action a) {
  typename E::Observation;
  typename E::Action;
  { env.Reset(rng) } -> std::same_as<typename E::Observation>;
  { env.Step(a, rng) } -> std::same_as<StepResult<typename E::Observation>>;
  { cenv.MaxSteps() } -> std::convertible_to<int>;
  { cenv.Discount() } -> std::convertible_to<double>;
};

// A differentiable stochastic policy over an environment's observations and actions.
// AddScore adds weight * grad_theta log pi(a | obs) to `out` (size NumParams()).
template <class P, class Obs, class Action>
concept Policy = requires(const P& p, const Obs& o, Action a, Stream& rng, double w,
                          Eigen::VectorXd& out) {
  { p.NumParams() } -> std::convertible_to<int>;
  { p.Sample(o, rng) } -> std::same_as<Action>;
  p.AddScore(o, a, w, out);
};

// A policy whose score is fixed per (state, action) cell of a table of TableSize() cells: a
// tabular softmax (grad log pi(a|s) = e_{s,a} - pi(.|s) placed in row s), or a network over
// one-hot states (policy/one_hot_mlp.h). Rollouts exploit it: they add weights into Index(s, a)
// and turn the table into a gradient once per batch (ScatterToGradient), which makes a step cost
// O(1) instead of O(actions) or O(params). AddLogitGradient maps a gradient with respect to the
// logits table (the all-action estimator's) into the parameters.
template <class P, class Obs, class Action>
concept TabularScore = Policy<P, Obs, Action> &&
    requires(const P& p, const Obs& o, Action a, const Eigen::VectorXd& w, Eigen::VectorXd& g) {
  { p.Index(o, a) } -> std::convertible_to<int>;
  { p.TableSize() } -> std::convertible_to<int>;
  p.ScatterToGradient(w, g);
  p.AddLogitGradient(w, g);
};

// A policy that adds the score of one step under several weights for the cost of one (a
// network's forward and backward pass): outs[k] += weights[k] * grad log pi(a | o), k < count.
template <class P, class Obs, class Action>
concept MultiScore = Policy<P, Obs, Action> &&
    requires(const P& p, const Obs& o, Action a, const double* w, Eigen::VectorXd* const* outs,
             int count) {
  p.AddScores(o, a, w, outs, count);
};

}  // namespace pgvar
