// pgvar: sweep policy-gradient estimators over batch size, reward offset, baseline and
// reward-to-go, and report their bias and variance against the true gradient.
#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <sstream>
#include <stdexcept>

#include "cli/exit_status.h"
#include "cli/fdcheck.h"
#include "config/config.h"
#include "config/json_check.h"
#include "report/diff.h"
#include "sweep/checkpoint.h"
#include "sweep/merge.h"
#ifdef PGVAR_HAVE_MPI
#include "sweep/mpi/mpi_executor.h"
#endif
#include "cli/quiet.h"
#include "report/report_checks.h"
#include "report/report_io.h"
#include "report/report_schema.h"
#include "report/table.h"
#include "sweep/sweep.h"
#include "train/train.h"
#include "train/train_report.h"

namespace {

using pgvar::kExitBadInput;

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw pgvar::ConfigError(path, "cannot read the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Checks a report against its schema, writes it atomically and prints its table.
void WriteReport(const nlohmann::json& report, const std::string& out) {
  try {
    pgvar::ValidateReport(report);      // the writer keeps to the schema its readers check,
    pgvar::CheckReportMeaning(report);  // and to what they check beyond it
  } catch (const pgvar::ConfigError& e) {
    throw std::logic_error(std::string("the report does not pass its own readers' checks: ") +
                           e.what());
  }
  pgvar::WriteFileAtomically(out, pgvar::ReportText(report));
  if (pgvar::Quiet()) return;
  fmt::print("{}", pgvar::RenderTable(report, {}));
  fmt::print(stderr, "wrote {} ({} cells, {} skipped, {:.1f} s)\n", out, report["cells"].size(),
             report["skipped"].size(), report["meta"]["seconds"].get<double>());
}

// SIGINT and SIGTERM: the first stops the sweep between groups (every finished one is kept in the
// checkpoint); a second ends the process at once, which loses nothing already persisted, since
// every file is renamed into place whole.
std::atomic<int> g_stop_signal{0};

extern "C" void OnStopSignal(int sig) {
  if (g_stop_signal.exchange(sig) != 0) {
    static const char msg[] = "\npgvar: second signal, stopping now\n";
    [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg, sizeof msg - 1);
    ::_exit(128 + sig);
  }
  static const char msg[] =
      "\npgvar: stopping after the groups running now (again to stop at once)\n";
  [[maybe_unused]] const ssize_t w = ::write(STDERR_FILENO, msg, sizeof msg - 1);
}

void CatchStopSignals() {
  struct sigaction sa {};
  sa.sa_handler = OnStopSignal;
  sigemptyset(&sa.sa_mask);
  ::sigaction(SIGINT, &sa, nullptr);
  ::sigaction(SIGTERM, &sa, nullptr);
}

// A rank of mpirun's other than 0 (known before MPI_Init).
bool IsMpiWorker() {
#ifdef PGVAR_HAVE_MPI
  return pgvar::LaunchedAsMpiRanks() && pgvar::MpiRankFromEnvironment() > 0;
#else
  return false;
#endif
}

// The command line as a shell would take it back, with --resume added if it was not there.
std::string ResumeCommand(int argc, char** argv) {
  std::string cmd;
  bool has_resume = false;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    has_resume = has_resume || a == "--resume";
    const bool plain =
        !a.empty() &&
        a.find_first_not_of(
            "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+@%") ==
            std::string::npos;
    std::string quoted = "'";
    for (char c : a) quoted += c == '\'' ? std::string("'\\''") : std::string(1, c);
    cmd += (i ? " " : "") + (plain ? a : quoted + "'");
  }
  return has_resume ? cmd : cmd + " --resume";
}

struct SweepArgs {
  std::string config_path, out = "pgvar-report.json", shard, checkpoint;
  int threads = 1;
  std::optional<int64_t> seed;
  double alpha = 0.01;
  bool resume = false, quiet = false;
};

int RunAndWrite(const pgvar::SweepConfig& config, pgvar::SweepOptions& options, const SweepArgs& a,
                int argc, char** argv);

int Sweep(const SweepArgs& a, int argc, char** argv) {
  pgvar::SetQuiet(a.quiet);
  const bool embedded = a.config_path.empty();
  const std::string source = embedded ? "(default sweep)" : a.config_path;
  const nlohmann::json j = pgvar::ParseJsonText(
      embedded ? pgvar::DefaultSweepConfig() : ReadText(a.config_path), source);
  pgvar::SweepConfig config = pgvar::ParseConfig(j);
  if (a.seed) config.OverrideSeed(static_cast<uint64_t>(*a.seed));
  pgvar::CheckSomeCellRuns(config);
  pgvar::SweepOptions options;
  if (!a.shard.empty())
    std::tie(options.shard_index, options.shard_count) = pgvar::ParseShard(a.shard);
  options.part = !a.shard.empty();
  if (a.resume && a.checkpoint.empty())
    throw pgvar::ConfigError("--resume", "needs --checkpoint DIR, the directory to resume from");
  // Before any work: an unwritable --out or a checkpoint of another run costs nothing. Under
  // mpirun only rank 0 writes, so only rank 0 checks (--out may exist on its node alone).
  if (!IsMpiWorker()) {
    pgvar::CheckWritable(a.out);
    if (!a.checkpoint.empty())
      pgvar::Checkpoint::Check(a.checkpoint, pgvar::RunFingerprint(config), a.resume);
  }

  options.threads = a.threads;
  options.alpha = a.alpha;
  options.checkpoint = a.checkpoint;
  options.resume = a.resume;
  options.stop = &g_stop_signal;
#ifdef PGVAR_HAVE_MPI
  if (pgvar::LaunchedAsMpiRanks()) {
    if (options.shard_count > 1)
      throw pgvar::ConfigError(
          "--shard", "is for separate processes; under mpirun the ranks share the groups already");
    pgvar::MpiSession mpi(&argc, &argv);
    // Past MPI_Init an error on one rank must end every rank (MPI_Abort): the others would wait
    // for it forever.
    const int status = pgvar::RunReportingErrors([&] {
      if (mpi.Rank() > 0) {              // a worker: no progress, no files; rank 0 reports
        omp_set_num_threads(a.threads);  // for its truths, e.g. a reference
        pgvar::SweepGroups groups(config, a.threads);
        pgvar::RunMpiWorker([&](size_t g) { return groups.Run(g); },
                            pgvar::FingerprintHash(pgvar::RunFingerprint(config)));
        return 0;
      }
      pgvar::MpiExecutor executor(mpi, a.threads,
                                  pgvar::FingerprintHash(pgvar::RunFingerprint(config)));
      options.executor = &executor;
      return RunAndWrite(config, options, a, argc, argv);
    });
    if (status == pgvar::kExitBadInput || status == pgvar::kExitInternalError) mpi.Abort(status);
    return status;
  }
#endif
  return RunAndWrite(config, options, a, argc, argv);
}

// Runs the sweep (or its shard) and writes the report (or part), or says how to resume.
int RunAndWrite(const pgvar::SweepConfig& config, pgvar::SweepOptions& options, const SweepArgs& a,
                int argc, char** argv) {
  omp_set_num_threads(a.threads);  // for work outside the cell groups, e.g. a reference truth
  if (!a.quiet && ::isatty(STDERR_FILENO)) {
    const auto start = std::chrono::steady_clock::now();
    // The ETA from the estimated cost of the groups left, each env at its own measured rate
    // (SweepProgress): cart-pole groups take most of the time, bandit cells most of the count.
    options.progress = [start](const pgvar::SweepProgress& p) {
      const double s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
      const std::string eta = p.eta_seconds
                                  ? fmt::format("{:.0f}% · ETA {:.0f} s",
                                                100.0 * s / (s + *p.eta_seconds), *p.eta_seconds)
                                  : std::string("ETA ?");
      fmt::print(stderr, "\r  groups {}/{} · {:.1f} s · {}   ", p.groups_done, p.groups_total, s,
                 eta);
      if (p.groups_done == p.groups_total) fmt::print(stderr, "\n");
    };
  }
  CatchStopSignals();
  const std::optional<nlohmann::json> result = pgvar::RunSweepStages(config, options);
  if (!result) {
    const int sig = g_stop_signal.load();
    fmt::print(stderr, "pgvar: interrupted by {}; nothing written to {}.\n",
               sig == SIGINT ? "SIGINT" : "SIGTERM", a.out);
    if (a.checkpoint.empty())
      fmt::print(stderr, "  (no --checkpoint DIR was given, so no finished group was kept)\n");
    else
      fmt::print(stderr, "  Every finished group is kept in {}. To resume:\n  {}\n", a.checkpoint,
                 ResumeCommand(argc, argv));
    return 128 + sig;
  }
  const nlohmann::json& report = *result;
  if (options.part) {
    pgvar::WriteFileAtomically(a.out, pgvar::ReportText(report));
    if (!a.quiet)
      fmt::print(stderr,
                 "wrote {} (shard {}/{}: {} groups, {:.1f} s); join the shards with pgvar merge\n",
                 a.out, options.shard_index, options.shard_count, report["groups"].size(),
                 report["meta"]["seconds"].get<double>());
    return 0;
  }
  WriteReport(report, a.out);
  return 0;
}

int FdCheck(const std::string& config_path, const std::string& out, pgvar::FdCheckOptions o,
            std::optional<int64_t> seed) {
  pgvar::SweepConfig config =
      pgvar::ParseConfig(pgvar::ParseJsonText(ReadText(config_path), config_path));
  if (seed) config.OverrideSeed(static_cast<uint64_t>(*seed));
  if (!out.empty()) pgvar::CheckWritable(out);
  omp_set_num_threads(o.threads);
  const std::vector<pgvar::FdCheckEnv> envs = pgvar::RunFdCheck(config, o);
  if (!out.empty())
    pgvar::WriteFileAtomically(out, pgvar::FdCheckJson(envs, o, config).dump(1) + "\n");
  fmt::print("{}", pgvar::FdCheckText(envs, o));
  bool agree = true;
  for (const pgvar::FdCheckEnv& e : envs) agree = agree && e.max_abs_z <= o.z_limit;
  return agree ? 0 : 1;
}

// pgvar train: every training of the config's runs, and its report (src/train/TRAIN_NOTES.md).
int Train(const std::string& config_path, const std::string& out, int threads,
          std::optional<int64_t> seed) {
  pgvar::TrainConfig config =
      pgvar::ParseTrainConfig(pgvar::ParseJsonText(ReadText(config_path), config_path));
  if (seed) config.sweep.OverrideSeed(static_cast<uint64_t>(*seed));
  pgvar::CheckWritable(out);
  omp_set_num_threads(threads);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<pgvar::TrainRun> runs = pgvar::PlanTraining(config);
  const auto curves = pgvar::TrainAll(config, runs, threads);
  nlohmann::json meta = pgvar::RunMeta(config.sweep, threads);
  meta["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json report = pgvar::TrainReport(config, runs, curves, std::move(meta));
  pgvar::WriteFileAtomically(out, pgvar::TrainReportText(report));
  fmt::print("{}", pgvar::RenderTrainTable(report, "md"));
  fmt::print(stderr, "wrote {} ({} runs x {} seeds, {:.1f} s)\n", out, runs.size(),
             config.train.seeds, report["meta"]["seconds"].get<double>());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The suite parallelises over replicate blocks, with results fixed for any thread count. Eigen
  // would also split its large products (the lqr oracle's) over OpenMP's threads, in partial sums
  // whose order follows how many threads it got: one thread, so that no number depends on that.
  Eigen::setNbThreads(1);
  CLI::App app{"pgvar: bias and variance of policy-gradient estimators, against the true gradient"};
  app.require_subcommand(1);
  app.set_version_flag("--version", pgvar::BuildInfoLine(),
                       "Print the build (version, commit, compiler, "
                       "flags, random streams) on one line and exit");
  app.footer(
      "Exit status: 0 success; 1 an internal error (or a failed check: fdcheck, "
      "diff --fail-on-change); 2 bad input (config, flags, unreadable files), nothing written.");

  auto* sweep = app.add_subcommand("sweep", "Run a sweep and write its JSON report");
  SweepArgs sa;
  int threads = omp_get_max_threads();
  sa.threads = threads;
  sweep
      ->add_option("CONFIG", sa.config_path,
                   "Sweep config (JSON); without it, the embedded default sweep")
      ->check(CLI::ExistingFile);
  sweep->add_option("--out", sa.out, "Report file (or part, with --shard), written atomically")
      ->capture_default_str();
  sweep->add_option("--threads", sa.threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  sweep->add_option("--seed", sa.seed, "Override the config's seed")->check(CLI::NonNegativeNumber);
  sweep
      ->add_option("--alpha", sa.alpha,
                   "Family-wise level of the bias verdicts over all cells (Holm), in (0, 1)")
      ->check(CLI::Range(1e-12, 0.5))
      ->capture_default_str();
  sweep->add_option("--shard", sa.shard,
                    "I/N: run shard I of N (groups balanced by estimated cost) and write a part "
                    "for `pgvar merge`");
  sweep->add_option("--checkpoint", sa.checkpoint,
                    "Directory where each finished group is kept as it completes");
  sweep->add_flag("--resume", sa.resume, "Take the groups already kept in --checkpoint DIR");
  sweep->add_flag("--quiet", sa.quiet,
                  "Print nothing but warnings and errors: no progress, no table, no notices");

  auto* train = app.add_subcommand(
      "train",
      "Follow each run's gradient estimate: learning curves, iterations to target (pgvar-train/1)");
  std::string train_config, train_out = "pgvar-train.json";
  int train_threads = threads;
  std::optional<int64_t> train_seed;
  train->add_option("CONFIG", train_config, "Sweep config with a \"train\" object (JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  train->add_option("--out", train_out, "Report file, written atomically")->capture_default_str();
  train->add_option("--threads", train_threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  train->add_option("--seed", train_seed, "Override the config's seed")
      ->check(CLI::NonNegativeNumber);

  auto* merge = app.add_subcommand("merge", "Join the parts of a sharded sweep into one report");
  std::vector<std::string> parts;
  std::string merge_out = "pgvar-report.json";
  merge->add_option("PARTS", parts, "Every part written by `pgvar sweep --shard I/N`")
      ->required()
      ->check(CLI::ExistingFile);
  merge->add_option("--out", merge_out, "Report file, written atomically")->capture_default_str();

  auto* table = app.add_subcommand("table", "Print variance-versus-batch-size tables of a report");
  std::string report_path;
  pgvar::TableOptions topt;
  double offset = 0;
  std::string env;
  table->add_option("REPORT", report_path, "Report file written by `pgvar sweep`")->required();
  auto* metric_opt =
      table->add_option("--metric", topt.metric, std::string("One of: ") + pgvar::TableMetrics())
          ->capture_default_str();
  table->add_option("--format", topt.format, "md, csv or json")->capture_default_str();
  auto* env_opt = table->add_option("--env", env, "Only the env with this label");
  auto* offset_opt = table->add_option("--offset", offset, "Only this reward offset");
  table->add_flag("--ci", topt.ci,
                  "md: each value with its 95% interval [lo, hi], where the report has one "
                  "(csv and json always carry the bounds)");
  auto* against_opt =
      table
          ->add_option(
              "--against", topt.against,
              "variance_ratio: the reference variant (the same estimator without a baseline)")
          ->capture_default_str();

  auto* diff = app.add_subcommand("diff", "Compare two reports cell by cell");
  std::string diff_a, diff_b;
  bool fail_on_change = false;
  double diff_z = 4.0;
  diff->add_option("A", diff_a, "The old report")->required()->check(CLI::ExistingFile);
  diff->add_option("B", diff_b, "The new report")->required()->check(CLI::ExistingFile);
  diff->add_flag("--fail-on-change", fail_on_change, "Exit 1 if any cell changed significantly");
  diff->add_option("--z", diff_z, "Significance threshold on |z|")->capture_default_str();

  auto* fdcheck = app.add_subcommand(
      "fdcheck",
      "Check the score-function gradient against finite differences of J (common random "
      "numbers); exit 1 if some |z| > 4");
  std::string fd_config, fd_out;
  pgvar::FdCheckOptions fdopt;
  fdopt.threads = threads;
  std::optional<int64_t> fd_seed;
  fdcheck
      ->add_option("CONFIG", fd_config,
                   "Sweep config (JSON) naming the envs to check; its seed is used")
      ->required()
      ->check(CLI::ExistingFile);
  fdcheck->add_option("--eps", fdopt.eps, "Finite-difference step, on every parameter (> 0)")
      ->capture_default_str();  // checked by RunFdCheck, with a readable message
  fdcheck
      ->add_option("--episodes", fdopt.episodes,
                   "Episodes per finite-difference evaluation, and for the score function")
      ->check(CLI::Range(int64_t{2}, int64_t{1'000'000'000}))
      ->capture_default_str();
  fdcheck->add_option("--out", fd_out,
                      "Also write a JSON report here (schema pgvar-fdcheck/1), atomically");
  fdcheck->add_option("--threads", fdopt.threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  fdcheck->add_option("--seed", fd_seed, "Override the config's seed")
      ->check(CLI::NonNegativeNumber);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : kExitBadInput;
  }
  return pgvar::RunReportingErrors([&] {
    if (*sweep) {
#ifdef PGVAR_HAVE_MPI
      // Under mpirun every rank checks the same input: rank 0 alone says what is wrong.
      if (pgvar::LaunchedAsMpiRanks() && pgvar::MpiRankFromEnvironment() > 0) try {
          return Sweep(sa, argc, argv);
        } catch (const pgvar::ConfigError&) {
          return pgvar::kExitBadInput;
        }
#endif
      return Sweep(sa, argc, argv);
    }
    if (*merge) {
      pgvar::CheckWritable(merge_out);
      const nlohmann::json report = pgvar::MergeParts(parts);
      pgvar::ValidateReport(report, "the merged parts");  // cells from the parts: bad input, exit 2
      pgvar::CheckReportMeaning(report, "the merged parts");
      WriteReport(report, merge_out);
      return 0;
    }
    if (*fdcheck) return FdCheck(fd_config, fd_out, fdopt, fd_seed);
    if (*train) return Train(train_config, train_out, train_threads, train_seed);
    if (*diff) {
      for (const std::string& path : {diff_a, diff_b})
        if (pgvar::IsTrainReport(pgvar::ParseJsonText(ReadText(path), path)))
          throw pgvar::ConfigError(
              path,
              "is a train report (pgvar-train/1): pgvar diff compares sweep "
              "reports cell by cell; compare training runs with pgvar table on each");
      const pgvar::DiffResult r =
          pgvar::DiffReports(pgvar::ReadReport(diff_a), pgvar::ReadReport(diff_b), diff_z);
      fmt::print("{}", r.text);
      return fail_on_change && r.significant > 0 ? 1 : 0;
    }
    if (*env_opt) topt.env = env;
    if (*offset_opt) topt.offset = offset;
    if (const nlohmann::json any = pgvar::ParseJsonText(ReadText(report_path), report_path);
        pgvar::IsTrainReport(any)) {
      // A flag that does not apply is an error, never ignored.
      for (const auto& [opt, name] :
           {std::pair{metric_opt, "--metric"}, std::pair{env_opt, "--env"},
            std::pair{offset_opt, "--offset"}, std::pair{against_opt, "--against"}})
        if (opt->count() > 0)
          throw pgvar::ConfigError(name, report_path +
                                             " is a train report: its table has one layout "
                                             "(iterations to target per run), and no " +
                                             std::string(name));
      fmt::print("{}", pgvar::RenderTrainTable(any, topt.format));
      return 0;
    }
    fmt::print("{}", pgvar::RenderTable(pgvar::ReadReport(report_path), topt));
    return 0;
  });
}
