// The bandit rollout-and-score core (K = 10, N = 64, loo), and a plain reference loop doing the
// same work with std::mt19937_64, measured in the same run.
#include <random>

#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>

#include "env_model.h"
#include "softmax.h"
#include "sweep.h"

namespace {

constexpr int kArms = 10;
constexpr int kBatch = 64;
constexpr int kReplicates = 4096;  // batches per iteration

nlohmann::json BanditSpec() {
  std::vector<double> means;
  for (int a = 0; a < kArms; ++a) means.push_back(0.1 * a);
  return {{"name", "bandit"}, {"means", means}, {"stddev", 1.0}};
}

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
BENCHMARK(BM_BanditRolloutScore)->ArgName("threads")->Arg(1)->Arg(2)->UseRealTime()
    ->Unit(benchmark::kMillisecond);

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
BENCHMARK(BM_BanditReferenceMt19937)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace
