// The tabular env: the layers and the cell-group matrix on two tables, and the exact oracle.
//   table:0  FrozenLake-v1 (4x4, slippery, H = 100, uniform policy: episodes end early, 7.6
//            steps on average), what users run;
//   table:1  the default chain as a table (chain_table.h: 5 states, 2 actions, 2 branches each,
//            H = 20), the same MDP as BM_ChainRollout runs, so that the two rollouts' costs per
//            step compare like for like (target: within 1.5x of the chain's).
// The floor draws what a step of either draws: 64 bits for the action, 64 for the branch.
#include <benchmark/benchmark.h>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/chain/chain_table.h"
#include "envs/tabular/tabular_env.h"
#include "envs/tabular/tabular_grids.h"
#include "envs/tabular/tabular_groups.h"
#include "envs/tabular/tabular_oracle.h"

namespace pgvar::bench {
namespace {

TabularDef Table(int64_t which) {
  return which == 0 ? *TabularPreset("FrozenLake-v1") : ChainTable(ChainDef{});
}

// The floor: per step two 64-bit draws (action, branch) in the episode's own stream, 20 steps.
void BM_TabularRandomFloor(benchmark::State& state) {
  constexpr int kSteps = 20;
  RandomFloor(state, "pgvar_bench|tabular floor", kSteps, [](Stream& rng) {
    uint64_t sum = 0;
    for (int t = 0; t < kSteps; ++t) sum += (rng.Bits() & 1) + (rng.Bits() >> 63);
    return static_cast<double>(sum);
  });
}

// Layer 1: the env step alone, actions from a fixed bit pattern, Reset when an episode ends.
void BM_TabularEnvStep(benchmark::State& state) {
  const TabularDef def = Table(state.range(0));
  TabularEnv env(std::make_shared<const TabularSampler>(def));
  Stream rng(StreamKey{1, Hash64("tabular env step")}, Purpose::kTest, 0, 0);
  env.Reset(rng);
  uint64_t pattern = 0x9e3779b97f4a7c15ULL;
  int t = 0;
  int64_t episodes = 0;
  for (auto _ : state) {
    const StepResult<int> r = env.Step(static_cast<int>(pattern % def.actions), rng);
    benchmark::DoNotOptimize(r.reward);
    pattern = (pattern >> 2) | (pattern << 62);
    if (r.terminal || ++t == def.horizon) {
      t = 0;
      env.Reset(rng);
      ++episodes;
    }
  }
  ReportRates(state, static_cast<double>(state.iterations()), static_cast<double>(episodes));
}

// Layer 3: BatchRollout::Run, one thread, one batch of N per iteration.
void BM_TabularRollout(benchmark::State& state) {
  const TabularDef def = Table(state.range(0));
  const TabularSoftmax policy(TabularLogits(def));
  TabularEnv env(std::make_shared<const TabularSampler>(def));
  RunRolloutLayer(state, env, policy, static_cast<int>(state.range(1)),
                  "pgvar_bench|tabular rollout");
}

// Layer 4: the cell group on FrozenLake-v1 (see bench_common.h).
void BM_TabularGroup(benchmark::State& state) {
  const TabularDef def = Table(0);
  const TabularSoftmax policy(TabularLogits(def));
  const auto sampler = std::make_shared<const TabularSampler>(def);
  const Eigen::VectorXd truth = Eigen::VectorXd::Constant(policy.NumParams(), 0.01);
  // 16x the usual episodes (4096 replicates at N = 64): FrozenLake's episodes are 7.6 steps and
  // its 64 parameters make a group's fixed cost (accumulators of 64^2, their merge, warm-up) weigh
  // more per step than the chain's; at 1024 replicates it cost 10% (the sweep at R = 1024 and at
  // R = 16384: 25.1 and 27.4 M steps/s), so the iteration is as long as the sweep case's blocks.
  GroupBody(state, "tabular", 16 * kGroupEpisodes, truth, [&](const GroupPlan& plan) {
    return RunGroup<TabularEnv>(plan, policy,
                                std::function<TabularEnv()>([&] { return TabularEnv(sampler); }));
  });
}

// The exact covariance of the plain full-return estimator on FrozenLake8x8-v1 at H = 200 (256
// parameters): the oracle's second-moment program, what one exact cell costs.
void BM_TabularOracleCovariance(benchmark::State& state) {
  const TabularOracle oracle(*TabularPreset("FrozenLake8x8-v1"));
  for (auto _ : state) {
    const Result<Eigen::MatrixXd> cov = oracle.EpisodeCovariance({});
    benchmark::DoNotOptimize(cov->data());
  }
}

}  // namespace

void RegisterTabularBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_TabularRandomFloor", BM_TabularRandomFloor), o, 256);
  Iters(benchmark::RegisterBenchmark("BM_TabularEnvStep", BM_TabularEnvStep), o, 1 << 18)
      ->ArgName("table")
      ->DenseRange(0, 1);
  Iters(benchmark::RegisterBenchmark("BM_TabularRollout", BM_TabularRollout), o, 256)
      ->ArgNames({"table", "batch"})
      ->Args({0, 64})
      ->Args({1, 64});
  GroupMatrix(Iters(benchmark::RegisterBenchmark("BM_TabularGroup", BM_TabularGroup), o, 1));
  Iters(benchmark::RegisterBenchmark("BM_TabularOracleCovariance", BM_TabularOracleCovariance), o,
        1)
      ->Unit(benchmark::kSecond)
      ->Iterations(1);
}
PGVAR_BENCHMARKS(10, RegisterTabularBenchmarks);

}  // namespace pgvar::bench
