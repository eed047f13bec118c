// A multilayer perceptron, z = W_L f(... f(W_0 x + b_0) ...) + b_L with f = tanh or ReLU, and its
// backward pass, for policies whose logits (softmax head) or mean (Gaussian head) it computes.
//
// The parameter vector, in order (PyTorch's nn.Linear layout, so that a state_dict flattens onto
// it): for each layer l = 0 .. L, "layer<l>.W" (out x in, row by row, as nn.Linear.weight is
// stored) then "layer<l>.b" (out); the Gaussian head's state-independent "log_std" (one per
// action dimension) comes last, and is the policy's, not the network's (mlp_policy.h).
//
// Forward and Backward work in a Workspace made once per network and thread (MlpScratch): no call
// here allocates.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <string>
#include <vector>

#include "model/param_block.h"

namespace pgvar {

enum class MlpActivation { kTanh, kRelu };

inline const char* ActivationName(MlpActivation a) {
  return a == MlpActivation::kTanh ? "tanh" : "relu";
}

struct MlpShape {
  int inputs = 0;
  std::vector<int> hidden;  // widths of the hidden layers, input side first
  int outputs = 0;
  MlpActivation activation = MlpActivation::kTanh;

  int Layers() const { return static_cast<int>(hidden.size()) + 1; }
  int In(int l) const { return l == 0 ? inputs : hidden[l - 1]; }
  int Out(int l) const { return l == Layers() - 1 ? outputs : hidden[l]; }
  // Where layer l's W starts in the parameter vector; its b follows it.
  int WeightOffset(int l) const {
    int offset = 0;
    for (int k = 0; k < l; ++k) offset += (In(k) + 1) * Out(k);
    return offset;
  }
  int NumParams() const { return WeightOffset(Layers()); }
  bool operator==(const MlpShape&) const = default;
};

// The network's blocks, layer0.W, layer0.b, ..., in parameter order.
inline std::vector<ParamBlock> MlpBlocks(const MlpShape& shape) {
  std::vector<ParamBlock> blocks;
  for (int l = 0; l < shape.Layers(); ++l) {
    const int w = shape.WeightOffset(l), size = shape.In(l) * shape.Out(l);
    blocks.push_back({"layer" + std::to_string(l) + ".W", w, size});
    blocks.push_back({"layer" + std::to_string(l) + ".b", w + size, shape.Out(l)});
  }
  return blocks;
}

class Mlp {
 public:
  using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using ConstMatrix = Eigen::Map<const RowMajor>;
  using Matrix = Eigen::Map<RowMajor>;

  // The activations of one forward pass and the deltas of one backward pass.
  struct Workspace {
    // act[0] the input, act[l + 1] the output of layer l (after f for hidden layers; the last is
    // z); delta[l] = d(objective)/d(pre-activation of layer l); scaled is a weighted delta.
    std::vector<Eigen::VectorXd> act, delta;
    Eigen::VectorXd scaled;
    const Eigen::VectorXd& Output() const { return act.back(); }
    Eigen::VectorXd& Input() { return act.front(); }
  };

  // REQUIRES: params.size() == shape.NumParams() (the policy's parser checks it).
  Mlp(MlpShape shape, Eigen::VectorXd params)
      : shape_(std::move(shape)), theta_(std::move(params)) {}

  const MlpShape& Shape() const { return shape_; }
  const Eigen::VectorXd& Params() const { return theta_; }
  int NumParams() const { return shape_.NumParams(); }

  Workspace MakeWorkspace() const {
    Workspace ws;
    ws.act.resize(shape_.Layers() + 1);
    ws.delta.resize(shape_.Layers());
    ws.act[0].setZero(shape_.inputs);
    int widest = 0;
    for (int l = 0; l < shape_.Layers(); ++l) {
      ws.act[l + 1].setZero(shape_.Out(l));
      ws.delta[l].setZero(shape_.Out(l));
      widest = std::max(widest, shape_.Out(l));
    }
    ws.scaled.setZero(widest);
    return ws;
  }

