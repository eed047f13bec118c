// The chain as a finite MDP table (envs/tabular/tabular_def.h): for every (state, chosen action)
// two branches, the action applied as chosen (probability 1 - slip) and flipped (slip), each
// leading where ChainApply says. Never terminal; starts in state 0. The chain's exact oracle is
// the tabular one on this table (chain_oracle.h).
#pragma once

#include <vector>

#include "envs/chain/chain.h"
#include "envs/tabular/tabular_def.h"

namespace pgvar {

inline TabularDef ChainTable(const ChainDef& def) {
  ValidateChainDef(def);
  TabularDef t;
  t.states = def.states;
  t.actions = kChainActions;
  std::vector<std::vector<TabularBranch>> lists;
  for (int s = 0; s < def.states; ++s)
    for (int a = 0; a < kChainActions; ++a) {
      const ChainMove kept = ChainApply(def, s, a), flipped = ChainApply(def, s, 1 - a);
      lists.push_back({{1.0 - def.slip, kept.next, kept.reward, false},
                       {def.slip, flipped.next, flipped.reward, false}});
    }
  SetBranches(t, lists);
  t.initial = Eigen::VectorXd::Zero(def.states);
  t.initial[0] = 1.0;
  t.horizon = def.horizon;
  t.discount = def.discount;
  t.logits = ChainLogits(def);
  return t;
}

}  // namespace pgvar
