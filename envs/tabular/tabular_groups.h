// The tabular env's group runner, instantiated once, in envs/tabular/tabular_groups.cpp, for the
// sweep (tabular_model.cpp) and the benchmarks (tabular_bench.cpp) alike (PGVAR_GROUP_INSTANCES,
// core/group.h).
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/tabular/tabular_env.h"
#include "policy/one_hot_mlp.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(extern, TabularEnv, TabularSoftmax)
PGVAR_GROUP_INSTANCES(extern, TabularEnv, OneHotMlpPolicy)

}  // namespace pgvar
