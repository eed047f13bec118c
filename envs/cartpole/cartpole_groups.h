// The group runners of the cart-pole envs (Box2D and analytic physics, discrete and continuous
// actions, with their linear policies), instantiated once, in envs/cartpole/cartpole_groups.cpp,
// for the sweep (envs/cartpole/cartpole_model.cpp) and the benchmarks (bench/cartpole_bench.cpp)
// alike.
//
// Why: as with the tabular envs (tabular_groups.h), each translation unit that used RunGroup
// and BatchRollout::Run made its own copy with its own inlining, and the linker kept the
// benchmark's copy in pgvar_bench and cartpole_model.cpp's in pgvar (`nm -C -S` showed
// RunGroup<Cartpole, LinearSoftmaxPolicy> at 0x1529 bytes in one and 0xd7f in the other): the
// benchmark did not time the code `pgvar sweep` runs. With these declarations there is one copy.
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/linear_policy.h"

namespace pgvar {

// E x P of the four (env, policy) pairs that CartpoleModel runs.
#define PGVAR_CARTPOLE_GROUPS(PREFIX, E, P)                                                        \
  PREFIX template void BatchRollout<E, P>::Run(                                                    \
      E&, StreamKey, uint64_t, int, RolloutScratch<E::Observation, E::Action>&, BatchSums&) const; \
  PREFIX template GroupResult RunGroup<E, P>(const GroupPlan&, const P&, const std::function<E()>&);

PGVAR_CARTPOLE_GROUPS(extern, Cartpole, LinearSoftmaxPolicy)
PGVAR_CARTPOLE_GROUPS(extern, CartpoleContinuous, GaussianLinearPolicy)
PGVAR_CARTPOLE_GROUPS(extern, CartpoleAnalytic, LinearSoftmaxPolicy)
PGVAR_CARTPOLE_GROUPS(extern, CartpoleAnalyticContinuous, GaussianLinearPolicy)

}  // namespace pgvar
