// LQR, the double integrator (n = 2, m = 1, H = 20, W = 1e-3 I, x0_cov = 0.1 I,
// K = [0.8, 1.2], log_std = -1; the fixed-size instantiation of lqr_groups.h): the layers, the
// cell-group matrix, and the floor of its random numbers. Target: the rollout within 2x
// of BM_LqrNormalsFloor, the cost of exactly the normals an episode draws (lqr_env.h: rank x0_cov
// at the reset; per step m for the policy and rank W for the noise, none on the last step
// without a final cost) from the repo's streams, one stream per episode as the rollout makes.
#include <benchmark/benchmark.h>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "envs/lqr/lqr.h"
#include "envs/lqr/lqr_env.h"
#include "envs/lqr/lqr_groups.h"

namespace pgvar::bench {
namespace {

Eigen::VectorXd Theta() { return Eigen::Vector3d(0.8, 1.2, -1); }

Stream BenchStream(const char* what) {
  return Stream(StreamKey{1, Hash64(what)}, Purpose::kTest, 0, 0);
}

// Layer 1: the env step alone (its noise draws included), actions from a fixed cycle, Reset at
// the horizon as the rollout does.
void BM_LqrEnvStep(benchmark::State& state) {
  Lqr21Env env(DoubleIntegratorDef());
  Stream rng = BenchStream("lqr env step");
  env.Reset(rng);
  const int horizon = env.MaxSteps();
  Lqr21Env::Action actions[4];
  for (int k = 0; k < 4; ++k) actions[k].u[0] = actions[k].eps[0] = 0.3 * (k - 1.5);
  int t = 0;
  int64_t episodes = 0;
  for (auto _ : state) {
    const StepResult<Lqr21Env::Observation> r = env.Step(actions[t & 3], rng);
    benchmark::DoNotOptimize(r.reward);
    if (++t == horizon) {
      t = 0;
      env.Reset(rng);
      ++episodes;
    }
  }
  ReportRates(state, static_cast<double>(state.iterations()), static_cast<double>(episodes));
}

// Layer 2: the policy's sample and the score additions of one step as the rollout does them
// (S, X with Rb_t and Y with Db_t), on a fixed cycle of states.
void BM_LqrPolicySampleScore(benchmark::State& state) {
  const Lqr21Policy policy(2, 1, Theta());
  Stream rng = BenchStream("lqr policy");
  Eigen::VectorXd s = Eigen::VectorXd::Zero(3), xi = s, yi = s;
  const Lqr21Policy::Observation states[4] = {{1, 0}, {0.5, -0.3}, {-0.2, 0.4}, {0.1, 0.1}};
  int k = 0;
  double rb = 0.0, db = 0.0;
  for (auto _ : state) {
    const Lqr21Policy::Observation& x = states[k & 3];
    const auto a = policy.Sample(x, rng);
    policy.AddScore(x, a, 1.0, s);
    policy.AddScore(x, a, rb, xi);
    policy.AddScore(x, a, db, yi);
    rb -= 0.5;
    db += 1.0;
    if (++k == 20) k = 0, rb = db = 0.0;
  }
  benchmark::DoNotOptimize(s.data());
  benchmark::DoNotOptimize(xi.data());
  benchmark::DoNotOptimize(yi.data());
  ReportRates(state, static_cast<double>(state.iterations()),
              static_cast<double>(state.iterations()) / 20);
}

// Layer 3: BatchRollout::Run, one thread, one batch of N per iteration.
void BM_LqrRollout(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const Lqr21Policy policy(2, 1, Theta());
  Lqr21Env env(DoubleIntegratorDef());
  RunRolloutLayer(state, env, policy, n, "pgvar_bench|lqr rollout");
}

// The floor: exactly the standard normals one batch of 64 episodes draws, from one stream per
// episode (keyed as the rollout keys them), and nothing else. Items are env steps.
void BM_LqrNormalsFloor(benchmark::State& state) {
  const Lqr21Env env(DoubleIntegratorDef());
  const int horizon = env.MaxSteps(), m = env.ActionDim();
  const int reset = env.ResetNormals(), per_step = m + env.StepNormals();
  const int last = m + (env.PaysFinal() ? env.StepNormals() : 0);
  const int n = 64;
  const StreamKey key{7, Hash64("pgvar_bench|lqr floor")};
  uint64_t replicate = 0;
  double sum = 0.0;
  for (auto _ : state) {
    for (int i = 0; i < n; ++i) {
      Stream rng(key, Purpose::kBatch, replicate, static_cast<uint64_t>(i));
      for (int k = 0; k < reset; ++k) sum += rng.Normal();
      for (int t = 0; t < horizon - 1; ++t)
        for (int k = 0; k < per_step; ++k) sum += rng.Normal();
      for (int k = 0; k < last; ++k) sum += rng.Normal();
    }
    ++replicate;
    benchmark::DoNotOptimize(sum);
  }
  ReportRates(state, static_cast<double>(state.iterations()) * n * horizon,
              static_cast<double>(state.iterations()) * n);
  state.counters["normals_per_step"] =
      static_cast<double>(reset + (horizon - 1) * per_step + last) / horizon;
}

// Layer 4: the cell group (see bench_common.h).
void BM_LqrGroup(benchmark::State& state) {
  const LqrDef def = DoubleIntegratorDef();
  const Lqr21Policy policy(2, 1, Theta());
  const Eigen::VectorXd truth = Eigen::VectorXd::Constant(policy.NumParams(), 0.1);
  GroupBody(state, "lqr", kGroupEpisodes, truth, [&](const GroupPlan& plan) {
    return RunGroup<Lqr21Env>(plan, policy,
                              std::function<Lqr21Env()>([&] { return Lqr21Env(def); }));
  });
}

}  // namespace

void RegisterLqrBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_LqrEnvStep", BM_LqrEnvStep), o, 1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_LqrPolicySampleScore", BM_LqrPolicySampleScore), o,
        1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_LqrRollout", BM_LqrRollout), o, 256)
      ->ArgName("batch")
      ->Arg(64);
  Iters(benchmark::RegisterBenchmark("BM_LqrNormalsFloor", BM_LqrNormalsFloor), o, 256);
  GroupMatrix(Iters(benchmark::RegisterBenchmark("BM_LqrGroup", BM_LqrGroup), o, 1));
}
PGVAR_BENCHMARKS(10, RegisterLqrBenchmarks);

}  // namespace pgvar::bench
