// EnvModelFor<Derived>: the part of an EnvModel that is the same for every env, written once.
//
// An env's model derives from EnvModelFor<itself> and gives one function template,
//
//   template <class F> auto WithPolicy(const Eigen::VectorXd& params, F&& f) const;
//
// which builds the concrete policy at `params` (laid out as PolicyParams()) and calls
// f(policy, make_env), make_env a std::function<E()> of the concrete env type E. From it this
// adapter runs the cell groups, the nested variance decomposition, the episodes of finite
// differences, and reads the rollout's capabilities off the env's type. The env keeps what is
// its own: its parameters, its truth, its oracle, its training copy.
//
// Run() calls RunGroup<E, P>, a template: an env whose groups are instantiated once for the sweep
// and the benchmarks alike (envs/<env>/<env>_groups.h) includes those extern declarations in the
// translation unit that instantiates this adapter.
#pragma once

#include <algorithm>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <vector>

#include "core/group.h"
#include "core/replicates.h"
#include "core/rollout.h"
#include "model/env_model.h"
#include "stats/nested_mc.h"

namespace pgvar {

template <class Derived>
class EnvModelFor : public EnvModel {
 public:
  RolloutSupport Support() const override {
    return Self().WithPolicy(PolicyParams(), [](const auto&, const auto& make_env) {
      return kRolloutSupportOf<typename EnvOf<decltype(make_env)>::Observation>;
    });
  }

  GroupResult Run(const GroupPlan& plan) const override {
    return Self().WithPolicy(PolicyParams(), [&](const auto& policy, const auto& make_env) {
      return RunGroup(plan, policy, make_env);
    });
  }

  // Every run above is at these parameters: an env must say what its policy's are (no default).
  Eigen::VectorXd PolicyParams() const override = 0;

  bool SupportsNestedDecomposition() const override { return true; }
  std::vector<VarianceDecomposition> NestedDecomposition(const std::vector<NestedVariant>& variants,
                                                         const DecomposeSpec& spec, StreamKey key,
                                                         int threads) const override {
    const bool value =
        std::any_of(variants.begin(), variants.end(), [](const auto& v) { return v.value; });
    if (value && !SupportsValue())
      throw std::logic_error("NestedDecomposition: env " + std::string(Name()) +
                             " has no value baseline");
    const ValueTable table = value ? ValueBaseline() : ValueTable{};
    return Self().WithPolicy(PolicyParams(), [&](const auto& policy, const auto& make_env) {
      return NestedDecompose(policy, make_env, variants, value ? &table : nullptr, spec, key,
                             threads);
    });
  }

  // Finite differences run any env's episodes; an env says whether its returns are smooth enough
  // in the parameters for them to mean something (SupportsFiniteDiff).
  std::vector<double> ReturnsAt(const Eigen::VectorXd& params, StreamKey key, int64_t episodes,
                                int threads) const override {
    if (params.size() != NumParams())
      throw std::invalid_argument("ReturnsAt: expected " + std::to_string(NumParams()) +
                                  " params, got " + std::to_string(params.size()));
    return Self().WithPolicy(params, [&](const auto& policy, const auto& make_env) {
      return EpisodeReturns(policy, make_env, key, Purpose::kFiniteDiff, episodes, threads);
    });
  }

 protected:
  // The env type a make_env (a std::function<E()>) makes.
  template <class MakeEnv>
  using EnvOf = typename std::decay_t<MakeEnv>::result_type;

 private:
  const Derived& Self() const { return static_cast<const Derived&>(*this); }
};

}  // namespace pgvar
