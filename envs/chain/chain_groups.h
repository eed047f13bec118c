// The chain's group runner, instantiated once, in envs/chain/chain_groups.cpp, for the sweep
// (envs/chain/chain_model.cpp) and the benchmarks (chain_bench.cpp) alike (PGVAR_GROUP_INSTANCES,
// core/group.h).
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/chain/chain.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(extern, ChainEnv, TabularSoftmax)

}  // namespace pgvar
