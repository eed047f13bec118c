// BM_Sweep/env:<name>/threads:<T>: the whole `pgvar sweep` path, from the config's JSON text to
// the in-memory report (ParseJsonText, ParseConfig, RunSweep: truths, the cell group, the cell's
// JSON, the family verdicts), without writing a file. One config per sweep case of each env's
// manifest (envs/<env>/bench.json), one cell each, sized for ~10-100 ms an iteration on one thread;
// the same cells scripts/sweep-vs-bench runs through `pgvar sweep` at a larger R. So the regression
// gate guards what users run, not only the layers below it.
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

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>
#include <vector>

#include "bench/bench_common.h"
#include "bench_manifests_text.h"
#include "config/config.h"
#include "sweep/sweep.h"

namespace pgvar::bench {
namespace {

struct SweepCase {
  std::string env;     // the case's name in its manifest
  std::string config;  // the sweep config, JSON text
};

// One cell each, from every env's manifest (envs/<env>/bench.json, sweep_cases), in the manifests'
// rank order: the config scripts/sweep-vs-bench runs through `pgvar sweep`, at the manifest's
// bench_replicates (sized for ~10-100 ms an iteration on one thread) instead of its R.
std::vector<SweepCase> SweepCases() {
  std::vector<std::pair<int, nlohmann::json>> manifests;
  for (const detail::ManifestText& m : detail::kBenchManifests) {
    nlohmann::json j = ParseJsonText(m.text, m.path);
    const int rank = j.at("rank").get<int>();
    manifests.emplace_back(rank, std::move(j));
  }
  std::stable_sort(manifests.begin(), manifests.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<SweepCase> cases;
  for (const auto& [rank, m] : manifests)
    for (const nlohmann::json& c : m.at("sweep_cases")) {
      nlohmann::json config = c.at("config");
      config["replicates"] = c.at("bench_replicates");
      cases.push_back({c.at("name").get<std::string>(), config.dump()});
    }
  return cases;
}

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
  static const std::vector<SweepCase> cases = SweepCases();
  for (const SweepCase& c : cases)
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
