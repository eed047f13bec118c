// The one instantiation of the tabular envs' group runners (see tabular_groups.h).
#include "envs/tabular/tabular_groups.h"

namespace pgvar {

template void BatchRollout<BanditEnv, TabularSoftmax>::Run(BanditEnv&, StreamKey, uint64_t, int,
                                                           RolloutScratch<int, int>&,
                                                           BatchSums&) const;
template GroupResult RunGroup<BanditEnv, TabularSoftmax>(const GroupPlan&, const TabularSoftmax&,
                                                         const std::function<BanditEnv()>&);
template void BatchRollout<ChainEnv, TabularSoftmax>::Run(ChainEnv&, StreamKey, uint64_t, int,
                                                          RolloutScratch<int, int>&,
                                                          BatchSums&) const;
template GroupResult RunGroup<ChainEnv, TabularSoftmax>(const GroupPlan&, const TabularSoftmax&,
                                                        const std::function<ChainEnv()>&);

}  // namespace pgvar
