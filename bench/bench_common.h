// Shared pieces of pgvar_bench: options, counters, and the cell-group benchmark every env runs.
//
// Benchmarks are registered from main() (bench/main.cpp), not by static BENCHMARK macros, so
// that an option can change how they are registered: with --pgvar_fixed every benchmark runs a
// fixed iteration count chosen here, which makes a run a fixed workload whose instruction count
// (valgrind --tool=callgrind, scripts/bench-regress --callgrind) depends on the code only.
//
// Names: <family>/<arg>:<value>/..., with ArgNames, so that the JSON says what was measured.
// Layers, so that a regression can be located:
//   ...EnvStep            the environment's Step alone (Reset when an episode ends);
//   ...PolicySampleScore  the policy's Sample and the score bookkeeping the rollout does per step;
//   ...Rollout            BatchRollout::Run, one batch, one thread: env + policy + score sums;
//   ...Group              pgvar::RunGroup: rollouts, estimates and statistics of a cell group,
//                         OpenMP, timed as wall time. The full matrix: rtg (0 = full return,
//                         1 = reward-to-go) x baseline (0 = none, 1 = loo; loo needs N >= 2)
//                         x batch (1, 64, 1024) x threads (1, 2).
//   Sweep                 the whole `pgvar sweep` path, config text to in-memory report, on one
//                         small cell per env (bench/sweep_bench.cpp), threads (1, 2).
// Rates: items_per_second = env steps/s (SetItemsProcessed), samples_per_second = episodes/s
// (one episode is one sample of the single-episode gradient estimator).
#pragma once

#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <Eigen/Core>
#include <algorithm>
#include <cstdint>
#include <functional>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "core/baseline.h"
#include "core/group.h"
#include "core/rng.h"
#include "core/rollout.h"

