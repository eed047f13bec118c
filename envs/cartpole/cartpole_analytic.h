// The classic cart-pole equations (Barto, Sutton & Anderson 1983, as coded in Gymnasium's
// CartPole-v1), integrated in double precision. The reference the Box2D cart-pole (cartpole.h)
// is checked against.
#pragma once

#include <cmath>

#include "envs/cartpole/cartpole_task.h"

namespace pgvar {

enum class CartpoleIntegrator {
  kSemiImplicitEuler,  // velocities first, positions with the new velocities (what Box2D does)
  kExplicitEuler,      // positions with the old velocities: Gymnasium's default "euler"
};

struct CartpoleAnalyticDef {
  int max_steps = cartpole::kDefaultMaxSteps;
  CartpoleIntegrator integrator = CartpoleIntegrator::kSemiImplicitEuler;
};

class AnalyticCartpole {
 public:
  using Def = CartpoleAnalyticDef;

  explicit AnalyticCartpole(const Def& def = Def{}) : integrator_(def.integrator) {}

  void SetState(const CartpoleObs& s) { s_ = s; }
  CartpoleObs State() const { return s_; }
  // The state is s_ exactly (double precision): nothing else to save.
  using Saved = CartpoleObs;
  Saved Snapshot() const { return s_; }
  void Restore(const Saved& s) { s_ = s; }

  // The accelerations are Gymnasium's CartPoleEnv.step, operation for operation (its
  // `theta_dot**2` is theta_dot * theta_dot, exactly), so that the same state and force give the
  // same bits as Gymnasium's float64 state.
  CartpoleObs Advance(double force) {
    using namespace cartpole;
    constexpr double kTotalMass = kPoleMass + kCartMass;
    constexpr double kPoleMassLength = kPoleMass * kPoleHalfLength;
    auto& [x, x_dot, theta, theta_dot] = s_;
    const double cos_t = std::cos(theta);
    const double sin_t = std::sin(theta);
    const double temp = (force + kPoleMassLength * (theta_dot * theta_dot) * sin_t) / kTotalMass;
    const double theta_acc =
        (kGravity * sin_t - cos_t * temp) /
        (kPoleHalfLength * (4.0 / 3.0 - kPoleMass * (cos_t * cos_t) / kTotalMass));
    const double x_acc = temp - kPoleMassLength * theta_acc * cos_t / kTotalMass;
    if (integrator_ == CartpoleIntegrator::kExplicitEuler) {
      x += kTau * x_dot;
      x_dot += kTau * x_acc;
      theta += kTau * theta_dot;
      theta_dot += kTau * theta_acc;
    } else {
      x_dot += kTau * x_acc;
      x += kTau * x_dot;
      theta_dot += kTau * theta_acc;
      theta += kTau * theta_dot;
    }
    return s_;
  }

 private:
  CartpoleIntegrator integrator_;
  CartpoleObs s_{};
};

using CartpoleAnalytic = CartpoleTask<AnalyticCartpole, CartpoleActions::kDiscrete>;
using CartpoleAnalyticContinuous = CartpoleTask<AnalyticCartpole, CartpoleActions::kContinuous>;

static_assert(Environment<CartpoleAnalytic>);
static_assert(Environment<CartpoleAnalyticContinuous>);

}  // namespace pgvar
