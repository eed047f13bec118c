// A network policy as a config gives it: "policy": {"type": "mlp", ...} in an env's object. The
// keys, their defaults and their errors are in mlp_config.cpp; the parameter layout in mlp.h.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "policy/mlp.h"

namespace pgvar {

enum class MlpHead { kSoftmax, kGaussian };

// What the env offers a network: its input size and, per head it accepts, the output size.
struct MlpEnvShape {
  int inputs = 0;
  int actions = 0;         // softmax outputs; 0: the env has no discrete actions
  int action_dims = 0;     // Gaussian outputs; 0: no continuous actions
  std::string inputs_are;  // for messages: "the one-hot state (16)", "[x, x_dot, theta, theta_dot]"
};

struct MlpPolicyConfig {
  MlpShape shape;
  MlpHead head = MlpHead::kSoftmax;
  Eigen::VectorXd params;  // the network's, then log_std for the Gaussian head
  // Written into the env's Params() (and so into the stream keys): the spec with every default
  // filled in, and for explicit weights a 64-bit fingerprint of their bits instead of the numbers.
  nlohmann::json canonical;

  int LogStdSize() const { return head == MlpHead::kGaussian ? shape.outputs : 0; }
  // The network at params (the log_std, if any, is the policy's).
  std::shared_ptr<const Mlp> Net() const;
  Eigen::VectorXd LogStd() const { return params.tail(LogStdSize()); }
  // layer0.W, layer0.b, ..., log_std.
  std::vector<ParamBlock> Blocks() const;
  // One name per parameter: layer0.W[i,j], layer0.b[i], ..., log_std (or log_std[k]).
  std::vector<std::string> ParamNames() const;
  // The same policy at other parameters (training, finite differences): the canonical spec then
  // names the weights by their fingerprint.
  MlpPolicyConfig WithParams(const Eigen::VectorXd& p) const;
};

// Throws ConfigError at the JSON path of the first problem: a type other than "mlp", an unknown
// activation, head or init scheme, a head the env cannot take, hidden widths out of range, a
// "layers" list whose shapes do not chain from the env's inputs to its outputs or that does not
// match "hidden", a log_std out of [-20, 20], more than kMaxMlpParams parameters.
MlpPolicyConfig ParseMlpPolicy(const nlohmann::json& j, const std::string& path,
                               const MlpEnvShape& env);

inline constexpr int kMaxMlpParams = 1 << 20;

// FNV-1a over the bits of `v`, as 16 hex digits: the fingerprint of explicit weights.
std::string ParamsFingerprint(const Eigen::VectorXd& v);

}  // namespace pgvar
