#include "envs/bandit/bandit.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "config/json_check.h"
#include "envs/bandit/bandit_groups.h"
#include "model/env_model_for.h"

namespace pgvar {

TabularSoftmax BanditPolicy(const BanditDef& def) {
  Eigen::MatrixXd logits = Eigen::MatrixXd::Zero(1, def.means.size());
  for (size_t a = 0; a < def.logits.size(); ++a) logits(0, a) = def.logits[a];
  return TabularSoftmax(logits);
}

BanditOracle::BanditOracle(const BanditDef& def) {
  const int k = static_cast<int>(def.means.size());
  const TabularSoftmax policy = BanditPolicy(def);
  pi_.resize(k);
  mu_.resize(k);
  var_.resize(k);
  for (int a = 0; a < k; ++a) {
    pi_[a] = policy.Prob(0, a);
    mu_[a] = def.means[a];
    var_[a] = def.rewards == BanditRewards::kBernoulli ? mu_[a] * (1 - mu_[a])
                                                       : def.stddev[a] * def.stddev[a];
  }
}

double BanditOracle::Objective(double offset) const { return pi_.dot(mu_) + offset; }

Eigen::VectorXd BanditOracle::Gradient(double) const {
  return (pi_.array() * (mu_.array() - pi_.dot(mu_))).matrix();
}

double BanditOracle::StateValue(int, int, double offset) const { return Objective(offset); }

double BanditOracle::BaselineOf(const EpisodeEstimator& e) const {
  switch (e.baseline) {
    case ExactBaseline::kNone:
      return 0.0;
    case ExactBaseline::kConstant:
      return e.constant;
    case ExactBaseline::kValue:
      return Objective(e.offset);
    case ExactBaseline::kOptimal:
      return OptimalBaseline(e.reward_to_go, e.offset);
  }
  return 0.0;
}

double BanditOracle::OptimalBaseline(bool, double offset) const {
  // |s_a|^2 = 1 - 2 pi_a + |pi|^2
  const Eigen::ArrayXd norm2 = 1.0 - 2.0 * pi_.array() + pi_.squaredNorm();
  const Eigen::ArrayXd w = pi_.array() * norm2;
  return (w * (mu_.array() + offset)).sum() / w.sum();
}

Result<Eigen::MatrixXd> BanditOracle::EpisodeCovariance(const EpisodeEstimator& e) const {
  const double c = e.offset;
  const double b = BaselineOf(e);
  const int k = static_cast<int>(pi_.size());
  const Eigen::VectorXd g = Gradient(c);
  Eigen::MatrixXd cov = -g * g.transpose();
  for (int a = 0; a < k; ++a) {
    Eigen::VectorXd s = -pi_;
    s[a] += 1.0;
    const double m = mu_[a] + c - b;
    cov += pi_[a] * (m * m + var_[a]) * s * s.transpose();
  }
  return cov;
}

namespace {

class BanditModel final : public EnvModelFor<BanditModel> {
 public:
  explicit BanditModel(BanditDef def)
      : def_(std::move(def)), policy_(BanditPolicy(def_)), oracle_(def_) {}