namespace pgvar::bench {

struct Options {
  bool fixed = false;  // --pgvar_fixed: fixed iteration counts (for instruction counting)
};

// Applies the fixed iteration count when asked for; otherwise the time-based default.
inline benchmark::internal::Benchmark* Iters(benchmark::internal::Benchmark* b, const Options& o,
                                             int64_t fixed_iterations) {
  if (o.fixed) b->Iterations(std::max<int64_t>(1, fixed_iterations));
  return b;
}

// The rate counters: env steps as items, episodes as samples.
inline void ReportRates(benchmark::State& state, double steps, double episodes) {
  state.SetItemsProcessed(static_cast<int64_t>(steps));
  if (episodes <= 0) return;  // a per-step layer: no episodes
  state.counters["samples_per_second"] = benchmark::Counter(episodes, benchmark::Counter::kIsRate);
  state.counters["steps_per_episode"] = steps / episodes;
}

inline const char* EstimatorName(int64_t rtg) { return rtg ? "reward_to_go" : "full_return"; }
inline const char* BaselineArgName(int64_t b) { return b ? "loo" : "none"; }

// Registers the rtg x baseline x batch x threads matrix on `b` (loo only where N >= 2).
inline benchmark::internal::Benchmark* GroupMatrix(benchmark::internal::Benchmark* b) {
  return b->ArgNames({"rtg", "baseline", "batch", "threads"})
      ->ArgsProduct({{0, 1}, {0}, {1, 64, 1024}, {1, 2}})
      ->ArgsProduct({{0, 1}, {1}, {64, 1024}, {1, 2}})
      ->UseRealTime()
      ->Unit(benchmark::kMillisecond);
}

// The plan of one cell group with one variant, as MeasureGroup (src/sweep/sweep.cpp) fills it.
inline GroupPlan MakePlan(const std::string& what, int batch, int64_t replicates, int threads,
                          bool rtg, bool loo, const Eigen::VectorXd& truth) {
  GroupPlan plan;
  plan.key = {7, Hash64(fmt::format("pgvar_bench|{}|N={}", what, batch))};
  plan.batch_size = batch;
  plan.replicates = replicates;
  plan.threads = threads;
  Variant v;
  v.baseline.kind = loo ? BaselineKind::kLoo : BaselineKind::kNone;
  v.reward_to_go = rtg;
  plan.variants = {v};
  plan.optimal_b = {0.0};
  plan.truths = {truth};
  plan.needs = NeedsOf(plan.variants);
  return plan;
}

// Episodes an iteration of a group benchmark asks for, at least: at N = 64 that is 256
// replicates, BlockCount's 32 blocks, as many as the sweep's cells have (scripts/sweep-vs-bench).
// With 4 blocks on 2 threads, one vCPU slowed to half speed by the host left the other idle at
// the end of every iteration: the cart-pole group fell from 2.1 to 1.3-1.5 M steps/s while the
// sweep stayed at 2.0, a disagreement CI saw.
inline constexpr int64_t kGroupEpisodes = int64_t{1} << 14;

// Replicates per iteration: about `episodes` episodes, and at least 16 batches (2 blocks of
// replicates, so that 2 threads have a block each).
inline int64_t ReplicatesFor(int64_t episodes, int batch) {
  return std::max<int64_t>(16, episodes / batch);
}

// The body of every ...Group benchmark: RunGroup over the plan given by the benchmark's args.
// `run(plan)` runs the group; `episodes` sizes an iteration (see ReplicatesFor).
inline void GroupBody(benchmark::State& state, const std::string& what, int64_t episodes,
                      const Eigen::VectorXd& truth,
                      const std::function<GroupResult(const GroupPlan&)>& run) {
  const bool rtg = state.range(0) != 0;
  const bool loo = state.range(1) != 0;
  const int batch = static_cast<int>(state.range(2));
  const int threads = static_cast<int>(state.range(3));
  const GroupPlan plan =
      MakePlan(what, batch, ReplicatesFor(episodes, batch), threads, rtg, loo, truth);
  double steps = 0, eps = 0;
  for (auto _ : state) {
    const GroupResult r = run(plan);
    benchmark::DoNotOptimize(r.variants[0].all.Mean().data());
    steps += r.steps;
    eps += r.episodes;
  }
  ReportRates(state, steps, eps);
  state.SetLabel(fmt::format("{} {} N={} threads={}", EstimatorName(rtg), BaselineArgName(loo),
                             batch, threads));
}

// The floor of an env: exactly the random numbers one batch of 64 episodes draws, from one stream
// per episode made as BatchRollout::Run makes them (EpisodeStreams), and nothing else.
// `draw(rng)` draws one episode's numbers and returns something of them to keep; items are the
// episode's `steps` env steps.
template <class Draw>
void RandomFloor(benchmark::State& state, const char* what, int steps, Draw draw) {
  constexpr int n = 64;
  const StreamKey key{7, Hash64(what)};
  uint64_t replicate = 0;
  double sum = 0.0;
  for (auto _ : state) {
    EpisodeStreams streams(key, Purpose::kBatch, replicate++);
    for (int first = 0; first < n; first += EpisodeStreams::kWidth) {
      streams.Fill(static_cast<uint64_t>(first), EpisodeStreams::kWidth);
      for (int j = 0; j < EpisodeStreams::kWidth; ++j) {
        Stream rng(streams, j);
        sum += draw(rng);
      }
    }
    benchmark::DoNotOptimize(sum);
  }
  ReportRates(state, static_cast<double>(state.iterations()) * n * steps,
              static_cast<double>(state.iterations()) * n);
}

// Each file registers its own benchmarks: `PGVAR_BENCHMARKS(rank, RegisterXBenchmarks);` at
// namespace scope enters RegisterX in the list main() calls once the flags are read, in increasing
// rank (ties by name), so a new env's benchmark file is the only bench file it touches. Ranks:
// 10 the envs' layers, 90 the whole sweep path.
using Registrar = void (*)(const Options&);
struct Registration {
  int rank;
  std::string name;
  Registrar registrar;
};
inline std::vector<Registration>& Registrations() {
  static std::vector<Registration> all;
  return all;
}
inline bool AddRegistrar(int rank, const char* name, Registrar registrar) {
  Registrations().push_back({rank, name, registrar});
  return true;
}
inline void RegisterAll(const Options& o) {
  std::vector<Registration> all = Registrations();
  std::sort(all.begin(), all.end(), [](const Registration& a, const Registration& b) {
    return std::tie(a.rank, a.name) < std::tie(b.rank, b.name);
  });
  for (const Registration& r : all) r.registrar(o);
}
#define PGVAR_BENCHMARKS(rank, function)                    \
  [[maybe_unused]] const bool pgvar_registered_##function = \
      ::pgvar::bench::AddRegistrar(rank, #function, &function)

// Layer 3, one thread: BatchRollout::Run of batches of n episodes on `env`, with streams
// keyed by `tag`. Returns the env steps done, after reporting the rates.
template <class Env, class P>
double RunRolloutLayer(benchmark::State& state, Env& env, const P& policy, int n, const char* tag) {
  const BatchRollout<Env, P> rollout(policy, BatchNeeds{}, nullptr, 0);
  RolloutScratch<typename Env::Observation, typename Env::Action> scratch;
  BatchSums sums;
  const StreamKey key{7, Hash64(tag)};
  uint64_t replicate = 0;
  double steps = 0;
  for (auto _ : state) {
    rollout.Run(env, key, replicate++, n, scratch, sums);
    benchmark::DoNotOptimize(sums.a1.data());
    steps += sums.steps;
  }
  ReportRates(state, steps, static_cast<double>(state.iterations()) * n);
  return steps;
}

}  // namespace pgvar::bench
