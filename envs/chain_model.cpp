// The chain as the sweep sees it: config parsing and the EnvModel.
#include <fmt/format.h>

#include "chain.h"
#include "chain_estimator_truth.h"
#include "chain_oracle.h"
#include "env_model.h"
#include "tabular_groups.h"
#include "json_check.h"
#include "softmax.h"

namespace pgvar {
namespace {

class ChainModel : public EnvModel {
 public:
  explicit ChainModel(ChainDef def)
      : def_(std::move(def)), policy_(ChainLogits(def_)), oracle_(def_) {}

  std::string_view Name() const override { return "chain"; }
  nlohmann::json Params() const override {
    const Eigen::MatrixXd logits = ChainLogits(def_);
    nlohmann::json rows = nlohmann::json::array();
    for (int s = 0; s < logits.rows(); ++s) rows.push_back({logits(s, 0), logits(s, 1)});
    return {{"states", def_.states},   {"slip", def_.slip},       {"step_reward", def_.step_reward},
            {"large", def_.large},     {"small", def_.small},     {"horizon", def_.horizon},
            {"discount", def_.discount}, {"logits", rows}};
  }
  int NumParams() const override { return policy_.NumParams(); }
  int Horizon() const override { return def_.horizon; }
  double Discount() const override { return def_.discount; }
  const ExactOracle* Oracle() const override { return &oracle_; }
  int TabularStates() const override { return def_.states; }
  RolloutSupport Support() const override { return kRolloutSupportOf<ChainEnv::Observation>; }
  Truth TruthAt(double offset) const override {
    return {.source = "exact", .objective = oracle_.Objective(offset),
            .gradient = oracle_.Gradient(offset)};
  }
  std::optional<ActionValueTable> ActionValues() const override { return ChainActionValues(def_); }
  std::optional<Eigen::VectorXd> EstimatorMean(const Variant& v, int n, std::string* why) const override {
    return ChainVariantMean(def_, v, n, why);
  }
  GroupResult Run(const GroupPlan& plan) const override {
    return RunGroup<ChainEnv>(plan, policy_, std::function<ChainEnv()>([this] { return ChainEnv(def_); }));
  }

 private:
  ChainDef def_;
  TabularSoftmax policy_;
  ChainOracle oracle_;
};

}  // namespace

std::unique_ptr<EnvModel> ParseChain(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path, {"name", "label", "states", "slip", "step_reward", "large", "small",
                        "horizon", "discount", "logits"});
  ChainDef def;
  auto number = [&](const char* key, double& field) {
    if (j.contains(key)) field = Number(j[key], Join(path, key));
  };
  if (j.contains("states")) def.states = static_cast<int>(Integer(j["states"], Join(path, "states"), 2, 1000));
  if (j.contains("horizon"))
    def.horizon = static_cast<int>(Integer(j["horizon"], Join(path, "horizon"), 1, 100000));
  number("slip", def.slip);
  number("step_reward", def.step_reward);
  number("large", def.large);
  number("small", def.small);
  number("discount", def.discount);
  if (def.slip < 0 || def.slip > 1)
    throw ConfigError(Join(path, "slip"), fmt::format("expected a probability in [0, 1], got {}", def.slip));
  if (!(def.discount > 0 && def.discount <= 1))
    throw ConfigError(Join(path, "discount"), fmt::format("expected a number in (0, 1], got {}", def.discount));
  if (j.contains("logits")) def.logits = NumberMatrix(j["logits"], Join(path, "logits"), def.states, 2);
  // Before the oracle allocates its tables (ChainOracle::kMaxTableCells).
  if (static_cast<double>(def.states) * def.horizon > ChainOracle::kMaxTableCells)
    throw ConfigError(Join(path, j.contains("horizon") ? "horizon" : "states"),
                      fmt::format("states * horizon = {} * {} is past the chain's limit of {:g} (the "
                                  "exact oracle's tables take 32 bytes per state and step)",
                                  def.states, def.horizon, ChainOracle::kMaxTableCells));
  return std::make_unique<ChainModel>(std::move(def));
}

}  // namespace pgvar
