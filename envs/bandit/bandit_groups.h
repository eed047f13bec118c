// The bandit's group runner, instantiated once, in envs/bandit/bandit_groups.cpp, for the sweep
// (envs/bandit/bandit.cpp) and the benchmarks (bandit_bench.cpp) alike (PGVAR_GROUP_INSTANCES,
// core/group.h).
#pragma once

#include <functional>

#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/bandit/bandit.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(extern, BanditEnv, TabularSoftmax)

}  // namespace pgvar
