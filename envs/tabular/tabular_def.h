// A finite MDP as a table: for every (state, action) a list of branches (probability, next state,
// reward, terminated), as Gymnasium's toy-text envs expose it in `env.unwrapped.P[s][a]`.
//
// An episode starts in a state drawn from `initial` and runs until a branch with `terminated`
// true is taken (that step still pays its reward) or `horizon` steps have been taken (the time
// limit truncates it). The policy is a tabular softmax over `logits` (states x actions); its
// parameters are the logits row by row. Reward offsets are not applied here: the estimator layer
// adds c to the reward of every step taken, so with early termination J_c = J + c E[sum_t gamma^t].
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

namespace pgvar {

struct TabularBranch {
  double prob = 0;
  int next = 0;
  double reward = 0;
  bool terminated = false;
  bool operator==(const TabularBranch&) const = default;
};

struct TabularDef {
  int states = 0;
  int actions = 0;
  // Branches of (s, a) are branches[first[s * actions + a] .. first[s * actions + a + 1]).
  std::vector<int> first;
  std::vector<TabularBranch> branches;
  Eigen::VectorXd initial;  // P(s_0 = s), sums to 1
  int horizon = 100;        // the time limit
  double discount = 1.0;
  Eigen::MatrixXd logits{};  // states x actions; empty means all zero

  int Index(int s, int a) const { return s * actions + a; }
  int BranchBegin(int s, int a) const { return first[Index(s, a)]; }
  int BranchEnd(int s, int a) const { return first[Index(s, a) + 1]; }
};

// Builds the offsets from per-(s, a) lists: lists[s * actions + a] are the branches of (s, a).
inline void SetBranches(TabularDef& def, const std::vector<std::vector<TabularBranch>>& lists) {
  def.first.assign(1, 0);
  def.branches.clear();
  for (const auto& list : lists) {
    def.branches.insert(def.branches.end(), list.begin(), list.end());
    def.first.push_back(static_cast<int>(def.branches.size()));
  }
}

// The logits table the policy uses: def.logits, or states x actions zeros when it is empty.
inline Eigen::MatrixXd TabularLogits(const TabularDef& def) {
  if (def.logits.size() == 0) return Eigen::MatrixXd::Zero(def.states, def.actions);
  return def.logits;
}

}  // namespace pgvar
