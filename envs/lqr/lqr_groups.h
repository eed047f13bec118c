// The group runners of the lqr env (lqr_env.h), instantiated once, in envs/lqr/lqr_groups.cpp, for
// the sweep (envs/lqr/lqr_model.cpp) and the benchmarks (bench/lqr_bench.cpp) alike, so that both
// run the same machine code (see tabular_groups.h for why that matters).
//
// Two shapes: the double integrator's 2 states x 1 action at fixed size (Eigen's fixed-size
// products, and the dense fitted value: DenseValueFeatures of a fixed-size vector), and any
// other n x m up to kLqrMaxDim at run-time size (no dense fit: its features need a fixed count).
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "envs/lqr/lqr_env.h"

namespace pgvar {

using Lqr21Env = LqrEnv<2, 1>;
using Lqr21Policy = LqrPolicy<2, 1>;
using LqrAnyEnv = LqrEnv<Eigen::Dynamic, Eigen::Dynamic>;
using LqrAnyPolicy = LqrPolicy<Eigen::Dynamic, Eigen::Dynamic>;

static_assert(Environment<Lqr21Env> && Environment<LqrAnyEnv>);
static_assert(Policy<Lqr21Policy, Lqr21Env::Observation, Lqr21Env::Action>);
static_assert(Policy<LqrAnyPolicy, LqrAnyEnv::Observation, LqrAnyEnv::Action>);

#define PGVAR_LQR_GROUPS(PREFIX, E, P)                                                             \
  PREFIX template void BatchRollout<E, P>::Run(                                                    \
      E&, StreamKey, uint64_t, int, RolloutScratch<E::Observation, E::Action>&, BatchSums&) const; \
  PREFIX template GroupResult RunGroup<E, P>(const GroupPlan&, const P&, const std::function<E()>&);

PGVAR_LQR_GROUPS(extern, Lqr21Env, Lqr21Policy)
PGVAR_LQR_GROUPS(extern, LqrAnyEnv, LqrAnyPolicy)

}  // namespace pgvar
