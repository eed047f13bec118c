// pgvar train: every training of the config's runs, and its report (src/train/TRAIN_NOTES.md).
#include <fmt/format.h>
#include <omp.h>

#include <chrono>
#include <memory>

#include "cli/commands/command.h"
#include "config/json_check.h"
#include "report/report_io.h"
#include "sweep/sweep.h"
#include "train/train.h"
#include "train/train_report.h"

namespace pgvar::cli {
namespace {

struct TrainArgs {
  std::string config_path;
  RunOptions run{.out = "pgvar-train.json", .threads = 1, .seed = std::nullopt};
};

int Train(const TrainArgs& a) {
  TrainConfig config = ParseTrainConfig(ParseJsonText(ReadText(a.config_path), a.config_path));
  if (a.run.seed) config.sweep.OverrideSeed(static_cast<uint64_t>(*a.run.seed));
  CheckWritable(a.run.out);
  omp_set_num_threads(a.run.threads);
  const auto start = std::chrono::steady_clock::now();
  const std::vector<TrainRun> runs = PlanTraining(config);
  const auto curves = TrainAll(config, runs, a.run.threads);
  nlohmann::json meta = RunMeta(config.sweep, a.run.threads);
  meta["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  const nlohmann::json report = TrainReport(config, runs, curves, std::move(meta));
  WriteFileAtomically(a.run.out, TrainReportText(report));
  fmt::print("{}", RenderTrainTable(report, "md"));
  fmt::print(stderr, "wrote {} ({} runs x {} seeds, {:.1f} s)\n", a.run.out, runs.size(),
             config.train.seeds, report["meta"]["seconds"].get<double>());
  return 0;
}

}  // namespace

Command AddTrainCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "train",
      "Follow each run's gradient estimate: learning curves, iterations to target (pgvar-train/1)");
  auto a = std::make_shared<TrainArgs>();
  cmd->add_option("CONFIG", a->config_path, "Sweep config with a \"train\" object (JSON)")
      ->required()
      ->check(CLI::ExistingFile);
  AddRunOptions(*cmd, a->run, "Report file, written atomically");
  return {cmd, [a] { return Train(*a); }};
}

}  // namespace pgvar::cli
