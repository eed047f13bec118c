// The value fits that rollouts make beside the scored batch (rollout.h): the one-hot fit over
// (state, t) on the stored steps or on an independent batch, and the dense fit on an independent
// batch. The independent batches run on the kFitBatch streams of the same replicate.
#pragma once

#include <cstdint>

#include "core/concepts.h"
#include "core/episode.h"
#include "core/rng.h"
#include "core/value_fit.h"

namespace pgvar {

// The dense fit on n more episodes from the kFitBatch streams (no scores, nothing stored).
template <Environment E, class P, class Scratch>
void DenseFitOnIndependentBatch(E& env, const P& policy, StreamKey key, uint64_t replicate, int n,
                                Scratch& sc) {
  using Features = DenseValueFeatures<typename E::Observation>;
  const int horizon = env.MaxSteps();
  const double inv_horizon = 1.0 / horizon;
  auto& fit = sc.dense;
  fit.Clear();
  for (int i = 0; i < n; ++i) {
    Stream rng(key, Purpose::kFitBatch, replicate, static_cast<uint64_t>(i));
    fit.BeginEpisode();
    const auto end = RunEpisode(env, policy, rng, horizon,
                                [&](int t, const auto& obs, const auto&, double rb, double db) {
                                  Features::Compute(obs, t, inv_horizon, fit.phi);
                                  fit.AddStep(fit.phi, rb, db);
                                });
    fit.EndEpisode(end.r, end.d);
  }
  fit.Solve();
}

// Fits the one-hot value on the steps in the buffer: targets w_t and D - Db_t.
template <class Scratch>
void FitOn(Scratch& sc, int fit_states, int horizon) {
  sc.fit.Clear(fit_states * horizon);
  for (const auto& ep : sc.episodes)
    for (int k = ep.begin; k < ep.end; ++k) {
      const auto& st = sc.steps[k];
      sc.fit.Add(st.t * fit_states + st.obs, ep.r - st.rb, ep.d - st.db);
    }
}

// Rolls out n more episodes from the kFitBatch streams (no scores) and fits on them.
template <Environment E, class P, class Scratch>
void FitOnIndependentBatch(E& env, const P& policy, int fit_states, StreamKey key,
                           uint64_t replicate, int n, Scratch& sc) {
  const int horizon = env.MaxSteps();
  sc.fit.Clear(fit_states * horizon);
  auto& visits = sc.fit_visits;
  for (int i = 0; i < n; ++i) {
    Stream rng(key, Purpose::kFitBatch, replicate, static_cast<uint64_t>(i));
    visits.clear();
    const auto end = RunEpisode(
        env, policy, rng, horizon, [&](int t, const auto& obs, const auto&, double rb, double db) {
          visits.push_back({.cell = t * fit_states + obs, .rb = rb, .db = db});
        });
    for (const auto& v : visits) sc.fit.Add(v.cell, end.r - v.rb, end.d - v.db);
  }
}

}  // namespace pgvar
