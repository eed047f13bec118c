// The sums one batch of N episodes is reduced to (src/core/rollout.h fills them), from which every
// estimator variant of a cell is computed (src/core/estimator.h).
//
// Notation (src/model/oracle.h): s_t the score, R the return, Rb_t = sum_{k<t} gamma^k r_k the
// return gathered before step t, D = sum_{k<T} gamma^k and Db_t = sum_{k<t} gamma^k the same for a
// reward of 1 per step (which is how an offset c enters: r_k -> r_k + c). Per episode i,
//   S_i = sum_t s_t,  X_i = sum_t s_t Rb_t,  Y_i = sum_t s_t Db_t,
// and the reward-to-go estimator is sum_t s_t w_t = S_i (R_i + c D_i) - X_i - c Y_i,
// so one forward pass, with no look-ahead, serves every offset and both return weightings.
#pragma once

#include <Eigen/Core>
#include <vector>

#include "core/baseline.h"

namespace pgvar {

// What a batch must gather beyond the basic sums.
struct BatchNeeds {
  bool norms = false;              // per-episode |S|^2 products (optimal_batch)
  bool time = false;               // the time baseline
  bool value = false;              // the oracle value baseline
  bool fitted = false;             // fitted_value: a fit on an independent batch
  bool fitted_same_batch = false;  // fitted_value_same_batch
  bool direct = false;             // estimators computed from the stored steps (DirectEstimator)
  bool Steps() const { return time || value || fitted || fitted_same_batch || direct; }
};

// The oracle's action values for the all-action estimator: gamma^t Q_t(s, a) at offset 0, indexed
// (t * states + s) * actions + a, and, where episodes can end early, the offset's coefficient q1
// (the same index): the offset then adds more to an action that keeps the episode going. Without
// early termination q1 is empty: c adds the same number to every action's Q, which
// sum_a grad pi(a|s) cancels.
struct ActionValueTable {
  int states = 0, actions = 0;
  std::vector<double> q;
  std::vector<double> q1{};
};

// An estimator variant off the sums path (a Variant with an estimator axis away from its
// default, baseline.h), computed by the rollout from the stored steps of the batch
// (rollout.h, DirectEstimates; the formulas in src/core/ESTIMATOR_NOTES.md). Per step t of an
// episode, with r_t the reward plus the offset c and gamma' the estimator's discount:
//   G_t = sum_{k>=t} gamma'^{k-t} r_k,  b_t the baseline's value estimate (from-t units),
//   A_t = G_t - b_t, or with GAE sum_k (gamma' lambda)^k delta_{t+k},
//         delta_t = r_t + gamma' b_{t+1} - b_t (b = 0 past the episode's end);
//   optionally A standardised over all the batch's steps; weight_t = gamma'^t A_t (textbook)
//   or A_t (common). The batch sum is sum_{i,t} s_t weight_t.
// all_action instead sums sum_a grad pi(a|s_t) gamma^t Q_t(s_t, a) over the visited steps.
struct DirectEstimator {
  double offset = 0;
  double gamma = 1;  // gamma'
  bool textbook = true;
  bool gae = false;
  double lambda = 1;
  bool normalize = false;
  BaselineKind baseline = BaselineKind::kNone;
  double constant = 0;  // for the constant baseline
  bool all_action = false;
};

// The value baseline beta_t = gamma^t V_t(s) at offset 0 (v0) and its offset coefficient (v1),
// in one of two forms:
//   tabulated by integer state (states > 0): v0, v1 indexed t * states + s;
//   quadratic in a vector state (states == 0, `quadratic` holds one matrix per step):
//     gamma^t V_t(x) = x' quadratic[t] x + v0[t] + c v1[t], indexed by t alone.
struct ValueTable {
  int states = 0;
  std::vector<double> v0{}, v1{};
  std::vector<Eigen::MatrixXd> quadratic{};
};

// Sums over the N episodes of one batch. Vectors have the policy's NumParams() entries.
struct BatchSums {
  int episodes = 0;
  double steps = 0;
  Eigen::VectorXd a1, a_r, a_d;       // sum_i S_i, sum_i R_i S_i, sum_i D_i S_i
  Eigen::VectorXd x, y;               // sum_i X_i, sum_i Y_i
  double sum_r = 0, sum_d = 0;        // sum_i R_i, sum_i D_i
  double nn = 0, nn_r = 0, nn_d = 0;  // sum_i |S_i|^2 {1, R_i, D_i}
  double sx = 0, sy = 0;              // sum_i S_i.X_i, sum_i S_i.Y_i
  // Per-step baselines: sum_{i,t} s_t beta_t, at offset 0 (first) and the offset coefficient.
  Eigen::VectorXd time0, time1;      // beta_t = M_t, the batch total of reward-to-go at step t
  Eigen::VectorXd value0, value1;    // beta_t = gamma^t V_t(s_t)
  Eigen::VectorXd fitted0, fitted1;  // beta_t = fitted value, independent batch
  Eigen::VectorXd fitted_same_batch0, fitted_same_batch1;  // beta_t = fitted value, same batch
  std::vector<Eigen::VectorXd> direct;  // per DirectEstimator: sum_{i,t} s_t weight_t

  void Resize(int params) {
    for (Eigen::VectorXd* v : {&a1, &a_r, &a_d, &x, &y, &time0, &time1, &value0, &value1, &fitted0,
                               &fitted1, &fitted_same_batch0, &fitted_same_batch1})
      v->setZero(params);
    episodes = 0;
    steps = sum_r = sum_d = nn = nn_r = nn_d = sx = sy = 0;
  }
};

}  // namespace pgvar
