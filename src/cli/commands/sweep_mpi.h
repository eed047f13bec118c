// The sweep under mpirun, behind one interface: the only file that knows whether this pgvar was
// built with Open MPI is sweep_mpi.cpp.
#pragma once

#include <functional>
#include <optional>

#include "sweep/sweep.h"

namespace pgvar::cli {

// A rank of mpirun's other than 0 (known before MPI_Init); false in a build without MPI.
bool IsMpiWorker();

// Under mpirun: rank 0 runs `run_and_write` with an executor that hands the groups to every rank,
// the others run groups until rank 0 is done; an error on any rank ends them all (MPI_Abort).
// nullopt when not launched under mpirun, or built without MPI: the caller runs alone.
std::optional<int> RunUnderMpi(const SweepConfig& config, SweepOptions& options, int threads,
                               int* argc, char*** argv,
                               const std::function<int(SweepOptions&)>& run_and_write);

}  // namespace pgvar::cli
