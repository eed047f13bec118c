// `cartpole_analytic`'s two integrators: each is Gymnasium CartPole-v1's step, bit for bit, and
// the two give objectives that differ by what envs/cartpole/CARTPOLE_NOTES.md says.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <nlohmann/json.hpp>
#include <vector>

#include "envs/cartpole/cartpole_analytic.h"
#include "model/env_model.h"

namespace pgvar {
namespace {

// Gymnasium's CartPoleEnv.step (gymnasium/envs/classic_control/cartpole.py), transcribed
// statement by statement from its documentation and source, in its own names. Python's
// `theta_dot**2` is libm's pow(theta_dot, 2), the correctly rounded square: theta_dot * theta_dot.
struct GymnasiumState {
  double x, x_dot, theta, theta_dot;
};

GymnasiumState GymnasiumStep(GymnasiumState s, int action, bool euler) {
  const double gravity = 9.8, masscart = 1.0, masspole = 0.1;
  const double total_mass = masspole + masscart;
  const double length = 0.5;  // half the pole's length
  const double polemass_length = masspole * length;
  const double force_mag = 10.0, tau = 0.02;
  double x = s.x, x_dot = s.x_dot, theta = s.theta, theta_dot = s.theta_dot;
  const double force = action == 1 ? force_mag : -force_mag;
  const double costheta = std::cos(theta);
  const double sintheta = std::sin(theta);
  const double temp = (force + polemass_length * (theta_dot * theta_dot) * sintheta) / total_mass;
  const double thetaacc = (gravity * sintheta - costheta * temp) /
                          (length * (4.0 / 3.0 - masspole * (costheta * costheta) / total_mass));
  const double xacc = temp - polemass_length * thetaacc * costheta / total_mass;
  if (euler) {
    x = x + tau * x_dot;
    x_dot = x_dot + tau * xacc;
    theta = theta + tau * theta_dot;
    theta_dot = theta_dot + tau * thetaacc;
  } else {  // semi-implicit euler
    x_dot = x_dot + tau * xacc;
    x = x + tau * x_dot;
    theta_dot = theta_dot + tau * thetaacc;
    theta = theta + tau * theta_dot;
  }
  return {x, x_dot, theta, theta_dot};
}

bool SameBits(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST(CartpoleIntegrator, EachIsGymnasiumsStepBitForBit) {
  for (const bool euler : {true, false}) {
    CartpoleAnalytic env({.max_steps = 500,
                          .integrator = euler ? CartpoleIntegrator::kExplicitEuler
                                              : CartpoleIntegrator::kSemiImplicitEuler});
    const CartpoleObs start = {0.031, -0.042, 0.017, 0.044};
    env.SetState(start);
    GymnasiumState g{start[0], start[1], start[2], start[3]};
    Stream unused({1, 2}, Purpose::kTest, 0, 0);
    // A fixed action sequence that is not periodic over the run: the bits of a 64-bit constant,
    // then of its square, and so on. 400 steps: the state leaves the thresholds, which the
    // equations do not care about.
    uint64_t bits = 0x9e3779b97f4a7c15ULL;
    for (int t = 0; t < 400; ++t) {
      if (t % 64 == 0 && t > 0) bits = bits * bits + 1;
      const int a = static_cast<int>((bits >> (t % 64)) & 1);
      const CartpoleObs s = env.Step(a, unused).obs;
      g = GymnasiumStep(g, a, euler);
      ASSERT_TRUE(SameBits(s[0], g.x) && SameBits(s[1], g.x_dot) && SameBits(s[2], g.theta) &&
                  SameBits(s[3], g.theta_dot))
          << (euler ? "euler" : "semi_implicit_euler") << " step " << t << ": " << s[0] << " "
          << g.x;
    }
  }
}

std::unique_ptr<EnvModel> AnalyticAt(const char* integrator) {
  // A policy that balances for a while (E[T] of ~150 of the 500 steps): right pushes when the
  // pole leans and falls right. The explicit integrator adds energy to the swing, so episodes
  // end sooner.
  nlohmann::json j = {{"name", "cartpole_analytic"},
                      {"max_steps", 500},
                      {"weights", {{0, 0, 0, 0, 0}, {0.5, 1, 10, 2, 0}}}};
  if (integrator) j["integrator"] = integrator;
  return MakeEnv(j, "envs[0]");
}

struct Paired {
  double mean, stderr;
};

Paired PairedDifference(const std::vector<double>& a, const std::vector<double>& b) {
  double m = 0, ss = 0;
  const double n = static_cast<double>(a.size());
  for (size_t i = 0; i < a.size(); ++i) m += (a[i] - b[i]) / n;
  for (size_t i = 0; i < a.size(); ++i) ss += (a[i] - b[i] - m) * (a[i] - b[i] - m);
  return {m, std::sqrt(ss / (n - 1) / n)};
}

// The figures of envs/cartpole/CARTPOLE_NOTES.md ("Gymnasium's integrator"), measured there with
// seed 1; this test measures them again on other streams (seed 2) and asks for agreement within 4
// combined standard errors, and for a difference beyond 4 of its own.
constexpr double kNotesObjectiveDifference = -44.40;  // J_euler - J_semi_implicit
constexpr double kNotesObjectiveDifferenceSe = 1.30;
constexpr double kNotesGradientDifference = 36.2;  // d/d(right.theta_dot) of the same
constexpr double kNotesGradientDifferenceSe = 4.39;

TEST(CartpoleIntegrator, ObjectivesAndGradientsDifferAsTheNotesSay) {
  const auto euler = AnalyticAt("euler");
  const auto semi = AnalyticAt(nullptr);
  EXPECT_EQ(euler->Params()["integrator"], "euler");
  EXPECT_EQ(semi->Params()["integrator"], "semi_implicit_euler");
  const int64_t episodes = 20000;
  const uint64_t seed =
      std::getenv("PGVAR_NOTES_SEED") ? std::atoi(std::getenv("PGVAR_NOTES_SEED")) : 2;
  const StreamKey key{seed, 77};
  // J: the same streams for both (common random numbers), paired episode by episode.
  const Eigen::VectorXd theta = semi->PolicyParams();
  const std::vector<double> je = euler->ReturnsAt(theta, key, episodes, 2);
  const std::vector<double> js = semi->ReturnsAt(theta, key, episodes, 2);
  const Paired dj = PairedDifference(je, js);
  double mean_e = 0, mean_s = 0;
  for (size_t i = 0; i < je.size(); ++i) mean_e += je[i] / je.size(), mean_s += js[i] / js.size();
  // dJ/d(right.theta_dot) by central differences on the same streams, per episode.
  const int k = 5 + 3;  // right.theta_dot
  const double eps = 0.2;
  auto derivative = [&](const EnvModel& env) {
    Eigen::VectorXd up = theta, down = theta;
    up[k] += eps;
    down[k] -= eps;
    const std::vector<double> ru = env.ReturnsAt(up, key, episodes, 2),
                              rd = env.ReturnsAt(down, key, episodes, 2);
    std::vector<double> g(ru.size());
    for (size_t i = 0; i < g.size(); ++i) g[i] = (ru[i] - rd[i]) / (2 * eps);
    return g;
  };
  const std::vector<double> ge = derivative(*euler), gs = derivative(*semi);
  const Paired dg = PairedDifference(ge, gs);
  std::printf(
      "seed %llu: J euler %.3f, semi-implicit %.3f, difference %.4f +- %.4f; "
      "dJ/d(right.theta_dot) difference %.4f +- %.4f\n",
      static_cast<unsigned long long>(seed), mean_e, mean_s, dj.mean, dj.stderr, dg.mean,
      dg.stderr);
  EXPECT_GT(std::abs(dj.mean), 4 * dj.stderr) << "the integrators should give different objectives";
  EXPECT_GT(std::abs(dg.mean), 4 * dg.stderr) << "and different gradients";
  EXPECT_LT(std::abs(dj.mean - kNotesObjectiveDifference),
            4 * std::hypot(dj.stderr, kNotesObjectiveDifferenceSe));
  EXPECT_LT(std::abs(dg.mean - kNotesGradientDifference),
            4 * std::hypot(dg.stderr, kNotesGradientDifferenceSe));
}

}  // namespace
}  // namespace pgvar
