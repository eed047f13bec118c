// An environment as the sweep sees it: parsed from its config, able to say what the truth is,
// and able to run a cell group. Virtual dispatch happens here, once per group; inside Run() the
// rollout is a template over the concrete environment and policy.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <string_view>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

#include "group.h"
#include "oracle.h"

namespace pgvar {

// The gradient a cell is compared against.
struct Truth {
  std::string source;  // "exact" (closed form) or "reference" (a large independent estimate)
  double objective = 0.0;
  std::optional<double> objective_stderr;
  Eigen::VectorXd gradient;
  std::optional<Eigen::VectorXd> gradient_stderr;  // per component, for a reference
};

class EnvModel {
 public:
  virtual ~EnvModel() = default;

  // The env name used in configs ("bandit").
  virtual std::string_view Name() const = 0;
  // Every parameter, defaults filled in: written to the report and hashed into stream keys.
  virtual nlohmann::json Params() const = 0;
  virtual int NumParams() const = 0;
  virtual int Horizon() const = 0;
  virtual double Discount() const = 0;
  // The exact oracle, or nullptr where there is none.
  virtual const ExactOracle* Oracle() const { return nullptr; }
  // For tabular envs, the number of states (observations are 0 .. n-1), which the one-hot
  // fitted value baselines need; 0 otherwise.
  virtual int TabularStates() const { return 0; }
  // The truth at reward offset c.
  virtual Truth TruthAt(double offset) const = 0;
  // Runs one group (see group.h).
  virtual GroupResult Run(const GroupPlan& plan) const = 0;

  const std::string& Label() const { return label_; }
  void SetLabel(std::string label) { label_ = std::move(label); }

 private:
  std::string label_;
};

// Builds an env from its config object. `path` is its JSON path ("envs[0]") for messages.
// Throws ConfigError.
std::unique_ptr<EnvModel> MakeEnv(const nlohmann::json& spec, const std::string& path);
// Names of the known envs, for messages.
std::string KnownEnvNames();

}  // namespace pgvar
