#include "envs/cartpole/linear_policy.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pgvar {
namespace {

Stream TestStream(uint64_t episode) { return Stream(StreamKey{11, 5}, Purpose::kTest, 0, episode); }

CartpoleObs RandomObs(Stream& rng) {
  const double scale[4] = {2.0, 2.0, 0.3, 2.0};
  CartpoleObs o;
  for (int i = 0; i < 4; ++i) o[i] = scale[i] * (2.0 * rng.Uniform() - 1.0);
  return o;
}

Eigen::VectorXd RandomParams(int n, double scale, Stream& rng) {
  Eigen::VectorXd p(n);
  for (int i = 0; i < n; ++i) p[i] = scale * rng.Normal();
  return p;
}

// Central differences of LogProb in each parameter.
template <class P>
Eigen::VectorXd FiniteDiffScore(const Eigen::VectorXd& params, const CartpoleObs& o,
                                typename P::Action a, double h) {
  Eigen::VectorXd g(params.size());
  for (int i = 0; i < params.size(); ++i) {
    Eigen::VectorXd plus = params, minus = params;
    plus[i] += h;
    minus[i] -= h;
    g[i] = (P(plus).LogProb(o, a) - P(minus).LogProb(o, a)) / (2.0 * h);
  }
  return g;
}

TEST(LinearSoftmaxPolicy, ScoreMatchesFiniteDifferences) {
  Stream rng = TestStream(0);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd params = RandomParams(10, 1.5, rng);
    const LinearSoftmaxPolicy pi(params);
    const CartpoleObs o = RandomObs(rng);
    for (int a = 0; a < 2; ++a) {
      Eigen::VectorXd score = Eigen::VectorXd::Zero(10);
      pi.AddScore(o, a, 1.0, score);
      const Eigen::VectorXd fd = FiniteDiffScore<LinearSoftmaxPolicy>(params, o, a, 1e-5);
      const double err =
          (score - fd).lpNorm<Eigen::Infinity>() / (1.0 + fd.lpNorm<Eigen::Infinity>());
      worst = std::max(worst, err);
      ASSERT_LT(err, 1e-7) << "trial " << trial << " action " << a;
    }
  }
  RecordProperty("worst_relative_error", std::to_string(worst));
}

TEST(LinearSoftmaxPolicy, AddScoreAccumulatesWithWeight) {
  Stream rng = TestStream(1);
  const LinearSoftmaxPolicy pi(RandomParams(10, 1.0, rng));
  const CartpoleObs o = RandomObs(rng);
  Eigen::VectorXd unit = Eigen::VectorXd::Zero(10);
  pi.AddScore(o, 1, 1.0, unit);
  Eigen::VectorXd out = Eigen::VectorXd::Constant(10, 0.25);
  pi.AddScore(o, 1, -2.5, out);
  EXPECT_LT((out - (Eigen::VectorXd::Constant(10, 0.25) - 2.5 * unit)).norm(), 1e-14);
}

TEST(LinearSoftmaxPolicy, ParamsAreWRowByRow) {
  Eigen::VectorXd p(10);
  for (int i = 0; i < 10; ++i) p[i] = i;
  const LinearSoftmaxPolicy pi(p);
  EXPECT_EQ(pi.W()(0, 4), 4.0);
  EXPECT_EQ(pi.W()(1, 0), 5.0);
  EXPECT_EQ(pi.Params(), p);
  // Logits: z_a = W(a, :) . phi.
  const CartpoleObs o{0.1, -0.2, 0.03, 0.4};
  const double z0 = 0 * 0.1 + 1 * -0.2 + 2 * 0.03 + 3 * 0.4 + 4;
  const double z1 = 5 * 0.1 + 6 * -0.2 + 7 * 0.03 + 8 * 0.4 + 9;
  EXPECT_NEAR(pi.LogProb(o, 1), z1 - std::log(std::exp(z0) + std::exp(z1)), 1e-12);
}

