// The tabular env as the sweep sees it: the EnvModel over a parsed table (tabular_parse.h).
#include "envs/tabular/tabular_model.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "core/softmax.h"
#include "envs/tabular/tabular_env.h"
#include "envs/tabular/tabular_estimator_truth.h"
#include "envs/tabular/tabular_groups.h"
#include "envs/tabular/tabular_mlp_oracle.h"
#include "envs/tabular/tabular_optimum.h"
#include "envs/tabular/tabular_oracle.h"
#include "envs/tabular/tabular_parse.h"
#include "model/env_model_for.h"
#include "policy/one_hot_mlp.h"

namespace pgvar {
namespace {

class TabularModel final : public EnvModelFor<TabularModel> {
 public:
  TabularModel(TabularDef def, nlohmann::json source, std::optional<MlpPolicyConfig> mlp,
               std::string name, std::optional<Result<double>> best)
      : def_(std::move(def)),
        best_(std::move(best)),
        source_(std::move(source)),
        mlp_(std::move(mlp)),
        name_(std::move(name)),
        policy_(TabularLogits(def_)),
        oracle_(def_),
        sampler_(std::make_shared<const TabularSampler>(def_)) {
    if (mlp_) mlp_oracle_.emplace(oracle_, OneHotTables(*mlp_->Net()).jacobian);
  }

  std::string_view Name() const override { return name_; }
  nlohmann::json Params() const override {
    nlohmann::json p = source_;
    p["states"] = def_.states;
    p["actions"] = def_.actions;
    // A network's logits z(s) too: the action probabilities it gives, so that a tabular policy
    // with the same ones can be configured beside it.
    if (mlp_) p["policy"] = mlp_->canonical;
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
  int NumParams() const override {
    return mlp_ ? static_cast<int>(mlp_->params.size()) : policy_.NumParams();
  }
  int Horizon() const override { return def_.horizon; }
  double Discount() const override { return def_.discount; }
  const ExactOracle* Oracle() const override {
    if (mlp_oracle_) return &*mlp_oracle_;
    return &oracle_;
  }
  int TabularStates() const override { return def_.states; }
  Truth TruthAt(double offset) const override {
    return {.source = "exact",
            .objective = Oracle()->Objective(offset),
            .gradient = Oracle()->Gradient(offset)};
  }
  Eigen::VectorXd PolicyParams() const override {
    if (mlp_) return mlp_->params;
    const Eigen::MatrixXd logits = TabularLogits(def_);
    Eigen::VectorXd theta(logits.size());
    for (int s = 0; s < def_.states; ++s)
      for (int a = 0; a < def_.actions; ++a) theta[s * def_.actions + a] = logits(s, a);
    return theta;
  }
  std::vector<std::string> ParamNames() const override {
    if (mlp_) return mlp_->ParamNames();
    return EnvModel::ParamNames();
  }
  std::vector<ParamBlock> ParamBlocks() const override {
    if (mlp_) return mlp_->Blocks();
    return EnvModel::ParamBlocks();
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    TabularDef def = def_;
    std::optional<MlpPolicyConfig> mlp = mlp_;
    SetLogits(params, def, mlp);
    auto out =
        std::make_unique<TabularModel>(std::move(def), source_, std::move(mlp), name_, best_);
    out->SetLabel(Label());
    return out;
  }
  bool SetPolicyParams(const Eigen::VectorXd& params) override {
    mlp_oracle_.reset();  // it refers to oracle_, rebuilt below
    std::optional<OneHotMlpTables> tables = SetLogits(params, def_, mlp_);
    policy_ = TabularSoftmax(TabularLogits(def_));
    oracle_ = TabularOracle(def_);
    if (tables) mlp_oracle_.emplace(oracle_, std::move(tables->jacobian));
    return true;
  }
  // J*: the best time-dependent policy's value by finite-horizon dynamic programming, which a
  // stationary softmax may not reach (tabular_optimum.h says when the gap is known).
  Result<double> BestObjective() const override {
    return best_ ? *best_ : TimeDependentOptimum(def_);
  }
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
  // The logits' E[g] mapped by the network's Jacobian: every estimator covered is linear in the
  // scores (tabular_mlp_oracle.h).
  Result<Eigen::VectorXd> EstimatorMean(const Variant& v, int n) const override {
    Result<Eigen::VectorXd> g = TabularVariantMean(def_, v, n);
    if (!g || !mlp_oracle_) return g;
    return Eigen::VectorXd(mlp_oracle_->Jacobian() * *g);
  }
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    std::function<TabularEnv()> make_env([this] { return TabularEnv(sampler_); });
    if (mlp_) {
      const OneHotMlpPolicy policy(Mlp(mlp_->shape, params));
      return f(policy, make_env);
    }
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const TabularSoftmax policy(
        Eigen::MatrixXd(Eigen::Map<const RowMajor>(params.data(), def_.states, def_.actions)));
    return f(policy, make_env);
  }

 private:
  // The policy at `params`: the network's (and def.logits its z(s)), or the logits table row by
  // row.
  // Returns the network's tables (one pass makes both), nullopt for the logits table.
  static std::optional<OneHotMlpTables> SetLogits(const Eigen::VectorXd& params, TabularDef& def,
                                                  std::optional<MlpPolicyConfig>& mlp) {
    if (mlp) {
      mlp = mlp->WithParams(params);
      OneHotMlpTables tables = OneHotTables(*mlp->Net());
      def.logits = tables.logits;
      return tables;
    }
    def.logits.resize(def.states, def.actions);
    for (int s = 0; s < def.states; ++s)
      for (int a = 0; a < def.actions; ++a) def.logits(s, a) = params[s * def.actions + a];
    return std::nullopt;
  }

  // E[T]: the expected number of steps taken, sum_t sum_s d_t(s).
  double TabularStateDistributionSteps() const {
    double steps = 0;
    for (int t = 0; t < def_.horizon; ++t)
      for (int s = 0; s < def_.states; ++s) steps += oracle_.StateProb(t, s);
    return steps;
  }

  TabularDef def_;
  std::optional<Result<double>> best_;  // J* where the env that made the table knows it better
  nlohmann::json source_;
  std::optional<MlpPolicyConfig> mlp_;
  std::string name_;
  TabularSoftmax policy_;  // the action probabilities, whatever computes the logits
  TabularOracle oracle_;   // in the logits' coordinates
  std::optional<TabularMlpOracle> mlp_oracle_;
  std::shared_ptr<const TabularSampler> sampler_;
};

}  // namespace

std::unique_ptr<EnvModel> MakeTabularModel(TabularDef def, nlohmann::json source,
                                           std::optional<MlpPolicyConfig> mlp, std::string name,
                                           std::optional<Result<double>> best) {
  return std::make_unique<TabularModel>(std::move(def), std::move(source), std::move(mlp),
                                        std::move(name), std::move(best));
}

std::unique_ptr<EnvModel> ParseTabular(const nlohmann::json& j, const std::string& path) {
  ParsedTabular parsed = ParseTabularDef(j, path);
  return MakeTabularModel(std::move(parsed.def), std::move(parsed.source), std::move(parsed.mlp));
}

}  // namespace pgvar
