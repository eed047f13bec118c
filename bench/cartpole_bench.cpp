// Cart-pole step costs. Arg 1 = Box2D's step profiling on (its b2Timer clock reads, the library's
// default behaviour), 0 = off (pgvar's default; see envs/CARTPOLE_NOTES.md).
#include <box2d/box2d.h>
#include <benchmark/benchmark.h>

#include "cartpole.h"
#include "cartpole_analytic.h"

namespace pgvar {
namespace {

class ProfilingScope {
 public:
  explicit ProfilingScope(bool on) : before_(Box2DProfiling()) { SetBox2DProfiling(on); }
  ~ProfilingScope() { SetBox2DProfiling(before_); }
  ProfilingScope(const ProfilingScope&) = delete;
  ProfilingScope& operator=(const ProfilingScope&) = delete;

 private:
  bool before_;
};

// The bare b2World::Step of the env's world with a fixed +10 N on the cart, at the env's
// iteration counts. The state goes back to upright every 200 steps (one SetState, amortised)
// so the system stays in the range the env sees.
void BM_RawBox2DStep(benchmark::State& state) {
  const ProfilingScope profiling(state.range(0) != 0);
  Box2DCartpole physics;
  b2World* world = physics.world();
  b2Body* cart = physics.cart();
  const float dt = static_cast<float>(cartpole::kTau);
  const int vi = physics.def().velocity_iterations;
  const int pi = physics.def().position_iterations;
  int t = 0;
  for (auto _ : state) {
    cart->ApplyForceToCenter(b2Vec2(10.0f, 0.0f), true);
    world->Step(dt, vi, pi);
    if (++t == 200) {
      t = 0;
      physics.SetState(CartpoleObs{});
    }
  }
  benchmark::DoNotOptimize(cart->GetPosition().x);
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_RawBox2DStep)->ArgName("profiling")->Arg(0)->Arg(1);

// Env::Step with a fixed action, the termination check, and Reset when the episode ends.
template <class Env>
void EnvStep(benchmark::State& state) {
  Env env;
  Stream rng(StreamKey{1, Hash64("cartpole_bench")}, Purpose::kTest, 0, 0);
  env.Reset(rng);
  int64_t episodes = 0;
  for (auto _ : state) {
    const auto r = env.Step(1, rng);
    benchmark::DoNotOptimize(r.obs);
    if (r.terminal) {
      env.Reset(rng);
      ++episodes;
    }
  }
  state.SetItemsProcessed(state.iterations());
  state.counters["steps_per_episode"] =
      static_cast<double>(state.iterations()) / static_cast<double>(std::max<int64_t>(episodes, 1));
}

void BM_CartpoleEnvStep(benchmark::State& state) {
  const ProfilingScope profiling(state.range(0) != 0);
  EnvStep<Cartpole>(state);
}
BENCHMARK(BM_CartpoleEnvStep)->ArgName("profiling")->Arg(0)->Arg(1);

void BM_CartpoleAnalyticStep(benchmark::State& state) { EnvStep<CartpoleAnalytic>(state); }
BENCHMARK(BM_CartpoleAnalyticStep);

}  // namespace
}  // namespace pgvar
