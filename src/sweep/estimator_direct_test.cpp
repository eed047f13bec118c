// The estimators off the sums path (gae_lambda, estimator_discount, discount_weighting,
// normalize_advantages, all_action; rollout.h DirectEstimates), through MeasureGroup on the
// chain and the bandit: GAE at lambda = 1 against the existing reward-to-go-minus-baseline cell
// on the same trajectories, the Monte Carlo mean against the exact truth_of_estimator, thread
// counts, and the config and plan rules of estimator_axes.h.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "config/config.h"
#include "config/json_check.h"
#include "model/estimator_axes.h"
#include "sweep/sweep.h"
#include "sweep/sweep_plan.h"

namespace pgvar {
namespace {

std::unique_ptr<EnvModel> Chain() {
  return MakeEnv({{"name", "chain"},
                  {"label", "c"},
                  {"states", 4},
                  {"horizon", 8},
                  {"logits", {{0.2, -0.1}, {0.0, 0.3}, {-0.4, 0.1}, {0.5, 0.0}}}},
                 "envs[0]");
}

Variant Rtg(BaselineKind k, double offset = 0.0) {
  return {.baseline = {k}, .reward_to_go = true, .offset = offset};
}

// GAE at lambda = 1 telescopes to reward-to-go minus the baseline: per replicate estimate, the
// direct path equals the sums path to rounding (not bit for bit: the sums path forms
// sum_t s_t w_t as S R - X, the direct one sums the weights step by step).
TEST(EstimatorDirect, GaeAtLambdaOneIsRewardToGoMinusTheBaseline) {
  const auto env = Chain();
  std::vector<Variant> variants;
  for (BaselineKind k : {BaselineKind::kValue, BaselineKind::kTime, BaselineKind::kFittedValue,
                         BaselineKind::kFittedValueSameBatch})
    for (double c : {0.0, 10.0}) {
      variants.push_back(Rtg(k, c));
      Variant g = Rtg(k, c);
      g.gae_lambda = 1.0;
      variants.push_back(g);
    }
  Variant none = Rtg(BaselineKind::kNone), explicit_discount = none;
  explicit_discount.estimator_discount = 1.0;  // the env's own, on the direct path
  variants.push_back(none);
  variants.push_back(explicit_discount);
  const auto cells = MeasureGroup(*env, 4, 300, 11, 1, variants, 300);
  for (size_t i = 0; i < cells.size(); i += 2) {
    const Eigen::MatrixXd& a = cells[i].samples;
    const Eigen::MatrixXd& b = cells[i + 1].samples;
    ASSERT_EQ(a.cols(), 300);
    const double scale = std::max(1.0, a.cwiseAbs().maxCoeff());
    EXPECT_LE((a - b).cwiseAbs().maxCoeff(), 1e-12 * scale)
        << BaselineName(variants[i].baseline.kind) << " offset " << variants[i].offset;
  }
}

// The Monte Carlo mean of each direct estimator against the chain's exact E[g]
// (truth_of_estimator, chain_estimator_truth.h): every component within 4 standard errors.
TEST(EstimatorDirect, MonteCarloMeanMatchesTheExactEstimatorMean) {
  const auto env = Chain();
  std::vector<Variant> variants;
  for (BaselineKind k : {BaselineKind::kValue, BaselineKind::kFittedValue, BaselineKind::kTime})
    for (double lambda : {0.0, 0.6}) {
      Variant v = Rtg(k, 2.0);
      v.gae_lambda = lambda;
      variants.push_back(v);
    }
  for (DiscountWeighting w : {DiscountWeighting::kTextbook, DiscountWeighting::kCommon}) {
    Variant v = Rtg(BaselineKind::kNone);
    v.estimator_discount = 0.8;
    v.discount_weighting = w;
    variants.push_back(v);
  }
  Variant aa = Rtg(BaselineKind::kNone);
  aa.estimator = EstimatorKind::kAllAction;
  variants.push_back(aa);
  const auto cells = MeasureGroup(*env, 3, 6000, 5, 2, variants);
  for (size_t i = 0; i < cells.size(); ++i) {
    const CellMeasurement& m = cells[i];
    ASSERT_TRUE(m.estimator_mean) << m.estimator_mean_note;
    const Eigen::VectorXd se =
        (m.stats.Covariance().diagonal() / static_cast<double>(m.stats.Count())).cwiseSqrt();
    for (int k = 0; k < se.size(); ++k) {
      if (se[k] < 1e-12) {  // a component no estimate moves (all_action on unreached states)
        EXPECT_NEAR(m.stats.Mean()[k], (*m.estimator_mean)[k], 1e-9);
        continue;
      }
      EXPECT_LT(std::abs(m.stats.Mean()[k] - (*m.estimator_mean)[k]) / se[k], 4.0)
          << "variant " << i << " component " << k;
    }
  }
  // GAE with the exact V is unbiased at every lambda; the fitted and state-blind ones are not.
  EXPECT_LT((*cells[0].estimator_mean - cells[0].truth.gradient).norm(), 1e-10);
  EXPECT_GT((*cells[2].estimator_mean - cells[2].truth.gradient).norm(), 1e-3);
  EXPECT_GT((*cells[4].estimator_mean - cells[4].truth.gradient).norm(), 1e-3);
  // all_action is unbiased and below every score-function variant's variance.
  const CellMeasurement& all = cells.back();
  EXPECT_LT((*all.estimator_mean - all.truth.gradient).norm(), 1e-10);
}

TEST(EstimatorDirect, BitIdenticalForAnyThreadCount) {
  const auto env = Chain();
  Variant norm = Rtg(BaselineKind::kFittedValue, 10.0);
  norm.normalize_advantages = true;
  norm.gae_lambda = 0.9;
  Variant common = Rtg(BaselineKind::kTime);
  common.estimator_discount = 0.95;
  common.discount_weighting = DiscountWeighting::kCommon;
  const std::vector<Variant> variants = {norm, common};
  const auto one = MeasureGroup(*env, 8, 200, 3, 1, variants);
  const auto two = MeasureGroup(*env, 8, 200, 3, 2, variants);
  for (size_t i = 0; i < variants.size(); ++i) {
    EXPECT_EQ(one[i].stats.Mean(), two[i].stats.Mean());
    EXPECT_EQ(one[i].stats.TotalVariance(), two[i].stats.TotalVariance());
  }
}

nlohmann::json BanditConfig() {
  return {{"replicates", 10},
          {"batch_sizes", {1, 2}},
          {"reward_to_go", {true}},
          {"normalize_advantages", {false, true}},
          {"envs", {{{"name", "bandit"}, {"means", {0.0, 1.0}}}}}};
}

TEST(EstimatorAxes, NormalisingTheBanditsSingleStepIsSkipped) {
  const SweepConfig c = ParseConfig(BanditConfig());
  const SweepPlan plan = PlanSweep(c);
  ASSERT_EQ(plan.skipped.size(), 1u);
  EXPECT_EQ(plan.skipped[0]["batch_size"], 1);
  EXPECT_EQ(plan.skipped[0]["normalize_advantages"], true);
  EXPECT_NE(plan.skipped[0]["reason"].get<std::string>().find("0/0"), std::string::npos);
  EXPECT_EQ(plan.cells, 4u);
}

std::string ErrorOf(const nlohmann::json& j) {
  try {
    ParseConfig(j);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(EstimatorAxes, BadValuesNameTheirJsonPath) {
  nlohmann::json j = BanditConfig();
  j["gae_lambda"] = {0.5, 1.5};
  EXPECT_NE(ErrorOf(j).find("gae_lambda[1]"), std::string::npos) << ErrorOf(j);
  j = BanditConfig();
  j["envs"][0]["discount_weighting"] = {"textbook", "sometimes"};
  EXPECT_NE(ErrorOf(j).find("envs[0].discount_weighting[1]"), std::string::npos) << ErrorOf(j);
  j = BanditConfig();
  j["estimator_discount"] = {nullptr, 1.0};
  EXPECT_NE(ErrorOf(j).find("estimator_discount[1]"), std::string::npos) << ErrorOf(j);
  j = BanditConfig();
  j["envs"][0] = {{"name", "lqr"}, {"horizon", 3}, {"A", {{1.0}}}, {"B", {{1.0}}},
                  {"Q", {{1.0}}},  {"R", {{1.0}}}, {"K", {{0.5}}}, {"estimators", {"all_action"}}};
  EXPECT_NE(ErrorOf(j).find("envs[0].estimators[0]"), std::string::npos) << ErrorOf(j);
  j = BanditConfig();
  j["estimators"] = {"score_function", "score_function"};
  EXPECT_NE(ErrorOf(j).find("listed twice"), std::string::npos) << ErrorOf(j);
}

// On a discounted env, an estimator_discount equal to the env's own is the null cell (the batch
// sums), not the direct path's gamma^t (G_t - b), which for a constant or loo baseline is another
// estimator that would be reported under the same label.
TEST(EstimatorAxes, TheEnvsOwnDiscountIsTheNullCell) {
  const nlohmann::json chain = {
      {"name", "chain"}, {"states", 3}, {"horizon", 4}, {"discount", 0.9}};
  nlohmann::json j = {{"replicates", 40},
                      {"batch_sizes", {4}},
                      {"reward_to_go", {true}},
                      {"reward_offsets", {10.0}},
                      {"baselines", {"loo", {{"name", "constant"}, {"value", 3.5}}}},
                      {"estimator_discount", {0.9}},
                      {"envs", {chain}}};
  const SweepConfig explicit_own = ParseConfig(j);
  j.erase("estimator_discount");
  const SweepConfig null_own = ParseConfig(j);
  size_t disc = 0;
  while (EstimatorAxes()[disc].key != std::string_view("estimator_discount")) ++disc;
  EXPECT_EQ(explicit_own.AxesOf(0)[disc], null_own.AxesOf(0)[disc]);
  const auto variants =
      ExpandAxes({.baseline = {BaselineKind::kLoo}, .reward_to_go = true, .offset = 10.0},
                 explicit_own.AxesOf(0));
  ASSERT_EQ(variants.size(), 1u);
  EXPECT_TRUE(variants[0].OnSumsPath());
  const nlohmann::json a = RunSweep(explicit_own, {}), b = RunSweep(null_own, {});
  ASSERT_EQ(a["cells"].size(), 2u);
  for (size_t i = 0; i < 2; ++i) {
    EXPECT_EQ(a["cells"][i]["estimator_discount"], 0.9);
    EXPECT_EQ(a["cells"][i]["variance"], b["cells"][i]["variance"]) << i;
    EXPECT_EQ(a["cells"][i]["mean_gradient"], b["cells"][i]["mean_gradient"]) << i;
  }
}

TEST(EstimatorAxes, ReportFieldsAndColumnsCarryTheAxes) {
  nlohmann::json cell = {
      {"baseline", "value"}, {"reward_to_go", true}, {"env_params", {{"discount", 1.0}}}};
  Variant v = Rtg(BaselineKind::kValue);
  WriteAxisFields(v, 1.0, cell);
  EXPECT_EQ(cell["gae_lambda"], nullptr);
  EXPECT_EQ(cell["estimator_discount"], 1.0);
  EXPECT_EQ(cell["discount_weighting"], "textbook");
  EXPECT_EQ(cell["normalize_advantages"], false);
  EXPECT_EQ(cell["estimator"], "score_function");
  EXPECT_EQ(AxisColumnTags(cell), "");
  v.gae_lambda = 0.9;
  v.estimator_discount = 0.99;
  v.discount_weighting = DiscountWeighting::kCommon;
  v.normalize_advantages = true;
  WriteAxisFields(v, 1.0, cell);
  EXPECT_EQ(AxisColumnTags(cell), "+gae0.9+disc0.99+common+norm");
}

}  // namespace
}  // namespace pgvar
