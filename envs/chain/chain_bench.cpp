// Chain (NChain, n = 5, H = 20, slip 0.2, uniform tabular softmax over 5 x 2 logits): the
// layers and the cell-group matrix. Target: BM_ChainGroup/.../batch:64/threads:2,
// >= 100 M env steps/s.
#include <benchmark/benchmark.h>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/chain/chain.h"
#include "envs/chain/chain_groups.h"

namespace pgvar::bench {
namespace {

ChainDef Def() { return ChainDef{}; }  // states 5, slip 0.2, horizon 20, rewards 0 / 10 / 2

Stream BenchStream(const char* what) {
  return Stream(StreamKey{1, Hash64(what)}, Purpose::kTest, 0, 0);
}

// The floor: an episode's random numbers, per step 64 bits for the action (alias sampling) and
// one uniform for the slip, in its own stream.
void BM_ChainRandomFloor(benchmark::State& state) {
  const int horizon = Def().horizon;
  RandomFloor(state, "pgvar_bench|chain floor", horizon, [horizon](Stream& rng) {
    double sum = 0.0;
    for (int t = 0; t < horizon; ++t) {
      const uint64_t action_bits = rng.Bits();
      sum += static_cast<double>(action_bits & 1) + rng.Uniform();
    }
    return sum;
  });
}

// Layer 1: the env step alone (one uniform draw for the slip), actions from a fixed bit
// pattern, Reset at the horizon as the rollout does.
void BM_ChainEnvStep(benchmark::State& state) {
  ChainEnv env(Def());
  Stream rng = BenchStream("chain env step");
  env.Reset(rng);
  const int horizon = env.MaxSteps();
  uint64_t pattern = 0x9e3779b97f4a7c15ULL;
  int t = 0;
  int64_t episodes = 0;
  for (auto _ : state) {
    const StepResult<int> r = env.Step(static_cast<int>(pattern & 1), rng);
    benchmark::DoNotOptimize(r.reward);
    pattern = (pattern >> 1) | (pattern << 63);
    if (++t == horizon) {
      t = 0;
      env.Reset(rng);
      ++episodes;
    }
  }
  ReportRates(state, static_cast<double>(state.iterations()), static_cast<double>(episodes));
}

// Layer 2: the policy's sample and the tabular score bookkeeping of one step (what the rollout
// does per step: remember the visited index, add Rb_t and Db_t into the X and Y tables).
void BM_ChainPolicySampleScore(benchmark::State& state) {
  const ChainDef def = Def();
  const TabularSoftmax policy(ChainLogits(def));
  Stream rng = BenchStream("chain policy");
  Eigen::VectorXd wx = Eigen::VectorXd::Zero(policy.NumParams());
  Eigen::VectorXd wy = wx;
  std::vector<int> visits;
  visits.reserve(def.horizon);
  int s = 0;
  double rb = 0.0, db = 0.0;
  for (auto _ : state) {
    const int idx = policy.Index(s, policy.Sample(s, rng));
    visits.push_back(idx);
    wx[idx] += rb;
    wy[idx] += db;
    rb += 2.0;
    db += 1.0;
    s = s == def.states - 1 ? 0 : s + 1;
    if (static_cast<int>(visits.size()) == def.horizon) {
      visits.clear();
      rb = db = 0.0;
    }
  }
  benchmark::DoNotOptimize(wx.data());
  ReportRates(state, static_cast<double>(state.iterations()),
              static_cast<double>(state.iterations()) / def.horizon);
}

// Layer 3: BatchRollout::Run, one thread, one batch of N per iteration.
void BM_ChainRollout(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const ChainDef def = Def();
  const TabularSoftmax policy(ChainLogits(def));
  ChainEnv env(def);
  RunRolloutLayer(state, env, policy, n, "pgvar_bench|chain rollout");
}

// Layer 4: the cell group (see bench_common.h).
void BM_ChainGroup(benchmark::State& state) {
  const ChainDef def = Def();
  const TabularSoftmax policy(ChainLogits(def));
  const Eigen::VectorXd truth = Eigen::VectorXd::Constant(policy.NumParams(), 0.1);
  GroupBody(state, "chain", kGroupEpisodes, truth, [&](const GroupPlan& plan) {
    return RunGroup<ChainEnv>(plan, policy,
                              std::function<ChainEnv()>([&] { return ChainEnv(def); }));
  });
}

}  // namespace

void RegisterChainBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_ChainRandomFloor", BM_ChainRandomFloor), o, 256);
  Iters(benchmark::RegisterBenchmark("BM_ChainEnvStep", BM_ChainEnvStep), o, 1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_ChainPolicySampleScore", BM_ChainPolicySampleScore), o,
        1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_ChainRollout", BM_ChainRollout), o, 256)
      ->ArgName("batch")
      ->Arg(64);
  GroupMatrix(Iters(benchmark::RegisterBenchmark("BM_ChainGroup", BM_ChainGroup), o, 1));
}
PGVAR_BENCHMARKS(10, RegisterChainBenchmarks);

}  // namespace pgvar::bench
