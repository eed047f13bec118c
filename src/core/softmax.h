// Tabular softmax policy: pi(a | s) = exp(theta[s, a]) / sum_b exp(theta[s, b]).
#pragma once

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <stdexcept>
#include <vector>

#include "core/alias_table.h"
#include "core/rng.h"

namespace pgvar {

// log softmax of `logits`, stable for any magnitude: log p_a = x_a - max - log sum exp(x - max).
inline Eigen::VectorXd LogSoftmax(const Eigen::VectorXd& logits) {
  const double m = logits.maxCoeff();
  const double lse = std::log((logits.array() - m).exp().sum());
  return (logits.array() - m - lse).matrix();
}

inline Eigen::VectorXd Softmax(const Eigen::VectorXd& logits) {
  return LogSoftmax(logits).array().exp();
}

// A softmax table with one row per state. The parameter vector is the table flattened row by
// row: parameter s * actions + a is theta[s, a]. The score of (s, a) is e_{s,a} - pi(.|s) placed
// in row s, so it is zero outside that row.
class TabularSoftmax {
 public:
  // REQUIRES: logits.rows() >= 1, logits.cols() >= 2, all finite.
  explicit TabularSoftmax(const Eigen::MatrixXd& logits)
      : states_(static_cast<int>(logits.rows())), actions_(static_cast<int>(logits.cols())) {
    if (states_ < 1 || actions_ < 2)
      throw std::invalid_argument("softmax table needs >= 2 actions");
    probs_.resize(states_ * actions_);
    threshold_.resize(states_ * actions_);
    alias_.resize(states_ * actions_);
    for (int s = 0; s < states_; ++s) {
      const Eigen::VectorXd p = Softmax(logits.row(s).transpose());
      for (int a = 0; a < actions_; ++a) probs_[s * actions_ + a] = p[a];
      BuildAliasTable(p.data(), actions_, &threshold_[s * actions_], &alias_[s * actions_]);
    }
  }

  int NumParams() const { return states_ * actions_; }
  // The size of the per-(s, a) tables the rollout scatters (TabularScore): the parameters.
  int TableSize() const { return NumParams(); }
  int States() const { return states_; }
  int Actions() const { return actions_; }
  double Prob(int s, int a) const { return probs_[s * actions_ + a]; }

  // Draws a ~ pi(. | s) from one 64-bit draw by Walker's alias method: the high 32 bits pick a
  // column, the low 32 bits decide between the column and its alias. O(1) and branch-free; the
  // probabilities are exact to about 2^-32 (far below any Monte Carlo error here).
  int Sample(int s, Stream& rng) const {
    const uint64_t bits = rng.Bits();
    const int column = AliasColumn(bits, actions_);
    const int k = s * actions_ + column;
    return static_cast<uint32_t>(bits) < threshold_[k] ? column : alias_[k];
  }

  int Index(int s, int a) const { return s * actions_ + a; }

  void AddScore(int s, int a, double weight, Eigen::VectorXd& out) const {
    for (int b = 0; b < actions_; ++b) out[s * actions_ + b] -= weight * probs_[s * actions_ + b];
    out[s * actions_ + a] += weight;
  }

  // grad += g for a gradient g with respect to the logits: here the logits are the parameters.
  void AddLogitGradient(const Eigen::VectorXd& logit_gradient, Eigen::VectorXd& grad) const {
    grad += logit_gradient;
  }

  // `table` holds summed weights per (s, a) index; adds to `grad` the matching sum of scores:
  // grad[s, a] += table[s, a] - pi(a|s) * sum_b table[s, b].
  void ScatterToGradient(const Eigen::VectorXd& table, Eigen::VectorXd& grad) const {
    for (int s = 0; s < states_; ++s) {
      double row_total = 0.0;
      for (int a = 0; a < actions_; ++a) row_total += table[s * actions_ + a];
      for (int a = 0; a < actions_; ++a)
        grad[s * actions_ + a] += table[s * actions_ + a] - probs_[s * actions_ + a] * row_total;
    }
  }

 private:
  int states_;
  int actions_;
  std::vector<double> probs_;
  std::vector<uint32_t> threshold_;
  std::vector<int> alias_;
};

}  // namespace pgvar
