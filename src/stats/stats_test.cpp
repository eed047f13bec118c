#include "stats/stats.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "core/rng.h"

namespace pgvar {
namespace {

std::vector<Eigen::VectorXd> Sample(int n, int dim, uint64_t seed) {
  std::vector<Eigen::VectorXd> xs;
  for (int i = 0; i < n; ++i) {
    Stream rng({seed, 1}, Purpose::kTest, 0, static_cast<uint64_t>(i));
    Eigen::VectorXd x(dim);
    for (int k = 0; k < dim; ++k) x[k] = 1e4 + (k + 1) * rng.Normal() + (k == 0 ? 0 : x[0] - 1e4);
    xs.push_back(x);
  }
  return xs;
}

TEST(GradientAccumulator, MatchesTwoPassMeanAndCovariance) {
  const auto xs = Sample(500, 3, 1);
  GradientAccumulator acc(3, Eigen::VectorXd::Ones(3));
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(3);
  for (const auto& x : xs) {
    acc.Add(x);
    mean += x / xs.size();
  }
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(3, 3);
  for (const auto& x : xs) cov += (x - mean) * (x - mean).transpose() / (xs.size() - 1.0);
  EXPECT_LT((acc.Mean() - mean).norm(), 1e-9);
  EXPECT_LT((acc.Covariance() - cov).norm(), 1e-8 * cov.norm());
}

TEST(GradientAccumulator, MergeEqualsSequential) {
  const auto xs = Sample(301, 4, 2);
  GradientAccumulator all(4, Eigen::VectorXd::Ones(4)), a(4, Eigen::VectorXd::Ones(4)),
      b(4, Eigen::VectorXd::Ones(4));
  for (size_t i = 0; i < xs.size(); ++i) {
    all.Add(xs[i]);
    (i < 120 ? a : b).Add(xs[i]);
  }
  a.Merge(b);
  EXPECT_EQ(a.Count(), all.Count());
  EXPECT_LT((a.Mean() - all.Mean()).norm(), 1e-9);
  EXPECT_LT((a.Covariance() - all.Covariance()).norm(), 1e-9 * all.Covariance().norm());
  EXPECT_NEAR(a.MeanSquaredError(), all.MeanSquaredError(), 1e-6 * all.MeanSquaredError());
  EXPECT_DOUBLE_EQ(a.WrongDirectionFraction(), all.WrongDirectionFraction());
}

TEST(GradientAccumulator, CosineAndWrongDirection) {
  GradientAccumulator acc(2, Eigen::Vector2d(1, 0));
  acc.Add(Eigen::Vector2d(2, 0));   // cosine 1
  acc.Add(Eigen::Vector2d(-1, 0));  // cosine -1
  acc.Add(Eigen::Vector2d(0, 3));   // cosine 0
  acc.Add(Eigen::Vector2d(1, 1));   // cosine 1/sqrt 2
  EXPECT_NEAR(acc.MeanCosine(), (1 - 1 + 0 + std::sqrt(0.5)) / 4, 1e-15);
  EXPECT_DOUBLE_EQ(acc.WrongDirectionFraction(), 0.25);
  EXPECT_DOUBLE_EQ(acc.MeanSquaredError(), (1 + 4 + 10 + 1) / 4.0);
}

TEST(StudentT, KnownQuantiles) {
  // Tabulated 97.5% quantiles.
  EXPECT_NEAR(StudentT975(1), 12.7062, 1e-4);
  EXPECT_NEAR(StudentT975(2), 4.3027, 1e-4);
  EXPECT_NEAR(StudentT975(3), 3.1824, 1e-4);
  EXPECT_NEAR(StudentT975(5), 2.5706, 1e-4);
  EXPECT_NEAR(StudentT975(10), 2.2281, 1e-4);
  EXPECT_NEAR(StudentT975(31), 2.0395, 1e-4);
  EXPECT_NEAR(StudentT975(1000), 1.9623, 1e-4);
}

TEST(MeanAndStderr, IsTheSampleMeanAndSdOverRootN) {
  const MeanWithStderr m = MeanAndStderr({1, 2, 3, 4});
  EXPECT_EQ(m.count, 4);
  EXPECT_DOUBLE_EQ(m.mean, 2.5);
  EXPECT_DOUBLE_EQ(m.se, std::sqrt((1.5 * 1.5 * 2 + 0.5 * 0.5 * 2) / 3 / 4));
  EXPECT_DOUBLE_EQ(m.Ci95HalfWidth(), StudentT975(3) * m.se);
  // Non-finite values (a training that never reached its target) are left out, not averaged.
  const MeanWithStderr f =
      MeanAndStderr({1, std::numeric_limits<double>::infinity(), 2, 3, 4, NAN});
  EXPECT_EQ(f.count, 4);
  EXPECT_EQ(f.mean, m.mean);
  EXPECT_EQ(f.se, m.se);
  // One value has a mean and no spread; none has neither.
  const MeanWithStderr one = MeanAndStderr({7});
  EXPECT_EQ(one.mean, 7);
  EXPECT_TRUE(std::isnan(one.se));
  EXPECT_TRUE(std::isnan(one.Ci95HalfWidth()));
  EXPECT_TRUE(std::isnan(MeanAndStderr({}).mean));
}

TEST(LogLogSlope, RecoversAPowerLawAndItsError) {
  const std::vector<double> n = {1, 2, 4, 8, 16};
  std::vector<double> exact, noisy;
  for (double x : n) exact.push_back(3.0 / x);
  const auto s = LogLogSlope(n, exact);
  ASSERT_TRUE(s.has_value());
  EXPECT_NEAR(s->slope, -1.0, 1e-12);
  EXPECT_NEAR(s->se, 0.0, 1e-12);
  // Residuals +-e alternate in log space: slope unchanged, a non-zero standard error.
  for (size_t i = 0; i < n.size(); ++i) noisy.push_back(exact[i] * std::exp(i % 2 ? 0.1 : -0.1));
  const auto t = LogLogSlope(n, noisy);
  EXPECT_GT(t->se, 0.0);
  EXPECT_NEAR(t->slope, -1.0, 4 * t->se);
  EXPECT_FALSE(LogLogSlope({1, 2}, {1, 0.5}).has_value());
}

TEST(Blocks, CoverEveryReplicateOnce) {
  for (int64_t r : {2, 7, 8, 100, 255, 4000, 100000}) {
    const int b = BlockCount(r);
    EXPECT_GE(b, 1);
    EXPECT_LE(b, 32);
    EXPECT_EQ(BlockBegin(r, b, 0), 0);
    EXPECT_EQ(BlockBegin(r, b, b), r);
    for (int k = 0; k < b; ++k) EXPECT_LT(BlockBegin(r, b, k), BlockBegin(r, b, k + 1));
  }
}

}  // namespace
}  // namespace pgvar
