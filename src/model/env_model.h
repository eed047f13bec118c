// An environment as the sweep sees it: parsed from its config, able to say what the truth is,
// and able to run a cell group. Virtual dispatch happens here, once per group; inside Run() the
// rollout is a template over the concrete environment and policy.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/group.h"
#include "model/oracle.h"
#include "model/param_block.h"
#include "model/result.h"
#include "stats/decomposition.h"

namespace pgvar {

// The gradient a cell is compared against.
struct Truth {
  std::string source;  // "exact" (closed form) or "reference" (a large independent estimate)
  double objective = 0.0;
  std::optional<double> objective_stderr{};
  Eigen::VectorXd gradient{};
  std::optional<Eigen::VectorXd> gradient_stderr{};      // per component, for a reference
  std::optional<Eigen::MatrixXd> gradient_covariance{};  // all of the reference's error
};

class EnvModel {
 public:
  virtual ~EnvModel() = default;

  // The env name used in configs ("bandit").
  virtual std::string_view Name() const = 0;
  // Every parameter, defaults filled in: written to the report and, canonically
  // encoded (model/stream_key.h), hashed into stream keys.
  virtual nlohmann::json Params() const = 0;
  virtual int NumParams() const = 0;
  virtual int Horizon() const = 0;
  virtual double Discount() const = 0;
  // The exact oracle, or nullptr where there is none.
  virtual const ExactOracle* Oracle() const { return nullptr; }
  // For tabular envs, the number of states (observations are 0 .. n-1), which the value table
  // and the one-hot fitted value baselines need; 0 otherwise.
  virtual int TabularStates() const { return 0; }
  // What the batch rollout of this env can compute: kRolloutSupportOf<Observation> (rollout.h)
  // of the env type that Run() runs, so that the capability follows from the type.
  virtual RolloutSupport Support() const = 0;
  // Whether the value baseline can run: by default, the oracle's V_t(s) tabulated by integer
  // state; an env with vector states whose oracle knows V_t(x) overrides it (and ValueBaseline).
  virtual bool SupportsValue() const {
    return Oracle() != nullptr && Support().state_tables && TabularStates() > 0;
  }
  // The value baseline's table (batch_sums.h): by default gamma^t V_t(s) and its offset
  // coefficient, tabulated from Oracle()->StateValue by (t, s).
  // REQUIRES: SupportsValue().
  virtual ValueTable ValueBaseline() const {
    const ExactOracle* oracle = Oracle();
    if (oracle == nullptr)
      throw std::logic_error("ValueBaseline: env " + std::string(Name()) + " has no oracle");
    const ExactOracle& o = *oracle;
    ValueTable v;
    v.states = TabularStates();
    double disc = 1.0;
    for (int t = 0; t < Horizon(); ++t, disc *= Discount())
      for (int s = 0; s < v.states; ++s) {
        const double v0 = o.StateValue(t, s, 0.0);
        v.v0.push_back(disc * v0);
        v.v1.push_back(disc * (o.StateValue(t, s, 1.0) - v0));
      }
    return v;
  }
  // Whether the fitted value baselines can run: one-hot (state, t) features for integer states,
  // or the dense features of rollout.h (DenseValueFeatures) for vector observations.
  bool SupportsFittedValue() const {
    const RolloutSupport s = Support();
    return (s.state_tables && TabularStates() > 0) || s.dense_fit;
  }
  // The oracle's gamma^t Q_t(s, a) for the all-action estimator (batch_sums.h), or nullopt where
  // the env has none (only tabular envs with an exact oracle have one).
  virtual std::optional<ActionValueTable> ActionValues() const { return std::nullopt; }
  // The exact mean E[g] of one batch estimate of variant `v` at batch size n (truth_of_estimator),
  // or the reason it is not computed.
  virtual Result<Eigen::VectorXd> EstimatorMean(const Variant& /*v*/, int /*n*/) const {
    return Missing(
        "no exact estimator mean is implemented for this env (the chain and tabular envs have "
        "one)");
  }
  // The truth at reward offset c.
  virtual Truth TruthAt(double offset) const = 0;
  // Runs one group (see group.h).
  virtual GroupResult Run(const GroupPlan& plan) const = 0;

