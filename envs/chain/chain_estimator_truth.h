// The exact mean E[g] of the chain's estimators (truth_of_estimator), by dynamic programming,
// independent of the moment recursion of chain_oracle.cpp (it recomputes d_t, V_t and Q_t from
// the ChainDef alone), so that each checks the other.
//
// Every estimator it covers has, for step t, a weight f_t A_t with f_t = gamma'^t (textbook) or
// 1 (common) and
//   A_t = sum_{k>=0} kappa^k delta_{t+k},  delta_t = r_t + c + gamma' b_{t+1}(s_{t+1}) - b_t(s_t),
// kappa = gamma' lambda (lambda = 1 without GAE, when A_t telescopes to G_t - b_t), b a
// deterministic (t, s) table (b = 0 past the horizon). Then
//   E[g] = sum_t f_t sum_s d_t(s) sum_a grad pi(a|s) Adv_t(s, a),
//   Adv_t(s, a) = sum_applied p(applied | a) [r + c + gamma' b_{t+1}(s') - b_t(s) + kappa
//   U_{t+1}(s')], U_t(s) = sum_a pi(a|s) Adv_t(s, a),
// O(H n) work. A baseline that is random but independent of the scored episode (time, the
// independent fitted_value) enters through its expectation, by linearity: for the time baseline
// E b_t = sum_s d_t(s) V'_t(s) (V' the gamma'-value), for the one-hot fit on N independent
// episodes E b_t(s) = (1 - (1 - d_t(s))^N) V_t(s) (a cell's fit is the mean target of the
// episodes that visit it, each visit at most once per episode, and 0 if none does).
#pragma once

#include <Eigen/Core>
#include <string>

#include "core/baseline.h"
#include "core/batch_sums.h"
#include "envs/chain/chain.h"
#include "model/result.h"

namespace pgvar {

struct ChainEstimatorSpec {
  double offset = 0;         // c
  double gamma = 1;          // gamma', the estimator's discount
  bool textbook = true;      // f_t = gamma'^t; false: f_t = 1
  double lambda = 1;         // GAE's lambda (1: reward-to-go minus the baseline)
  Eigen::MatrixXd baseline;  // horizon x states, b_t(s) in from-t units; empty: 0
};

// E[g] of one episode's estimate sum_t f_t s_t A_t. Validates `def` (ValidateChainDef).
Eigen::VectorXd ChainEstimatorMean(const ChainDef& def, const ChainEstimatorSpec& spec);

// The value V_t(s) (horizon + 1 rows, the last 0) of discount `gamma` at offset c, and the
// state distribution d_t(s) (horizon + 1 rows), by the same recursions.
Eigen::MatrixXd ChainValueTable(const ChainDef& def, double gamma, double offset);
Eigen::MatrixXd ChainStateDistribution(const ChainDef& def);

// gamma^t Q_t(s, a) at offset 0, gamma the env's own, for the all-action estimator.
ActionValueTable ChainActionValues(const ChainDef& def);
// E[g] of the all-action estimator: sum_t gamma^t sum_s d_t(s) sum_a grad pi(a|s) Q_t(s, a).
Eigen::VectorXd ChainAllActionMean(const ChainDef& def);

// E[g] of one batch estimate of sweep variant `v` at batch size n (the batch mean of episodes'
// estimates, whose mean is one episode's, except where the baseline's own expectation depends
// on n), or the reason where it is not computed: baselines built from the scored batch itself
// (batch_mean, optimal_batch, fitted_value_same_batch), and normalize_advantages (the batch's
// own spread divides every weight).
Result<Eigen::VectorXd> ChainVariantMean(const ChainDef& def, const Variant& v, int n);

}  // namespace pgvar
