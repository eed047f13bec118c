#include "envs/cartpole/cartpole.h"

#include <box2d/box2d.h>

#include <atomic>
#include <cmath>

// The interposition needs ELF dynamic linking and b2Timer's Linux layout.
#if defined(__linux__) && !defined(PGVAR_NO_B2TIMER_INTERPOSITION)
#define PGVAR_INTERPOSE_B2TIMER 1
#include <dlfcn.h>
#endif

namespace pgvar {

namespace {

b2Body* CreateBody(b2World& world, b2BodyType type, int& counter) {
  b2BodyDef def;
  def.type = type;
  def.linearDamping = 0.0f;
  def.angularDamping = 0.0f;
  def.allowSleep = false;
  def.awake = true;
  ++counter;
  return world.CreateBody(&def);
}

}  // namespace

Box2DCartpole::Box2DCartpole(const Def& def)
    : def_(def),
      world_(std::make_unique<b2World>(b2Vec2(0.0f, -static_cast<float>(cartpole::kGravity)))) {
  using namespace cartpole;
  b2World& w = *world_;
  w.SetAllowSleeping(false);      // a balanced pole is slow, and must not be frozen
  w.SetWarmStarting(false);       // each step a function of (state, force) alone
  w.SetContinuousPhysics(false);  // nothing collides: no time-of-impact pass
  w.SetSubStepping(false);
  w.SetAutoClearForces(true);

  b2Body* ground = CreateBody(w, b2_staticBody, bodies_created_);

  // The cart: no fixture (nothing collides), rotation fixed (the classic cart has only x).
  cart_ = CreateBody(w, b2_dynamicBody, bodies_created_);
  cart_->SetFixedRotation(true);
  b2MassData cart_mass;
  cart_mass.mass = static_cast<float>(kCartMass);
  cart_mass.center.SetZero();
  cart_mass.I = 0.0f;
  cart_->SetMassData(&cart_mass);

  // The pole: a uniform rod of length 2 * kPoleHalfLength, its body origin at its centre, so
  // b2MassData::I (about the body origin) is the rod's inertia about its centre, m L^2 / 12.
  pole_ = CreateBody(w, b2_dynamicBody, bodies_created_);
  b2MassData pole_mass;
  pole_mass.mass = static_cast<float>(kPoleMass);
  pole_mass.center.SetZero();
  const double length = 2.0 * kPoleHalfLength;
  pole_mass.I = static_cast<float>(kPoleMass * length * length / 12.0);
  pole_->SetMassData(&pole_mass);

  b2PrismaticJointDef slide;
  slide.bodyA = ground;
  slide.bodyB = cart_;
  slide.localAnchorA.SetZero();
  slide.localAnchorB.SetZero();
  slide.localAxisA.Set(1.0f, 0.0f);
  slide.referenceAngle = 0.0f;
  slide.enableLimit = false;
  slide.enableMotor = false;
  slide.collideConnected = false;
  w.CreateJoint(&slide);
  ++joints_created_;

  b2RevoluteJointDef hinge;
  hinge.bodyA = cart_;
  hinge.bodyB = pole_;
  hinge.localAnchorA.SetZero();                                        // the cart's centre
  hinge.localAnchorB.Set(0.0f, -static_cast<float>(kPoleHalfLength));  // the pole's bottom end
  hinge.referenceAngle = 0.0f;
  hinge.enableLimit = false;
  hinge.enableMotor = false;
  hinge.collideConnected = false;
  w.CreateJoint(&hinge);
  ++joints_created_;

  SetState(CartpoleObs{});
}

Box2DCartpole::~Box2DCartpole() = default;
Box2DCartpole::Box2DCartpole(Box2DCartpole&&) noexcept = default;
Box2DCartpole& Box2DCartpole::operator=(Box2DCartpole&&) noexcept = default;

// Box2D's angle is counter-clockwise positive; theta is clockwise positive: theta = -angle.
// The pole's centre is at pivot + h (sin theta, cos theta), its velocity the derivative of that.
void Box2DCartpole::SetState(const CartpoleObs& s) {
  const auto [x, x_dot, theta, theta_dot] = s;
  const double h = cartpole::kPoleHalfLength;
  const double sin_t = std::sin(theta);
  const double cos_t = std::cos(theta);
  cart_->SetTransform(b2Vec2(static_cast<float>(x), 0.0f), 0.0f);
  cart_->SetLinearVelocity(b2Vec2(static_cast<float>(x_dot), 0.0f));
  cart_->SetAngularVelocity(0.0f);
  pole_->SetTransform(b2Vec2(static_cast<float>(x + h * sin_t), static_cast<float>(h * cos_t)),
                      static_cast<float>(-theta));
  pole_->SetLinearVelocity(b2Vec2(static_cast<float>(x_dot + h * cos_t * theta_dot),
                                  static_cast<float>(-h * sin_t * theta_dot)));
  pole_->SetAngularVelocity(static_cast<float>(-theta_dot));
}

CartpoleObs Box2DCartpole::State() const {
  return {cart_->GetPosition().x, cart_->GetLinearVelocity().x, -pole_->GetAngle(),
          -pole_->GetAngularVelocity()};
}

Box2DCartpole::Saved Box2DCartpole::Snapshot() const {
  const b2Vec2 cp = cart_->GetPosition(), cv = cart_->GetLinearVelocity();
  const b2Vec2 pp = pole_->GetPosition(), pv = pole_->GetLinearVelocity();
  return {.cart_x = cp.x,
          .cart_y = cp.y,
          .cart_angle = cart_->GetAngle(),
          .cart_vx = cv.x,
          .cart_vy = cv.y,
          .cart_w = cart_->GetAngularVelocity(),
          .pole_x = pp.x,
          .pole_y = pp.y,
          .pole_angle = pole_->GetAngle(),
          .pole_vx = pv.x,
          .pole_vy = pv.y,
          .pole_w = pole_->GetAngularVelocity()};
}

// With no local centre offset, SetTransform puts the sweep and the transform where a step leaves
// them (b2Body::SynchronizeTransform); warm starting is off, so the joints keep no impulses.
void Box2DCartpole::Restore(const Saved& s) {
  cart_->SetTransform(b2Vec2(s.cart_x, s.cart_y), s.cart_angle);
  cart_->SetLinearVelocity(b2Vec2(s.cart_vx, s.cart_vy));
  cart_->SetAngularVelocity(s.cart_w);
  pole_->SetTransform(b2Vec2(s.pole_x, s.pole_y), s.pole_angle);
  pole_->SetLinearVelocity(b2Vec2(s.pole_vx, s.pole_vy));
  pole_->SetAngularVelocity(s.pole_w);
}

CartpoleObs Box2DCartpole::Advance(double force) {
  cart_->ApplyForceToCenter(b2Vec2(static_cast<float>(force), 0.0f), true);
  world_->Step(static_cast<float>(cartpole::kTau), def_.velocity_iterations,
               def_.position_iterations);
  return State();
}

// ---- b2Timer interposition (see cartpole.h and CARTPOLE_NOTES.md) ----
//
// These definitions take the place of libbox2d's own (the executable's symbols come first in the
// dynamic linker's lookup). They live in this file, not one of their own, so that any program
// that uses the cart-pole links them: a static library's member is linked only when referenced.

#if defined(PGVAR_INTERPOSE_B2TIMER)

namespace {

using ResetFn = void (*)(b2Timer*);
using MillisFn = float (*)(const b2Timer*);

std::atomic<bool> g_profiling{false};
ResetFn g_real_reset = nullptr;  // libbox2d's own, found once by FindRealTimer
MillisFn g_real_millis = nullptr;

bool FindRealTimer() {
  static const bool found = [] {
    g_real_reset = reinterpret_cast<ResetFn>(dlsym(RTLD_NEXT, "_ZN7b2Timer5ResetEv"));
    g_real_millis = reinterpret_cast<MillisFn>(dlsym(RTLD_NEXT, "_ZNK7b2Timer15GetMillisecondsEv"));
    return g_real_reset != nullptr && g_real_millis != nullptr;
  }();
  return found;
}

}  // namespace

bool SetBox2DProfiling(bool on) {
  if (on && !FindRealTimer()) return false;
  g_profiling.store(on, std::memory_order_release);
  return true;
}

bool Box2DProfiling() { return g_profiling.load(std::memory_order_acquire); }

}  // namespace pgvar

b2Timer::b2Timer() { Reset(); }

void b2Timer::Reset() {
  if (pgvar::g_profiling.load(std::memory_order_acquire)) {
    pgvar::g_real_reset(this);
  } else {
    m_start_sec = 0;
    m_start_usec = 0;
  }
}

float b2Timer::GetMilliseconds() const {
  if (pgvar::g_profiling.load(std::memory_order_acquire)) return pgvar::g_real_millis(this);
  return 0.0f;
}

#else  // no interposition: Box2D keeps its own timers, always on

bool SetBox2DProfiling(bool on) { return on; }
bool Box2DProfiling() { return true; }

}  // namespace pgvar

#endif  // PGVAR_INTERPOSE_B2TIMER