  // ws.act[0] holds the input; fills every activation, the output z last.
  void Forward(Workspace& ws) const {
    const int layers = shape_.Layers();
    for (int l = 0; l < layers; ++l) {
      Eigen::VectorXd& out = ws.act[l + 1];
      out.noalias() = W(l) * ws.act[l];
      out += B(l);
      if (l + 1 < layers) Activate(out);
    }
  }

  // z(x) in plain loops of a fixed order (sum_j W(i, j) x_j from j = 0, then + b_i): the same bits
  // for any SIMD width and compiler, unlike Forward's matrix-vector products. For what enters an
  // env's parameters and stream keys (the one-hot logits table).
  Eigen::VectorXd ForwardInOrder(const Eigen::VectorXd& x) const {
    Eigen::VectorXd in = x;
    for (int l = 0; l < shape_.Layers(); ++l) {
      const ConstMatrix w = W(l);
      const auto b = B(l);
      Eigen::VectorXd out(shape_.Out(l));
      for (int i = 0; i < shape_.Out(l); ++i) {
        double acc = 0;
        for (int j = 0; j < shape_.In(l); ++j) acc += w(i, j) * in[j];
        acc += b[i];
        if (l + 1 < shape_.Layers())
          acc = shape_.activation == MlpActivation::kTanh ? std::tanh(acc) : std::max(acc, 0.0);
        out[i] = acc;
      }
      in.swap(out);
    }
    return in;
  }

  // With ws.delta[L] = d(objective)/dz set (L the output layer) after Forward on the same input:
  // adds weights[k] * d(objective)/d(theta) into outs[k][offset ...] for k < count, one backward
  // pass shared by every k.
  void Backward(Workspace& ws, const double* weights, Eigen::VectorXd* const* outs, int count,
                int offset = 0) const {
    for (int l = shape_.Layers() - 1; l >= 0; --l) {
      const Eigen::VectorXd& delta = ws.delta[l];
      const Eigen::VectorXd& in = ws.act[l];
      const int rows = shape_.Out(l), cols = shape_.In(l), w = offset + shape_.WeightOffset(l);
      Eigen::Ref<Eigen::VectorXd> scaled = ws.scaled.head(rows);
      for (int k = 0; k < count; ++k) {
        scaled.noalias() = weights[k] * delta;
        Matrix(outs[k]->data() + w, rows, cols).noalias() += scaled * in.transpose();
        outs[k]->segment(w + rows * cols, rows) += scaled;
      }
      if (l > 0) {
        Eigen::VectorXd& below = ws.delta[l - 1];
        below.noalias() = W(l).transpose() * delta;
        ActivationDerivativeTimes(ws.act[l], below);
      }
    }
  }

  ConstMatrix W(int l) const {
    return ConstMatrix(theta_.data() + shape_.WeightOffset(l), shape_.Out(l), shape_.In(l));
  }
  Eigen::Map<const Eigen::VectorXd> B(int l) const {
    return Eigen::Map<const Eigen::VectorXd>(
        theta_.data() + shape_.WeightOffset(l) + shape_.In(l) * shape_.Out(l), shape_.Out(l));
  }

 private:
  void Activate(Eigen::VectorXd& v) const {
    if (shape_.activation == MlpActivation::kTanh)
      v = v.array().tanh();
    else
      v = v.cwiseMax(0.0);
  }
  // d *= f'(pre-activation), from the activation h = f(pre): tanh' = 1 - h^2, relu' = [h > 0]
  // (0 at the kink, as PyTorch takes it).
  void ActivationDerivativeTimes(const Eigen::VectorXd& h, Eigen::VectorXd& d) const {
    if (shape_.activation == MlpActivation::kTanh)
      d.array() *= 1.0 - h.array().square();
    else
      d = (h.array() > 0.0).select(d, 0.0);
  }

  MlpShape shape_;
  Eigen::VectorXd theta_;
};

}  // namespace pgvar
