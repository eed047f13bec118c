#include "mpi_executor.h"

#include <fmt/format.h>
#include <mpi.h>
#include <omp.h>

#include <chrono>
#include <cstdlib>
#include <deque>
#include <exception>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>

#include "config/json_check.h"

namespace pgvar {
namespace {

// A worker sends kTagResult ("ready <fingerprint hash>" first, then "<group>\n<cells>"); rank 0
// answers kTagAssign with a group index, or -1 for "no more".
constexpr int kTagResult = 1;
constexpr int kTagAssign = 2;

void Check(int rc, const char* what) {
  if (rc != MPI_SUCCESS) throw std::runtime_error(std::string("MPI: ") + what + " failed");
}

void Idle() { std::this_thread::sleep_for(std::chrono::microseconds(500)); }

}  // namespace

bool LaunchedAsMpiRanks() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMIX_SIZE", "PMI_SIZE"})
    if (const char* s = std::getenv(v); s && std::atoi(s) > 1) return true;
  return false;
}

int MpiRankFromEnvironment() {
  for (const char* v : {"OMPI_COMM_WORLD_RANK", "PMIX_RANK", "PMI_RANK"})
    if (const char* s = std::getenv(v)) return std::atoi(s);
  return 0;
}

MpiSession::MpiSession(int* argc, char*** argv) {
  int provided = 0;
  Check(MPI_Init_thread(argc, argv, MPI_THREAD_FUNNELED, &provided), "MPI_Init_thread");
  if (provided < MPI_THREAD_FUNNELED)
    throw std::runtime_error("MPI: no MPI_THREAD_FUNNELED support");
  MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
  MPI_Comm_size(MPI_COMM_WORLD, &size_);
}

MpiSession::~MpiSession() {
  MPI_Request barrier;
  MPI_Ibarrier(MPI_COMM_WORLD, &barrier);
  for (int flag = 0; !flag; Idle()) MPI_Test(&barrier, &flag, MPI_STATUS_IGNORE);
  MPI_Finalize();
}

void MpiSession::Abort(int status) const {
  MPI_Abort(MPI_COMM_WORLD, status);
  std::_Exit(status);  // MPI_Abort does not return; if it did, nothing may go on
}

