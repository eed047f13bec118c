// The exact mean E[g] of the estimators on a finite MDP (truth_of_estimator), by dynamic
// programming, independent of the moment program of tabular_oracle.cpp (it recomputes d_t, V_t
// and Q_t from the table alone), so that each checks the other. Early termination included.
//
// Every estimator it covers has, for step t, a weight f_t A_t with f_t = gamma'^t (textbook) or
// 1 (common) and
//   A_t = sum_{k>=0} kappa^k delta_{t+k},  delta_t = r_t + c + gamma' b_{t+1}(s_{t+1}) - b_t(s_t),
// kappa = gamma' lambda (lambda = 1 without GAE, when A_t telescopes to G_t - b_t), b a
// deterministic (t, s) table, b = 0 past the episode's end (a terminal step or the time limit),
// as the rollout takes it. Then
//   E[g] = sum_t f_t sum_s d_t(s) sum_a grad pi(a|s) Adv_t(s, a),
//   Adv_t(s, a) = sum_branches p [r + c - b_t(s) + (1 - terminated)(gamma' b_{t+1}(s') +
//   kappa U_{t+1}(s'))],  U_t(s) = sum_a pi(a|s) Adv_t(s, a),
// d_t the alive mass, O(H * branches) work. A baseline random but independent of the scored
// episode enters through its expectation: for the time baseline (the other episodes' mean G_t,
// 0 for an ended one) E b_t = sum_s d_t(s) V'_t(s); for the one-hot fit on N independent
// episodes E b_t(s) = (1 - (1 - d_t(s))^N) V_t(s).
#pragma once

#include <Eigen/Core>

#include "core/baseline.h"
#include "core/batch_sums.h"
#include "envs/tabular/tabular_def.h"
#include "model/result.h"

namespace pgvar {

struct TabularEstimatorSpec {
  double offset = 0;         // c
  double gamma = 1;          // gamma', the estimator's discount
  bool textbook = true;      // f_t = gamma'^t; false: f_t = 1
  double lambda = 1;         // GAE's lambda
  Eigen::MatrixXd baseline;  // horizon x states, b_t(s) in from-t units; empty: 0
};

// E[g] of one episode's estimate sum_t f_t s_t A_t.
Eigen::VectorXd TabularEstimatorMean(const TabularDef& def, const TabularEstimatorSpec& spec);
// V_t(s) of discount `gamma` at offset c (horizon + 1 rows, the last 0), and the alive mass
// d_t(s) (horizon + 1 rows).
Eigen::MatrixXd TabularValueTable(const TabularDef& def, double gamma, double offset);
Eigen::MatrixXd TabularStateDistribution(const TabularDef& def);
// gamma^t Q_t(s, a) at offset 0 and its offset coefficient, gamma the table's own, for the
// all-action estimator.
ActionValueTable TabularActionValues(const TabularDef& def);
// E[g] of the all-action estimator at offset c.
Eigen::VectorXd TabularAllActionMean(const TabularDef& def, double offset);
// E[g] of one batch estimate of sweep variant `v` at batch size n, or the reason where it is
// not computed (baselines built from the scored batch, normalize_advantages).
Result<Eigen::VectorXd> TabularVariantMean(const TabularDef& def, const Variant& v, int n);

}  // namespace pgvar
