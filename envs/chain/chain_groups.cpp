// The one instantiation of the chain's group runner (see chain_groups.h).
#include "envs/chain/chain_groups.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(, ChainEnv, TabularSoftmax)

}  // namespace pgvar