  // ---- Finite differences (pgvar fdcheck) ----
  // Whether ReturnsAt is implemented.
  virtual bool SupportsFiniteDiff() const { return false; }
  // The policy parameters the gradient is taken against, and a short name for each.
  virtual Eigen::VectorXd PolicyParams() const { return Eigen::VectorXd::Zero(NumParams()); }
  // The policy's parameters in named blocks, in order, covering them all (a network's layers);
  // by default one block, "theta".
  virtual std::vector<ParamBlock> ParamBlocks() const { return {{"theta", 0, NumParams()}}; }
  virtual std::vector<std::string> ParamNames() const {
    std::vector<std::string> names;
    for (int k = 0; k < NumParams(); ++k) names.push_back("theta[" + std::to_string(k) + "]");
    return names;
  }
  // The return (at offset 0) of each of `episodes` episodes run with the policy parameters set to
  // `params`, episode i on stream (key, Purpose::kFiniteDiff, 0, i): two calls with the same key
  // and different parameters use common random numbers. The same numbers for any thread count.
  // REQUIRES: SupportsFiniteDiff(), params.size() == NumParams().
  virtual std::vector<double> ReturnsAt(const Eigen::VectorXd& /*params*/, StreamKey /*key*/,
                                        int64_t /*episodes*/, int /*threads*/) const {
    throw std::logic_error("ReturnsAt: not supported by env " + std::string(Name()));
  }

  // ---- Training (pgvar train, src/train/train.h; definitions in src/train/TRAIN_NOTES.md) ----
  // This env with the policy parameters (the gradient's layout) set to `params`, the label kept;
  // nullptr for an env that cannot (pgvar train refuses it).
  virtual std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& /*params*/) const {
    return nullptr;
  }
  // The same, in place: the policy's parameters set to `params` and what depends on them (the
  // policy's tables, the oracle) recomputed, what does not (the env's tables and samplers, the
  // config's JSON, the label) kept; the same state WithPolicyParams makes. False for an env that
  // cannot (pgvar train then rebuilds it each step).
  virtual bool SetPolicyParams(const Eigen::VectorXd& /*params*/) { return false; }
  // J* at offset 0: the best objective any policy attains (bandit: the best arm; chain: dynamic
  // programming; cart-pole: max_steps), or the reason pgvar does not know it.
  virtual Result<double> BestObjective() const {
    return Missing("pgvar does not know the best attainable objective of env " +
                   std::string(Name()));
  }
  // The policy's entropy where it is known without sampling (tabular: exact; Gaussian: from
  // log_std); nullopt where only Evaluate() measures it.
  virtual std::optional<double> PolicyEntropy() const { return std::nullopt; }
  // Monte Carlo evaluation of the policy, for envs with no oracle: per episode i, on stream
  // (key, Purpose::kEvaluation, 0, i), its return at offset 0 and the mean entropy of the policy
  // over the states it visited. The same numbers for any thread count.
  virtual bool SupportsEvaluate() const { return false; }
  struct EvaluationEpisodes {
    std::vector<double> returns, entropies;
  };
  virtual EvaluationEpisodes Evaluate(StreamKey /*key*/, int64_t /*episodes*/,
                                      int /*threads*/) const {
    throw std::logic_error("Evaluate: not supported by env " + std::string(Name()));
  }

  // ---- The variance decomposition by nested Monte Carlo (src/stats/nested_mc.h) ----
  // Whether the env's state can be saved and restored, so that NestedDecomposition can branch.
  virtual bool SupportsNestedDecomposition() const { return false; }
  // One episode's decomposition of each of `variants`, on streams (key, Purpose::kDecompose, ...)
  // of its own; the same for any thread count.
  // REQUIRES: SupportsNestedDecomposition(), SupportsValue() for a variant with .value.
  virtual std::vector<VarianceDecomposition> NestedDecomposition(
      const std::vector<NestedVariant>& /*variants*/, const DecomposeSpec& /*spec*/,
      StreamKey /*key*/, int /*threads*/) const {
    throw std::logic_error("NestedDecomposition: not supported by env " + std::string(Name()));
  }

  const std::string& Label() const { return label_; }
  void SetLabel(std::string label) { label_ = std::move(label); }

 private:
  std::string label_;
};

// Builds an env from its config object. `path` is its JSON path ("envs[0]") for messages.
// Throws ConfigError.
std::unique_ptr<EnvModel> MakeEnv(const nlohmann::json& spec, const std::string& path);
// Names of the registered envs (those whose example spec has the capability, if one is given), in
// registration order: every list of envs outside an env's folder is made from these.
std::vector<std::string> EnvNames(const std::function<bool(const EnvModel&)>& has_capability = {});
// The same, comma-separated, for messages.
std::string KnownEnvNames();
std::string EnvNamesWhere(const std::function<bool(const EnvModel&)>& has_capability);

}  // namespace pgvar
