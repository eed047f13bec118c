// The one instantiation of the tabular env's group runner (see tabular_groups.h).
#include "envs/tabular/tabular_groups.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(, TabularEnv, TabularSoftmax)
PGVAR_GROUP_INSTANCES(, TabularEnv, OneHotMlpPolicy)

}  // namespace pgvar
