// A cell group: every variant (baseline x reward-to-go x offset) of one environment at one
// batch size. The group is the unit of work: its description (env spec, N, replicates, seed,
// variants) is all it needs, its random streams are keyed by it, and its results do not depend
// on anything else, so groups can be run anywhere and in any order.
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "core/episode.h"
#include "core/estimator.h"
#include "core/replicates.h"
#include "core/rollout.h"
#include "stats/stats.h"

namespace pgvar {

struct GroupPlan {
  StreamKey key;
  int batch_size = 1;
  int64_t replicates = 1;
  int threads = 1;
  std::vector<Variant> variants;
  std::vector<double> optimal_b;        // per variant: the oracle's b* (kOptimal only)
  std::vector<Eigen::VectorXd> truths;  // per variant: the gradient to compare against
  BatchNeeds needs;
  const ValueTable* value = nullptr;
  int fit_states = 0;                 // states for the one-hot fitted value
  int64_t sample_count = 0;           // keep the estimates of replicates 0 .. sample_count-1
  Purpose purpose = Purpose::kBatch;  // of the scored batches' streams (kTrain for training)
  // The variants off the sums path (Variant::OnSumsPath), computed from the stored steps:
  // direct_index[v] is variant v's entry in `direct`, or -1 for a variant of the sums path.
  std::vector<DirectEstimator> direct;
  std::vector<int> direct_index;
  const ActionValueTable* action_values = nullptr;  // for all_action
};

struct VariantResult {
  GradientAccumulator all;
  std::vector<double> block_totals;  // tr(Cov) of each block, for the confidence interval
  std::vector<double> block_mse;     // E|g - truth|^2 of each block: the same blocks, paired
  Eigen::MatrixXd samples;           // one column per kept replicate estimate
};

// Means over replicates of the Gram products of the unbaselined parts of a batch's estimate,
// u = a_r - [rtg] x and v = a_d - [rtg] y (rollout.h), so that the mean squared size of the
// unbaselined estimate at offset c is (uu + 2 c uv + c^2 vv) / N^2: the scale of the summands
// that rounding is measured against (verdict.h, RoundingTolerance).
struct RawScale {
  double uu = 0, uv = 0, vv = 0;
  void Add(const RawScale& o, double w = 1.0) {
    uu += w * o.uu;
    uv += w * o.uv;
    vv += w * o.vv;
  }
  static RawScale Of(const Eigen::VectorXd& u, const Eigen::VectorXd& v) {
    return {u.squaredNorm(), u.dot(v), v.squaredNorm()};
  }
};

struct GroupResult {
  std::vector<VariantResult> variants;
  RawScale raw_full, raw_rtg;  // RawScale of the full return and of reward-to-go
  double seconds = 0.0;        // wall time of the rollouts and scoring
  double episodes = 0.0;       // scored episodes (independent fit batches not counted)
  double steps = 0.0;          // env steps of the scored episodes
};

// The sums a batch must gather for these variants.
BatchNeeds NeedsOf(const std::vector<Variant>& variants);

// Runs a plan with environments made by `make_env` (one per thread, all built before the
// parallel region). Blocks of replicates are fixed by the replicate count and merged in block
// order, so the result is bit-identical for any thread count.
template <Environment E, class P>
GroupResult RunGroup(const GroupPlan& plan, const P& policy, const std::function<E()>& make_env) {
  const int dim = policy.NumParams();
  const int nv = static_cast<int>(plan.variants.size());
  const int blocks = BlockCount(plan.replicates);
  const int threads = std::max(1, plan.threads);
  EnvPool<E> envs(threads, make_env);

  // acc[b * nv + v]: variant v in block b.
  std::vector<GradientAccumulator> acc;
  acc.reserve(static_cast<size_t>(blocks) * nv);
  for (int b = 0; b < blocks; ++b)
    for (int v = 0; v < nv; ++v) acc.emplace_back(dim, plan.truths[v]);
  std::vector<double> block_steps(blocks, 0.0);
  std::vector<RawScale> block_full(blocks), block_rtg(blocks);
  const int64_t kept = std::min(plan.sample_count, plan.replicates);
  std::vector<Eigen::MatrixXd> samples(nv, Eigen::MatrixXd(dim, kept));
  const BatchRollout<E, P> rollout(policy, plan.needs, plan.value, plan.fit_states, plan.purpose,
                                   &plan.direct, plan.action_values);
  const double inv_n = 1.0 / plan.batch_size;

  const auto start = std::chrono::steady_clock::now();
  // A block's state: accumulated apart and copied out when done, so that threads never write next
  // to each other's accumulators.
  struct Local {
    std::vector<GradientAccumulator> acc;
    Eigen::VectorXd g, u, v;
    double steps = 0.0;
    RawScale full, rtg;
  };
  auto make_local = [&] {
    Local l{.acc = {},
            .g = Eigen::VectorXd(dim),
            .u = Eigen::VectorXd(dim),
            .v = Eigen::VectorXd(dim),
            .steps = 0.0,
            .full = {},
            .rtg = {}};
    for (int v = 0; v < nv; ++v) l.acc.emplace_back(dim, plan.truths[v]);
    return l;
  };
  auto consume = [&](Local& l, int64_t r, const BatchSums& sums) {
    l.steps += sums.steps;
    l.full.Add(RawScale::Of(sums.a_r, sums.a_d));
    l.u = sums.a_r - sums.x;
    l.v = sums.a_d - sums.y;
    l.rtg.Add(RawScale::Of(l.u, l.v));
    for (int v = 0; v < nv; ++v) {
      const int d = plan.direct_index.empty() ? -1 : plan.direct_index[v];
      if (d >= 0) {
        l.g = sums.direct[d] * inv_n;
      } else {
        Estimate(sums, plan.variants[v], plan.optimal_b[v], l.g);
      }
      l.acc[v].Add(l.g);
      if (r < kept) samples[v].col(r) = l.g;
    }
  };
  auto close = [&](Local& l, int64_t b) {
    block_steps[b] = l.steps;
    block_full[b] = l.full;
    block_rtg[b] = l.rtg;
    for (int v = 0; v < nv; ++v) acc[static_cast<size_t>(b) * nv + v] = std::move(l.acc[v]);
  };
  RunReplicates(rollout, envs, plan.key, plan.batch_size,
                {.first = 0, .count = plan.replicates, .blocks = blocks}, make_local, consume,
                close);
  GroupResult out;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  out.episodes = static_cast<double>(plan.replicates) * plan.batch_size;
  for (double s : block_steps) out.steps += s;
  for (int b = 0; b < blocks; ++b) {  // in block order: the same sums for any thread count
    out.raw_full.Add(block_full[b], 1.0 / static_cast<double>(plan.replicates));
    out.raw_rtg.Add(block_rtg[b], 1.0 / static_cast<double>(plan.replicates));
  }
  for (int v = 0; v < nv; ++v) {
    VariantResult vr{.all = GradientAccumulator(dim, plan.truths[v]),
                     .block_totals = {},
                     .block_mse = {},
                     .samples = std::move(samples[v])};
    for (int b = 0; b < blocks; ++b) {
      const GradientAccumulator& a = acc[static_cast<size_t>(b) * nv + v];
      vr.all.Merge(a);
      if (a.Count() >= 2) {  // every variant has the same blocks: the lists pair up
        vr.block_totals.push_back(a.TotalVariance());
        vr.block_mse.push_back(a.MeanSquaredError());
      }
    }
    out.variants.push_back(std::move(vr));
  }
  return out;
}

// PGVAR_GROUP_INSTANCES(extern, E, P) in an env's <env>_groups.h, PGVAR_GROUP_INSTANCES(, E, P)
// in its <env>_groups.cpp: the env's group runner and batch rollout, instantiated once for the
// sweep (the env's model) and the benchmarks alike.
//
// Why: RunGroup and BatchRollout::Run are templates, and each translation unit that uses them
// makes its own copy with its own inlining; the linker keeps one copy per binary, and pgvar_bench's
// could differ from pgvar's, so that the benchmark would not time the code `pgvar sweep` runs.
// With the extern declarations there is one copy.
#define PGVAR_GROUP_INSTANCES(PREFIX, E, P)                                                        \
  PREFIX template void BatchRollout<E, P>::Run(                                                    \
      E&, StreamKey, uint64_t, int, RolloutScratch<E::Observation, E::Action>&, BatchSums&) const; \
  PREFIX template GroupResult RunGroup<E, P>(const GroupPlan&, const P&, const std::function<E()>&);

}  // namespace pgvar
