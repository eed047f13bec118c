// The bias verdicts on constructed cases whose answer is known, and on real cells.
#include "stats/verdict.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "config/config.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

TEST(Holm, MatchesTheDefinition) {
  // Sorted: 0.001 <= 0.01/4, 0.003 <= 0.01/3, 0.006 > 0.01/2: stop; 0.009 is not rejected even
  // though it is below alpha.
  const std::vector<bool> r = HolmReject({0.006, 0.001, 0.009, 0.003}, 0.01);
  EXPECT_EQ(r, (std::vector<bool>{false, true, false, true}));
  EXPECT_EQ(HolmReject({0.0, 0.5}, 0.01), (std::vector<bool>{true, false}));
  EXPECT_TRUE(HolmReject({}, 0.01).empty());
}

// A sample of R draws of a p-dimensional estimate with covariance `cov` and mean `mean`.
struct Sample {
  Eigen::VectorXd mean;
  Eigen::MatrixXd cov;
};
Sample Draw(const Eigen::MatrixXd& root, const Eigen::VectorXd& mu, int r, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> z;
  const int p = static_cast<int>(mu.size());
  Eigen::MatrixXd x(p, r);
  for (int i = 0; i < r; ++i) {
    Eigen::VectorXd e(root.cols());
    for (int k = 0; k < e.size(); ++k) e[k] = z(rng);
    x.col(i) = mu + root * e;
  }
  const Eigen::VectorXd m = x.rowwise().mean();
  const Eigen::MatrixXd c = x.colwise() - m;
  return {m, c * c.transpose() / (r - 1)};
}

BiasTestInput Input(const Sample& s, const Eigen::VectorXd& truth, int r) {
  BiasTestInput in;
  in.bias = s.mean - truth;
  in.covariance = s.cov;
  in.replicates = r;
  in.truth = truth;
  in.rounding = RoundingTolerance(1, 1, static_cast<int>(truth.size()),
                                  std::sqrt(s.cov.trace() + s.mean.squaredNorm()), truth.norm());
  return in;
}

TEST(TestBias, TestsOnTheSupportOfASingularCovariance) {
  // Estimates that sum to zero, like a softmax's score: rank p - 1.
  const int p = 5, r = 400;
  Eigen::MatrixXd root = Eigen::MatrixXd::Identity(p, p);
  root -= Eigen::MatrixXd::Constant(p, p, 1.0 / p);  // projects out (1, ..., 1)
  Eigen::VectorXd truth(p);
  truth << 1, -1, 0.5, -0.25, -0.25;
  int small_p = 0;
  const int trials = 400;
  for (int t = 0; t < trials; ++t) {
    const BiasTest test = TestBias(Input(Draw(root, truth, r, 100 + t), truth, r));
    ASSERT_EQ(test.method, kHotelling);
    ASSERT_EQ(test.df, p - 1);
    ASSERT_EQ(test.df_denominator, r - (p - 1));
    small_p += *test.p_value < 0.05;
  }
  // Under the null, P(p < 0.05) = 0.05 within 4 binomial standard errors.
  EXPECT_NEAR(small_p / double(trials), 0.05, 4 * std::sqrt(0.05 * 0.95 / trials));
}

TEST(TestBias, DetectsABiasOnTheSupport) {
  const int p = 3, r = 1000;
  const Eigen::MatrixXd root = Eigen::MatrixXd::Identity(p, p);
  const Eigen::VectorXd truth = Eigen::VectorXd::Ones(p);
  const BiasTest test = TestBias(Input(Draw(root, 1.2 * truth, r, 5), truth, r));
  EXPECT_LT(*test.p_value, 1e-10);
}

TEST(TestBias, AStructuralZeroWithABiasIsCertain) {
  // The estimate is always (1, 0): no spread at all, and the truth is (1, 1). The estimator
  // is known to be deterministic (batch_mean at N = 1, say).
  const int p = 2, r = 100;
  Sample s{Eigen::Vector2d(1, 0), Eigen::MatrixXd::Zero(p, p)};
  BiasTestInput in = Input(s, Eigen::Vector2d(1, 1), r);
  in.deterministic = true;
  const BiasTest test = TestBias(in);
  EXPECT_EQ(test.method, kStructuralBias);
  EXPECT_EQ(*test.p_value, 0.0);
}

