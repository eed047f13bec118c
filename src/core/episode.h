// The one episode loop, and the one pool of per-thread envs, that every rollout, fit batch,
// reference, finite difference and fingerprint runs on.
#pragma once

#include <omp.h>

#include <algorithm>
#include <functional>
#include <vector>

#include "core/concepts.h"
#include "core/rng.h"

namespace pgvar {

// What an episode gathered: T steps, R = sum_{k<T} gamma^k r_k and D = sum_{k<T} gamma^k.
struct EpisodeEnd {
  int steps;
  double r, d;
};

// Resets `env` from `rng`, then samples and steps until the env ends the episode or `horizon`
// steps. Before each step, visit(t, obs, action, rb, db) sees the step about to be taken, with
// Rb_t and Db_t, the discounted return and discount sum gathered before it (0 at t = 0); at the
// end, finish(obs) sees the observation the episode ended on. The order of the floating-point
// operations is fixed here, once: every caller gets the same bits. Always inlined: it is the hot
// loop of every rollout, and GCC, left to itself, kept it out of line in the lqr's rollout
// (BM_LqrRollout 15% slower than the loop written in place).
template <Environment E, class P, class Visit, class Finish>
[[gnu::always_inline]] inline EpisodeEnd RunEpisode(E& env, const P& policy, Stream& rng,
                                                    int horizon, Visit&& visit, Finish&& finish) {
  using Obs = typename E::Observation;
  const double gamma = env.Discount();
  Obs obs = env.Reset(rng);
  double rb = 0.0, db = 0.0, disc = 1.0;
  int t = 0;
  while (t < horizon) {
    const typename E::Action a = policy.Sample(obs, rng);
    visit(t, obs, a, rb, db);
    const StepResult<Obs> step = env.Step(a, rng);
    rb += disc * step.reward;
    db += disc;
    disc *= gamma;
    obs = step.obs;
    ++t;
    if (step.terminal) break;
  }
  finish(obs);
  return {.steps = t, .r = rb, .d = db};
}

template <Environment E, class P, class Visit>
[[gnu::always_inline]] inline EpisodeEnd RunEpisode(E& env, const P& policy, Stream& rng,
                                                    int horizon, Visit&& visit) {
  return RunEpisode(env, policy, rng, horizon, visit, [](const auto&) {});
}

// The return of one episode, nothing recorded.
template <Environment E, class P>
inline double EpisodeReturn(E& env, const P& policy, Stream& rng) {
  return RunEpisode(env, policy, rng, env.MaxSteps(),
                    [](int, const auto&, const auto&, double, double) {})
      .r;
}

// One env per OpenMP thread, built before any parallel region, each on cache lines of its own:
// envs write their state every step, and two side by side in one vector made the threads fight
// over a line (false sharing).
template <class E>
class EnvPool {
 public:
  EnvPool(int threads, const std::function<E()>& make_env) {
    envs_.reserve(std::max(1, threads));
    for (int t = 0; t < std::max(1, threads); ++t) envs_.push_back(OwnLines{make_env()});
  }
  int Threads() const { return static_cast<int>(envs_.size()); }
  // The calling thread's env. REQUIRES: inside a parallel region of at most Threads() threads.
  E& Mine() { return envs_[omp_get_thread_num()].env; }

 private:
  struct alignas(64) OwnLines {
    E env;
  };
  std::vector<OwnLines> envs_;
};

}  // namespace pgvar
