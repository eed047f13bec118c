// Batch gradient estimates of every variant, from the sums of one batch (src/core/rollout.h).
#pragma once

#include <Eigen/Core>

#include "core/baseline.h"
#include "core/rollout.h"

namespace pgvar {

// Sets g to the batch estimate (1/N) sum_i g_i of `v` on the batch summed in `b`.
// `optimal_b` is the oracle's b* for v (used by BaselineKind::kOptimal only).
// REQUIRES: b.episodes >= MinBatchSize(v.baseline.kind), and the sums that v needs were gathered.
void Estimate(const BatchSums& b, const Variant& v, double optimal_b, Eigen::VectorXd& g);

}  // namespace pgvar
