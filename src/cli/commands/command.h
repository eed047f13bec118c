// pgvar's commands, one file each (src/cli/commands/<name>_command.cpp). Each adds its CLI11
// subcommand to the app and returns what runs once the flags are parsed; main() runs the one the
// command line names, inside RunReportingErrors (exit_status.h).
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace pgvar::cli {

struct Command {
  CLI::App* subcommand = nullptr;
  std::function<int()> run;  // the exit status
};

// What every command that runs work takes, declared once: --out, --threads and --seed.
struct RunOptions {
  std::string out;
  int threads = 1;
  std::optional<int64_t> seed;
};
// Adds --out (with `out_help`; its default is o.out as given), --threads (default: OpenMP's) and
// --seed to `cmd`, bound to `o`.
void AddRunOptions(CLI::App& cmd, RunOptions& o, const std::string& out_help);

// The file's text; a ConfigError naming the path if it cannot be read.
std::string ReadText(const std::string& path);

// Checks a sweep report against its schema and its readers' checks (a failure is a bug: exit 1),
// writes it atomically and, unless quiet, prints its table.
void WriteSweepReport(const nlohmann::json& report, const std::string& out);

Command AddSweepCommand(CLI::App& app, int argc, char** argv);
Command AddTrainCommand(CLI::App& app);
Command AddMergeCommand(CLI::App& app);
Command AddTableCommand(CLI::App& app);
Command AddDiffCommand(CLI::App& app);
Command AddFdCheckCommand(CLI::App& app);

}  // namespace pgvar::cli
