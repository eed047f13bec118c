// pgvar table: variance-versus-batch-size tables of a sweep report, or the table of a train report.
#include <fmt/format.h>

#include <memory>
#include <string>
#include <utility>

#include "cli/commands/command.h"
#include "config/json_check.h"
#include "report/report_io.h"
#include "report/table.h"
#include "train/train_report.h"

namespace pgvar::cli {

Command AddTableCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("table", "Print variance-versus-batch-size tables of a report");
  struct Args {
    std::string report_path, env;
    TableOptions options;
    double offset = 0;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("REPORT", a->report_path, "Report file written by `pgvar sweep`")->required();
  auto* metric =
      cmd->add_option("--metric", a->options.metric, std::string("One of: ") + TableMetrics())
          ->capture_default_str();
  cmd->add_option("--format", a->options.format, "md, csv or json")->capture_default_str();
  auto* env = cmd->add_option("--env", a->env, "Only the env with this label");
  auto* offset = cmd->add_option("--offset", a->offset, "Only this reward offset");
  cmd->add_flag("--ci", a->options.ci,
                "md: each value with its 95% interval [lo, hi], where the report has one "
                "(csv and json always carry the bounds)");
  auto* against =
      cmd->add_option("--against", a->options.against,
                      "variance_ratio: the reference variant (the same estimator without a "
                      "baseline)")
          ->capture_default_str();
  return {cmd, [a, metric, env, offset, against] {
            if (*env) a->options.env = a->env;
            if (*offset) a->options.offset = a->offset;
            const nlohmann::json any = ParseJsonText(ReadText(a->report_path), a->report_path);
            if (IsTrainReport(any)) {
              // A flag that does not apply is an error, never ignored.
              for (const auto& [opt, name] :
                   {std::pair{metric, "--metric"}, std::pair{env, "--env"},
                    std::pair{offset, "--offset"}, std::pair{against, "--against"}})
                if (opt->count() > 0)
                  throw ConfigError(name, a->report_path +
                                              " is a train report: its table has one layout "
                                              "(iterations to target per run), and no " +
                                              std::string(name));
              fmt::print("{}", RenderTrainTable(any, a->options.format));
              return 0;
            }
            fmt::print("{}", RenderTable(ReadReport(a->report_path), a->options));
            return 0;
          }};
}

}  // namespace pgvar::cli
