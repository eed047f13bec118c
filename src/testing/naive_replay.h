// The naive side of the equivalence tests (estimator_equivalence_test.cpp,
// estimator_direct_equivalence_test.cpp): batches replayed episode by episode on the streams the
// rollout gives them, with every step's state, action, reward and score stored.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <utility>
#include <vector>

#include "core/concepts.h"
#include "core/rng.h"

namespace pgvar {

// One stored episode.
template <class Obs, class Action>
struct Episode {
  std::vector<Obs> obs;  // the state each action was taken in
  std::vector<Action> actions;
  std::vector<double> rewards;          // r_t, without the offset
  std::vector<Eigen::VectorXd> scores;  // s_t
  int Steps() const { return static_cast<int>(rewards.size()); }
};

// Replays episodes 0 .. n-1 of (key, purpose, replicate) the way BatchRollout::RunEpisode (and
// the fit batches) draw them: Reset, then per step Sample and Step, truncated at MaxSteps().
template <class E, class P>
std::vector<Episode<typename E::Observation, typename E::Action>> Replay(
    E& env, const P& policy, StreamKey key, Purpose purpose, uint64_t replicate, int n) {
  std::vector<Episode<typename E::Observation, typename E::Action>> out(n);
  for (int i = 0; i < n; ++i) {
    Stream rng(key, purpose, replicate, static_cast<uint64_t>(i));
    auto& ep = out[i];
    typename E::Observation obs = env.Reset(rng);
    for (int t = 0; t < env.MaxSteps(); ++t) {
      const typename E::Action a = policy.Sample(obs, rng);
      Eigen::VectorXd s = Eigen::VectorXd::Zero(policy.NumParams());
      policy.AddScore(obs, a, 1.0, s);
      const StepResult<typename E::Observation> step = env.Step(a, rng);
      ep.obs.push_back(obs);
      ep.actions.push_back(a);
      ep.rewards.push_back(step.reward);
      ep.scores.push_back(std::move(s));
      obs = step.obs;
      if (step.terminal) break;
    }
  }
  return out;
}

}  // namespace pgvar
