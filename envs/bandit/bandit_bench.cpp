// Bandit (K = 10 arms, means 0.1 a, stddev 1, uniform softmax): the layers, the cell-group
// matrix, the target benchmark (BM_BanditRolloutScore: the whole sweep path, N = 64,
// loo) and a plain reference loop doing that work with std::mt19937_64, in the same binary.
#include <benchmark/benchmark.h>

#include <nlohmann/json.hpp>
#include <random>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/bandit/bandit.h"
#include "envs/bandit/bandit_groups.h"
#include "model/env_model.h"
#include "sweep/sweep.h"

namespace pgvar::bench {
namespace {

constexpr int kArms = 10;
constexpr int kBatch = 64;
constexpr int kReplicates = 4096;  // batches per iteration of BM_BanditRolloutScore

nlohmann::json BanditSpec() {
  std::vector<double> means;
  for (int a = 0; a < kArms; ++a) means.push_back(0.1 * a);
  return {{"name", "bandit"}, {"means", means}, {"stddev", 1.0}};
}

BanditDef Def() {
  BanditDef def;
  for (int a = 0; a < kArms; ++a) def.means.push_back(0.1 * a);
  def.stddev.assign(kArms, 1.0);
  return def;
}

Stream BenchStream(const char* what) {
  return Stream(StreamKey{1, Hash64(what)}, Purpose::kTest, 0, 0);
}

// The target: MeasureGroup (what `pgvar sweep` runs per cell group), N = 64, loo.
// Unchanged since the foundation, so the regression gate can compare it with older commits.
void BM_BanditRolloutScore(benchmark::State& state) {
  const auto env = pgvar::MakeEnv(BanditSpec(), "bench");
  const int threads = static_cast<int>(state.range(0));
  const std::vector<pgvar::Variant> loo = {{{pgvar::BaselineKind::kLoo}, false, 0.0}};
  uint64_t seed = 0;
  for (auto _ : state) {
    auto cells = pgvar::MeasureGroup(*env, kBatch, kReplicates, ++seed, threads, loo);
    benchmark::DoNotOptimize(cells[0].stats.Mean().data());
  }
  const double samples = static_cast<double>(state.iterations()) * kReplicates * kBatch;
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["samples_per_second"] = benchmark::Counter(samples, benchmark::Counter::kIsRate);
}

// The reference: one thread, std::mt19937_64, std::discrete_distribution and
// std::normal_distribution, the loo estimate of each batch summed into a mean.
void BM_BanditReferenceMt19937(benchmark::State& state) {
  std::vector<double> means, pi(kArms, 1.0 / kArms);
  for (int a = 0; a < kArms; ++a) means.push_back(0.1 * a);
  std::mt19937_64 gen(1);
  std::discrete_distribution<int> arm(pi.begin(), pi.end());
  std::normal_distribution<double> noise(0.0, 1.0);
  std::vector<int> arms(kBatch);
  std::vector<double> rewards(kBatch), grad(kArms, 0.0);
  for (auto _ : state) {
    for (int r = 0; r < kReplicates; ++r) {
      double total = 0.0;
      for (int i = 0; i < kBatch; ++i) {
        arms[i] = arm(gen);
        rewards[i] = means[arms[i]] + noise(gen);
        total += rewards[i];
      }
      for (int i = 0; i < kBatch; ++i) {
        const double w = (rewards[i] - (total - rewards[i]) / (kBatch - 1)) / kBatch;
        for (int k = 0; k < kArms; ++k) grad[k] += ((k == arms[i]) - pi[k]) * w;
      }
    }
    benchmark::DoNotOptimize(grad.data());
  }
  const double samples = static_cast<double>(state.iterations()) * kReplicates * kBatch;
  state.SetItemsProcessed(static_cast<int64_t>(samples));
  state.counters["samples_per_second"] = benchmark::Counter(samples, benchmark::Counter::kIsRate);
}

// The floor: an episode's random numbers, 64 bits for the policy's arm (alias sampling) and one
// normal for the reward, in its own stream (one Philox block almost always).
void BM_BanditRandomFloor(benchmark::State& state) {
  RandomFloor(state, "pgvar_bench|bandit floor", 1, [](Stream& rng) {
    const uint64_t arm_bits = rng.Bits();
    return static_cast<double>(arm_bits & 1) + rng.Normal();
  });
}

// Layer 1: the env step alone (one Gaussian reward draw), arms in turn.
void BM_BanditEnvStep(benchmark::State& state) {
  BanditEnv env(Def());
  Stream rng = BenchStream("bandit env step");
  int arm = 0;
  for (auto _ : state) {
    const StepResult<int> r = env.Step(arm, rng);
    benchmark::DoNotOptimize(r.reward);
    arm = arm == kArms - 1 ? 0 : arm + 1;
  }
  ReportRates(state, static_cast<double>(state.iterations()),
              static_cast<double>(state.iterations()));
}

// Layer 2: the policy's sample and the tabular score bookkeeping of one step (the rollout adds
// the episode's weights into the visited (s, a) index of its tables).
void BM_BanditPolicySampleScore(benchmark::State& state) {
  const TabularSoftmax policy = BanditPolicy(Def());
  Stream rng = BenchStream("bandit policy");
  Eigen::VectorXd w1 = Eigen::VectorXd::Zero(policy.NumParams());
  Eigen::VectorXd wr = w1, wd = w1;
  double reward = 0.0;
  for (auto _ : state) {
    const int idx = policy.Index(0, policy.Sample(0, rng));
    w1[idx] += 1.0;
    wr[idx] += reward;
    wd[idx] += 1.0;
    reward += 0.5;
  }
  benchmark::DoNotOptimize(wr.data());
  ReportRates(state, static_cast<double>(state.iterations()),
              static_cast<double>(state.iterations()));
}

// Layer 3: BatchRollout::Run, one thread, one batch of N per iteration (no per-step needs:
// none, loo, full return and reward-to-go all come from the same sums).
void BM_BanditRollout(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const TabularSoftmax policy = BanditPolicy(Def());
  BanditEnv env(Def());
  RunRolloutLayer(state, env, policy, n, "pgvar_bench|bandit rollout");
}

// Layer 4: the cell group (see bench_common.h).
void BM_BanditGroup(benchmark::State& state) {
  const BanditDef def = Def();
  const TabularSoftmax policy = BanditPolicy(def);
  const BanditOracle oracle(def);
  GroupBody(state, "bandit", 4 * kGroupEpisodes, oracle.Gradient(0.0), [&](const GroupPlan& plan) {
    return RunGroup<BanditEnv>(plan, policy,
                               std::function<BanditEnv()>([&] { return BanditEnv(def); }));
  });
}

}  // namespace

void RegisterBanditBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_BanditReferenceMt19937", BM_BanditReferenceMt19937), o, 4)
      ->UseRealTime()
      ->Unit(benchmark::kMillisecond);
  Iters(benchmark::RegisterBenchmark("BM_BanditRolloutScore", BM_BanditRolloutScore), o, 1)
      ->ArgName("threads")
      ->Arg(1)
      ->Arg(2)
      ->UseRealTime()
      ->Unit(benchmark::kMillisecond);
  Iters(benchmark::RegisterBenchmark("BM_BanditRandomFloor", BM_BanditRandomFloor), o, 4096);
  Iters(benchmark::RegisterBenchmark("BM_BanditEnvStep", BM_BanditEnvStep), o, 1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_BanditPolicySampleScore", BM_BanditPolicySampleScore), o,
        1 << 18);
  Iters(benchmark::RegisterBenchmark("BM_BanditRollout", BM_BanditRollout), o, 4096)
      ->ArgName("batch")
      ->Arg(64);
  GroupMatrix(Iters(benchmark::RegisterBenchmark("BM_BanditGroup", BM_BanditGroup), o, 2));
}
PGVAR_BENCHMARKS(10, RegisterBanditBenchmarks);

}  // namespace pgvar::bench