  std::string_view Name() const override { return "bandit"; }
  nlohmann::json Params() const override {
    nlohmann::json j;
    j["rewards"] = def_.rewards == BanditRewards::kBernoulli ? "bernoulli" : "gaussian";
    j["means"] = def_.means;
    if (def_.rewards == BanditRewards::kGaussian) j["stddev"] = def_.stddev;
    std::vector<double> logits(def_.means.size(), 0.0);
    for (size_t a = 0; a < def_.logits.size(); ++a) logits[a] = def_.logits[a];
    j["logits"] = logits;
    return j;
  }
  int NumParams() const override { return policy_.NumParams(); }
  int Horizon() const override { return 1; }
  double Discount() const override { return 1.0; }
  const ExactOracle* Oracle() const override { return &oracle_; }
  int TabularStates() const override { return 1; }
  Truth TruthAt(double offset) const override {
    return {.source = "exact",
            .objective = oracle_.Objective(offset),
            .objective_stderr = std::nullopt,
            .gradient = oracle_.Gradient(offset),
            .gradient_stderr = std::nullopt,
            .gradient_covariance = std::nullopt};
  }
  Eigen::VectorXd PolicyParams() const override {
    Eigen::VectorXd theta = Eigen::VectorXd::Zero(NumParams());
    for (size_t a = 0; a < def_.logits.size(); ++a) theta[a] = def_.logits[a];
    return theta;
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    BanditDef def = def_;
    def.logits.assign(params.data(), params.data() + params.size());
    auto out = std::make_unique<BanditModel>(std::move(def));
    out->SetLabel(Label());
    return out;
  }
  bool SetPolicyParams(const Eigen::VectorXd& params) override {
    def_.logits.assign(params.data(), params.data() + params.size());
    policy_ = BanditPolicy(def_);
    oracle_ = BanditOracle(def_);
    return true;
  }
  Result<double> BestObjective() const override {
    return *std::max_element(def_.means.begin(), def_.means.end());
  }
  // The entropy of the arm distribution.
  std::optional<double> PolicyEntropy() const override {
    double h = 0;
    for (int a = 0; a < NumParams(); ++a)
      if (const double p = policy_.Prob(0, a); p > 0) h -= p * std::log(p);
    return h;
  }
  // One state, one step: Q_0(0, a) is the arm's mean.
  std::optional<ActionValueTable> ActionValues() const override {
    return ActionValueTable{
        .states = 1, .actions = static_cast<int>(def_.means.size()), .q = def_.means};
  }
  // The policy at `params` (one logit per arm) and the env factory, for EnvModelFor.
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    const TabularSoftmax policy(params.transpose());
    return f(policy, std::function<BanditEnv()>([this] { return BanditEnv(def_); }));
  }

 private:
  BanditDef def_;
  TabularSoftmax policy_;
  BanditOracle oracle_;
};

}  // namespace

std::unique_ptr<EnvModel> ParseBandit(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path, {"name", "label", "means", "stddev", "rewards", "logits"});
  BanditDef def;
  if (!j.contains("means"))
    throw ConfigError(Join(path, "means"), "required: one mean reward per arm");
  def.means = NumberArray(j["means"], Join(path, "means"));
  const int k = static_cast<int>(def.means.size());
  if (k < 2)
    throw ConfigError(Join(path, "means"),
                      fmt::format("a bandit needs at least 2 arms, got {}", k));
  if (j.contains("rewards")) {
    const std::string r = String(j["rewards"], Join(path, "rewards"));
    if (r == "bernoulli")
      def.rewards = BanditRewards::kBernoulli;
    else if (r != "gaussian")
      throw ConfigError(Join(path, "rewards"),
                        "expected \"gaussian\" or \"bernoulli\", got \"" + r + "\"");
  }
  if (def.rewards == BanditRewards::kBernoulli) {
    if (j.contains("stddev"))
      throw ConfigError(Join(path, "stddev"),
                        "Bernoulli rewards have no stddev (their variance is m(1-m))");
    for (int a = 0; a < k; ++a)
      if (def.means[a] < 0 || def.means[a] > 1)
        throw ConfigError(Index(Join(path, "means"), a),
                          fmt::format("a Bernoulli mean must be in [0, 1], got {}", def.means[a]));
  } else {
    def.stddev.assign(k, 1.0);
    if (j.contains("stddev")) {
      const auto& s = j["stddev"];
      if (s.is_array())
        def.stddev = NumberArray(s, Join(path, "stddev"), k, "one per arm");
      else
        def.stddev.assign(k, Number(s, Join(path, "stddev")));
      for (int a = 0; a < k; ++a)
        if (def.stddev[a] < 0)
          throw ConfigError(
              s.is_array() ? Index(Join(path, "stddev"), a) : Join(path, "stddev"),
              fmt::format("a standard deviation must be >= 0, got {}", def.stddev[a]));
    }
  }
  if (j.contains("logits"))
    def.logits = NumberArray(j["logits"], Join(path, "logits"), k, "one per arm");
  return std::make_unique<BanditModel>(std::move(def));
}

}  // namespace pgvar
