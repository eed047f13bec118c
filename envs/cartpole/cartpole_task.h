// The cart-pole task (Gymnasium CartPole-v1's constants and rules) over an interchangeable
// physics engine: Box2D (cartpole.h) or the classic closed-form equations (cartpole_analytic.h).
//
// State and observation are (x, x_dot, theta, theta_dot): x positive to the right, theta the
// pole's angle from upright, positive when it leans right; a positive force pushes the cart right.
#pragma once

#include <algorithm>
#include <array>
#include <cassert>
#include <numbers>
#include <type_traits>

#include "core/concepts.h"
#include "core/rng.h"

namespace pgvar {

using CartpoleObs = std::array<double, 4>;  // x, x_dot, theta, theta_dot

// Gymnasium CartPole-v1's constants.
namespace cartpole {
inline constexpr double kGravity = 9.8;
inline constexpr double kCartMass = 1.0;
inline constexpr double kPoleMass = 0.1;
inline constexpr double kPoleHalfLength = 0.5;  // a uniform rod of length 1.0
inline constexpr double kForceMag = 10.0;       // N
inline constexpr double kTau = 0.02;            // s per step
inline constexpr double kThetaThreshold = 12.0 * 2.0 * std::numbers::pi / 360.0;  // rad
inline constexpr double kXThreshold = 2.4;
inline constexpr double kResetBound = 0.05;  // each state variable starts uniform in [-b, b]
inline constexpr int kDefaultMaxSteps = 200;
}  // namespace cartpole

enum class CartpoleActions {
  kDiscrete,    // Action = int: 0 pushes left (-10 N), 1 pushes right (+10 N)
  kContinuous,  // Action = double: the force in N, clipped to [-10, 10]
};

// The task: reset distribution, action -> force, reward 1 per step (the terminal step included),
// termination at |theta| > 12 degrees or |x| > 2.4, no discount. Truncation at MaxSteps() is the
// rollout's job. `Physics` provides:
//   using Def = ...;                        (with an `int max_steps` field)
//   explicit Physics(const Def&);
//   void SetState(const CartpoleObs&);     puts the system in that state
//   CartpoleObs State() const;             the state it is in
//   CartpoleObs Advance(double force);     one time step of kTau under `force`; the new state
template <class Physics, CartpoleActions Kind>
class CartpoleTask {
 public:
  using Observation = CartpoleObs;
  using Action = std::conditional_t<Kind == CartpoleActions::kDiscrete, int, double>;
  using Def = typename Physics::Def;

  explicit CartpoleTask(const Def& def = Def{}) : physics_(def), max_steps_(def.max_steps) {}

  // Draws x, x_dot, theta, theta_dot (in that order) uniform in [-0.05, 0.05] from `rng`.
  Observation Reset(Stream& rng) {
    Observation s;
    for (double& v : s) v = cartpole::kResetBound * (2.0 * rng.Uniform() - 1.0);
    physics_.SetState(s);
    return physics_.State();
  }

  // REQUIRES (discrete): a is 0 or 1. `rng` is unused: the dynamics are deterministic.
  StepResult<Observation> Step(Action a, Stream& /*rng*/) {
    const Observation s = physics_.Advance(Force(a));
    return {s, 1.0, Terminal(s)};
  }

  int MaxSteps() const { return max_steps_; }
  double Discount() const { return 1.0; }

  static double Force(Action a) {
    if constexpr (Kind == CartpoleActions::kDiscrete) {
      assert(a == 0 || a == 1);
      return a == 1 ? cartpole::kForceMag : -cartpole::kForceMag;
    } else {
      return std::clamp(a, -cartpole::kForceMag, cartpole::kForceMag);
    }
  }

  static bool Terminal(const Observation& s) {
    return s[0] < -cartpole::kXThreshold || s[0] > cartpole::kXThreshold ||
           s[2] < -cartpole::kThetaThreshold || s[2] > cartpole::kThetaThreshold;
  }

  // For tests: start from a given state (what Reset does after its draw), read the state.
  Observation SetState(const Observation& s) {
    physics_.SetState(s);
    return physics_.State();
  }
  Observation State() const { return physics_.State(); }

  // Snapshot and restore (src/stats/nested_mc.h): the physics' whole state.
  using Saved = typename Physics::Saved;
  Saved Snapshot() const { return physics_.Snapshot(); }
  void Restore(const Saved& s) { physics_.Restore(s); }

  Physics& physics() { return physics_; }
  const Physics& physics() const { return physics_; }

 private:
  Physics physics_;
  int max_steps_;
};

}  // namespace pgvar
