// pgvar: sweep policy-gradient estimators over batch size, reward offset, baseline and
// reward-to-go, and report their bias and variance against the true gradient. Each command is a
// file of src/cli/commands/.
#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <vector>

#include "cli/commands/command.h"
#include "cli/exit_status.h"
#include "sweep/sweep.h"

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
  namespace cli = pgvar::cli;
  const std::vector<cli::Command> commands = {cli::AddSweepCommand(app, argc, argv),
                                              cli::AddTrainCommand(app),
                                              cli::AddMergeCommand(app),
                                              cli::AddTableCommand(app),
                                              cli::AddDiffCommand(app),
                                              cli::AddFdCheckCommand(app)};
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : pgvar::kExitBadInput;
  }
  for (const cli::Command& c : commands)
    if (*c.subcommand) return pgvar::RunReportingErrors(c.run);
  return pgvar::kExitBadInput;  // require_subcommand(1): not reached
}
