// The group runners of the lqr env (lqr_env.h), instantiated once, in envs/lqr/lqr_groups.cpp, for
// the sweep (lqr_model.cpp) and the benchmarks (lqr_bench.cpp) alike, so that both run the same
// machine code (PGVAR_GROUP_INSTANCES, core/group.h, says why that matters).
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

PGVAR_GROUP_INSTANCES(extern, Lqr21Env, Lqr21Policy)
PGVAR_GROUP_INSTANCES(extern, LqrAnyEnv, LqrAnyPolicy)

}  // namespace pgvar
