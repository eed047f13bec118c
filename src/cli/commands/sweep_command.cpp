// pgvar sweep: run a sweep (or one shard of it, or under mpirun) and write its report.
#include <fmt/format.h>
#include <omp.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <csignal>
#include <tuple>

#include "cli/commands/command.h"
#include "cli/commands/sweep_mpi.h"
#include "cli/exit_status.h"
#include "cli/quiet.h"
#include "config/config.h"
#include "config/json_check.h"
#include "report/report_io.h"
#include "sweep/checkpoint.h"
#include "sweep/merge.h"
#include "sweep/sweep.h"

namespace pgvar::cli {
namespace {

struct SweepArgs {
  RunOptions run{.out = "pgvar-report.json", .threads = 1, .seed = std::nullopt};
  std::string config_path, shard, checkpoint;
  double alpha = 0.01;
  bool resume = false, quiet = false;
};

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

// Runs the sweep (or its shard) and writes the report (or part), or says how to resume.
int RunAndWrite(const SweepConfig& config, SweepOptions& options, const SweepArgs& a, int argc,
                char** argv) {
  omp_set_num_threads(a.run.threads);  // for work outside the cell groups, e.g. a reference truth
  if (!a.quiet && ::isatty(STDERR_FILENO)) {
    const auto start = std::chrono::steady_clock::now();
    // The ETA from the estimated cost of the groups left, each env at its own measured rate
    // (SweepProgress): cart-pole groups take most of the time, bandit cells most of the count.
    options.progress = [start](const SweepProgress& p) {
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
  const std::optional<nlohmann::json> result = RunSweepStages(config, options);
  if (!result) {
    const int sig = g_stop_signal.load();
    fmt::print(stderr, "pgvar: interrupted by {}; nothing written to {}.\n",
               sig == SIGINT ? "SIGINT" : "SIGTERM", a.run.out);
    if (a.checkpoint.empty())
      fmt::print(stderr, "  (no --checkpoint DIR was given, so no finished group was kept)\n");
    else
      fmt::print(stderr, "  Every finished group is kept in {}. To resume:\n  {}\n", a.checkpoint,
                 ResumeCommand(argc, argv));
    return 128 + sig;
  }
  const nlohmann::json& report = *result;
  if (options.part) {
    WriteFileAtomically(a.run.out, ReportText(report));
    if (!a.quiet)
      fmt::print(stderr,
                 "wrote {} (shard {}/{}: {} groups, {:.1f} s); join the shards with pgvar merge\n",
                 a.run.out, options.shard_index, options.shard_count, report["groups"].size(),
                 report["meta"]["seconds"].get<double>());
    return 0;
  }
  WriteSweepReport(report, a.run.out);
  return 0;
}

int Sweep(const SweepArgs& a, int argc, char** argv) {
  SetQuiet(a.quiet);
  const bool embedded = a.config_path.empty();
  const std::string source = embedded ? "(default sweep)" : a.config_path;
  const nlohmann::json j =
      ParseJsonText(embedded ? DefaultSweepConfig() : ReadText(a.config_path), source);
  SweepConfig config = ParseConfig(j);
  if (a.run.seed) config.OverrideSeed(static_cast<uint64_t>(*a.run.seed));
  CheckSomeCellRuns(config);
  SweepOptions options;
  if (!a.shard.empty()) std::tie(options.shard_index, options.shard_count) = ParseShard(a.shard);
  options.part = !a.shard.empty();
  if (a.resume && a.checkpoint.empty())
    throw ConfigError("--resume", "needs --checkpoint DIR, the directory to resume from");
  // Before any work: an unwritable --out or a checkpoint of another run costs nothing. Under
  // mpirun only rank 0 writes, so only rank 0 checks (--out may exist on its node alone).
  if (!IsMpiWorker()) {
    CheckWritable(a.run.out);
    if (!a.checkpoint.empty()) Checkpoint::Check(a.checkpoint, RunFingerprint(config), a.resume);
  }
  options.threads = a.run.threads;
  options.alpha = a.alpha;
  options.checkpoint = a.checkpoint;
  options.resume = a.resume;
  options.stop = &g_stop_signal;
  auto run_and_write = [&](SweepOptions& o) { return RunAndWrite(config, o, a, argc, argv); };
  if (const std::optional<int> status =
          RunUnderMpi(config, options, a.run.threads, &argc, &argv, run_and_write))
    return *status;
  return run_and_write(options);
}

}  // namespace

Command AddSweepCommand(CLI::App& app, int argc, char** argv) {
  auto* cmd = app.add_subcommand("sweep", "Run a sweep and write its JSON report");
  auto a = std::make_shared<SweepArgs>();
  cmd->add_option("CONFIG", a->config_path,
                  "Sweep config (JSON); without it, the embedded default sweep")
      ->check(CLI::ExistingFile);
  AddRunOptions(*cmd, a->run, "Report file (or part, with --shard), written atomically");
  cmd->add_option("--alpha", a->alpha,
                  "Family-wise level of the bias verdicts over all cells (Holm), in (0, 1)")
      ->check(CLI::Range(1e-12, 0.5))
      ->capture_default_str();
  cmd->add_option("--shard", a->shard,
                  "I/N: run shard I of N (groups balanced by estimated cost) and write a part "
                  "for `pgvar merge`");
  cmd->add_option("--checkpoint", a->checkpoint,
                  "Directory where each finished group is kept as it completes");
  cmd->add_flag("--resume", a->resume, "Take the groups already kept in --checkpoint DIR");
  cmd->add_flag("--quiet", a->quiet,
                "Print nothing but warnings and errors: no progress, no table, no notices");
  return {cmd, [a, argc, argv] {
            // Under mpirun every rank checks the same input: rank 0 alone says what is wrong.
            if (IsMpiWorker()) try {
                return Sweep(*a, argc, argv);
              } catch (const ConfigError&) {
                return kExitBadInput;
              }
            return Sweep(*a, argc, argv);
          }};
}

}  // namespace pgvar::cli
