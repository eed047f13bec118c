// The NChain environment of Strens (2000), episodic with a fixed horizon.
//
// States 0..n-1, every episode starts in state 0. Actions: 0 = back, 1 = forward. With
// probability `slip` the chosen action is flipped before it takes effect. The applied action:
//   forward from s < n-1  -> s + 1, reward step_reward;
//   forward from n-1      -> stays at n-1, reward large;
//   back (from any s)     -> 0, reward small.
// Episodes never terminate early; the rollout truncates them at MaxSteps() = horizon. Reward
// offsets are not applied here (the estimator layer adds c to every reward).
//
// The policy for this environment is TabularSoftmax(ChainLogits(def)) with observation = state
// (not time-dependent); its parameter vector is the n x 2 logits table flattened row by row.
#pragma once

#include <Eigen/Core>
#include <bit>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <string>

#include "core/concepts.h"
#include "core/rng.h"

namespace pgvar {

inline constexpr int kChainBack = 0;
inline constexpr int kChainForward = 1;
inline constexpr int kChainActions = 2;

struct ChainDef {
  int states = 5;
  double slip = 0.2;         // probability that the chosen action is flipped
  double step_reward = 0.0;  // forward from s < n-1
  double large = 10.0;       // forward from n-1
  double small = 2.0;        // back
  int horizon = 20;
  double discount = 1.0;
  Eigen::MatrixXd logits{};  // states x 2; empty means all zero
};

// Throws std::invalid_argument naming the first bad field of `def`.
inline void ValidateChainDef(const ChainDef& def) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("chain: " + what); };
  if (def.states < 2) bad("states must be >= 2, got " + std::to_string(def.states));
  if (!(def.slip >= 0.0 && def.slip <= 1.0))
    bad("slip must be in [0, 1], got " + std::to_string(def.slip));
  if (!std::isfinite(def.step_reward)) bad("step_reward must be finite");
  if (!std::isfinite(def.large)) bad("large must be finite");
  if (!std::isfinite(def.small)) bad("small must be finite");
  if (def.horizon < 1) bad("horizon must be >= 1, got " + std::to_string(def.horizon));
  if (!(def.discount > 0.0 && def.discount <= 1.0))
    bad("discount must be in (0, 1], got " + std::to_string(def.discount));
  if (def.logits.size() != 0) {
    if (def.logits.rows() != def.states || def.logits.cols() != kChainActions)
      bad("logits must be states x 2 (" + std::to_string(def.states) + " x 2), got " +
          std::to_string(def.logits.rows()) + " x " + std::to_string(def.logits.cols()));
    if (!def.logits.allFinite()) bad("logits must be finite");
  }
}

// The logits table the policy uses: def.logits, or states x 2 zeros when it is empty.
inline Eigen::MatrixXd ChainLogits(const ChainDef& def) {
  if (def.logits.size() == 0) return Eigen::MatrixXd::Zero(def.states, kChainActions);
  return def.logits;
}

// Where an applied action leads and what it pays.
struct ChainMove {
  int next;
  double reward;
};

// The deterministic effect of the applied (post-slip) action in state s. Selects, not branches:
// the applied action is random, so a branch on it was mispredicted about every other step. The
// selects on `forward` are masks on the bits: written as ?:, GCC made them a branch again once
// the step was inlined into the rollout (30% of BM_ChainRollout's samples sat behind it, perf).
inline ChainMove ChainApply(const ChainDef& def, int s, int applied) {
  const bool forward = applied != kChainBack;
  const bool at_end = s == def.states - 1;
  const int forward_next = at_end ? s : s + 1;
  const double forward_reward = at_end ? def.large : def.step_reward;
  const uint64_t keep = uint64_t{0} - static_cast<uint64_t>(forward);  // all ones iff forward
  const uint64_t reward_bits = (std::bit_cast<uint64_t>(forward_reward) & keep) |
                               (std::bit_cast<uint64_t>(def.small) & ~keep);
  return {forward_next & static_cast<int>(keep), std::bit_cast<double>(reward_bits)};
}

class ChainEnv {
 public:
  using Observation = int;
  using Action = int;

  // Validates `def` (ValidateChainDef).
  explicit ChainEnv(const ChainDef& def) : def_(def) {
    ValidateChainDef(def_);
    def_.logits.resize(0, 0);  // the environment does not need the policy's table
  }

  // Starts an episode in state 0; draws nothing from `rng`.
  int Reset(Stream& /*rng*/) {
    state_ = 0;
    return state_;
  }

  // REQUIRES: a is kChainBack or kChainForward. Draws exactly one rng.Uniform() u in (0, 1]
  // and flips the action iff u <= slip, so the flip probability is slip (exactly 0 for
  // slip = 0 and exactly 1 for slip = 1, since u is never 0). Never terminal.
  StepResult<int> Step(int a, Stream& rng) {
    const double u = rng.Uniform();
    const int applied = a ^ static_cast<int>(u <= def_.slip);  // flipped with probability slip
    const ChainMove m = ChainApply(def_, state_, applied);
    state_ = m.next;
    return {state_, m.reward, false};
  }

  int MaxSteps() const { return def_.horizon; }
  double Discount() const { return def_.discount; }
  int State() const { return state_; }
  // Snapshot and restore (src/stats/nested_mc.h): the state is the current chain state.
  using Saved = int;
  Saved Snapshot() const { return state_; }
  void Restore(Saved s) { state_ = s; }
  const ChainDef& Def() const { return def_; }  // without logits

 private:
  ChainDef def_;
  int state_ = 0;
};

static_assert(Environment<ChainEnv>);

}  // namespace pgvar
