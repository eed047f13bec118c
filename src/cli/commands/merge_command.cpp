// pgvar merge: join the parts of a sharded sweep into one report.
#include <memory>
#include <string>
#include <vector>

#include "cli/commands/command.h"
#include "report/report_checks.h"
#include "report/report_io.h"
#include "report/report_schema.h"
#include "sweep/merge.h"

namespace pgvar::cli {

Command AddMergeCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("merge", "Join the parts of a sharded sweep into one report");
  struct Args {
    std::vector<std::string> parts;
    std::string out = "pgvar-report.json";
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("PARTS", a->parts, "Every part written by `pgvar sweep --shard I/N`")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", a->out, "Report file, written atomically")->capture_default_str();
  return {cmd, [a] {
            CheckWritable(a->out);
            const nlohmann::json report = MergeParts(a->parts);
            // Cells from the parts: a report that fails its checks is bad input, exit 2.
            ValidateReport(report, "the merged parts");
            CheckReportMeaning(report, "the merged parts");
            WriteSweepReport(report, a->out);
            return 0;
          }};
}

}  // namespace pgvar::cli
