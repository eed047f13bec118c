// Cart-pole on Box2D 2.4: a static ground, the cart on a prismatic joint along x, the pole on a
// revolute joint at the cart's centre. Masses and the pole's inertia are the classic ones, so the
// dynamics match the closed-form equations of cartpole_analytic.h (checked in cartpole_test.cpp).
// Settings and measurements: CARTPOLE_NOTES.md.
#pragma once

#include <memory>

#include "envs/cartpole/cartpole_task.h"

class b2World;
class b2Body;
class b2Joint;

namespace pgvar {

struct CartpoleDef {
  int max_steps = cartpole::kDefaultMaxSteps;
  // Box2D solver iterations per step. Warm starting is off (each step depends only on the state
  // and the force, so an episode replays the same whatever ran before it), so the velocity
  // solver starts from zero impulses every step; these defaults converge it to float precision.
  int velocity_iterations = 8;
  int position_iterations = 3;
};

// The Box2D physics; the `Physics` of CartpoleTask. Builds its world once; SetState moves the
// bodies (no allocation). Movable, not copyable. One thread at a time per instance.
class Box2DCartpole {
 public:
  using Def = CartpoleDef;

  explicit Box2DCartpole(const Def& def = Def{});
  ~Box2DCartpole();
  Box2DCartpole(Box2DCartpole&&) noexcept;
  Box2DCartpole& operator=(Box2DCartpole&&) noexcept;

  void SetState(const CartpoleObs& s);
  CartpoleObs State() const;
  // The bodies' own single-precision state: SetState(State()) is not exact (the pole's centre
  // and velocity are recomputed from the angle), Restore(Snapshot()) is, bit for bit (tested).
  struct Saved {
    float cart_x, cart_y, cart_angle, cart_vx, cart_vy, cart_w;
    float pole_x, pole_y, pole_angle, pole_vx, pole_vy, pole_w;
  };
  Saved Snapshot() const;
  void Restore(const Saved& s);
  CartpoleObs Advance(double force);

  // How many bodies and joints this instance has created (3 and 2, all in the constructor).
  int BodiesCreated() const { return bodies_created_; }
  int JointsCreated() const { return joints_created_; }

  b2World* world() { return world_.get(); }
  b2Body* cart() { return cart_; }
  b2Body* pole() { return pole_; }
  const Def& def() const { return def_; }

 private:
  Def def_;
  std::unique_ptr<b2World> world_;
  b2Body* cart_ = nullptr;
  b2Body* pole_ = nullptr;
  int bodies_created_ = 0;
  int joints_created_ = 0;
};

using Cartpole = CartpoleTask<Box2DCartpole, CartpoleActions::kDiscrete>;
using CartpoleContinuous = CartpoleTask<Box2DCartpole, CartpoleActions::kContinuous>;

static_assert(Environment<Cartpole>);
static_assert(Environment<CartpoleContinuous>);

// Box2D 2.4's b2World::Step profiles itself: it reads the clock (gettimeofday, via b2Timer)
// about 14 times per step, which for a world this small is a large share of the step. This file's
// .cpp interposes b2Timer's methods (libbox2d calls them through its PLT) so that they skip the
// clock unless profiling is switched on; physics does not depend on them, only
// b2World::GetProfile() does (all zeros while off). Process-wide; off by default.
// SetBox2DProfiling returns whether the request took effect (false if the real b2Timer could not
// be found to forward to).
bool SetBox2DProfiling(bool on);
bool Box2DProfiling();

}  // namespace pgvar
