// Where the variance of the score-function estimator comes from (the math, the
// estimators and their cost: src/stats/DECOMPOSITION_NOTES.md).
//
// With g = sum_t g_t, g_t = s_t (u_t - b_t(s_t)) (oracle.h), the law of total variance splits
// the trace of Cov(g) into
//   state      = sum_t tr Var_s( E[g_t | s_t] ),
//   action     = sum_t tr E_s Var_{a|s}( E[g_t | s_t, a_t] )   (all that any baseline can change),
//   trajectory = sum_t tr E_{s,a} Var( g_t | s_t, a_t )        (the noise no baseline touches),
//   cross_time = sum_{t != t'} tr Cov(g_t, g_t'),
// so that state + action + trajectory + cross_time = tr Cov(g). Everything here is of one
// episode; a batch of N independent episodes has each term divided by N.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

namespace pgvar {

// What "s_t" conditions on. kState: the env's state at t (and t). kHistory: the whole past up to
// s_t (the nested Monte Carlo branches from a visited state with its past fixed). The two differ
// only where past rewards enter g_t and are not a function of s_t (the full return on the chain
// and the lqr): there kHistory moves E_s[Var(Rb_t | s_t)] E|s_t|^2 from trajectory to action.
enum class Conditioning { kState, kHistory };

// The four terms of one episode's tr Cov(g), each with its standard error (0 when exact).
struct VarianceDecomposition {
  double state = 0, action = 0, trajectory = 0, cross_time = 0;
  double state_se = 0, action_se = 0, trajectory_se = 0, cross_time_se = 0;
  double sum_se = 0;   // of Sum(), the terms' correlation included
  std::string method;  // "exact" or "nested_mc"
  Conditioning conditioning = Conditioning::kState;
  // Nested Monte Carlo only: tr Cov(g) of the outer episodes (an independent estimate of the
  // total, which the four terms must match), its standard error, and the work done.
  double outer_total = 0, outer_total_se = 0;
  int64_t outer_episodes = 0;  // with branches
  int64_t total_episodes = 0;  // all outer episodes: cross_time and outer_total use them all
  int actions = 0, continuations = 0;
  double env_steps = 0;  // env steps of the outer episodes and every branch
  double seconds = 0;    // wall time of the computation (not part of any compared result)

  double Sum() const { return state + action + trajectory + cross_time; }
};

// How the sweep decomposes an env's cells ("decompose" in an env's config).
struct DecomposeSpec {
  bool on = false;
  // "exact" where the oracle has a closed form, else "nested_mc"; a config may ask for
  // "nested_mc" on an exact env to compare the two.
  bool force_nested = false;
  int64_t outer = 1000;   // outer episodes
  int actions = 4;        // M action draws per visited state, >= 2
  int continuations = 4;  // L continuations per (state, action), >= 2
  // Outer episodes without branches, for cross_time and the total (cheap: no branches), in all;
  // 0 means 10 x outer. Never fewer than `outer` (the branched ones are among them).
  int64_t total_episodes = 0;
  int64_t TotalEpisodes() const { return total_episodes > 0 ? total_episodes : 10 * outer; }
};

struct ValueTable;  // batch_sums.h

// One estimator for the nested Monte Carlo: its weighting, offset and a baseline b_t(s) that is
// `constant` (none: 0; constant: b; optimal: the oracle's b*) plus, with `value`, the env's value
// table gamma^t V_t(s) at this offset (env_model.h, ValueBaseline).
struct NestedVariant {
  bool reward_to_go = false;
  double offset = 0.0;
  double constant = 0.0;
  bool value = false;
};

inline const char* ConditioningName(Conditioning c) {
  return c == Conditioning::kState ? "state" : "history";
}

}  // namespace pgvar