TEST(TestBias, ASamplingZeroIsUntestedNotFlagged) {
  // Component 2 had no spread in R replicates (a state no episode reached), and its truth is
  // not 0. Without an oracle saying otherwise, that proves nothing.
  const int r = 50;
  Eigen::MatrixXd root = Eigen::MatrixXd::Zero(3, 2);
  root(0, 0) = root(1, 1) = 1.0;
  const Eigen::Vector3d truth(0.5, 0.5, 1e-3);
  const Sample s = Draw(root, Eigen::Vector3d(0.5, 0.5, 0.0), r, 9);
  const BiasTest test = TestBias(Input(s, truth, r));
  EXPECT_EQ(test.method, kPartial);
  EXPECT_EQ(test.untested, 1);
  EXPECT_EQ(test.df, 2);
  EXPECT_GT(*test.p_value, 1e-4);  // the support alone: no bias there

  // The oracle's exact covariance has spread along component 2: still a sampling zero.
  BiasTestInput with_exact = Input(s, truth, r);
  with_exact.exact_covariance = Eigen::Vector3d(1, 1, 1e-4).asDiagonal();
  EXPECT_EQ(TestBias(with_exact).method, kPartial);
  // The oracle says the estimator cannot vary there: a structural zero, flagged with p = 0.
  with_exact.exact_covariance = Eigen::Vector3d(1, 1, 0).asDiagonal();
  const BiasTest structural = TestBias(with_exact);
  EXPECT_EQ(structural.method, kStructuralBias);
  EXPECT_EQ(*structural.p_value, 0.0);
}

TEST(TestBias, RoundingLevelBiasInTheNullSpaceIsIgnored) {
  const int p = 4, r = 200;
  Eigen::MatrixXd root = Eigen::MatrixXd::Identity(p, p);
  root -= Eigen::MatrixXd::Constant(p, p, 1.0 / p);
  Eigen::VectorXd truth(p);
  truth << 0.3, -0.1, -0.1, -0.1;
  Sample s = Draw(root, truth, r, 3);
  s.mean += Eigen::VectorXd::Constant(p, 1e-17);  // rounding along (1, ..., 1)
  EXPECT_EQ(TestBias(Input(s, truth, r)).method, kHotelling);
}

TEST(TestBias, TooFewReplicatesForTheRankIsInconclusive) {
  const int p = 6, r = 5;
  const Eigen::MatrixXd root = Eigen::MatrixXd::Identity(p, p);
  const Eigen::VectorXd truth = Eigen::VectorXd::Ones(p);
  const BiasTest test = TestBias(Input(Draw(root, truth, r, 1), truth, r));
  EXPECT_EQ(test.method, kTooFewReplicates);
  EXPECT_FALSE(test.p_value.has_value());
}

TEST(DetectableBias, MatchesTheNoncentralFPowerOnADiagonalCase) {
  // One component, variance 1 per replicate, R replicates: C = 1/R, information = R. A bias
  // delta is detected by a two-sided z test at level a with power 0.8 when
  // delta sqrt(R) ~ z_{1-a/2} + z_{0.8}; F(1, R - 1) is t^2, so for large R that is the answer.
  const int r = 100000;
  const double level = 0.01;
  const std::optional<double> d = DetectableBias(1, r - 1, r, 1.0, level);
  ASSERT_TRUE(d);
  EXPECT_NEAR(*d * std::sqrt(r), 2.5758293 + 0.8416212, 1e-3);
  EXPECT_FALSE(DetectableBias(0, r, r, 1.0, level));
  EXPECT_FALSE(DetectableBias(1, r, 0.0, 1.0, level));
}

