// The direct path's per-step weights (rollout.h, DirectEstimates): the estimators off the batch
// sums (GAE, gamma', normalisation), computed from the steps a rollout stored. `sc` is the
// rollout's scratch (RolloutScratch): its steps and episodes in, its per-step vectors out.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>

#include "core/batch_sums.h"

namespace pgvar {

// Each stored step's reward (sc.reward) and gamma^t (sc.discount), from the running sums Rb_t, Db_t
// (exact for gamma = 1 and integer rewards; to rounding otherwise); sizes the per-step vectors.
template <class Scratch>
void StepRewards(Scratch& sc) {
  const auto& steps = sc.steps;
  const size_t n_steps = steps.size();
  sc.reward.resize(n_steps);
  sc.discount.resize(n_steps);
  for (const auto& ep : sc.episodes)
    for (int k = ep.begin; k < ep.end; ++k) {
      const bool last = k + 1 == ep.end;
      const double rb1 = last ? ep.r : steps[k + 1].rb, db1 = last ? ep.d : steps[k + 1].db;
      sc.discount[k] = db1 - steps[k].db;
      sc.reward[k] = (rb1 - steps[k].rb) / sc.discount[k];
    }
  sc.return_from_t.resize(n_steps);
  sc.baseline.resize(n_steps);
  sc.advantage.resize(n_steps);
}

// Estimator d's weight of each stored step, in sc.advantage: its return G_t (discount gamma', from
// the offset reward), less its baseline, as GAE if asked, normalised over the batch if asked, and
// weighted by gamma'^t for the textbook convention. REQUIRES: StepRewards(sc) first.
template <class Scratch>
void DirectAdvantages(const DirectEstimator& d, int n, int horizon, Scratch& sc) {
  const auto& steps = sc.steps;
  const size_t n_steps = steps.size();
  const double c = d.offset, gp = d.gamma;
  for (const auto& ep : sc.episodes) {  // G_t, backwards
    double g = 0.0;
    for (int k = ep.end - 1; k >= ep.begin; --k)
      sc.return_from_t[k] = g = sc.reward[k] + c + gp * g;
  }
  std::fill(sc.baseline.begin(), sc.baseline.end(), 0.0);
  const double others = n > 1 ? 1.0 / (n - 1) : 0.0;
  switch (d.baseline) {
    case BaselineKind::kConstant:
      std::fill(sc.baseline.begin(), sc.baseline.end(), d.constant);
      break;
    case BaselineKind::kLoo: {  // the other episodes' mean gamma'-return from t = 0
      double total = 0.0;
      for (const auto& ep : sc.episodes) total += sc.return_from_t[ep.begin];
      for (const auto& ep : sc.episodes)
        for (int k = ep.begin; k < ep.end; ++k)
          sc.baseline[k] = (total - sc.return_from_t[ep.begin]) * others;
      break;
    }
    case BaselineKind::kTime:  // the other episodes' mean G_t at step t (0 once ended)
      sc.time_return_total.assign(horizon, 0.0);
      for (size_t k = 0; k < n_steps; ++k) sc.time_return_total[steps[k].t] += sc.return_from_t[k];
      for (size_t k = 0; k < n_steps; ++k)
        sc.baseline[k] = (sc.time_return_total[steps[k].t] - sc.return_from_t[k]) * others;
      break;
    case BaselineKind::kValue:  // the channels hold gamma^t V: back to from-t units
      for (size_t k = 0; k < n_steps; ++k)
        sc.baseline[k] = (sc.value_b0[k] + c * sc.value_b1[k]) / sc.discount[k];
      break;
    case BaselineKind::kFittedValue:
      for (size_t k = 0; k < n_steps; ++k)
        sc.baseline[k] = (sc.fitted_b0[k] + c * sc.fitted_b1[k]) / sc.discount[k];
      break;
    case BaselineKind::kFittedValueSameBatch:
      for (size_t k = 0; k < n_steps; ++k)
        sc.baseline[k] =
            (sc.fitted_same_batch_b0[k] + c * sc.fitted_same_batch_b1[k]) / sc.discount[k];
      break;
    default:
      break;  // none (the plan skips the others: WhyImpossible)
  }
  if (d.gae) {
    const double kappa = gp * d.lambda;
    for (const auto& ep : sc.episodes) {
      double a = 0.0, b_next = 0.0;  // b = 0 past the end
      for (int k = ep.end - 1; k >= ep.begin; --k) {
        a = (sc.reward[k] + c + gp * b_next - sc.baseline[k]) + kappa * a;
        sc.advantage[k] = a;
        b_next = sc.baseline[k];
      }
    }
  } else {
    for (size_t k = 0; k < n_steps; ++k) sc.advantage[k] = sc.return_from_t[k] - sc.baseline[k];
  }
  if (d.normalize) {  // (A - mean) / (sd + 1e-8) over the batch's steps, sd with n - 1
    double mean = 0.0, ss = 0.0;
    for (size_t k = 0; k < n_steps; ++k) mean += sc.advantage[k];
    mean /= static_cast<double>(n_steps);
    for (size_t k = 0; k < n_steps; ++k) ss += (sc.advantage[k] - mean) * (sc.advantage[k] - mean);
    const double sd = n_steps > 1 ? std::sqrt(ss / static_cast<double>(n_steps - 1)) : 0.0;
    for (size_t k = 0; k < n_steps; ++k) sc.advantage[k] = (sc.advantage[k] - mean) / (sd + 1e-8);
  }
  if (d.textbook)
    for (const auto& ep : sc.episodes) {
      double f = 1.0;
      for (int k = ep.begin; k < ep.end; ++k, f *= gp) sc.advantage[k] *= f;
    }
}

}  // namespace pgvar
