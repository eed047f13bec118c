// The group runners of the tabular envs (bandit, chain), instantiated once, in
// envs/tabular/tabular_groups.cpp, for the sweep (envs/*_model.cpp, bandit.cpp) and the benchmarks
// alike.
//
// Why: RunGroup and BatchRollout are templates, and each translation unit that used them made
// its own copy, compiled with its own inlining choices; the linker kept one copy per binary. The
// sweep's copy (bandit.cpp) and the benchmark's (bench/bandit_bench.cpp) differed, and the sweep
// ran the bandit at half the benchmark's speed on the same work. With these declarations there
// is one copy, so `pgvar sweep` runs exactly what `pgvar_bench` measures.
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/bandit/bandit.h"
#include "envs/chain/chain.h"

namespace pgvar {

extern template void BatchRollout<BanditEnv, TabularSoftmax>::Run(BanditEnv&, StreamKey, uint64_t,
                                                                  int, RolloutScratch<int, int>&,
                                                                  BatchSums&) const;
extern template GroupResult RunGroup<BanditEnv, TabularSoftmax>(const GroupPlan&,
                                                                const TabularSoftmax&,
                                                                const std::function<BanditEnv()>&);
extern template void BatchRollout<ChainEnv, TabularSoftmax>::Run(ChainEnv&, StreamKey, uint64_t,
                                                                 int, RolloutScratch<int, int>&,
                                                                 BatchSums&) const;
extern template GroupResult RunGroup<ChainEnv, TabularSoftmax>(const GroupPlan&,
                                                               const TabularSoftmax&,
                                                               const std::function<ChainEnv()>&);

}  // namespace pgvar
