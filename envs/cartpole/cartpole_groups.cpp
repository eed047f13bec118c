// The one instantiation of the cart-pole envs' group runners (see cartpole_groups.h).
#include "envs/cartpole/cartpole_groups.h"

namespace pgvar {

PGVAR_GROUP_INSTANCES(, Cartpole, LinearSoftmaxPolicy)
PGVAR_GROUP_INSTANCES(, CartpoleContinuous, GaussianLinearPolicy)
PGVAR_GROUP_INSTANCES(, CartpoleAnalytic, LinearSoftmaxPolicy)
PGVAR_GROUP_INSTANCES(, CartpoleAnalyticContinuous, GaussianLinearPolicy)
PGVAR_GROUP_INSTANCES(, Cartpole, MlpSoftmaxPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(, CartpoleContinuous, MlpGaussianPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(, CartpoleAnalytic, MlpSoftmaxPolicy<CartpoleObs>)
PGVAR_GROUP_INSTANCES(, CartpoleAnalyticContinuous, MlpGaussianPolicy<CartpoleObs>)

}  // namespace pgvar
