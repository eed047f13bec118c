// pgvar diff: compare two sweep reports cell by cell.
#include <fmt/format.h>

#include <memory>
#include <string>

#include "cli/commands/command.h"
#include "config/json_check.h"
#include "report/diff.h"
#include "report/report_io.h"
#include "train/train_report.h"

namespace pgvar::cli {

Command AddDiffCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand("diff", "Compare two reports cell by cell");
  struct Args {
    std::string a, b;
    bool fail_on_change = false;
    double z = 4.0;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("A", a->a, "The old report")->required()->check(CLI::ExistingFile);
  cmd->add_option("B", a->b, "The new report")->required()->check(CLI::ExistingFile);
  cmd->add_flag("--fail-on-change", a->fail_on_change, "Exit 1 if any cell changed significantly");
  cmd->add_option("--z", a->z, "Significance threshold on |z|")->capture_default_str();
  return {cmd, [a] {
            for (const std::string& path : {a->a, a->b})
              if (IsTrainReport(ParseJsonText(ReadText(path), path)))
                throw ConfigError(path,
                                  "is a train report (pgvar-train/1): pgvar diff compares sweep "
                                  "reports cell by cell; compare training runs with pgvar table "
                                  "on each");
            const DiffResult r = DiffReports(ReadReport(a->a), ReadReport(a->b), a->z);
            fmt::print("{}", r.text);
            return a->fail_on_change && r.significant > 0 ? 1 : 0;
          }};
}

}  // namespace pgvar::cli
