// The lqr env and policy (lqr_env.h) on their own: dynamics, rewards and scores against the
// formulas of lqr.h replayed by hand, the random numbers drawn (and only those), the PSD
// factor, and the fixed-size instantiation against the run-time-size one.
#include "envs/lqr/lqr.h"

#include <gtest/gtest.h>

#include <cmath>

#include "envs/lqr/lqr_env.h"
#include "envs/lqr/lqr_groups.h"

namespace pgvar {
namespace {

// 3 states, 2 actions, singular W and x0_cov, a final cost and a discount.
LqrDef ThreeByTwo() {
  LqrDef d;
  d.A = (Eigen::MatrixXd(3, 3) << 0.9, 0.2, 0, -0.1, 1.0, 0.1, 0, 0.05, 0.95).finished();
  d.B = (Eigen::MatrixXd(3, 2) << 1, 0, 0, 0.5, 0.2, 1).finished();
  d.Q = (Eigen::MatrixXd(3, 3) << 2, 0.5, 0, 0.5, 1, 0, 0, 0, 0.5).finished();
  d.R = (Eigen::MatrixXd(2, 2) << 0.3, 0.1, 0.1, 0.2).finished();
  d.Q_final = Eigen::MatrixXd::Identity(3, 3);
  Eigen::Vector3d v(1, -1, 0.5);
  d.W = 0.01 * v * v.transpose();  // rank 1
  d.x0_mean = (Eigen::VectorXd(3) << 0.5, -0.2, 1).finished();
  d.x0_cov = (Eigen::MatrixXd(3, 3) << 0.2, 0.1, 0, 0.1, 0.2, 0, 0, 0, 0).finished();  // rank 2
  d.K = (Eigen::MatrixXd(2, 3) << 0.3, 0.1, -0.2, 0, 0.4, 0.2).finished();
  d.log_std = -0.5;
  d.horizon = 7;
  d.discount = 0.9;
  return WithLqrDefaults(d);
}

Eigen::VectorXd Theta(const LqrDef& d) {
  Eigen::VectorXd theta(d.NumParams());
  for (int i = 0; i < d.ActionDim(); ++i)
    for (int j = 0; j < d.StateDim(); ++j) theta[i * d.StateDim() + j] = d.K(i, j);
  theta[d.NumParams() - 1] = d.log_std;
  return theta;
}

Stream TestStream(uint64_t episode) {
  return Stream({11, Hash64("lqr_test")}, Purpose::kTest, 0, episode);
}

TEST(PsdFactor, ReproducesSingularCovariancesWithTheirRank) {
  const LqrDef d = ThreeByTwo();
  for (const Eigen::MatrixXd& s :
       {d.W, d.x0_cov, Eigen::MatrixXd(d.Q), Eigen::MatrixXd(Eigen::MatrixXd::Zero(3, 3))}) {
    const Eigen::MatrixXd l = PsdFactor(s);
    EXPECT_LT((l * l.transpose() - s).cwiseAbs().maxCoeff(),
              1e-14 * std::max(1.0, s.cwiseAbs().maxCoeff()));
    const Eigen::VectorXd eig = Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd>(s).eigenvalues();
    int rank = 0;
    for (double e : eig) rank += e > 1e-12 * std::max(1e-300, eig.cwiseAbs().maxCoeff());
    EXPECT_EQ(l.cols(), rank);
  }
  EXPECT_EQ(PsdFactor(d.W).cols(), 1);
  EXPECT_EQ(PsdFactor(d.x0_cov).cols(), 2);
  EXPECT_EQ(PsdFactor(Eigen::MatrixXd::Zero(3, 3)).cols(), 0);
}

// One episode replayed by hand from the same stream: x_0 = mean + L0 z, then per step
// eps (m normals), u = -K x + sigma eps, r = -(x'Qx + u'Ru), x' = A x + B u + L_W v, and the
// final cost on the last step. Checks rewards, states and the discounted return.
template <class E, class P>
void ExpectEpisodeMatchesTheFormulas(const LqrDef& d) {
  E env(d);
  const P policy(d.StateDim(), d.ActionDim(), Theta(d));
  const Eigen::MatrixXd l0 = PsdFactor(d.x0_cov), lw = PsdFactor(d.W);
  const double sigma = std::exp(d.log_std);
  for (uint64_t ep = 0; ep < 5; ++ep) {
    Stream rng = TestStream(ep), replay = TestStream(ep);
    typename E::Observation x = env.Reset(rng);
    Eigen::VectorXd y = d.x0_mean;
    for (Eigen::Index k = 0; k < l0.cols(); ++k) y += replay.Normal() * l0.col(k);
    for (int t = 0; t < d.horizon; ++t) {
      ASSERT_LT((Eigen::VectorXd(x) - y).norm(), 1e-12 * (1 + y.norm())) << "t = " << t;
      const auto a = policy.Sample(x, rng);
      Eigen::VectorXd eps(d.ActionDim());
      for (int i = 0; i < d.ActionDim(); ++i) eps[i] = replay.Normal();
      const Eigen::VectorXd u = -d.K * y + sigma * eps;
      ASSERT_LT((Eigen::VectorXd(a.u) - u).norm(), 1e-12 * (1 + u.norm()));
      double r = -(y.dot(d.Q * y) + u.dot(d.R * u));
      const auto step = env.Step(a, rng);
      EXPECT_FALSE(step.terminal);
      Eigen::VectorXd next = d.A * y + d.B * u;
      const bool last = t == d.horizon - 1;
      if (!last || d.Q_final.cwiseAbs().maxCoeff() > 0) {
        for (Eigen::Index k = 0; k < lw.cols(); ++k) next += replay.Normal() * lw.col(k);
        if (last) r -= next.dot(d.Q_final * next);
        y = next;
      }
      EXPECT_NEAR(step.reward, r, 1e-12 * (1 + std::abs(r))) << "t = " << t;
      x = step.obs;
    }
    // Nothing else was drawn: both streams are at the same place.
    EXPECT_EQ(rng.Bits(), replay.Bits());
  }
}

TEST(LqrEnv, EpisodesFollowTheDocumentedFormulasAndDrawOnlyWhatTheyUse) {
  ExpectEpisodeMatchesTheFormulas<Lqr21Env, Lqr21Policy>(DoubleIntegratorDef());
  ExpectEpisodeMatchesTheFormulas<LqrAnyEnv, LqrAnyPolicy>(DoubleIntegratorDef());
  ExpectEpisodeMatchesTheFormulas<LqrAnyEnv, LqrAnyPolicy>(ThreeByTwo());
}

TEST(LqrEnv, ZeroCovariancesDrawNothing) {
  LqrDef d = DoubleIntegratorDef();
  d.W.setZero();
  d.x0_cov.setZero();
  const Lqr21Env env0(d);
  EXPECT_EQ(env0.ResetNormals(), 0);
  EXPECT_EQ(env0.StepNormals(), 0);
  EXPECT_FALSE(env0.PaysFinal());
  Lqr21Env env(d);
  const Lqr21Policy policy(2, 1, Theta(d));
  Stream rng = TestStream(9), count = TestStream(9);
  Lqr21Env::Observation x = env.Reset(rng);
  EXPECT_EQ(x, Lqr21Env::Observation(1, 0));
  for (int t = 0; t < d.horizon; ++t) x = env.Step(policy.Sample(x, rng), rng).obs;
  for (int t = 0; t < d.horizon; ++t) count.Normal();  // the policy's one normal a step
  EXPECT_EQ(rng.Bits(), count.Bits());
}

TEST(LqrEnv, FixedAndRunTimeSizesAgreeToRounding) {
  const LqrDef d = DoubleIntegratorDef();
  Lqr21Env fixed(d);
  LqrAnyEnv any(d);
  const Lqr21Policy pf(2, 1, Theta(d));
  const LqrAnyPolicy pa(2, 1, Theta(d));
  for (uint64_t ep = 0; ep < 20; ++ep) {
    Stream r1 = TestStream(100 + ep), r2 = TestStream(100 + ep);
    Lqr21Env::Observation x1 = fixed.Reset(r1);
    LqrAnyEnv::Observation x2 = any.Reset(r2);
    for (int t = 0; t < d.horizon; ++t) {
      const auto s1 = fixed.Step(pf.Sample(x1, r1), r1);
      const auto s2 = any.Step(pa.Sample(x2, r2), r2);
      EXPECT_NEAR(s1.reward, s2.reward, 1e-13 * (1 + std::abs(s1.reward)));
      x1 = s1.obs;
      x2 = s2.obs;
    }
  }
}

// log pi(u | x) = -|u + K x|^2 / (2 sigma^2) - m log sigma - m/2 log(2 pi).
double LogDensity(const LqrDef& d, const Eigen::VectorXd& theta, const Eigen::VectorXd& x,
                  const Eigen::VectorXd& u) {
  const int n = d.StateDim(), m = d.ActionDim();
  Eigen::MatrixXd k(m, n);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) k(i, j) = theta[i * n + j];
  const double log_std = theta[m * n];
  return -(u + k * x).squaredNorm() / (2 * std::exp(2 * log_std)) - m * log_std -
         0.5 * m * std::log(2 * M_PI);
}

TEST(LqrPolicy, ScoreIsTheGradientOfTheLogDensity) {
  for (const LqrDef& d : {DoubleIntegratorDef(), ThreeByTwo()}) {
    const LqrAnyPolicy policy(d.StateDim(), d.ActionDim(), Theta(d));
    Stream rng = TestStream(7);
    for (int rep = 0; rep < 5; ++rep) {
      LqrAnyPolicy::Observation x(d.StateDim());
      for (int j = 0; j < d.StateDim(); ++j) x[j] = rng.Normal();
      const auto a = policy.Sample(x, rng);
      Eigen::VectorXd score = Eigen::VectorXd::Zero(d.NumParams());
      policy.AddScore(x, a, 2.0, score);  // weight 2: the score counted twice
      const Eigen::VectorXd theta = Theta(d);
      for (int k = 0; k < d.NumParams(); ++k) {
        const double h = 1e-6;
        Eigen::VectorXd p = theta, q = theta;
        p[k] += h;
        q[k] -= h;
        const double fd = (LogDensity(d, p, x, a.u) - LogDensity(d, q, x, a.u)) / (2 * h);
        EXPECT_NEAR(score[k], 2 * fd, 1e-6 * (1 + std::abs(fd))) << "param " << k;
      }
    }
  }
}

TEST(LqrPolicy, RejectsParametersOfTheWrongShape) {
  EXPECT_THROW(Lqr21Policy(3, 1, Eigen::VectorXd::Zero(4)), std::invalid_argument);
  EXPECT_THROW(LqrAnyPolicy(2, 1, Eigen::VectorXd::Zero(4)), std::invalid_argument);
  EXPECT_THROW(LqrAnyPolicy(kLqrMaxDim + 1, 1, Eigen::VectorXd::Zero(kLqrMaxDim + 2)),
               std::invalid_argument);
}

}  // namespace
}  // namespace pgvar
