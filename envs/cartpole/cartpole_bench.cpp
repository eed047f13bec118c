// Cart-pole on Box2D (Cartpole) and on the classic equations (CartpoleAnalytic): the layers,
// the rollout-and-score core per env step (BM_CartpoleRolloutScore, softmax and
// gaussian, target <= 1.10x BM_RawBox2DStep) and the cell-group matrix (linear softmax, W = 0:
// the uniform random policy, ~21 steps an episode).
//
// Arg profiling: 1 = Box2D's step profiling on (its b2Timer clock reads, the library's default
// behaviour), 0 = off (pgvar's default; see envs/cartpole/CARTPOLE_NOTES.md). Everything else runs
// with pgvar's default (off). Arg policy: 0 = linear softmax (discrete), 1 = linear Gaussian.
#include <benchmark/benchmark.h>
#include <box2d/box2d.h>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/cartpole_groups.h"
#include "envs/cartpole/linear_policy.h"

namespace pgvar::bench {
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

Stream BenchStream(const char* what) {
  return Stream(StreamKey{1, Hash64(what)}, Purpose::kTest, 0, 0);
}

// Seconds per env step, next to items_per_second: what the 1.10x target is stated in.
void ReportPerStep(benchmark::State& state, double steps) {
  state.counters["seconds_per_step"] =
      benchmark::Counter(steps, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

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

// Layer 1: Env::Step with a fixed action, the termination check, and Reset when the episode
// ends.
template <class Env>
void EnvStep(benchmark::State& state) {
  Env env;
  Stream rng = BenchStream("cartpole_bench");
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

void BM_CartpoleAnalyticStep(benchmark::State& state) { EnvStep<CartpoleAnalytic>(state); }

// 256 observations of random-action episodes, for the policy layer.
std::vector<CartpoleObs> Observations() {
  CartpoleAnalytic env;
  Stream rng = BenchStream("cartpole observations");
  std::vector<CartpoleObs> out;
  CartpoleObs obs = env.Reset(rng);
  while (out.size() < 256) {
    out.push_back(obs);
    const auto r = env.Step(static_cast<int>(rng.Bits() & 1), rng);
    obs = r.terminal ? env.Reset(rng) : r.obs;
  }
  return out;
}

// Layer 2: Sample and the dense score of one step as the rollout does it (AddScore into S_i,
// X_i and Y_i), over recorded observations.
template <class P>
void PolicySampleScore(benchmark::State& state, const P& policy) {
  const std::vector<CartpoleObs> obs = Observations();
  Stream rng = BenchStream("cartpole policy");
  Eigen::VectorXd s = Eigen::VectorXd::Zero(policy.NumParams()), xi = s, yi = s;
  size_t k = 0;
  double rb = 0.0;
  for (auto _ : state) {
    const CartpoleObs& o = obs[k];
    const auto a = policy.Sample(o, rng);
    policy.AddScore(o, a, 1.0, s);
    policy.AddScore(o, a, rb, xi);
    policy.AddScore(o, a, static_cast<double>(k), yi);
    rb += 1.0;
    if (++k == obs.size()) {
      k = 0;
      rb = 0.0;
    }
  }
  benchmark::DoNotOptimize(s.data());
  benchmark::DoNotOptimize(xi.data());
  benchmark::DoNotOptimize(yi.data());
  ReportRates(state, static_cast<double>(state.iterations()), 0.0);
}

void BM_CartpolePolicySampleScore(benchmark::State& state) {
  if (state.range(0) == 0)
    PolicySampleScore(state, LinearSoftmaxPolicy());
  else
    PolicySampleScore(state, GaussianLinearPolicy());
}

// Layer 3: BatchRollout::Run, one thread, one batch of N per iteration, per env step.
template <class Env, class P>
void RolloutScore(benchmark::State& state, const P& policy) {
  const int n = static_cast<int>(state.range(1));
  Env env;
  const double steps = RunRolloutLayer(state, env, policy, n, "pgvar_bench|cartpole rollout");
  ReportPerStep(state, steps);
}

void BM_CartpoleRolloutScore(benchmark::State& state) {
  if (state.range(0) == 0)
    RolloutScore<Cartpole>(state, LinearSoftmaxPolicy());
  else
    RolloutScore<CartpoleContinuous>(state, GaussianLinearPolicy());
}

void BM_CartpoleAnalyticRolloutScore(benchmark::State& state) {
  if (state.range(0) == 0)
    RolloutScore<CartpoleAnalytic>(state, LinearSoftmaxPolicy());
  else
    RolloutScore<CartpoleAnalyticContinuous>(state, GaussianLinearPolicy());
}

// Layer 4: the cell group (see bench_common.h), linear softmax.
template <class Env>
void Group(benchmark::State& state, const char* what, int64_t episodes) {
  const LinearSoftmaxPolicy policy;
  const Eigen::VectorXd truth = Eigen::VectorXd::Constant(policy.NumParams(), 0.1);
  GroupBody(state, what, episodes, truth, [&](const GroupPlan& plan) {
    return RunGroup<Env>(plan, policy, std::function<Env()>([] { return Env(); }));
  });
}

void BM_CartpoleGroup(benchmark::State& state) {
  Group<Cartpole>(state, "cartpole", kGroupEpisodes);
}
void BM_CartpoleAnalyticGroup(benchmark::State& state) {
  Group<CartpoleAnalytic>(state, "cartpole_analytic", kGroupEpisodes);
}

}  // namespace

void RegisterCartpoleBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_RawBox2DStep", BM_RawBox2DStep), o, 1 << 14)
      ->ArgName("profiling")
      ->Arg(0)
      ->Arg(1);
  Iters(benchmark::RegisterBenchmark("BM_CartpoleEnvStep", BM_CartpoleEnvStep), o, 1 << 14)
      ->ArgName("profiling")
      ->Arg(0)
      ->Arg(1);
  Iters(benchmark::RegisterBenchmark("BM_CartpoleAnalyticStep", BM_CartpoleAnalyticStep), o,
        1 << 16);
  Iters(benchmark::RegisterBenchmark("BM_CartpolePolicySampleScore", BM_CartpolePolicySampleScore),
        o, 1 << 16)
      ->ArgName("policy")
      ->Arg(0)
      ->Arg(1);
  Iters(benchmark::RegisterBenchmark("BM_CartpoleRolloutScore", BM_CartpoleRolloutScore), o, 16)
      ->ArgNames({"policy", "batch"})
      ->ArgsProduct({{0, 1}, {64}});
  Iters(benchmark::RegisterBenchmark("BM_CartpoleAnalyticRolloutScore",
                                     BM_CartpoleAnalyticRolloutScore),
        o, 64)
      ->ArgNames({"policy", "batch"})
      ->ArgsProduct({{0, 1}, {64}});
  GroupMatrix(Iters(benchmark::RegisterBenchmark("BM_CartpoleGroup", BM_CartpoleGroup), o, 1));
  GroupMatrix(Iters(
      benchmark::RegisterBenchmark("BM_CartpoleAnalyticGroup", BM_CartpoleAnalyticGroup), o, 1));
}
PGVAR_BENCHMARKS(10, RegisterCartpoleBenchmarks);

}  // namespace pgvar::bench
