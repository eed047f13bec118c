// The exact mean E[g] of the chain's estimators (truth_of_estimator): the finite-MDP estimator
// truth (envs/tabular/tabular_estimator_truth.h) on the chain's table (chain_table.h), which
// reproduced the chain's own recursion to rounding and replaced it (chain_oracle.h says so).
#pragma once

#include <Eigen/Core>

#include "envs/chain/chain_table.h"
#include "envs/tabular/tabular_estimator_truth.h"

namespace pgvar {

using ChainEstimatorSpec = TabularEstimatorSpec;

// E[g] of one episode's estimate sum_t f_t s_t A_t. Validates `def` (ValidateChainDef).
inline Eigen::VectorXd ChainEstimatorMean(const ChainDef& def, const ChainEstimatorSpec& spec) {
  return TabularEstimatorMean(ChainTable(def), spec);
}
// V_t(s) of discount `gamma` at offset c (horizon + 1 rows), and d_t(s).
inline Eigen::MatrixXd ChainValueTable(const ChainDef& def, double gamma, double offset) {
  return TabularValueTable(ChainTable(def), gamma, offset);
}
inline Eigen::MatrixXd ChainStateDistribution(const ChainDef& def) {
  return TabularStateDistribution(ChainTable(def));
}
// gamma^t Q_t(s, a) at offset 0, for the all-action estimator.
inline ActionValueTable ChainActionValues(const ChainDef& def) {
  return TabularActionValues(ChainTable(def));
}
// E[g] of the all-action estimator (the offset cancels: every episode has H steps).
inline Eigen::VectorXd ChainAllActionMean(const ChainDef& def) {
  return TabularAllActionMean(ChainTable(def), 0.0);
}
// E[g] of one batch estimate of sweep variant `v` at batch size n, or the reason (tabular).
inline Result<Eigen::VectorXd> ChainVariantMean(const ChainDef& def, const Variant& v, int n) {
  return TabularVariantMean(ChainTable(def), v, n);
}

}  // namespace pgvar
