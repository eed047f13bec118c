// The group runners of the cart-pole envs (Box2D and analytic physics, discrete and continuous
// actions, with their linear policies), instantiated once, in envs/cartpole/cartpole_groups.cpp,
// for the sweep (cartpole_model.cpp) and the benchmarks (cartpole_bench.cpp) alike
// (PGVAR_GROUP_INSTANCES, core/group.h, says why: before, `nm -C -S` showed
// RunGroup<Cartpole, LinearSoftmaxPolicy> at 0x1529 bytes in pgvar_bench and 0xd7f in pgvar).
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/linear_policy.h"
#include "policy/mlp_policy.h"

namespace pgvar {

// E x P of the four (env, policy) pairs that CartpoleModel runs.
PGVAR_GROUP_INSTANCES(extern, Cartpole, LinearSoftmaxPolicy)
PGVAR_GROUP_INSTANCES(extern, CartpoleContinuous, GaussianLinearPolicy)
PGVAR_GROUP_INSTANCES(extern, CartpoleAnalytic, LinearSoftmaxPolicy)
PGVAR_GROUP_INSTANCES(extern, CartpoleAnalyticContinuous, GaussianLinearPolicy)
PGVAR_GROUP_INSTANCES(extern, Cartpole, MlpSoftmaxPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(extern, CartpoleContinuous, MlpGaussianPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(extern, CartpoleAnalytic, MlpSoftmaxPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(extern, CartpoleAnalyticContinuous, MlpGaussianPolicy<CartpoleObs>)

}  // namespace pgvar
