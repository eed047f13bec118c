// An MLP softmax policy over a finite state space, the state fed to the network one-hot: what a
// tabular env runs when its config asks for a network (mlp_config.h).
//
// With finitely many states the network is needed once per state, not per step: the logits table
// z(s) and the Jacobian M, whose column s * A + a is d z_a(s) / d theta, are computed at
// construction, and the policy then behaves as a tabular softmax on that table (TabularScore): the
// rollout adds weights per (s, a) and turns the table into a gradient once per batch, here by one
// product with the precomputed scores Psi = M (I - pi) (column s * A + a is
// grad log pi(a|s) = sum_b (e_ab - pi(b|s)) d z_b(s) / d theta). Everything exact that a tabular
// oracle knows in the logits' coordinates maps to the network's by M (one_hot_mlp_oracle.h).
#pragma once

#include <Eigen/Core>
#include <memory>

#include "core/softmax.h"
#include "policy/mlp.h"

namespace pgvar {

// The logits table (states x actions) and the Jacobian M (params x states * actions) of a network
// with `states` inputs and `actions` outputs, on one-hot inputs.
struct OneHotMlpTables {
  Eigen::MatrixXd logits;
  Eigen::MatrixXd jacobian;
};

inline OneHotMlpTables OneHotTables(const Mlp& net) {
  const int states = net.Shape().inputs, actions = net.Shape().outputs;
  OneHotMlpTables t{Eigen::MatrixXd(states, actions),
                    Eigen::MatrixXd::Zero(net.NumParams(), states * actions)};
  Mlp::Workspace ws = net.MakeWorkspace();
  Eigen::VectorXd column(net.NumParams());
  for (int s = 0; s < states; ++s) {
    ws.Input().setZero();
    ws.Input()[s] = 1.0;
    net.Forward(ws);  // the activations the Jacobian's backward passes need
    // The logits in a fixed order (Mlp::ForwardInOrder): they enter the env's parameters and its
    // stream keys, which must not depend on the build's SIMD width.
    t.logits.row(s) = net.ForwardInOrder(ws.Input()).transpose();
    for (int a = 0; a < actions; ++a) {  // Backward keeps the activations: one forward pass
      ws.delta.back().setZero();
      ws.delta.back()[a] = 1.0;
      column.setZero();
      Eigen::VectorXd* outs[1] = {&column};
      const double one = 1.0;
      net.Backward(ws, &one, outs, 1);
      t.jacobian.col(s * actions + a) = column;
    }
  }
  return t;
}

class OneHotMlpPolicy {
 public:
  using Observation = int;
  using Action = int;

  // REQUIRES: net.Shape().inputs is the number of states, outputs the number of actions (>= 2).
  explicit OneHotMlpPolicy(const Mlp& net) : OneHotMlpPolicy(OneHotTables(net)) {}
  explicit OneHotMlpPolicy(const OneHotMlpTables& t)
      : table_(t.logits), jacobian_(t.jacobian), scores_(t.jacobian) {
    const int actions = table_.Actions();
    for (int s = 0; s < table_.States(); ++s)
      for (int a = 0; a < actions; ++a) {
        Eigen::Ref<Eigen::VectorXd> col = scores_.col(s * actions + a);
        for (int b = 0; b < actions; ++b) col -= table_.Prob(s, b) * jacobian_.col(s * actions + b);
      }
  }

  int NumParams() const { return static_cast<int>(jacobian_.rows()); }
  int TableSize() const { return table_.NumParams(); }
  int States() const { return table_.States(); }
  int Actions() const { return table_.Actions(); }
  double Prob(int s, int a) const { return table_.Prob(s, a); }
  const TabularSoftmax& Table() const { return table_; }
  // M: column s * A + a is d z_a(s) / d theta.
  const Eigen::MatrixXd& Jacobian() const { return jacobian_; }

  int Sample(int s, Stream& rng) const { return table_.Sample(s, rng); }
  int Index(int s, int a) const { return table_.Index(s, a); }

  void AddScore(int s, int a, double weight, Eigen::VectorXd& out) const {
    out.noalias() += weight * scores_.col(Index(s, a));
  }
  // grad += sum over (s, a) of table[s, a] grad log pi(a|s).
  void ScatterToGradient(const Eigen::VectorXd& table, Eigen::VectorXd& grad) const {
    grad.noalias() += scores_ * table;
  }
  // grad += M g: a gradient in the logits' coordinates (a table, TableSize()) in the network's.
  void AddLogitGradient(const Eigen::VectorXd& logit_gradient, Eigen::VectorXd& grad) const {
    grad.noalias() += jacobian_ * logit_gradient;
  }

 private:
  TabularSoftmax table_;
  Eigen::MatrixXd jacobian_;  // params x states * actions
  Eigen::MatrixXd scores_;    // params x states * actions
};

}  // namespace pgvar
