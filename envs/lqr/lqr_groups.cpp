// The one instantiation of the lqr env's group runners (see lqr_groups.h).
#include "envs/lqr/lqr_groups.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(, Lqr21Env, Lqr21Policy)
PGVAR_GROUP_INSTANCES(, LqrAnyEnv, LqrAnyPolicy)

}  // namespace pgvar