TEST(WeightedLogLogSlope, RecoversAPowerLawAndIgnoresNothingItIsGiven) {
  const std::vector<double> n = {1, 2, 4, 8, 16};
  std::vector<double> v, se;
  for (double x : n) v.push_back(3.0 / x), se.push_back(0.01 * 3.0 / x);
  const std::optional<Slope> s = WeightedLogLogSlope(n, v, se);
  ASSERT_TRUE(s);
  EXPECT_NEAR(s->slope, -1.0, 1e-12);
  EXPECT_EQ(s->points, 5);
  // A point with a huge error barely moves the fit.
  v[0] = 30.0, se[0] = 1e6;
  EXPECT_NEAR(WeightedLogLogSlope(n, v, se)->slope, -1.0, 1e-6);
  EXPECT_FALSE(WeightedLogLogSlope({1, 2}, {1, 0.5}, {0.1, 0.1}));
}

// Found in review: each of these unbiased cells was once flagged with p = 0.
TEST(Verdicts, UnbiasedCellsAtTheEdgesAreNotFlagged) {
  // A large constant baseline: the softmax's score sums to zero only to rounding, and that
  // rounding, times b, is the same in every replicate. A rare arm (probability 5e-15): its
  // direction has exact variance, just no spread in R replicates.
  SweepConfig config = ParseConfig(ParseJsonText(R"({"seed": 4, "replicates": 400,
    "batch_sizes": [1, 4, 16], "reward_offsets": [0, 10],
    "baselines": ["none", {"name": "constant", "value": 100}, {"name": "constant", "value": -100}],
    "envs": [{"name": "bandit", "means": [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]},
             {"name": "bandit", "label": "rare", "means": [0, 1, 2], "logits": [0, 0, -33]}]})",
                                                 "test"));
  SweepOptions o;
  o.threads = 2;
  const nlohmann::json report = RunSweep(config, o);
  for (const nlohmann::json& c : report["cells"]) {
    EXPECT_FALSE(c["bias"]["significant"].get<bool>())
        << c["label"] << " " << c["baseline"] << " " << c["batch_size"] << " "
        << c["bias"]["test"].dump();
    EXPECT_NE(c["bias"]["test"]["method"], kStructuralBias);
  }
}

TEST(DetectableBias, PastWhatBoostCanEvaluateIsNotReachable) {
  // df2 = 1 at a tiny level needs a noncentrality past 2^31, where Boost throws.
  EXPECT_FALSE(DetectableBias(5, 1, 1e-6, 1.0, 1e-9).has_value());
  EXPECT_FALSE(DetectableBias(3, 1, 1.0, 1.0, 1e-7).has_value());
}

// Through the sweep: a degenerate cell reports variance 0, no huge z, and enters no slope.
TEST(Verdicts, DegenerateCellsThroughTheSweep) {
  SweepConfig config = ParseConfig(ParseJsonText(R"({"seed": 2, "replicates": 200,
    "batch_sizes": [1, 2, 4, 8], "reward_offsets": [0, 100],
    "baselines": ["none", "batch_mean", "optimal_batch"],
    "envs": [{"name": "bandit", "means": [0, 0.5, 1], "stddev": 1}]})",
                                                 "test"));
  SweepOptions o;
  o.threads = 2;
  const nlohmann::json report = RunSweep(config, o);
  int degenerate = 0;
  for (const nlohmann::json& c : report["cells"]) {
    const bool n1 = c["batch_size"] == 1 && c["baseline"] != "none";
    EXPECT_EQ(c["variance"]["degenerate"].get<bool>(), n1) << c.dump();
    if (c["bias"]["max_z"].is_number()) {
      EXPECT_LT(c["bias"]["max_z"].get<double>(), 1e6);
    }
    if (n1) {
      ++degenerate;
      EXPECT_EQ(c["variance"]["total"], 0.0);
      EXPECT_EQ(c["bias"]["test"]["method"], kStructuralBias);
      EXPECT_TRUE(c["bias"]["significant"].get<bool>());
      EXPECT_TRUE(c["bias"]["max_z"].is_null());
    }
    if (c["baseline"] == "none") {
      EXPECT_FALSE(c["bias"]["significant"].get<bool>()) << c.dump();
    }
  }
  EXPECT_EQ(degenerate, 4);
  EXPECT_EQ(report["meta"]["bias_test"]["alpha"], 0.01);
  EXPECT_EQ(report["meta"]["bias_test"]["multiplicity"], "holm");
}

}  // namespace
}  // namespace pgvar