bool MpiExecutor::RunAll(const std::vector<size_t>& todo,
                         const std::function<nlohmann::json(size_t)>& run,
                         const std::function<void(size_t, nlohmann::json)>& done,
                         const std::atomic<int>* stop) {
  groups_by_rank_.assign(size_, 0);
  std::mutex mu;
  size_t next = 0;  // the queue: todo[next..]
  std::deque<std::pair<size_t, nlohmann::json>> local_done;
  bool local_finished = false;
  std::exception_ptr local_failure;  // a group that threw on rank 0's own thread
  auto take = [&]() -> long long {   // REQUIRES: mu held
    if ((stop && stop->load() != 0) || next >= todo.size()) return -1;
    return static_cast<long long>(todo[next++]);
  };
  // Rank 0's own share, on a thread of its own, so that this thread can answer the others.
  std::thread local([&] {
    omp_set_num_threads(threads_);  // a new thread starts from OpenMP's default
    for (;;) {
      long long g;
      {
        std::lock_guard<std::mutex> lock(mu);
        g = take();
        if (g < 0) break;
        ++groups_by_rank_[0];
      }
      try {
        nlohmann::json cells = run(static_cast<size_t>(g));
        std::lock_guard<std::mutex> lock(mu);
        local_done.emplace_back(static_cast<size_t>(g), std::move(cells));
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        local_failure = std::current_exception();
        break;
      }
    }
    std::lock_guard<std::mutex> lock(mu);
    local_finished = true;
  });
  int workers = size_ - 1;
  std::string buffer;
  // Anything thrown here (a checkpoint write, a worker of another run) stops the queue and waits
  // for rank 0's own group before it leaves: the caller then aborts every rank (RunUnderMpi,
  // src/cli/commands/sweep_mpi.cpp).
  try {
    for (;;) {
      bool busy = false;
      std::deque<std::pair<size_t, nlohmann::json>> finished;
      bool local_over;
      std::exception_ptr failure;
      {
        std::lock_guard<std::mutex> lock(mu);
        finished.swap(local_done);
        local_over = local_finished;
        failure = local_failure;
      }
      if (failure) {  // the caller then aborts every rank (sweep_mpi.cpp)
        local.join();
        std::rethrow_exception(failure);
      }
      for (auto& [g, cells] : finished) done(g, std::move(cells));
      busy = !finished.empty();
      if (workers > 0) {
        int flag = 0;
        MPI_Status status;
        Check(MPI_Iprobe(MPI_ANY_SOURCE, kTagResult, MPI_COMM_WORLD, &flag, &status), "MPI_Iprobe");
        if (flag) {
          busy = true;
          int count = 0;
          MPI_Get_count(&status, MPI_CHAR, &count);
          buffer.resize(count);
          Check(MPI_Recv(buffer.data(), count, MPI_CHAR, status.MPI_SOURCE, kTagResult,
                         MPI_COMM_WORLD, MPI_STATUS_IGNORE),
                "MPI_Recv");
          if (buffer.rfind("ready ", 0) == 0) {
            if (buffer.substr(6) != fingerprint_)
              throw ConfigError(fmt::format("rank {}", status.MPI_SOURCE),
                                "runs another config, seed or build than rank 0 (run fingerprint " +
                                    buffer.substr(6) + ", rank 0's " + fingerprint_ +
                                    "): every rank must read the same config with the same pgvar");
          } else {
            const size_t nl = buffer.find('\n');
            const size_t g = std::stoull(buffer.substr(0, nl));
            done(g, nlohmann::json::parse(buffer.begin() + nl + 1, buffer.end()));
          }
          long long g;
          {
            std::lock_guard<std::mutex> lock(mu);
            g = take();
            if (g >= 0) ++groups_by_rank_[status.MPI_SOURCE];
          }
          Check(MPI_Send(&g, 1, MPI_LONG_LONG, status.MPI_SOURCE, kTagAssign, MPI_COMM_WORLD),
                "MPI_Send");
          if (g < 0) --workers;
        }
      }
      if (workers == 0 && local_over && !busy) {
        std::lock_guard<std::mutex> lock(mu);
        if (local_done.empty()) break;
      }
      if (!busy) Idle();
    }
  } catch (...) {
    {
      std::lock_guard<std::mutex> lock(mu);
      next = todo.size();  // rank 0's thread takes no further group
    }
    local.join();
    throw;
  }
  local.join();
  return next >= todo.size();  // every group handed out (and so done): not stopped early
}

nlohmann::json MpiExecutor::Describe() const {
  return {{"kind", "mpi"},
          {"ranks", size_},
          {"threads_per_rank", threads_},
          {"groups_by_rank", groups_by_rank_}};
}

void RunMpiWorker(const std::function<nlohmann::json(size_t)>& run,
                  const std::string& fingerprint) {
  std::string message = "ready " + fingerprint;
  for (;;) {
    Check(MPI_Send(message.data(), static_cast<int>(message.size()), MPI_CHAR, 0, kTagResult,
                   MPI_COMM_WORLD),
          "MPI_Send");
    long long g = -1;
    MPI_Request req;
    Check(MPI_Irecv(&g, 1, MPI_LONG_LONG, 0, kTagAssign, MPI_COMM_WORLD, &req), "MPI_Irecv");
    for (int flag = 0; !flag;) {  // a sleeping wait: a blocking MPI_Recv would spin a core
      MPI_Test(&req, &flag, MPI_STATUS_IGNORE);
      if (!flag) Idle();
    }
    if (g < 0) return;
    message = std::to_string(g) + "\n" + run(static_cast<size_t>(g)).dump();
  }
}

}  // namespace pgvar
