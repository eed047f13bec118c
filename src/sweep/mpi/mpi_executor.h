// Sweeps over MPI ranks (built with PGVAR_MPI): `mpirun -n R pgvar sweep CONFIG --out r.json`.
// Every rank plans the same groups (sweep_plan.h); rank 0 hands them out from one queue, dearest
// first, to whichever rank asks next (itself included, on a thread of its own), so that one slow
// cart-pole group does not leave the other ranks idle at the end. Each rank runs its groups with
// its own OpenMP threads; the cells travel back to rank 0 as JSON, which keeps every double, and
// rank 0 keeps the checkpoint and writes the report, its cells bit-identical to one process's.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "sweep/sweep.h"

namespace pgvar {

// Whether mpirun started this process as one of several ranks (Open MPI's OMPI_COMM_WORLD_SIZE,
// or PMIx's): without it pgvar runs as a plain process and never initialises MPI.
bool LaunchedAsMpiRanks();
// This process's rank as mpirun set it (OMPI_COMM_WORLD_RANK or PMIX_RANK), 0 if unset: known
// before MPI_Init, so that only rank 0 reports a bad input every rank finds.
int MpiRankFromEnvironment();

// MPI_Init_thread (funneled: only the main thread calls MPI) and, at the end, MPI_Finalize once
// every rank is done: ranks wait at a non-blocking barrier, sleeping, so that a rank finished
// early does not spin a core that the others' threads are using.
class MpiSession {
 public:
  MpiSession(int* argc, char*** argv);
  ~MpiSession();
  MpiSession(const MpiSession&) = delete;
  MpiSession& operator=(const MpiSession&) = delete;
  // Ends every rank with this status (an error on one rank that the others would wait on).
  [[noreturn]] void Abort(int status) const;
  int Rank() const { return rank_; }
  int Size() const { return size_; }

 private:
  int rank_ = 0, size_ = 1;
};

// Rank 0's side of the queue.
class MpiExecutor final : public GroupExecutor {
 public:
  // `fingerprint`: the hash of this run's fingerprint (checkpoint.h); a worker that reports another
  // (another config file or binary on its node) ends the run with exit status 2.
  MpiExecutor(const MpiSession& session, int threads, std::string fingerprint)
      : size_(session.Size()), threads_(threads), fingerprint_(std::move(fingerprint)) {}
  bool RunAll(const std::vector<size_t>& todo, const std::function<nlohmann::json(size_t)>& run,
              const std::function<void(size_t, nlohmann::json)>& done,
              const std::atomic<int>* stop) override;
  nlohmann::json Describe() const override;
  int Parallelism() const override { return size_; }

 private:
  int size_, threads_;
  std::string fingerprint_;
  std::vector<int> groups_by_rank_;
};

// The other ranks: ask rank 0 for a group, run it, send its cells, until told there are no more.
// Its first message carries `fingerprint`, which rank 0 checks against its own.
void RunMpiWorker(const std::function<nlohmann::json(size_t)>& run, const std::string& fingerprint);

}  // namespace pgvar
