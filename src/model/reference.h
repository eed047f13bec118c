// A reference truth for envs without a closed form: a large, independent Monte Carlo estimate
// of the gradient with its standard error, grown until that error is small, and cached on disk.
//
// The estimator is the reward-to-go one with the `time` baseline (leave-one-out mean
// reward-to-go at step t; unbiased, value-free) on batches of `batch_size` episodes from their
// own streams (key, Purpose::kReference, replicate, episode). Replicates are added in chunks
// until |stderr| <= target * |gradient| (|.| the Euclidean norm; stderr per component is
// sqrt(Cov_kk / R) over the R replicate batches). Where to stop is decided from the replicates
// alone, and they are reduced in replicate order: the result is bit-identical for any thread
// count.
#pragma once

#include <Eigen/Core>
#include <chrono>
#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "core/concepts.h"
#include "core/episode.h"
#include "core/estimator.h"
#include "core/replicates.h"
#include "core/rng.h"
#include "core/rollout.h"

namespace pgvar {

struct ReferenceSettings {
  uint64_t seed = 0x5245464552454e43ULL;  // "REFERENC": the reference's own, not the sweep's
  int batch_size = 64;                    // episodes per batch (the time baseline's N)
  int64_t chunk = 64;                     // replicate batches added at a time
  int64_t min_replicates = 128;           // before the stopping rule is trusted
  int64_t max_episodes = int64_t{1} << 22;
  double target_relative_stderr = 0.02;  // stop once |stderr| <= this * |gradient|
  // Everything above, for cache keys.
  nlohmann::json ToJson() const;
};

struct ReferenceEstimate {
  Eigen::VectorXd gradient, gradient_stderr;  // grad E[R] at offset 0, and its standard error
  // The covariance of `gradient` (its stderr squared on the diagonal): a softmax's score ties
  // components together (the cart-pole's come in +- pairs), so the bias test needs all of it.
  Eigen::MatrixXd gradient_covariance;
  double objective = 0, objective_stderr = 0;  // E[R] at offset 0
  int batch_size = 0;
  int64_t replicates = 0, episodes = 0;
  double steps = 0;        // env steps of all the episodes
  double seconds = 0;      // wall time of the computation (0 when loaded from the cache)
  bool converged = false;  // the target was reached within max_episodes
  double RelativeStderr() const { return gradient_stderr.norm() / gradient.norm(); }
};

nlohmann::json ReferenceToJson(const ReferenceEstimate& r);
// nullopt if `j` is not a well-formed reference.
std::optional<ReferenceEstimate> ReferenceFromJson(const nlohmann::json& j);

// The cache directory: $PGVAR_REFERENCE_DIR if set (empty: no cache), else the user's cache,
// $XDG_CACHE_HOME/pgvar/reference or ~/.cache/pgvar/reference ("" without a home).
std::string ReferenceCacheDir();
// The cache file of `key` (any JSON describing everything the reference depends on):
// DIR/<16 hex digits of Hash64(CanonicalEncoding(key)), model/stream_key.h>.json. Empty if there is
// no cache.
std::string ReferenceCachePath(const nlohmann::json& key);
// The cached reference of `key`, if a file exists, parses, and records exactly this key.
std::optional<ReferenceEstimate> LoadReference(const nlohmann::json& key);
// The same for the text of a cache file: nullopt unless it is a well-formed reference of `key`.
std::optional<ReferenceEstimate> ParseCachedReference(const std::string& text,
                                                      const nlohmann::json& key);
// Writes the reference atomically (creating the directory). A failure is reported on stderr and
// otherwise ignored: the cache only saves time. Returns the path written, or "".
std::string StoreReference(const nlohmann::json& key, const ReferenceEstimate& r);

// Runs the estimator. With fixed_replicates > 0, exactly that many batches (no stopping rule).
template <Environment E, class P>
ReferenceEstimate EstimateReference(const P& policy, const std::function<E()>& make_env,
                                    StreamKey key, const ReferenceSettings& s, int threads,
                                    int64_t fixed_replicates = 0) {
  const auto start = std::chrono::steady_clock::now();
  const int dim = policy.NumParams();
  const int n = s.batch_size;
  threads = std::max(1, threads);
  EnvPool<E> envs(threads, make_env);
  BatchNeeds needs;
  needs.time = true;
  const BatchRollout<E, P> rollout(policy, needs, nullptr, 0, Purpose::kReference);
  const Variant variant{.baseline = {BaselineKind::kTime}, .reward_to_go = true, .offset = 0.0};

  Eigen::MatrixXd g(dim, 0);       // column r: the estimate of replicate batch r
  std::vector<double> ret, steps;  // per replicate: mean return, env steps
  const int64_t max_replicates = std::max<int64_t>(2, s.max_episodes / n);
  int64_t target = fixed_replicates > 0
                       ? fixed_replicates
                       : std::min(max_replicates, std::max<int64_t>(2, s.min_replicates));
  ReferenceEstimate out;
  for (;;) {
    const int64_t done = g.cols();
    g.conservativeResize(dim, target);
    ret.resize(target);
    steps.resize(target);
    // One replicate a block: each writes its own column, so the blocks' sizes change nothing.
    RunReplicates(
        rollout, envs, key, n,
        {.first = done, .count = target - done, .blocks = static_cast<int>(target - done)},
        [&] { return Eigen::VectorXd(dim); },
        [&](Eigen::VectorXd& q, int64_t r, const BatchSums& sums) {
          Estimate(sums, variant, 0.0, q);
          g.col(r) = q;
          ret[r] = sums.sum_r / n;
          steps[r] = sums.steps;
        },
        [](Eigen::VectorXd&, int64_t) {});
    const double R = static_cast<double>(target);
    out.gradient = g.rowwise().sum() / R;
    const Eigen::MatrixXd centred = g.colwise() - out.gradient;
    out.gradient_covariance = centred * centred.transpose() / (R - 1) / R;
    out.gradient_stderr = out.gradient_covariance.diagonal().cwiseSqrt();
    double mean = 0, ss = 0;
    for (double x : ret) mean += x;
    mean /= R;
    for (double x : ret) ss += (x - mean) * (x - mean);
    out.objective = mean;
    out.objective_stderr = std::sqrt(ss / (R - 1) / R);
    const double se = out.gradient_stderr.norm(), norm = out.gradient.norm();
    out.converged = se <= s.target_relative_stderr * norm;
    if (fixed_replicates > 0 || out.converged || target >= max_replicates) break;
    // Grow to where the standard error should meet the target (it falls as 1/sqrt(R)), with 10%
    // to spare, by at least one chunk, in whole chunks.
    const double ratio = norm > 0 ? se / (s.target_relative_stderr * norm) : 2.0;
    int64_t want = static_cast<int64_t>(std::ceil(R * std::min(ratio * ratio * 1.1, 64.0)));
    want = std::max(want, target + s.chunk);
    want = (want + s.chunk - 1) / s.chunk * s.chunk;
    target = std::min(want, max_replicates);
  }
  out.batch_size = n;
  out.replicates = g.cols();
  out.episodes = out.replicates * n;
  for (double x : steps) out.steps += x;
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace pgvar
