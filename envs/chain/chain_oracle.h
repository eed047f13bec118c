// The exact oracle of the chain under its tabular softmax policy: the finite-MDP oracle
// (envs/tabular/tabular_oracle.h) on the chain's table (chain_table.h).
//
// Until the tabular env came, the chain had a moment program of its own, written for its two
// actions and slip; the general one reproduced it to rounding on every quantity
// (J, grad J, V, d, b*, the covariance of every estimator, both decompositions, the estimator
// truth: within 1e-11 relative, scale of the plain estimator's covariance) and replaced it.
#pragma once

#include <cmath>
#include <stdexcept>
#include <string>

#include "envs/chain/chain.h"
#include "envs/chain/chain_table.h"
#include "envs/tabular/tabular_oracle.h"

namespace pgvar {

class ChainOracle : public TabularOracle {
 public:
  // Limit on states * horizon, checked before anything is allocated: d_t, V_t and Q_t take
  // about 100 bytes per (state, step), 100 MB here (the largest chain the config allows, 1000
  // states and horizon 100000, would take 10 GB), and the sweep's value table and one-hot fits
  // about as much again. The config (ParseChain) rejects a chain past it.
  static constexpr double kMaxTableCells = 1e6;
  // Validates `def` (ValidateChainDef). Throws std::length_error, before allocating, past
  // kMaxTableCells.
  explicit ChainOracle(const ChainDef& def) : TabularOracle(Checked(def)) {}

 private:
  static TabularDef Checked(const ChainDef& def) {
    ValidateChainDef(def);
    if (static_cast<double>(def.states) * def.horizon > kMaxTableCells)
      throw std::length_error("ChainOracle: states * horizon = " + std::to_string(def.states) +
                              " * " + std::to_string(def.horizon) +
                              " is past kMaxTableCells = 1e6");
    return ChainTable(def);
  }
};

}  // namespace pgvar
