#include "envs/cartpole/cartpole.h"

#include <box2d/box2d.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <new>
#include <string>
#include <thread>
#include <vector>

#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/linear_policy.h"
#include "model/reference.h"
#include "testing/allocation_counter.h"

// ---- Allocation counters for the no-allocation test ----
// Every C++ allocation of this test binary, and every Box2D allocation (libbox2d calls
// b2Alloc_Default through its PLT, so this definition takes the place of the library's).
namespace {
using pgvar_test::g_news;
std::atomic<long> g_b2_allocs{0};
}  // namespace

void* b2Alloc_Default(int32 size) {
  g_b2_allocs.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size);
}
void b2Free_Default(void* mem) { std::free(mem); }

namespace pgvar {
namespace {

constexpr StreamKey kKey{20240611, Hash64("cartpole_test")};

Stream EpisodeStream(uint64_t episode, uint64_t replicate = 0) {
  return Stream(kKey, Purpose::kTest, replicate, episode);
}

// A linear feedback force that balances the pole smoothly (well damped).
double BalancingForce(const CartpoleObs& s) {
  return 0.5 * s[0] + 1.0 * s[1] + 15.0 * s[2] + 8.0 * s[3];
}

uint64_t HashObs(const CartpoleObs& o, uint64_t h) {
  unsigned char bytes[sizeof(o)];
  std::memcpy(bytes, o.data(), sizeof(o));
  for (unsigned char c : bytes) h = (h ^ c) * 0x100000001b3ULL;
  return h;
}

// `steps` steps of back-to-back episodes (episode k on EpisodeStream(k), truncated at
// MaxSteps) under `policy`; the FNV-1a hash of every observation's bits, the reset ones included.
template <class Env, class P>
uint64_t TrajectoryHash(Env& env, const P& policy, int steps, int* episodes = nullptr) {
  uint64_t h = 0xcbf29ce484222325ULL;
  int k = 0;
  for (int done = 0; done < steps; ++k) {
    Stream rng = EpisodeStream(k);
    CartpoleObs o = env.Reset(rng);
    h = HashObs(o, h);
    for (int t = 0; t < env.MaxSteps() && done < steps; ++t, ++done) {
      const auto r = env.Step(policy.Sample(o, rng), rng);
      o = r.obs;
      h = HashObs(o, h);
      if (r.terminal) break;
    }
  }
  if (episodes) *episodes = k;
  return h;
}

// A stochastic policy that mostly balances: logit gap of "push right" ~ the balancing force.
LinearSoftmaxPolicy GoldenPolicy() {
  LinearSoftmaxPolicy::Weights w = LinearSoftmaxPolicy::Weights::Zero();
  w.row(1) << 0.5, 1.0, 15.0, 8.0, 0.0;
  return LinearSoftmaxPolicy(w);
}

// The golden hash of TrajectoryHash(Cartpole{}, GoldenPolicy(), 1000). It pins the Box2D build
// (Debian's libbox2d 2.4.1, float, baseline x86-64) together with this code; see
// CARTPOLE_NOTES.md for what may change it.
constexpr uint64_t kGoldenHash = 0xb2ff04199e632354ULL;  // with Philox4x32-10 streams

struct EpisodeStats {
  double mean = 0, se = 0;
};
EpisodeStats Stats(const std::vector<int>& lengths) {
  double s = 0, s2 = 0;
  for (int n : lengths) s += n, s2 += static_cast<double>(n) * n;
  const double m = s / lengths.size();
  const double var = (s2 - lengths.size() * m * m) / (lengths.size() - 1);
  return {m, std::sqrt(var / lengths.size())};
}

// Lengths of `n` episodes of `env` under the uniform random policy, episode k on
// EpisodeStream(k, replicate).
template <class Env>
std::vector<int> RandomPolicyLengths(Env& env, int n, uint64_t replicate) {
  const LinearSoftmaxPolicy uniform;
  std::vector<int> lengths(n);
  for (int k = 0; k < n; ++k) {
    Stream rng = EpisodeStream(k, replicate);
    CartpoleObs o = env.Reset(rng);
    int t = 0;
    while (t < env.MaxSteps()) {
      const auto r = env.Step(uniform.Sample(o, rng), rng);
      o = r.obs;
      ++t;
      if (r.terminal) break;
    }
    lengths[k] = t;
  }
  return lengths;
}

// ---- Structure ----

TEST(Cartpole, BodiesHaveTheClassicMassesAndInertia) {
  Cartpole env;
  Box2DCartpole& p = env.physics();
  EXPECT_FLOAT_EQ(p.cart()->GetMass(), 1.0f);
  EXPECT_FLOAT_EQ(p.pole()->GetMass(), 0.1f);
  // b2Body::GetInertia is about the body origin, here the pole's centre: m L^2 / 12 with L = 1.
  EXPECT_FLOAT_EQ(p.pole()->GetInertia(), 0.1f / 12.0f);
  EXPECT_FLOAT_EQ(p.pole()->GetLocalCenter().Length(), 0.0f);
  EXPECT_TRUE(p.cart()->IsFixedRotation());
  EXPECT_EQ(p.world()->GetBodyCount(), 3);
  EXPECT_EQ(p.world()->GetJointCount(), 2);
  EXPECT_EQ(p.world()->GetContactCount(), 0);
  EXPECT_FALSE(p.world()->GetAllowSleeping());
  EXPECT_FALSE(p.world()->GetWarmStarting());
  for (b2Joint* j = p.world()->GetJointList(); j; j = j->GetNext()) {
    EXPECT_FALSE(j->GetCollideConnected());
  }
  for (b2Body* b = p.world()->GetBodyList(); b; b = b->GetNext()) {
    EXPECT_EQ(b->GetFixtureList(), nullptr);  // nothing to collide
    EXPECT_EQ(b->GetLinearDamping(), 0.0f);
    EXPECT_EQ(b->GetAngularDamping(), 0.0f);
    EXPECT_FALSE(b->IsSleepingAllowed());
  }
  EXPECT_EQ(env.MaxSteps(), 200);
  EXPECT_EQ(env.Discount(), 1.0);
}

TEST(Cartpole, BodiesAndJointsAreNotRecreatedAndNothingIsAllocatedPerEpisode) {
  if (!pgvar_test::kCountsAllocations)
    GTEST_SKIP() << "no allocation counter under ThreadSanitizer";
  Cartpole env;
  const Box2DCartpole& p = env.physics();
  EXPECT_EQ(p.BodiesCreated(), 3);
  EXPECT_EQ(p.JointsCreated(), 2);
  b2Body* const cart = env.physics().cart();
  b2Body* const pole = env.physics().pole();
  const LinearSoftmaxPolicy uniform;
  const long news = g_news.load();
  const long b2_allocs = g_b2_allocs.load();
  for (int k = 0; k < 1000; ++k) {
    Stream rng = EpisodeStream(k);
    CartpoleObs o = env.Reset(rng);
    for (int t = 0; t < env.MaxSteps(); ++t) {
      const auto r = env.Step(uniform.Sample(o, rng), rng);
      o = r.obs;
      if (r.terminal) break;
    }
  }
  EXPECT_EQ(g_news.load() - news, 0);
  EXPECT_EQ(g_b2_allocs.load() - b2_allocs, 0);
  EXPECT_EQ(p.BodiesCreated(), 3);
  EXPECT_EQ(p.JointsCreated(), 2);
  EXPECT_EQ(env.physics().world()->GetBodyCount(), 3);
  EXPECT_EQ(env.physics().world()->GetJointCount(), 2);
  EXPECT_EQ(env.physics().cart(), cart);
  EXPECT_EQ(env.physics().pole(), pole);
}

TEST(Cartpole, MovedEnvKeepsWorking) {
  Cartpole a;
  Stream rng = EpisodeStream(0);
  a.Reset(rng);
  Cartpole b = std::move(a);
  Cartpole c;
  c = std::move(b);
  const auto r = c.Step(1, rng);
  EXPECT_TRUE(std::isfinite(r.obs[0]));
  EXPECT_EQ(c.physics().BodiesCreated(), 3);
}

// ---- Reset, actions, conventions ----

TEST(Cartpole, ResetDrawsEachVariableUniformInTheBox) {
  Cartpole box2d;
  CartpoleAnalytic analytic;
  double lo[4] = {1, 1, 1, 1}, hi[4] = {-1, -1, -1, -1};
  for (int k = 0; k < 2000; ++k) {
    Stream r1 = EpisodeStream(k), r2 = EpisodeStream(k);
    const CartpoleObs b = box2d.Reset(r1);
    const CartpoleObs a = analytic.Reset(r2);
    for (int i = 0; i < 4; ++i) {
      ASSERT_LE(std::abs(a[i]), 0.05);
      EXPECT_NEAR(b[i], a[i], 1e-8) << "Box2D holds the drawn state to float precision";
      lo[i] = std::min(lo[i], a[i]);
      hi[i] = std::max(hi[i], a[i]);
    }
    EXPECT_EQ(r1.Bits(), r2.Bits()) << "both draw the same four numbers";
  }
  for (int i = 0; i < 4; ++i) {
    EXPECT_LT(lo[i], -0.049);
    EXPECT_GT(hi[i], 0.049);
  }
}

TEST(Cartpole, SignConventions) {
  // Pushing right accelerates the cart right and tips the pole left.
  Cartpole env;
  Stream rng = EpisodeStream(0);
  env.SetState({0, 0, 0, 0});
  auto r = env.Step(1, rng);
  EXPECT_GT(r.obs[1], 0.0);
  EXPECT_LT(r.obs[3], 0.0);
  env.SetState({0, 0, 0, 0});
  r = env.Step(0, rng);
  EXPECT_LT(r.obs[1], 0.0);
  EXPECT_GT(r.obs[3], 0.0);
  // With no force a pole leaning right falls right, and the cart recoils left.
  CartpoleContinuous cenv;
  cenv.SetState({0, 0, 0.1, 0});
  r = cenv.Step(0.0, rng);
  EXPECT_GT(r.obs[3], 0.0);
  EXPECT_LT(r.obs[1], 0.0);
  // Moving cart carries the pole along: x advances by x_dot dt.
  cenv.SetState({0, 1.0, 0, 0});
  r = cenv.Step(0.0, rng);
  EXPECT_NEAR(r.obs[0], 0.02, 1e-6);
  EXPECT_NEAR(r.obs[2], 0.0, 1e-6);
}

TEST(Cartpole, ContinuousForceIsClipped) {
  EXPECT_EQ(CartpoleContinuous::Force(25.0), 10.0);
  EXPECT_EQ(CartpoleContinuous::Force(-25.0), -10.0);
  EXPECT_EQ(CartpoleContinuous::Force(3.5), 3.5);
  EXPECT_EQ(Cartpole::Force(0), -10.0);
  EXPECT_EQ(Cartpole::Force(1), 10.0);
  CartpoleContinuous a, b;
  Cartpole d;
  Stream rng = EpisodeStream(0);
  const CartpoleObs s{0.1, -0.2, 0.03, 0.1};
  a.SetState(s);
  b.SetState(s);
  d.SetState(s);
  const CartpoleObs oa = a.Step(25.0, rng).obs;
  EXPECT_EQ(oa, b.Step(10.0, rng).obs);
  EXPECT_EQ(oa, d.Step(1, rng).obs);
}

TEST(Cartpole, TerminationThresholds) {
  const double th = 12.0 * 2.0 * std::numbers::pi / 360.0;
  EXPECT_FALSE(Cartpole::Terminal({2.4, 0, th, 0}));
  EXPECT_FALSE(Cartpole::Terminal({-2.4, 0, -th, 0}));
  EXPECT_TRUE(Cartpole::Terminal({std::nextafter(2.4, 3.0), 0, 0, 0}));
  EXPECT_TRUE(Cartpole::Terminal({-2.41, 0, 0, 0}));
  EXPECT_TRUE(Cartpole::Terminal({0, 0, std::nextafter(th, 1.0), 0}));
  EXPECT_TRUE(Cartpole::Terminal({0, 0, -0.21, 0}));
  // The terminal step pays its reward; the analytic env agrees.
  Cartpole env;
  Stream rng = EpisodeStream(0);
  env.SetState({0, 0, 0.2, 2.0});
  const auto r = env.Step(0, rng);
  EXPECT_TRUE(r.terminal);
  EXPECT_EQ(r.reward, 1.0);
  EXPECT_TRUE(CartpoleAnalytic::Terminal(r.obs));
}

// ---- Physics cross-check against the classic equations ----

// Same start, same force sequence (a smooth balancing rule evaluated on the analytic
// trajectory, replayed open loop on Box2D), 100 steps.
TEST(CartpolePhysics, TracksAnalyticUnderABalancingForceSequence) {
  double max_dtheta = 0, max_dx = 0;
  for (int k = 0; k < 200; ++k) {
    CartpoleContinuous box2d;
    CartpoleAnalyticContinuous analytic;
    Stream rng = EpisodeStream(k);
    analytic.SetState(box2d.Reset(rng));  // the start as Box2D holds it
    CartpoleObs s = analytic.State();
    for (int t = 0; t < 100; ++t) {
      const double f = BalancingForce(s);
      const auto ra = analytic.Step(f, rng);
      const auto rb = box2d.Step(f, rng);
      ASSERT_FALSE(ra.terminal || rb.terminal) << "episode " << k << " step " << t;
      max_dtheta = std::max(max_dtheta, std::abs(rb.obs[2] - ra.obs[2]));
      max_dx = std::max(max_dx, std::abs(rb.obs[0] - ra.obs[0]));
      s = ra.obs;
    }
  }
  std::printf(
      "balancing force, 200 starts x 100 steps: max |dtheta| = %.3g rad, max |dx| = %.3g m\n",
      max_dtheta, max_dx);
  RecordProperty("max_dtheta", std::to_string(max_dtheta));
  RecordProperty("max_dx", std::to_string(max_dx));
  EXPECT_LT(max_dtheta, 1e-3);
}

// One step from the same state: the two integrators agree to second order in the step.
TEST(CartpolePhysics, OneStepAgreesWithAnalytic) {
  Cartpole box2d;
  CartpoleAnalytic analytic;
  Stream rng = EpisodeStream(0);
  double worst[4] = {0, 0, 0, 0};
  for (int k = 0; k < 5000; ++k) {
    CartpoleObs s;
    const double scale[4] = {2.4, 2.0, 0.2, 2.0};
    for (int i = 0; i < 4; ++i) s[i] = scale[i] * (2.0 * rng.Uniform() - 1.0);
    analytic.SetState(box2d.SetState(s));
    const int a = k % 2;
    const CartpoleObs ob = box2d.Step(a, rng).obs;
    const CartpoleObs oa = analytic.Step(a, rng).obs;
    for (int i = 0; i < 4; ++i) worst[i] = std::max(worst[i], std::abs(ob[i] - oa[i]));
  }
  std::printf(
      "one step from |theta| <= 0.2, |theta_dot| <= 2: max |d| = x %.2g, x_dot %.2g, "
      "theta %.2g, theta_dot %.2g\n",
      worst[0], worst[1], worst[2], worst[3]);
  // The velocity change in one step is ~0.2 (x_dot) and ~0.3 (theta_dot).
  EXPECT_LT(worst[1], 2e-3);
  EXPECT_LT(worst[3], 5e-3);
  EXPECT_LT(worst[2], 1e-4);
}

// Random pushes (the same sequence for both): termination within one step. The angle tracks
// less tightly than under the balancing rule: random +-10 N pushes spin the pole fast
// (|theta_dot| ~ 2 near termination), where Box2D's velocity-level joint solve lags the
// centripetal term by a step (a few 1e-5 rad per step), and open loop the upright pole amplifies
// any difference by e^(4/s * t), so the longest episodes drift most.
TEST(CartpolePhysics, TerminatesWithinOneStepOfAnalyticUnderRandomActions) {
  const int n = 2000;
  int same = 0, max_diff = 0;
  double max_dtheta_short = 0, max_dtheta = 0;
  std::vector<double> dthetas;
  for (int k = 0; k < n; ++k) {
    Cartpole box2d;
    CartpoleAnalytic analytic;
    Stream rb = EpisodeStream(k, 1), ra = EpisodeStream(k, 1);
    const CartpoleObs s = box2d.Reset(rb);
    analytic.Reset(ra);
    analytic.SetState(s);  // the start as Box2D holds it
    Stream actions = EpisodeStream(k, 2);
    int tb = 0, ta = 0;
    double dtheta = 0;
    for (int t = 1; t <= 200 && (tb == 0 || ta == 0); ++t) {
      const int a = actions.Uniform() > 0.5 ? 1 : 0;
      if (tb == 0 && box2d.Step(a, rb).terminal) tb = t;
      if (ta == 0 && analytic.Step(a, ra).terminal) ta = t;
      if (tb == 0 && ta == 0)
        dtheta = std::max(dtheta, std::abs(box2d.State()[2] - analytic.State()[2]));
    }
    ASSERT_TRUE(ta > 0 && tb > 0);
    same += tb == ta;
    max_diff = std::max(max_diff, std::abs(tb - ta));
    if (std::max(ta, tb) <= 30) max_dtheta_short = std::max(max_dtheta_short, dtheta);
    max_dtheta = std::max(max_dtheta, dtheta);
    dthetas.push_back(dtheta);
  }
  std::sort(dthetas.begin(), dthetas.end());
  const double median = dthetas[n / 2];
  std::printf(
      "random actions, %d episodes: same termination step in %d, max |dT| = %d; "
      "|dtheta| before termination: median %.3g, max %.3g in episodes <= 30 steps, "
      "max %.3g overall\n",
      n, same, max_diff, median, max_dtheta_short, max_dtheta);
  RecordProperty("same_termination_step", same);
  RecordProperty("median_dtheta_random", std::to_string(median));
  RecordProperty("max_dtheta_random_short", std::to_string(max_dtheta_short));
  RecordProperty("max_dtheta_random", std::to_string(max_dtheta));
  EXPECT_LE(max_diff, 1);
  EXPECT_GT(same, n * 9 / 10);
  EXPECT_LT(median, 1e-3);
  EXPECT_LT(max_dtheta_short, 3e-3);
}

TEST(CartpolePhysics, MeanEpisodeLengthUnderTheRandomPolicyMatchesAnalytic) {
  const int n = 20000;
  Cartpole box2d;
  CartpoleAnalytic analytic;
  CartpoleAnalytic explicit_euler(
      CartpoleAnalyticDef{.integrator = CartpoleIntegrator::kExplicitEuler});
  // Independent episodes for the two (replicates 3 and 4), so the standard errors are honest.
  const EpisodeStats b = Stats(RandomPolicyLengths(box2d, n, 3));
  const EpisodeStats a = Stats(RandomPolicyLengths(analytic, n, 4));
  const EpisodeStats e = Stats(RandomPolicyLengths(explicit_euler, n, 5));
  std::printf(
      "random policy mean episode length (%d episodes each): Box2D %.3f +- %.3f, "
      "analytic semi-implicit Euler %.3f +- %.3f, explicit Euler (Gymnasium) %.3f +- %.3f\n",
      n, b.mean, b.se, a.mean, a.se, e.mean, e.se);
  RecordProperty("mean_length_box2d", std::to_string(b.mean));
  RecordProperty("mean_length_analytic", std::to_string(a.mean));
  RecordProperty("mean_length_explicit_euler", std::to_string(e.mean));
  EXPECT_LT(std::abs(b.mean - a.mean), 4.0 * std::hypot(b.se, a.se));
  EXPECT_NEAR(a.mean, 21.0, 1.0);
  EXPECT_NEAR(e.mean, 22.0, 1.0);
}

// ---- Determinism ----

TEST(CartpoleDeterminism, GoldenTrajectoryHash) {
  Cartpole env;
  int episodes = 0;
  const uint64_t h = TrajectoryHash(env, GoldenPolicy(), 1000, &episodes);
  std::printf("golden trajectory: 1000 steps in %d episodes, hash 0x%016llx\n", episodes,
              static_cast<unsigned long long>(h));
  EXPECT_GT(episodes, 3);
  EXPECT_EQ(h, kGoldenHash);
  // A second run on the same instance (after all those episodes) and on a fresh one.
  EXPECT_EQ(TrajectoryHash(env, GoldenPolicy(), 1000), h);
  Cartpole fresh;
  EXPECT_EQ(TrajectoryHash(fresh, GoldenPolicy(), 1000), h);
}

TEST(CartpoleDeterminism, SameHashFromTwoThreadsAtOnce) {
  Cartpole box2d[2];
  CartpoleAnalytic analytic[2];
  uint64_t hb[2] = {0, 0}, ha[2] = {0, 0};
  {
    std::vector<std::thread> threads;
    for (int i = 0; i < 2; ++i) {
      threads.emplace_back([&, i] {
        hb[i] = TrajectoryHash(box2d[i], GoldenPolicy(), 1000);
        ha[i] = TrajectoryHash(analytic[i], GoldenPolicy(), 1000);
      });
    }
    for (auto& t : threads) t.join();
  }
  EXPECT_EQ(hb[0], kGoldenHash);
  EXPECT_EQ(hb[1], kGoldenHash);
  CartpoleAnalytic single;
  const uint64_t ha_single = TrajectoryHash(single, GoldenPolicy(), 1000);
  EXPECT_EQ(ha[0], ha_single);
  EXPECT_EQ(ha[1], ha_single);
}

// An episode replays bit for bit on its own, whatever the instance ran before (warm starting
// is off, so no solver state carries over between steps).
TEST(CartpoleDeterminism, EpisodeReplaysAloneBitForBit) {
  const LinearSoftmaxPolicy policy = GoldenPolicy();
  auto run = [&](Cartpole& env, int k) {
    std::vector<CartpoleObs> obs;
    Stream rng = EpisodeStream(k);
    CartpoleObs o = env.Reset(rng);
    obs.push_back(o);
    for (int t = 0; t < env.MaxSteps(); ++t) {
      const auto r = env.Step(policy.Sample(o, rng), rng);
      o = r.obs;
      obs.push_back(o);
      if (r.terminal) break;
    }
    return obs;
  };
  Cartpole used;
  for (int k = 0; k < 7; ++k) run(used, k);
  const auto after_others = run(used, 7);
  Cartpole fresh;
  EXPECT_EQ(run(fresh, 7), after_others);
}

// ---- b2Timer interposition ----

TEST(CartpoleBox2DTimer, InterpositionIsActive) {
  Cartpole env;
  b2World* world = env.physics().world();
  Stream rng = EpisodeStream(0);
  auto profiled_steps = [&] {
    int nonzero = 0;
    env.Reset(rng);
    for (int t = 0; t < 2000; ++t) {
      if (env.Step(t % 2, rng).terminal) env.Reset(rng);
      const b2Profile& p = world->GetProfile();
      nonzero += p.step != 0.0f || p.solve != 0.0f || p.collide != 0.0f;
    }
    return nonzero;
  };
  ASSERT_FALSE(Box2DProfiling());
  EXPECT_EQ(profiled_steps(), 0) << "b2Timer still reads the clock: interposition not in effect";
  ASSERT_TRUE(SetBox2DProfiling(true));
  EXPECT_TRUE(Box2DProfiling());
  const int nonzero = profiled_steps();
  ASSERT_TRUE(SetBox2DProfiling(false));
  EXPECT_GT(nonzero, 0) << "profiling on, yet Box2D's profile stayed zero";
}

TEST(CartpoleBox2DTimer, TrajectoryIsBitIdenticalWithAndWithoutTimers) {
  Cartpole off_env, on_env;
  ASSERT_FALSE(Box2DProfiling());
  const uint64_t off = TrajectoryHash(off_env, GoldenPolicy(), 1000);
  ASSERT_TRUE(SetBox2DProfiling(true));
  const uint64_t on = TrajectoryHash(on_env, GoldenPolicy(), 1000);
  SetBox2DProfiling(false);
  EXPECT_EQ(on, off);
  EXPECT_EQ(off, kGoldenHash);
}

// The reference's replicate batches run on the replicate executor: each writes its own column,
// so the estimate, its covariance and the objective are the same bits on one thread and on two.
TEST(CartpoleReference, BitIdenticalForOneAndTwoThreads) {
  const LinearSoftmaxPolicy policy = GoldenPolicy();
  const std::function<Cartpole()> make_env = [] { return Cartpole(); };
  ReferenceSettings settings;
  settings.batch_size = 8;
  const StreamKey key{5, Hash64("reference threads")};
  const ReferenceEstimate one = EstimateReference(policy, make_env, key, settings, 1, 24);
  const ReferenceEstimate two = EstimateReference(policy, make_env, key, settings, 2, 24);
  ASSERT_EQ(one.replicates, 24);
  EXPECT_EQ(one.gradient, two.gradient);
  EXPECT_EQ(one.gradient_covariance, two.gradient_covariance);
  EXPECT_EQ(one.objective, two.objective);
  EXPECT_EQ(one.steps, two.steps);
  EXPECT_GT(one.gradient.norm(), 0.0);
}

}  // namespace
}  // namespace pgvar
