// pgvar: sweep policy-gradient estimators over batch size, reward offset, baseline and
// reward-to-go, and report their bias and variance against the true gradient.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include <unistd.h>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <fmt/format.h>
#include <omp.h>

#include "config.h"
#include "diff.h"
#include "exit_status.h"
#include "fdcheck.h"
#include "json_check.h"
#include "report_io.h"
#include "report_schema.h"
#include "sweep.h"
#include "table.h"

namespace {

using pgvar::kExitBadInput;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw pgvar::ConfigError(path, "cannot read the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

int Sweep(const std::string& config_path, std::string out, int threads,
          std::optional<int64_t> seed, double alpha) {
  const bool embedded = config_path.empty();
  const std::string source = embedded ? "(default sweep)" : config_path;
  const nlohmann::json j =
      pgvar::ParseJsonText(embedded ? pgvar::DefaultSweepConfig() : ReadText(config_path), source);
  pgvar::SweepConfig config = pgvar::ParseConfig(j);
  if (seed) config.OverrideSeed(static_cast<uint64_t>(*seed));
  pgvar::CheckSomeCellRuns(config);
  pgvar::CheckWritable(out);  // before any work: an unwritable --out costs nothing

  pgvar::SweepOptions options;
  options.threads = threads;
  options.alpha = alpha;
  omp_set_num_threads(threads);  // for work outside the cell groups, e.g. a reference truth
  if (::isatty(STDERR_FILENO)) {
    const auto start = std::chrono::steady_clock::now();
    options.progress = [start](size_t done, size_t total) {
      const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const double eta = done ? s * (total - done) / done : 0.0;
      fmt::print(stderr, "\r  cells {}/{} · {:.1f} s · ETA {:.0f} s   ", done, total, s, eta);
      if (done == total) fmt::print(stderr, "\n");
    };
  }
  const nlohmann::json report = pgvar::RunSweep(config, options);
  try {
    pgvar::ValidateReport(report);  // the writer keeps to the schema its readers check
  } catch (const pgvar::ConfigError& e) {
    throw std::logic_error(std::string("the report does not match its own schema: ") + e.what());
  }
  pgvar::WriteFileAtomically(out, pgvar::ReportText(report));
  fmt::print("{}", pgvar::RenderTable(report, {}));
  fmt::print(stderr, "wrote {} ({} cells, {} skipped, {:.1f} s)\n", out, report["cells"].size(),
             report["skipped"].size(), report["meta"]["seconds"].get<double>());
  return 0;
}

int FdCheck(const std::string& config_path, const std::string& out, pgvar::FdCheckOptions o,
            std::optional<int64_t> seed) {
  pgvar::SweepConfig config = pgvar::ParseConfig(pgvar::ParseJsonText(ReadText(config_path), config_path));
  if (seed) config.OverrideSeed(static_cast<uint64_t>(*seed));
  if (!out.empty()) pgvar::CheckWritable(out);
  omp_set_num_threads(o.threads);
  const std::vector<pgvar::FdCheckEnv> envs = pgvar::RunFdCheck(config, o);
  if (!out.empty()) pgvar::WriteFileAtomically(out, pgvar::FdCheckJson(envs, o, config).dump(1) + "\n");
  fmt::print("{}", pgvar::FdCheckText(envs, o));
  bool agree = true;
  for (const pgvar::FdCheckEnv& e : envs) agree = agree && e.max_abs_z <= o.z_limit;
  return agree ? 0 : 1;
}

}  // namespace

int main(int argc, char** argv) {
  // The suite parallelises over replicate blocks, with results fixed for any thread count. Eigen
  // would also split its large products (the lqr oracle's) over OpenMP's threads, in partial sums
  // whose order follows how many threads it got: one thread, so that no number depends on that.
  Eigen::setNbThreads(1);
  CLI::App app{"pgvar: bias and variance of policy-gradient estimators, against the true gradient"};
  app.require_subcommand(1);
  app.footer("Exit status: 0 success; 1 an internal error (or a failed check: fdcheck, "
             "diff --fail-on-change); 2 bad input (config, flags, unreadable files), nothing written.");

  auto* sweep = app.add_subcommand("sweep", "Run a sweep and write its JSON report");
  std::string config_path, out = "pgvar-report.json";
  int threads = omp_get_max_threads();
  std::optional<int64_t> seed;
  sweep->add_option("CONFIG", config_path, "Sweep config (JSON); without it, the embedded default sweep")
      ->check(CLI::ExistingFile);
  sweep->add_option("--out", out, "Report file, written atomically")->capture_default_str();
  sweep->add_option("--threads", threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  sweep->add_option("--seed", seed, "Override the config's seed")->check(CLI::NonNegativeNumber);
  double alpha = 0.01;
  sweep->add_option("--alpha", alpha,
                    "Family-wise level of the bias verdicts over all cells (Holm), in (0, 1)")
      ->check(CLI::Range(1e-12, 0.5))
      ->capture_default_str();

  auto* table = app.add_subcommand("table", "Print variance-versus-batch-size tables of a report");
  std::string report_path;
  pgvar::TableOptions topt;
  double offset = 0;
  std::string env;
  table->add_option("REPORT", report_path, "Report file written by `pgvar sweep`")->required();
  table->add_option("--metric", topt.metric, std::string("One of: ") + pgvar::TableMetrics())
      ->capture_default_str();
  table->add_option("--format", topt.format, "md, csv or json")->capture_default_str();
  auto* env_opt = table->add_option("--env", env, "Only the env with this label");
  auto* offset_opt = table->add_option("--offset", offset, "Only this reward offset");

  auto* diff = app.add_subcommand("diff", "Compare two reports cell by cell");
  std::string diff_a, diff_b;
  bool fail_on_change = false;
  double diff_z = 4.0;
  diff->add_option("A", diff_a, "The old report")->required()->check(CLI::ExistingFile);
  diff->add_option("B", diff_b, "The new report")->required()->check(CLI::ExistingFile);
  diff->add_flag("--fail-on-change", fail_on_change, "Exit 1 if any cell changed significantly");
  diff->add_option("--z", diff_z, "Significance threshold on |z|")->capture_default_str();

  auto* fdcheck = app.add_subcommand(
      "fdcheck", "Check the score-function gradient against finite differences of J (common random "
                 "numbers); exit 1 if some |z| > 4");
  std::string fd_config, fd_out;
  pgvar::FdCheckOptions fdopt;
  fdopt.threads = threads;
  std::optional<int64_t> fd_seed;
  fdcheck->add_option("CONFIG", fd_config, "Sweep config (JSON) naming the envs to check; its seed is used")
      ->required()
      ->check(CLI::ExistingFile);
  fdcheck->add_option("--eps", fdopt.eps, "Finite-difference step, on every parameter (> 0)")
      ->capture_default_str();  // checked by RunFdCheck, with a readable message
  fdcheck->add_option("--episodes", fdopt.episodes,
                      "Episodes per finite-difference evaluation, and for the score function")
      ->check(CLI::Range(int64_t{2}, int64_t{1'000'000'000}))
      ->capture_default_str();
  fdcheck->add_option("--out", fd_out, "Also write a JSON report here (schema pgvar-fdcheck/1), atomically");
  fdcheck->add_option("--threads", fdopt.threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  fdcheck->add_option("--seed", fd_seed, "Override the config's seed")->check(CLI::NonNegativeNumber);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitBadInput;
  }
  return pgvar::RunReportingErrors([&] {
    if (*sweep) return Sweep(config_path, out, threads, seed, alpha);
    if (*fdcheck) return FdCheck(fd_config, fd_out, fdopt, fd_seed);
    if (*diff) {
      const pgvar::DiffResult r =
          pgvar::DiffReports(pgvar::ReadReport(diff_a), pgvar::ReadReport(diff_b), diff_z);
      fmt::print("{}", r.text);
      return fail_on_change && r.significant > 0 ? 1 : 0;
    }
    if (*env_opt) topt.env = env;
    if (*offset_opt) topt.offset = offset;
    fmt::print("{}", pgvar::RenderTable(pgvar::ReadReport(report_path), topt));
    return 0;
  });
}
