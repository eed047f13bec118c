#include "cli/commands/sweep_mpi.h"

#ifdef PGVAR_HAVE_MPI
#include <omp.h>

#include <string>

#include "cli/exit_status.h"
#include "config/json_check.h"
#include "sweep/checkpoint.h"
#include "sweep/mpi/mpi_executor.h"
#endif

namespace pgvar::cli {

#ifdef PGVAR_HAVE_MPI

bool IsMpiWorker() { return LaunchedAsMpiRanks() && MpiRankFromEnvironment() > 0; }

std::optional<int> RunUnderMpi(const SweepConfig& config, SweepOptions& options, int threads,
                               int* argc, char*** argv,
                               const std::function<int(SweepOptions&)>& run_and_write) {
  if (!LaunchedAsMpiRanks()) return std::nullopt;
  if (options.shard_count > 1)
    throw ConfigError("--shard",
                      "is for separate processes; under mpirun the ranks share the groups already");
  MpiSession mpi(argc, argv);
  // Past MPI_Init an error on one rank must end every rank (MPI_Abort): the others would wait
  // for it forever.
  const int status = RunReportingErrors([&] {
    const std::string fingerprint = FingerprintHash(RunFingerprint(config));
    if (mpi.Rank() > 0) {            // a worker: no progress, no files; rank 0 reports
      omp_set_num_threads(threads);  // for its truths, e.g. a reference
      SweepGroups groups(config, threads);
      RunMpiWorker([&](size_t g) { return groups.Run(g); }, fingerprint);
      return 0;
    }
    MpiExecutor executor(mpi, threads, fingerprint);
    options.executor = &executor;
    return run_and_write(options);
  });
  if (status == kExitBadInput || status == kExitInternalError) mpi.Abort(status);
  return status;
}

#else

bool IsMpiWorker() { return false; }

std::optional<int> RunUnderMpi(const SweepConfig&, SweepOptions&, int, int*, char***,
                               const std::function<int(SweepOptions&)>&) {
  return std::nullopt;
}

#endif

}  // namespace pgvar::cli
