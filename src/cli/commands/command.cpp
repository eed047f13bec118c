#include "cli/commands/command.h"

#include <fmt/format.h>
#include <omp.h>

#include <fstream>
#include <sstream>
#include <stdexcept>

#include "cli/quiet.h"
#include "config/json_check.h"
#include "report/report_checks.h"
#include "report/report_io.h"
#include "report/report_schema.h"
#include "report/table.h"

namespace pgvar::cli {

void AddRunOptions(CLI::App& cmd, RunOptions& o, const std::string& out_help) {
  o.threads = omp_get_max_threads();
  cmd.add_option("--out", o.out, out_help)->capture_default_str();
  cmd.add_option("--threads", o.threads, "OpenMP threads (results do not depend on it)")
      ->check(CLI::Range(1, 1024))
      ->capture_default_str();
  cmd.add_option("--seed", o.seed, "Override the config's seed")->check(CLI::NonNegativeNumber);
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "cannot read the file");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void WriteSweepReport(const nlohmann::json& report, const std::string& out) {
  try {
    ValidateReport(report);      // the writer keeps to the schema its readers check,
    CheckReportMeaning(report);  // and to what they check beyond it
  } catch (const ConfigError& e) {
    throw std::logic_error(std::string("the report does not pass its own readers' checks: ") +
                           e.what());
  }
  WriteFileAtomically(out, ReportText(report));
  if (Quiet()) return;
  fmt::print("{}", RenderTable(report, {}));
  fmt::print(stderr, "wrote {} ({} cells, {} skipped, {:.1f} s)\n", out, report["cells"].size(),
             report["skipped"].size(), report["meta"]["seconds"].get<double>());
}

}  // namespace pgvar::cli
