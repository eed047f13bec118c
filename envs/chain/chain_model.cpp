// The chain as the sweep sees it: config parsing and the EnvModel.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "config/json_check.h"
#include "core/softmax.h"
#include "envs/chain/chain.h"
#include "envs/chain/chain_estimator_truth.h"
#include "envs/chain/chain_groups.h"
#include "envs/chain/chain_oracle.h"
#include "envs/chain/chain_table.h"
#include "envs/tabular/tabular_model.h"
#include "envs/tabular/tabular_parse.h"
#include "model/env_model_for.h"

namespace pgvar {
namespace {

class ChainModel final : public EnvModelFor<ChainModel> {
 public:
  explicit ChainModel(ChainDef def)
      : def_(std::move(def)), policy_(ChainLogits(def_)), oracle_(def_) {}

  std::string_view Name() const override { return "chain"; }
  nlohmann::json Params() const override {
    const Eigen::MatrixXd logits = ChainLogits(def_);
    nlohmann::json rows = nlohmann::json::array();
    for (int s = 0; s < logits.rows(); ++s) rows.push_back({logits(s, 0), logits(s, 1)});
    return {{"states", def_.states},     {"slip", def_.slip},   {"step_reward", def_.step_reward},
            {"large", def_.large},       {"small", def_.small}, {"horizon", def_.horizon},
            {"discount", def_.discount}, {"logits", rows}};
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
  // The logits table row by row, as the policy's gradient is laid out.
  Eigen::VectorXd PolicyParams() const override {
    const Eigen::MatrixXd logits = ChainLogits(def_);
    Eigen::VectorXd theta(logits.size());
    for (int s = 0; s < logits.rows(); ++s)
      for (int a = 0; a < kChainActions; ++a) theta[s * kChainActions + a] = logits(s, a);
    return theta;
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    ChainDef def = def_;
    def.logits.resize(def_.states, kChainActions);
    for (int s = 0; s < def_.states; ++s)
      for (int a = 0; a < kChainActions; ++a) def.logits(s, a) = params[s * kChainActions + a];
    auto out = std::make_unique<ChainModel>(std::move(def));
    out->SetLabel(Label());
    return out;
  }
  bool SetPolicyParams(const Eigen::VectorXd& params) override {
    def_.logits.resize(def_.states, kChainActions);
    for (int s = 0; s < def_.states; ++s)
      for (int a = 0; a < kChainActions; ++a) def_.logits(s, a) = params[s * kChainActions + a];
    policy_ = TabularSoftmax(ChainLogits(def_));
    oracle_ = ChainOracle(def_);
    return true;
  }
  // J* of the best policy the stationary tabular softmax can come near: the best deterministic
  // stationary policy, by exhaustive search with an exact forward pass for each (2^n of them, up to
  // n = kMaxSearchStates). Past that, the time-dependent dynamic-programming optimum, an upper
  // bound the policy class may not reach (on the default chain 62.57 against 60.43: near the end
  // of the horizon, going back for the small reward beats going forward).
  static constexpr int kMaxSearchStates = 16;
  Result<double> BestObjective() const override {
    if (def_.states > kMaxSearchStates) return TimeDependentOptimum();
    double best = -INFINITY;
    std::vector<double> d(def_.states), next(def_.states);
    for (uint32_t forward = 0; forward < (1u << def_.states); ++forward) {
      std::fill(d.begin(), d.end(), 0.0);
      d[0] = 1;
      double j = 0, disc = 1;
      for (int t = 0; t < def_.horizon; ++t, disc *= def_.discount) {
        std::fill(next.begin(), next.end(), 0.0);
        for (int s = 0; s < def_.states; ++s) {
          const int a = (forward >> s) & 1;
          const ChainMove kept = ChainApply(def_, s, a), flipped = ChainApply(def_, s, 1 - a);
          j += disc * d[s] * ((1 - def_.slip) * kept.reward + def_.slip * flipped.reward);
          next[kept.next] += d[s] * (1 - def_.slip);
          next[flipped.next] += d[s] * def_.slip;
        }
        d.swap(next);
      }
      best = std::max(best, j);
    }
    return best;
  }
  // V_0(0) of the optimal time-dependent policy: V_H = 0, V_t(s) = max_a E[r + gamma V_{t+1}(s')].
  double TimeDependentOptimum() const {
    std::vector<double> next(def_.states, 0.0), v(def_.states);
    for (int t = def_.horizon - 1; t >= 0; --t) {
      for (int s = 0; s < def_.states; ++s) {
        double best = -INFINITY;
        for (int a = 0; a < kChainActions; ++a) {
          const ChainMove kept = ChainApply(def_, s, a), flipped = ChainApply(def_, s, 1 - a);
          const double q = (1 - def_.slip) * (kept.reward + def_.discount * next[kept.next]) +
                           def_.slip * (flipped.reward + def_.discount * next[flipped.next]);
          best = std::max(best, q);
        }
        v[s] = best;
      }
      next.swap(v);
    }
    return next[0];
  }
  // The mean over steps t < H of the expected entropy of pi(. | s_t), s_t from the oracle's
  // exact state distribution d_t: the entropy of the states the policy visits.
  std::optional<double> PolicyEntropy() const override {
    double h = 0;
    for (int t = 0; t < def_.horizon; ++t)
      for (int s = 0; s < def_.states; ++s) {
        double hs = 0;
        for (int a = 0; a < kChainActions; ++a)
          if (const double p = policy_.Prob(s, a); p > 0) hs -= p * std::log(p);
        h += oracle_.StateProb(t, s) * hs;
      }
    return h / def_.horizon;
  }
  std::optional<ActionValueTable> ActionValues() const override { return ChainActionValues(def_); }
  Result<Eigen::VectorXd> EstimatorMean(const Variant& v, int n) const override {
    return ChainVariantMean(def_, v, n);
  }
  // The policy at `params` (the logits table row by row) and the env factory, for EnvModelFor.
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
    const TabularSoftmax policy(
        Eigen::MatrixXd(Eigen::Map<const RowMajor>(params.data(), def_.states, kChainActions)));
    return f(policy, std::function<ChainEnv()>([this] { return ChainEnv(def_); }));
  }

