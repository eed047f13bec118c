// The one instantiation of the cart-pole envs' group runners (see cartpole_groups.h).
#include "envs/cartpole/cartpole_groups.h"

namespace pgvar {

PGVAR_CARTPOLE_GROUPS(, Cartpole, LinearSoftmaxPolicy)
PGVAR_CARTPOLE_GROUPS(, CartpoleContinuous, GaussianLinearPolicy)
PGVAR_CARTPOLE_GROUPS(, CartpoleAnalytic, LinearSoftmaxPolicy)
PGVAR_CARTPOLE_GROUPS(, CartpoleAnalyticContinuous, GaussianLinearPolicy)

}  // namespace pgvar