TEST(LinearSoftmaxPolicy, LogProbStableForHugeLogits) {
  Eigen::VectorXd p = Eigen::VectorXd::Zero(10);
  p[9] = 1000.0;  // bias of action 1
  const LinearSoftmaxPolicy pi(p);
  const CartpoleObs o{};
  EXPECT_EQ(pi.LogProb(o, 1), 0.0);
  EXPECT_DOUBLE_EQ(pi.LogProb(o, 0), -1000.0);
  Eigen::VectorXd score = Eigen::VectorXd::Zero(10);
  pi.AddScore(o, 0, 1.0, score);
  EXPECT_TRUE(score.allFinite());
  EXPECT_DOUBLE_EQ(score[4], 1.0);
  EXPECT_DOUBLE_EQ(score[9], -1.0);
  Stream rng = TestStream(2);
  for (int i = 0; i < 100; ++i) EXPECT_EQ(pi.Sample(o, rng), 1);
}

TEST(LinearSoftmaxPolicy, SampleFrequencyMatchesProbability) {
  Stream rng = TestStream(3);
  const LinearSoftmaxPolicy pi(RandomParams(10, 0.5, rng));
  const CartpoleObs o{0.2, 0.1, -0.05, 0.3};
  const double p1 = std::exp(pi.LogProb(o, 1));
  const int n = 200000;
  int ones = 0;
  for (int i = 0; i < n; ++i) ones += pi.Sample(o, rng);
  const double se = std::sqrt(p1 * (1 - p1) / n);
  EXPECT_NEAR(static_cast<double>(ones) / n, p1, 4 * se);
}

TEST(GaussianLinearPolicy, ScoreMatchesFiniteDifferences) {
  Stream rng = TestStream(4);
  double worst = 0.0;
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::VectorXd params = RandomParams(6, 1.0, rng);
    const GaussianLinearPolicy pi(params);
    const CartpoleObs o = RandomObs(rng);
    const double a = pi.Sample(o, rng);
    Eigen::VectorXd score = Eigen::VectorXd::Zero(6);
    pi.AddScore(o, a, 1.0, score);
    const Eigen::VectorXd fd = FiniteDiffScore<GaussianLinearPolicy>(params, o, a, 1e-5);
    const double err =
        (score - fd).lpNorm<Eigen::Infinity>() / (1.0 + fd.lpNorm<Eigen::Infinity>());
    worst = std::max(worst, err);
    ASSERT_LT(err, 1e-7) << "trial " << trial;
  }
  RecordProperty("worst_relative_error", std::to_string(worst));
}

TEST(GaussianLinearPolicy, ScoreIsOfTheUnclippedSample) {
  // A sample far outside the env's [-10, 10]: the score uses it as drawn.
  Eigen::VectorXd p = Eigen::VectorXd::Zero(6);
  p[4] = 30.0;  // mean 30 N
  const GaussianLinearPolicy pi(p);
  const CartpoleObs o{};
  Eigen::VectorXd score = Eigen::VectorXd::Zero(6);
  pi.AddScore(o, 32.0, 1.0, score);
  EXPECT_DOUBLE_EQ(score[4], 2.0);  // (a - mu) / sigma^2 * phi_bias
  EXPECT_DOUBLE_EQ(score[5], 3.0);  // z^2 - 1
}

TEST(GaussianLinearPolicy, SampleMomentsMatch) {
  Stream rng = TestStream(5);
  Eigen::VectorXd p(6);
  p << 1.0, -2.0, 3.0, 0.5, 0.7, std::log(1.7);
  const GaussianLinearPolicy pi(p);
  const CartpoleObs o{0.1, 0.2, -0.1, 0.4};
  const double mu = pi.Mean(o);
  EXPECT_NEAR(mu, 0.1 - 0.4 - 0.3 + 0.2 + 0.7, 1e-15);
  const int n = 200000;
  double sum = 0, sum2 = 0;
  for (int i = 0; i < n; ++i) {
    const double a = pi.Sample(o, rng) - mu;
    sum += a;
    sum2 += a * a;
  }
  EXPECT_NEAR(sum / n, 0.0, 4 * 1.7 / std::sqrt(n));
  EXPECT_NEAR(sum2 / n, 1.7 * 1.7, 4 * 1.7 * 1.7 * std::sqrt(2.0 / n));
  EXPECT_NEAR(pi.LogProb(o, mu), -std::log(1.7) - 0.5 * std::log(2 * std::numbers::pi), 1e-14);
}

}  // namespace
}  // namespace pgvar
