// The tabular env as the sweep sees it: the EnvModel over a parsed table (tabular_parse.h).
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/softmax.h"
#include "envs/tabular/tabular_env.h"
#include "envs/tabular/tabular_estimator_truth.h"
#include "envs/tabular/tabular_groups.h"
#include "envs/tabular/tabular_optimum.h"
#include "envs/tabular/tabular_oracle.h"
#include "envs/tabular/tabular_parse.h"
#include "model/env_model_for.h"

namespace pgvar {
namespace {

class TabularModel final : public EnvModelFor<TabularModel> {
 public:
  TabularModel(TabularDef def, nlohmann::json source)
      : def_(std::move(def)),
        source_(std::move(source)),
        policy_(TabularLogits(def_)),
        oracle_(def_),
        sampler_(std::make_shared<const TabularSampler>(def_)) {}

  std::string_view Name() const override { return "tabular"; }
  nlohmann::json Params() const override {
    nlohmann::json p = source_;
    p["states"] = def_.states;
    p["actions"] = def_.actions;
    const Eigen::MatrixXd logits = TabularLogits(def_);
    nlohmann::json rows = nlohmann::json::array();
    for (int s = 0; s < def_.states; ++s) {
      nlohmann::json row = nlohmann::json::array();
      for (int a = 0; a < def_.actions; ++a) row.push_back(logits(s, a));
      rows.push_back(row);
    }
    p["logits"] = rows;
    return p;
  }
  int NumParams() const override { return policy_.NumParams(); }
  int Horizon() const override { return def_.horizon; }
  double Discount() const override { return def_.discount; }
  const ExactOracle* Oracle() const override { return &oracle_; }
  int TabularStates() const override { return def_.states; }
  Truth TruthAt(double offset) const override {
    return {.source = "exact",
            .objective = oracle_.Objective(offset),
            .gradient = oracle_.Gradient(offset)};
  }
  Eigen::VectorXd PolicyParams() const override {
    const Eigen::MatrixXd logits = TabularLogits(def_);
    Eigen::VectorXd theta(logits.size());
    for (int s = 0; s < def_.states; ++s)
      for (int a = 0; a < def_.actions; ++a) theta[s * def_.actions + a] = logits(s, a);
    return theta;
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    TabularDef def = def_;
    def.logits.resize(def_.states, def_.actions);
    for (int s = 0; s < def_.states; ++s)
      for (int a = 0; a < def_.actions; ++a) def.logits(s, a) = params[s * def_.actions + a];
    auto out = std::make_unique<TabularModel>(std::move(def), source_);
    out->SetLabel(Label());
    return out;
  }
  // J*: the best time-dependent policy's value by finite-horizon dynamic programming, which a
  // stationary softmax may not reach (tabular_optimum.h says when the gap is known).
  Result<double> BestObjective() const override { return TimeDependentOptimum(def_); }
  std::optional<double> PolicyEntropy() const override {
    double h = 0;
    for (int t = 0; t < def_.horizon; ++t)
      for (int s = 0; s < def_.states; ++s) {
        const double d = oracle_.StateProb(t, s);
        if (d == 0) continue;
        double hs = 0;
        for (int a = 0; a < def_.actions; ++a)
          if (const double p = policy_.Prob(s, a); p > 0) hs -= p * std::log(p);
        h += d * hs;
      }
    // The mean over the steps taken (the alive mass), not over the horizon: episodes end early.
    const double steps = TabularStateDistributionSteps();
    return steps > 0 ? h / steps : 0.0;
  }
  std::optional<ActionValueTable> ActionValues() const override {
    return TabularActionValues(def_);
  }
  Result<Eigen::VectorXd> EstimatorMean(const Variant& v, int n) const override {
    return TabularVariantMean(def_, v, n);
  }
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const TabularSoftmax policy(
        Eigen::MatrixXd(Eigen::Map<const RowMajor>(params.data(), def_.states, def_.actions)));
    return f(policy, std::function<TabularEnv()>([this] { return TabularEnv(sampler_); }));
  }

 private:
  // E[T]: the expected number of steps taken, sum_t sum_s d_t(s).
  double TabularStateDistributionSteps() const {
    double steps = 0;
    for (int t = 0; t < def_.horizon; ++t)
      for (int s = 0; s < def_.states; ++s) steps += oracle_.StateProb(t, s);
    return steps;
  }

  TabularDef def_;
  nlohmann::json source_;
  TabularSoftmax policy_;
  TabularOracle oracle_;
  std::shared_ptr<const TabularSampler> sampler_;
};

}  // namespace

std::unique_ptr<EnvModel> ParseTabular(const nlohmann::json& j, const std::string& path) {
  ParsedTabular parsed = ParseTabularDef(j, path);
  return std::make_unique<TabularModel>(std::move(parsed.def), std::move(parsed.source));
}

}  // namespace pgvar
