// Config-time checks of what an env can provide: a baseline its rollout cannot compute is a
// config error naming the JSON path, never a cell of silent zeros.
#include "config/config.h"

#include <gtest/gtest.h>

#include <array>
#include <string>
#include <vector>

#include "config/json_check.h"

namespace pgvar {
namespace {

// An oracle that knows everything, for an env that would like to use it.
class AnyOracle : public ExactOracle {
 public:
  double Objective(double) const override { return 0.0; }
  Eigen::VectorXd Gradient(double) const override { return Eigen::VectorXd::Zero(1); }
  double StateValue(int, int, double) const override { return 0.0; }
  double OptimalBaseline(bool, double) const override { return 0.0; }
  Result<Eigen::MatrixXd> EpisodeCovariance(const EpisodeEstimator&) const override {
    return Missing("");
  }
};

// An env with an exact oracle and observations of type Obs (an LQR, say, for a vector).
template <class Obs>
class OracleEnv : public EnvModel {
 public:
  OracleEnv() { SetLabel("lqr"); }
  std::string_view Name() const override { return "lqr"; }
  nlohmann::json Params() const override { return nlohmann::json::object(); }
  int NumParams() const override { return 1; }
  int Horizon() const override { return 10; }
  double Discount() const override { return 1.0; }
  const ExactOracle* Oracle() const override { return &oracle_; }
  RolloutSupport Support() const override { return kRolloutSupportOf<Obs>; }
  Truth TruthAt(double) const override { return {}; }
  GroupResult Run(const GroupPlan&) const override { return {}; }

 private:
  AnyOracle oracle_;
};

std::string Rejection(const EnvModel& env, BaselineKind k) {
  try {
    CheckBaselinesFor(env, {Baseline{BaselineKind::kNone}, Baseline{k}}, "envs[0].baselines",
                      "envs[0]");
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ConfigBaselines, ValueNeedsIntegerStatesNotJustAnOracle) {
  const OracleEnv<std::array<double, 2>> lqr;
  EXPECT_FALSE(lqr.SupportsValue());
  EXPECT_EQ(Rejection(lqr, BaselineKind::kValue).rfind("envs[0].baselines[1]: \"value\" needs", 0),
            0u)
      << Rejection(lqr, BaselineKind::kValue);
  EXPECT_EQ(Rejection(lqr, BaselineKind::kOptimal), "") << "b* needs only the oracle";
  EXPECT_EQ(Rejection(lqr, BaselineKind::kFittedValue), "") << "dense value features";
}

TEST(ConfigBaselines, FittedValueFollowsFromTheObservationType) {
  // No integer states and no DenseValueFeatures: neither fit exists.
  const OracleEnv<std::vector<double>> odd;
  EXPECT_FALSE(odd.SupportsFittedValue());
  EXPECT_NE(Rejection(odd, BaselineKind::kFittedValue).find("envs[0].baselines[1]"),
            std::string::npos);
  EXPECT_NE(Rejection(odd, BaselineKind::kFittedValueSameBatch).find("envs[0].baselines[1]"),
            std::string::npos);
  // Integer observations, but no state count (TabularStates() = 0): nothing to index by.
  const OracleEnv<int> untabled;
  EXPECT_FALSE(untabled.SupportsValue());
  EXPECT_FALSE(untabled.SupportsFittedValue());
}

}  // namespace
}  // namespace pgvar
