// The best objectives on a finite MDP, at offset 0.
//
// J* of the best time-dependent policy: finite-horizon dynamic programming,
//   V_H = 0,  V_t(s) = max_a sum_branches p [r + gamma (1 - terminated) V_{t+1}(next)],
//   J* = sum_s initial(s) V_0(s).
// A stationary softmax (pgvar's policy) may not reach J*: near the time limit the best action can
// change. The best deterministic stationary policy is known by exhaustive search over the
// actions^states policies while that count is at most kMaxStationarySearch, each evaluated
// exactly by a forward pass. With a time limit a stochastic stationary policy can beat every
// deterministic one (H = 2, "go" pays 1 and leads to a state that costs 1 a step: going with
// probability 1/2 gives 1/4, both deterministic policies 0), so that is a lower bound on what a
// softmax can approach, and J* an upper one.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "envs/tabular/tabular_def.h"

namespace pgvar {

// The finite-horizon dynamic program: J* of the best time-dependent policy; with `first`, also
// its actions at t = 0.
inline double TimeDependentOptimum(const TabularDef& def, std::vector<int>* first = nullptr) {
  std::vector<double> next(def.states, 0.0), v(def.states);
  if (first) first->assign(def.states, 0);
  for (int t = def.horizon - 1; t >= 0; --t) {
    for (int s = 0; s < def.states; ++s) {
      double best = -INFINITY;
      for (int a = 0; a < def.actions; ++a) {
        double q = 0;
        for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
          const TabularBranch& b = def.branches[k];
          q += b.prob * (b.reward + (b.terminated ? 0.0 : def.discount * next[b.next]));
        }
        if (q > best) {
          best = q;
          if (first && t == 0) (*first)[s] = a;
        }
      }
      v[s] = best;
    }
    next.swap(v);
  }
  double j = 0;
  for (int s = 0; s < def.states; ++s) j += def.initial[s] * next[s];
  return j;
}

// J of the deterministic stationary policy `action` (one action per state).
inline double StationaryObjective(const TabularDef& def, const std::vector<int>& action) {
  std::vector<double> d(def.initial.data(), def.initial.data() + def.states), next(def.states);
  double j = 0, disc = 1;
  for (int t = 0; t < def.horizon; ++t, disc *= def.discount) {
    std::fill(next.begin(), next.end(), 0.0);
    for (int s = 0; s < def.states; ++s) {
      if (d[s] == 0) continue;
      const int a = action[s];
      for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
        const TabularBranch& b = def.branches[k];
        j += disc * d[s] * b.prob * b.reward;
        if (!b.terminated) next[b.next] += d[s] * b.prob;
      }
    }
    d.swap(next);
  }
  return j;
}

// A deterministic stationary policy found by coordinate ascent from the time-dependent optimum's
// first actions: change one state's action while J improves. Its J is a lower bound on the best
// stationary policy's (and the time-dependent J* an upper one): the bracket in which the best a
// stationary softmax can approach lies, where the search below cannot enumerate.
inline double StationaryLowerBound(const TabularDef& def) {
  std::vector<int> action;
  TimeDependentOptimum(def, &action);
  double j = StationaryObjective(def, action);
  for (bool improved = true; improved;) {
    improved = false;
    for (int s = 0; s < def.states; ++s)
      for (int a = 0; a < def.actions; ++a) {
        if (a == action[s]) continue;
        const int kept = action[s];
        action[s] = a;
        const double x = StationaryObjective(def, action);
        if (x > j + 1e-15 * std::abs(j)) {
          j = x, improved = true;
        } else {
          action[s] = kept;
        }
      }
  }
  return j;
}

inline constexpr double kMaxStationarySearch = 1 << 16;

// The best deterministic stationary policy's J, or nullopt past kMaxStationarySearch policies.
inline std::optional<double> StationaryOptimum(const TabularDef& def) {
  if (std::pow(static_cast<double>(def.actions), def.states) > kMaxStationarySearch)
    return std::nullopt;
  std::vector<int> action(def.states, 0);
  double best = -INFINITY;
  while (true) {
    best = std::max(best, StationaryObjective(def, action));
    int s = 0;  // the next policy, counting in base `actions`
    while (s < def.states && ++action[s] == def.actions) action[s++] = 0;
    if (s == def.states) return best;
  }
}

}  // namespace pgvar
