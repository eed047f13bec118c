// pgvar train's iteration (src/train/train.cpp, TrainOnce): one gradient estimate and one step,
// per iteration, with the evaluations only at the first and the last of 512 iterations.
//   BM_TrainIteration/env:E/batch:N/in_place:I   E: 0 the bandit10, 1 chain5, 2 FrozenLake-v1;
//   N = 1 or 16; I: 1 the env's parameters set in place at each step (pgvar train's path), 0 the
//   env rebuilt at each step (the path before, TrainSettings::rebuild_each_step).
// Seconds per iteration; the overhead outside the rollout is what N = 1 costs beyond 1/16 of
// N = 16's rollout share, (16 t_1 - t_16) / 15, for an env whose rollout is linear in N.
#include <benchmark/benchmark.h>

#include <nlohmann/json.hpp>

#include "bench/bench_common.h"
#include "train/train.h"
#include "train/train_config.h"

namespace pgvar::bench {
namespace {

nlohmann::json EnvSpec(int64_t which) {
  if (which == 0)
    return {{"name", "bandit"},
            {"means", {0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9}},
            {"stddev", 1.0}};
  if (which == 1) return {{"name", "chain"}};
  return {{"name", "tabular"}, {"preset", "FrozenLake-v1"}};
}

constexpr int kIterations = 512;

void BM_TrainIteration(benchmark::State& state) {
  const int n = static_cast<int>(state.range(1));
  TrainConfig config = ParseTrainConfig({{"seed", 7},
                                         {"batch_sizes", {n}},
                                         {"reward_offsets", {0}},
                                         {"baselines", {"none"}},
                                         {"reward_to_go", {true}},
                                         {"envs", {EnvSpec(state.range(0))}},
                                         {"train",
                                          {{"iterations", kIterations},
                                           {"seeds", 2},
                                           {"eval_every", kIterations},
                                           {"learning_rates", {0.01}}}}});
  config.train.rebuild_each_step = state.range(2) == 0;
  const std::vector<TrainRun> runs = PlanTraining(config);
  for (auto _ : state) {
    const TrainCurve c = TrainOnce(config, runs.at(0), 0);
    benchmark::DoNotOptimize(c.objective.data());
  }
  state.counters["seconds_per_iteration"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kIterations,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

}  // namespace

void RegisterTrainBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_TrainIteration", BM_TrainIteration), o, 2)
      ->ArgNames({"env", "batch", "in_place"})
      ->ArgsProduct({{0, 1, 2}, {1, 16}, {0, 1}})
      ->Unit(benchmark::kMillisecond);
}
PGVAR_BENCHMARKS(80, RegisterTrainBenchmarks);

}  // namespace pgvar::bench
