// What a rollout stores of a batch (rollout.h): its steps and episodes, and the reusable buffers
// of one thread.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "core/value_fit.h"

namespace pgvar {
namespace detail {

template <class Obs, class Action>
struct StepRecord {
  Obs obs;
  Action action;
  int t;
  double rb, db;  // Rb_t, Db_t
};

struct EpisodeRecord {
  int begin, end;  // its steps in the step buffer
  double r, d;     // R_i, D_i
};

}  // namespace detail

// Reusable buffers of one thread; nothing in the hot loop allocates once they have grown.
template <class Obs, class Action>
struct RolloutScratch {
  Eigen::VectorXd s, xi, yi;           // per-episode S_i, X_i, Y_i (dense policies)
  Eigen::VectorXd w1, wr, wd, wx, wy;  // per-index weight tables (tabular policies)
  Eigen::VectorXd c0, c1;              // per-step channels
  std::vector<int> visits;             // indices visited this episode (tabular)
  std::vector<detail::StepRecord<Obs, Action>> steps;
  std::vector<detail::EpisodeRecord> episodes;
  std::vector<double> m0, m1;  // time baseline: sum_j w_t^j and its offset part
  detail::OneHotFit fit;
  struct FitVisit {
    int cell;
    double rb, db;
  };
  std::vector<FitVisit> fit_visits;
  detail::DenseFitFor<Obs> dense;  // the dense value fit (vector observations)
  // The direct path (DirectEstimates), per stored step: the per-step baselines' {b0, b1} as the
  // channels computed them (value, fitted, fitted same batch), the reward, gamma^t, and scratch.
  std::vector<double> dv0, dv1, df0, df1, dfs0, dfs1;
  std::vector<double> rew, disc, g, b, adv, mt;
};

}  // namespace pgvar
