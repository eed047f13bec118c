// The one instantiation of the bandit's group runner (see bandit_groups.h).
#include "envs/bandit/bandit_groups.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(, BanditEnv, TabularSoftmax)

}  // namespace pgvar
