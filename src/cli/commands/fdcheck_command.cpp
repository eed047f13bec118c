// pgvar fdcheck: the score-function gradient against finite differences of J (cli/fdcheck.h).
#include <fmt/format.h>
#include <omp.h>

#include <memory>
#include <string>
#include <vector>

#include "cli/commands/command.h"
#include "cli/fdcheck.h"
#include "config/config.h"
#include "config/json_check.h"
#include "report/report_io.h"

namespace pgvar::cli {

Command AddFdCheckCommand(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "fdcheck",
      "Check the score-function gradient against finite differences of J (common random "
      "numbers); exit 1 if some |z| > 4");
  struct Args {
    std::string config_path;
    RunOptions run;
    FdCheckOptions options;
  };
  auto a = std::make_shared<Args>();
  cmd->add_option("CONFIG", a->config_path,
                  "Sweep config (JSON) naming the envs to check; its seed is used")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--eps", a->options.eps, "Finite-difference step, on every parameter (> 0)")
      ->capture_default_str();  // checked by RunFdCheck, with a readable message
  cmd->add_option("--episodes", a->options.episodes,
                  "Episodes per finite-difference evaluation, and for the score function")
      ->check(CLI::Range(int64_t{2}, int64_t{1'000'000'000}))
      ->capture_default_str();
  AddRunOptions(*cmd, a->run, "Also write a JSON report here (schema pgvar-fdcheck/1), atomically");
  return {cmd, [a] {
            FdCheckOptions o = a->options;
            o.threads = a->run.threads;
            SweepConfig config =
                ParseConfig(ParseJsonText(ReadText(a->config_path), a->config_path));
            if (a->run.seed) config.OverrideSeed(static_cast<uint64_t>(*a->run.seed));
            const std::string& out = a->run.out;
            if (!out.empty()) CheckWritable(out);
            omp_set_num_threads(o.threads);
            const std::vector<FdCheckEnv> envs = RunFdCheck(config, o);
            if (!out.empty()) WriteFileAtomically(out, FdCheckJson(envs, o, config).dump(1) + "\n");
            fmt::print("{}", FdCheckText(envs, o));
            bool agree = true;
            for (const FdCheckEnv& e : envs) agree = agree && e.max_abs_z <= o.z_limit;
            return agree ? 0 : 1;
          }};
}

}  // namespace pgvar::cli
