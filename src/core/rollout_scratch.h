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
  Eigen::VectorXd channel0, channel1;  // per-step channels: sum s_t b0, sum s_t b1 (tabular)
  std::vector<int> visits;             // indices visited this episode (tabular)
  std::vector<detail::StepRecord<Obs, Action>> steps;
  std::vector<detail::EpisodeRecord> episodes;
  // The time baseline's M_t = sum_j w_t^j at offset 0 and its offset part, per step t.
  std::vector<double> time_total0, time_total1;
  detail::OneHotFit fit;
  struct FitVisit {
    int cell;
    double rb, db;
  };
  std::vector<FitVisit> fit_visits;
  detail::DenseFitFor<Obs> dense;  // the dense value fit (vector observations)
  // The direct path (DirectEstimates), per stored step: the per-step baselines' b_t = b0 + c b1
  // as the channels computed them (value, fitted, fitted same batch), gamma^t scaled.
  std::vector<double> value_b0, value_b1, fitted_b0, fitted_b1, fitted_same_batch_b0,
      fitted_same_batch_b1;
  // Per stored step: the reward r_t and gamma^t (StepRewards); the estimator's return G_t, its
  // baseline b_t and its weight (DirectAdvantages). Per step t: the batch total of G_t (the time
  // baseline's).
  std::vector<double> reward, discount, return_from_t, baseline, advantage;
  std::vector<double> action_row;  // all_action: one step's gamma^t Q_t(s, .) at the offset
  std::vector<double> time_return_total;
};

}  // namespace pgvar