 private:
  ChainDef def_;
  TabularSoftmax policy_;
  ChainOracle oracle_;
};

}  // namespace

std::unique_ptr<EnvModel> ParseChain(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path,
              {"name", "label", "states", "slip", "step_reward", "large", "small", "horizon",
               "discount", "logits", "policy"});
  ChainDef def;
  auto number = [&](const char* key, double& field) {
    if (j.contains(key)) field = Number(j[key], Join(path, key));
  };
  if (j.contains("states"))
    def.states = static_cast<int>(Integer(j["states"], Join(path, "states"), 2, 1000));
  if (j.contains("horizon"))
    def.horizon = static_cast<int>(Integer(j["horizon"], Join(path, "horizon"), 1, 100000));
  number("slip", def.slip);
  number("step_reward", def.step_reward);
  number("large", def.large);
  number("small", def.small);
  number("discount", def.discount);
  if (def.slip < 0 || def.slip > 1)
    throw ConfigError(Join(path, "slip"),
                      fmt::format("expected a probability in [0, 1], got {}", def.slip));
  if (!(def.discount > 0 && def.discount <= 1))
    throw ConfigError(Join(path, "discount"),
                      fmt::format("expected a number in (0, 1], got {}", def.discount));
  if (j.contains("logits") && j.contains("policy"))
    throw ConfigError(Join(path, "logits"),
                      "give either \"logits\" (the tabular softmax) or a network \"policy\", not "
                      "both");
  if (j.contains("logits"))
    def.logits = NumberMatrix(j["logits"], Join(path, "logits"), def.states, 2);
  // Before the oracle allocates its tables (ChainOracle::kMaxTableCells).
  if (static_cast<double>(def.states) * def.horizon > ChainOracle::kMaxTableCells)
    throw ConfigError(
        Join(path, j.contains("horizon") ? "horizon" : "states"),
        fmt::format("states * horizon = {} * {} is past the chain's limit of {:g} (the "
                    "exact oracle's tables take 32 bytes per state and step)",
                    def.states, def.horizon, ChainOracle::kMaxTableCells));
  if (j.contains("policy")) {
    // A network over one-hot states runs on the chain's table, as a tabular env does.
    TabularDef table = ChainTable(def);
    MlpPolicyConfig mlp = ParseOneHotMlp(j["policy"], Join(path, "policy"), table);
    const nlohmann::json source = {
        {"states", def.states},    {"slip", def.slip},   {"step_reward", def.step_reward},
        {"large", def.large},      {"small", def.small}, {"horizon", def.horizon},
        {"discount", def.discount}};
    // J* is the chain's own (the best stationary policy), the target pgvar train aims at.
    Result<double> best = ChainModel(def).BestObjective();
    return MakeTabularModel(std::move(table), source, std::move(mlp), "chain", std::move(best));
  }
  return std::make_unique<ChainModel>(std::move(def));
}

}  // namespace pgvar
