// The reference workload of scripts/bench-history: a fixed program, compiled once per machine
// and compiler (into build-history/ref-<hash of this file and the compiler>/), never from the
// commit under test. It runs interleaved with each commit's pgvar_bench, and every benchmark's
// time is also stored as a ratio to it, so that a machine that is slower at one time than at
// another (load, frequency, a different day) moves both and leaves the ratio.
//
// The work resembles pgvar's core: a counter-based random generator (a 64-bit mix), a
// transcendental per draw (log and sqrt: a Box-Muller radius), a small table updated at the
// drawn index (score tables), and a dependent chain through it. About 1 ms an iteration here.
// Do not change it: a change moves every ratio of the history (the hash in the cache path
// changes, and records carry the reference's hash, so detect compares like with like).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdint>
#include <vector>

namespace {

inline uint64_t Mix(uint64_t x) {  // splitmix64's finaliser
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

void BM_HistoryReference(benchmark::State& state) {
  constexpr int kDraws = 1 << 16;
  constexpr int kTable = 1 << 12;  // 32 KiB of doubles: the L1/L2 boundary
  std::vector<double> table(kTable, 0.0);
  uint64_t counter = 1;
  for (auto _ : state) {
    double acc = 0.0;
    for (int i = 0; i < kDraws; ++i) {
      const uint64_t r = Mix(counter++);
      const double u = (static_cast<double>(r >> 11) + 0.5) * 0x1.0p-53;
      const double radius = std::sqrt(-2.0 * std::log(u));
      const int idx = static_cast<int>((r ^ static_cast<uint64_t>(acc * 16.0)) & (kTable - 1));
      table[idx] += radius;
      acc = 0.5 * acc + table[idx] * 1e-3;
    }
    benchmark::DoNotOptimize(acc);
  }
  benchmark::DoNotOptimize(table.data());
  state.SetItemsProcessed(static_cast<int64_t>(state.iterations()) * kDraws);
}
BENCHMARK(BM_HistoryReference)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
