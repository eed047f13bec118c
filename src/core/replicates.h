// The replicate executor: replicate batches of one rollout spread over the threads of an env pool,
// used by the cell groups (group.h) and the reference truths (reference.h); and the loop under it,
// which the per-episode passes (finite differences, evaluation) use directly. (The nested
// decomposition, src/stats/nested_mc.h, runs passes of its own over the pool, with barriers
// between.)
#pragma once

#include <omp.h>

#include <cstdint>
#include <functional>
#include <utility>
#include <vector>

#include "core/episode.h"
#include "core/rollout.h"
#include "stats/stats.h"

namespace pgvar {

// Calls body(env, local, i) for every i in [0, count), `chunk` indices at a time, on the pool's
// threads: each thread with its own env and its own `local`, made on that thread by make_local().
// A body that writes only what belongs to i gives bit-identical results for any thread count. One
// thread wakes no team (a training step's batch is often a single replicate).
template <class E, class MakeLocal, class Body>
void ForEachOnPool(EnvPool<E>& envs, int64_t count, int chunk, MakeLocal&& make_local,
                   Body&& body) {
#pragma omp parallel num_threads(envs.Threads()) if (envs.Threads() > 1)
  {
    E& env = envs.Mine();
    auto local = make_local();
#pragma omp for schedule(dynamic, chunk)
    for (int64_t i = 0; i < count; ++i) body(env, local, i);
  }
}

// The returns of episodes [0, count), each on its own stream (key, purpose, 0, i).
template <Environment E, class P>
std::vector<double> EpisodeReturns(const P& policy, const std::function<E()>& make_env,
                                   StreamKey key, Purpose purpose, int64_t count, int threads) {
  EnvPool<E> envs(threads, make_env);
  std::vector<double> out(count);
  ForEachOnPool(
      envs, count, 64, [] { return 0; },
      [&](E& env, int&, int64_t i) {
        Stream rng(key, purpose, 0, static_cast<uint64_t>(i));
        out[i] = EpisodeReturn(env, policy, rng);
      });
  return out;
}

// Replicates [first, first + count) in `blocks` fixed blocks: block b is
// [Begin(b), Begin(b + 1)). The split depends on the counts alone, never on the threads.
struct ReplicateBlocks {
  int64_t first = 0;
  int64_t count = 0;
  int blocks = 1;
  int64_t Begin(int64_t b) const { return first + BlockBegin(count, blocks, static_cast<int>(b)); }
};

// Runs the replicate batches of `blocks`, a block at a time per thread: for each replicate r,
// rollout.Run on stream key (key, r), then consume(local, r, sums); after a block's last one,
// close(local, b), which copies the block's results out. `local` is made fresh for every block by
// make_local() (the accumulators of that block, say), so that no block sees what another left:
// which thread ran which blocks changes nothing.
template <Environment E, class P, class MakeLocal, class Consume, class Close>
void RunReplicates(const BatchRollout<E, P>& rollout, EnvPool<E>& envs, StreamKey key,
                   int batch_size, const ReplicateBlocks& blocks, MakeLocal&& make_local,
                   Consume&& consume, Close&& close) {
  struct Worker {  // a thread's buffers, reused from block to block: nothing of a result
    RolloutScratch<typename E::Observation, typename E::Action> scratch;
    BatchSums sums;
  };
  ForEachOnPool(
      envs, blocks.blocks, 1, [] { return Worker{}; },
      [&](E& env, Worker& w, int64_t b) {
        auto local = make_local();
        for (int64_t r = blocks.Begin(b); r < blocks.Begin(b + 1); ++r) {
          rollout.Run(env, key, static_cast<uint64_t>(r), batch_size, w.scratch, w.sums);
          consume(local, r, std::as_const(w.sums));
        }
        close(local, b);
      });
}

}  // namespace pgvar
