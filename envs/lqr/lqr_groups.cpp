// The one instantiation of the lqr env's group runners (see lqr_groups.h).
#include "envs/lqr/lqr_groups.h"

namespace pgvar {

PGVAR_LQR_GROUPS(, Lqr21Env, Lqr21Policy)
PGVAR_LQR_GROUPS(, LqrAnyEnv, LqrAnyPolicy)

}  // namespace pgvar
