#include "core/softmax.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pgvar {
namespace {

TEST(LogSoftmax, HugeLogitsStayFinite) {
  const Eigen::Vector3d logits(1e3, -1e3, 999.0);
  const Eigen::VectorXd lp = LogSoftmax(logits);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(std::isfinite(lp[k])) << k;
  EXPECT_NEAR(lp[0], -std::log1p(std::exp(-1.0)), 1e-12);
  EXPECT_NEAR(std::exp(lp[0]) + std::exp(lp[2]), 1.0, 1e-12);

  Eigen::MatrixXd table(1, 3);
  table << 1e3, -1e3, 999.0;
  const TabularSoftmax policy(table);
  Eigen::VectorXd score = Eigen::VectorXd::Zero(3);
  policy.AddScore(0, 1, 1.0, score);
  for (int k = 0; k < 3; ++k) EXPECT_TRUE(std::isfinite(score[k]));
  EXPECT_NEAR(score[1], 1.0, 1e-12);  // pi(1) underflows to 0: the score is e_1 - pi
}

TEST(TabularSoftmax, ScoreMatchesFiniteDifferences) {
  Eigen::MatrixXd logits(2, 3);
  logits << 0.3, -1.2, 0.8, 2.0, 0.1, -0.5;
  const TabularSoftmax policy(logits);
  const double eps = 1e-6;
  for (int s = 0; s < 2; ++s)
    for (int a = 0; a < 3; ++a) {
      Eigen::VectorXd score = Eigen::VectorXd::Zero(6);
      policy.AddScore(s, a, 1.0, score);
      for (int p = 0; p < 6; ++p) {
        Eigen::MatrixXd up = logits, dn = logits;
        up(p / 3, p % 3) += eps;
        dn(p / 3, p % 3) -= eps;
        const double fd =
            (std::log(TabularSoftmax(up).Prob(s, a)) - std::log(TabularSoftmax(dn).Prob(s, a))) /
            (2 * eps);
        EXPECT_NEAR(score[p], fd, 1e-7) << s << "," << a << "," << p;
      }
    }
}

TEST(TabularSoftmax, ScatterEqualsSumOfScores) {
  Eigen::MatrixXd logits(2, 2);
  logits << 0.5, -0.5, 1.0, 0.0;
  const TabularSoftmax policy(logits);
  Eigen::VectorXd table = Eigen::VectorXd::Zero(4), direct = Eigen::VectorXd::Zero(4),
                  scattered = Eigen::VectorXd::Zero(4);
  const int visits[][2] = {{0, 1}, {1, 0}, {0, 1}, {1, 1}};
  const double weights[] = {2.0, -1.0, 0.5, 3.0};
  for (int i = 0; i < 4; ++i) {
    policy.AddScore(visits[i][0], visits[i][1], weights[i], direct);
    table[policy.Index(visits[i][0], visits[i][1])] += weights[i];
  }
  policy.ScatterToGradient(table, scattered);
  EXPECT_LT((direct - scattered).norm(), 1e-14);
}

TEST(TabularSoftmax, SamplesFollowTheProbabilities) {
  Eigen::MatrixXd logits(1, 3);
  logits << 0.0, 1.0, -1.0;
  const TabularSoftmax policy(logits);
  const int n = 200000;
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < n; ++i) {
    Stream rng({3, 3}, Purpose::kTest, 0, static_cast<uint64_t>(i));
    ++counts[policy.Sample(0, rng)];
  }
  for (int a = 0; a < 3; ++a) {
    const double p = policy.Prob(0, a), se = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(counts[a] / double(n), p, 4 * se) << a;
  }
}

}  // namespace
}  // namespace pgvar
