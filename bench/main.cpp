// pgvar_bench: Google Benchmark's main, plus pgvar's own flag
//   --pgvar_fixed   every benchmark runs a fixed number of iterations (set where it is
//                   registered), so that a run is a fixed workload: for instruction counts
//                   under valgrind (scripts/bench-regress --callgrind), not for timing.
// Benchmarks are registered here, after the flags are read: every file's PGVAR_BENCHMARKS
// (bench_common.h).
#include <benchmark/benchmark.h>

#include <cstring>

#include "bench/bench_common.h"

int main(int argc, char** argv) {
  pgvar::bench::Options options;
  int kept = 1;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--pgvar_fixed") == 0 ||
        std::strcmp(argv[i], "--pgvar_fixed=1") == 0 ||
        std::strcmp(argv[i], "--pgvar_fixed=true") == 0)
      options.fixed = true;
    else
      argv[kept++] = argv[i];
  }
  argc = kept;
  pgvar::bench::RegisterAll(options);
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::AddCustomContext("pgvar_fixed_iterations", options.fixed ? "true" : "false");
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
