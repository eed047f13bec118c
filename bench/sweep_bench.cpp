// BM_Sweep/env:<name>/threads:<T>: the whole `pgvar sweep` path, from the config's JSON text to
// the in-memory report (ParseJsonText, ParseConfig, RunSweep: truths, the cell group, the cell's
// JSON, the family verdicts), without writing a file. One small fixed config per env, one cell
// each, sized for ~10-100 ms an iteration on one thread; the same cells scripts/sweep-vs-bench
// runs through `pgvar sweep` at a larger R. So the regression gate guards what users run, not
// only the layers below it.
//
// Rates come from the report itself: items_per_second = env steps/s and samples_per_second =
// episodes/s, both summed over the report's cells (throughput.steps_per_second x seconds, over
// shared_by_cells so that rollouts shared by several cells count once), against the wall time of
// the whole iteration (UseRealTime): parsing, truths and JSON count against the rate.
//
// The cart-pole has no closed-form truth: its reference (src/model/reference.h) is computed once
// and cached on disk. Here the cache is a temporary directory of this process's own
// (PGVAR_REFERENCE_DIR while a BM_Sweep runs), so that the benchmark neither reads nor writes
// results/reference nor depends on the working directory; one untimed RunSweep before the first
// timed loop fills it (~0.3 s, once a process), and each timed iteration, which parses a fresh
// EnvModel, loads it from there (a small JSON file) as `pgvar sweep` does with a warm cache.
#include <benchmark/benchmark.h>
#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <system_error>

#include "bench/bench_common.h"
#include "config/config.h"
#include "sweep/sweep.h"

namespace pgvar::bench {
namespace {

struct SweepCase {
  const char* env;
  const char* config;  // the sweep config, JSON text
};

// One cell each: bandit K = 10 (means 0 .. 0.9, stddev 1) N = 64 loo; the default chain
// (n = 5, H = 20) N = 64 none; the default cart-pole (Box2D, linear softmax, W = 0) N = 64 loo;
// the double integrator (H = 20) N = 64 loo (loo has no exact covariance: the cell
// times the sweep, not the oracle).
constexpr SweepCase kCases[] = {
    {"bandit", R"({"seed": 7, "replicates": 16384, "batch_sizes": [64], "baselines": ["loo"],
        "envs": [{"name": "bandit", "means": [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9],
                  "stddev": 1.0}]})"},
    {"chain", R"({"seed": 7, "replicates": 1024, "batch_sizes": [64], "baselines": ["none"],
        "envs": [{"name": "chain"}]})"},
    {"cartpole", R"({"seed": 7, "replicates": 128, "batch_sizes": [64], "baselines": ["loo"],
        "envs": [{"name": "cartpole", "policy": "softmax"}]})"},
    {"lqr", R"({"seed": 7, "replicates": 1024, "batch_sizes": [64], "baselines": ["loo"],
        "envs": [{"name": "lqr", "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]], "Q": [[1, 0], [0, 0.1]],
                  "R": [[0.01]], "W": [[1e-3, 0], [0, 1e-3]], "x0_mean": [1, 0],
                  "x0_cov": [[0.1, 0], [0, 0.1]], "horizon": 20, "K": [[0.8, 1.2]], "log_std": -1}]})"},
};

// A temporary directory for this process's reference cache, removed at exit: the first
// BM_Sweep that needs a reference computes it there, every later run (Google Benchmark calls a
// benchmark function several times while it settles the iteration count) loads it.
class ReferenceCacheDir {
 public:
  static const std::string& Path() {
    static const ReferenceCacheDir dir;
    return dir.path_;
  }

 private:
  ReferenceCacheDir() {
    std::string tmpl =
        (std::filesystem::temp_directory_path() / "pgvar_bench_reference.XXXXXX").string();
    if (::mkdtemp(tmpl.data()) == nullptr) throw std::runtime_error("mkdtemp failed for " + tmpl);
    path_ = tmpl;
  }
  ~ReferenceCacheDir() {
    std::error_code ignored;
    std::filesystem::remove_all(path_, ignored);
  }
  std::string path_;
};

// Points PGVAR_REFERENCE_DIR at ReferenceCacheDir for one scope, then restores it.
class ScopedReferenceCache {
 public:
  ScopedReferenceCache() {
    if (const char* old = std::getenv("PGVAR_REFERENCE_DIR")) old_ = old;
    ::setenv("PGVAR_REFERENCE_DIR", ReferenceCacheDir::Path().c_str(), 1);
  }
  ~ScopedReferenceCache() {
    if (old_)
      ::setenv("PGVAR_REFERENCE_DIR", old_->c_str(), 1);
    else
      ::unsetenv("PGVAR_REFERENCE_DIR");
  }
  ScopedReferenceCache(const ScopedReferenceCache&) = delete;
  ScopedReferenceCache& operator=(const ScopedReferenceCache&) = delete;

 private:
  std::optional<std::string> old_;
};

// One run of the sweep path, as `pgvar sweep` does it between reading the file and writing one.
nlohmann::json RunOnce(const SweepCase& c, int threads) {
  const SweepConfig config =
      ParseConfig(ParseJsonText(c.config, fmt::format("BM_Sweep/env:{}", c.env)));
  SweepOptions options;
  options.threads = threads;
  return RunSweep(config, options);
}

void BM_Sweep(benchmark::State& state, const SweepCase& c) {
  const int threads = static_cast<int>(state.range(0));
  const ScopedReferenceCache cache;
  // Untimed, once a process and case: computes and caches the cart-pole's reference truth.
  static std::set<std::string> warm;
  if (warm.insert(c.env).second) RunOnce(c, threads);
  double steps = 0, episodes = 0;
  for (auto _ : state) {
    const nlohmann::json report = RunOnce(c, threads);
    for (const nlohmann::json& cell : report["cells"]) {
      const nlohmann::json& t = cell["throughput"];
      const double seconds = t["seconds"].get<double>();
      const double shared = t["shared_by_cells"].get<double>();
      steps += t["steps_per_second"].get<double>() * seconds / shared;
      episodes += t["episodes_per_second"].get<double>() * seconds / shared;
    }
  }
  ReportRates(state, steps, episodes);
  state.SetLabel(fmt::format("{} threads={}", c.env, threads));
}

}  // namespace

void RegisterSweepBenchmarks(const Options& o) {
  for (const SweepCase& c : kCases)
    Iters(benchmark::RegisterBenchmark(fmt::format("BM_Sweep/env:{}", c.env).c_str(), BM_Sweep, c),
          o, 1)
        ->ArgName("threads")
        ->Arg(1)
        ->Arg(2)
        ->UseRealTime()
        ->Unit(benchmark::kMillisecond);
}
PGVAR_BENCHMARKS(90, RegisterSweepBenchmarks);

}  // namespace pgvar::bench
