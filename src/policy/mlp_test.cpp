// The network policies' scores against finite differences of their log-probabilities, their
// parameter layout against a hand computation in PyTorch's convention, the initialisations, the
// one-hot tables, and the config's messages.
//
// Eigen allocates with malloc, which the allocation counter (operator new) does not see: this
// file is built with Eigen's own check, EIGEN_RUNTIME_NO_MALLOC, so that a heap allocation by
// Eigen inside the no-allocation test aborts it. The network's inline functions are this object's
// copies (it is linked before pgvar_core, whose copies of them are then not pulled in).
#define EIGEN_RUNTIME_NO_MALLOC
#include "policy/mlp.h"

#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <nlohmann/json.hpp>

#include "config/json_check.h"
#include "policy/mlp_config.h"
#include "policy/mlp_policy.h"
#include "policy/one_hot_mlp.h"
#include "testing/allocation_counter.h"

namespace pgvar {
namespace {

using Obs3 = std::array<double, 3>;

Eigen::VectorXd RandomParams(const MlpShape& shape, int extra, uint64_t seed) {
  Stream rng(StreamKey{seed, 7}, Purpose::kTest, 0, 0);
  Eigen::VectorXd p(shape.NumParams() + extra);
  for (Eigen::Index k = 0; k < p.size(); ++k) p[k] = 0.8 * rng.Normal();
  return p;
}

Obs3 RandomObs(Stream& rng) { return {rng.Normal(), rng.Normal(), 2 * rng.Normal()}; }

// The central difference of log pi(a | o) along every parameter, against AddScore.
template <class MakePolicy, class Action>
void ExpectScoreMatchesFiniteDifferences(const Eigen::VectorXd& theta, MakePolicy make,
                                         const Obs3& o, Action a, double* worst) {
  const auto policy = make(theta);
  Eigen::VectorXd score = Eigen::VectorXd::Zero(theta.size());
  policy.AddScore(o, a, 1.0, score);
  const double h = 1e-6;
  for (Eigen::Index k = 0; k < theta.size(); ++k) {
    Eigen::VectorXd up = theta, down = theta;
    up[k] += h;
    down[k] -= h;
    const double fd = (make(up).LogProb(o, a) - make(down).LogProb(o, a)) / (2 * h);
    const double err = std::abs(fd - score[k]) / (1.0 + std::abs(fd));
    *worst = std::max(*worst, err);
    ASSERT_LT(err, 1e-6) << "parameter " << k << ": finite difference " << fd << ", score "
                         << score[k];
  }
}

TEST(MlpPolicy, SoftmaxScoreMatchesFiniteDifferencesForBothActivations) {
  double worst = 0;
  for (MlpActivation act : {MlpActivation::kTanh, MlpActivation::kRelu})
    for (const std::vector<int>& hidden : {std::vector<int>{}, {5}, {6, 4}}) {
      const MlpShape shape{.inputs = 3, .hidden = hidden, .outputs = 4, .activation = act};
      Stream rng(StreamKey{11, 3}, Purpose::kTest, 0, 0);
      for (int trial = 0; trial < 8; ++trial) {
        const Eigen::VectorXd theta = RandomParams(shape, 0, 100 + trial);
        auto make = [&](const Eigen::VectorXd& p) {
          return MlpSoftmaxPolicy<Obs3>(std::make_shared<const Mlp>(shape, p));
        };
        const Obs3 o = RandomObs(rng);
        const int a = static_cast<int>(rng.Bits() % 4);
        ExpectScoreMatchesFiniteDifferences(theta, make, o, a, &worst);
      }
    }
  RecordProperty("worst_relative_error", fmt::format("{:.2e}", worst));
}

TEST(MlpPolicy, GaussianScoreMatchesFiniteDifferencesForBothActivations) {
  double worst = 0;
  for (MlpActivation act : {MlpActivation::kTanh, MlpActivation::kRelu})
    for (const std::vector<int>& hidden : {std::vector<int>{}, {5}, {6, 4}}) {
      const MlpShape shape{.inputs = 3, .hidden = hidden, .outputs = 1, .activation = act};
      Stream rng(StreamKey{12, 3}, Purpose::kTest, 0, 0);
      for (int trial = 0; trial < 8; ++trial) {
        const Eigen::VectorXd theta = RandomParams(shape, 1, 200 + trial);
        auto make = [&](const Eigen::VectorXd& p) {
          return MlpGaussianPolicy<Obs3>(
              std::make_shared<const Mlp>(shape, p.head(shape.NumParams())), p.tail(1));
        };
        const Obs3 o = RandomObs(rng);
        const double a = 3 * rng.Normal();
        ExpectScoreMatchesFiniteDifferences(theta, make, o, a, &worst);
      }
    }
  RecordProperty("worst_relative_error", fmt::format("{:.2e}", worst));
}

// PyTorch's layout: W out x in row by row, then b; z = W1 tanh(W0 x + b0) + b1.
TEST(MlpPolicy, ParametersAreLaidOutAsPyTorchsLinearLayers) {
  const MlpShape shape{.inputs = 2, .hidden = {3}, .outputs = 2};
  ASSERT_EQ(shape.NumParams(), 3 * 2 + 3 + 2 * 3 + 2);
  Eigen::VectorXd theta(shape.NumParams());
  for (int k = 0; k < theta.size(); ++k) theta[k] = 0.1 * (k + 1) * (k % 3 == 0 ? -1 : 1);
  const Mlp net(shape, theta);
  Eigen::MatrixXd w0(3, 2), w1(2, 3);
  w0 << theta[0], theta[1], theta[2], theta[3], theta[4], theta[5];
  Eigen::VectorXd b0(3), b1(2), x(2);
  b0 << theta[6], theta[7], theta[8];
  w1 << theta[9], theta[10], theta[11], theta[12], theta[13], theta[14];
  b1 << theta[15], theta[16];
  x << 0.7, -1.3;
  const Eigen::VectorXd want = w1 * (w0 * x + b0).array().tanh().matrix() + b1;
  Mlp::Workspace ws = net.MakeWorkspace();
  ws.Input() = x;
  net.Forward(ws);
  EXPECT_NEAR((ws.Output() - want).norm(), 0.0, 1e-15);
  const std::vector<ParamBlock> blocks = MlpBlocks(shape);
  ASSERT_EQ(blocks.size(), 4u);
  EXPECT_EQ(blocks[2].name, "layer1.W");
  EXPECT_EQ(blocks[2].begin, 9);
  EXPECT_EQ(blocks[3].name, "layer1.b");
  EXPECT_EQ(blocks[3].begin, 15);
}

TEST(MlpPolicy, SeveralWeightsInOnePassEqualOnePassEach) {
  const MlpShape shape{.inputs = 3, .hidden = {8, 8}, .outputs = 2};
  const MlpSoftmaxPolicy<Obs3> policy(
      std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 5)));
  Stream rng(StreamKey{13, 3}, Purpose::kTest, 0, 0);
  for (int trial = 0; trial < 20; ++trial) {
    const Obs3 o = RandomObs(rng);
    const int a = policy.Sample(o, rng);
    const double w[3] = {1.0, -2.5, 0.25};
    Eigen::VectorXd one[3], many[3];
    Eigen::VectorXd* outs[3];
    for (int k = 0; k < 3; ++k) {
      one[k].setZero(policy.NumParams());
      many[k].setZero(policy.NumParams());
      outs[k] = &many[k];
      policy.AddScore(o, a, w[k], one[k]);
    }
    policy.AddScores(o, a, w, outs, 3);
    for (int k = 0; k < 3; ++k) EXPECT_EQ(one[k], many[k]);
  }
}

// The scratch caches the forward pass by input: interleaving inputs and policies must not mix
// them up, and a second policy with other weights must not reuse the first one's pass.
TEST(MlpPolicy, CachedForwardPassFollowsTheInputAndThePolicy) {
  const MlpShape shape{.inputs = 3, .hidden = {4}, .outputs = 3};
  const MlpSoftmaxPolicy<Obs3> p1(std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 1)));
  const MlpSoftmaxPolicy<Obs3> p2(std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 2)));
  const Obs3 x{0.1, 0.2, 0.3}, y{-1, 0.5, 2};
  const double p1x = p1.LogProb(x, 1), p1y = p1.LogProb(y, 1), p2x = p2.LogProb(x, 1);
  EXPECT_NE(p1x, p1y);
  EXPECT_NE(p1x, p2x);
  EXPECT_EQ(p1.LogProb(x, 1), p1x);
  EXPECT_EQ(p2.LogProb(x, 1), p2x);
  EXPECT_EQ(p1.LogProb(x, 1), p1x);
  EXPECT_EQ(p1.LogProb(y, 1), p1y);
}

TEST(MlpPolicy, SampleAndScoreDoNotAllocateOnceWarm) {
  if (!pgvar_test::kCountsAllocations) GTEST_SKIP() << "allocations are not counted here";
  const MlpShape shape{.inputs = 3, .hidden = {64, 64}, .outputs = 2};
  const MlpSoftmaxPolicy<Obs3> policy(
      std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 9)));
  Eigen::VectorXd g = Eigen::VectorXd::Zero(policy.NumParams());
  Stream rng(StreamKey{14, 3}, Purpose::kTest, 0, 0);
  Obs3 o = RandomObs(rng);
  policy.AddScore(o, policy.Sample(o, rng), 1.0, g);  // makes this thread's scratch
  const long before = pgvar_test::g_news.load();
  Eigen::internal::set_is_malloc_allowed(false);
  for (int k = 0; k < 100; ++k) {
    o = RandomObs(rng);
    policy.AddScore(o, policy.Sample(o, rng), 0.5, g);
  }
  Eigen::internal::set_is_malloc_allowed(true);
  EXPECT_EQ(pgvar_test::g_news.load() - before, 0);
}

TEST(MlpPolicy, SampledActionsFollowTheProbabilities) {
  const MlpShape shape{.inputs = 3, .hidden = {5}, .outputs = 3};
  const MlpSoftmaxPolicy<Obs3> policy(
      std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 21)));
  const Obs3 o{0.3, -0.2, 0.9};
  const int n = 200000;
  std::array<int, 3> counts{};
  for (int i = 0; i < n; ++i) {
    Stream rng(StreamKey{15, 3}, Purpose::kTest, 0, static_cast<uint64_t>(i));
    ++counts[policy.Sample(o, rng)];
  }
  for (int a = 0; a < 3; ++a) {
    const double p = policy.Prob(o, a), se = std::sqrt(p * (1 - p) / n);
    EXPECT_NEAR(counts[a] / static_cast<double>(n), p, 4 * se) << "action " << a;
  }
}

MlpEnvShape Env(int inputs, int actions, int action_dims) {
  MlpEnvShape env;
  env.inputs = inputs;
  env.actions = actions;
  env.action_dims = action_dims;
  return env;
}

MlpPolicyConfig Parse(const nlohmann::json& j, MlpEnvShape env = Env(4, 2, 1)) {
  return ParseMlpPolicy(j, "envs[0].policy", env);
}

TEST(MlpConfig, OrthogonalInitHasOrthonormalRowsOrColumnsTimesTheGain) {
  const MlpPolicyConfig c = Parse({{"type", "mlp"}, {"hidden", {64, 3}}});
  const auto net = c.Net();
  const Eigen::MatrixXd w0 = net->W(0);  // 64 x 4: orthonormal columns times sqrt 2
  EXPECT_NEAR((w0.transpose() * w0 - 2.0 * Eigen::MatrixXd::Identity(4, 4)).norm(), 0, 1e-12);
  const Eigen::MatrixXd w1 = net->W(1);  // 3 x 64: orthonormal rows
  EXPECT_NEAR((w1 * w1.transpose() - 2.0 * Eigen::MatrixXd::Identity(3, 3)).norm(), 0, 1e-12);
  const Eigen::MatrixXd w2 = net->W(2);  // 2 x 3, gain 0.01
  EXPECT_NEAR((w2 * w2.transpose() - 1e-4 * Eigen::MatrixXd::Identity(2, 2)).norm(), 0, 1e-15);
  for (int l = 0; l < 3; ++l) EXPECT_EQ(net->B(l).norm(), 0.0);
  // The same seed, the same weights; another seed, others.
  EXPECT_EQ(Parse({{"type", "mlp"}, {"hidden", {64, 3}}}).params, c.params);
  EXPECT_NE(Parse({{"type", "mlp"}, {"hidden", {64, 3}}, {"init", {{"seed", 2}}}}).params,
            c.params);
}

TEST(MlpConfig, GlorotInitStaysInItsBound) {
  const MlpPolicyConfig c =
      Parse({{"type", "mlp"}, {"hidden", {16}}, {"init", {{"scheme", "glorot"}}}});
  const double bound = std::sqrt(6.0 / (4 + 16));
  const Eigen::MatrixXd w0 = c.Net()->W(0);
  EXPECT_LE(w0.cwiseAbs().maxCoeff(), bound);
  EXPECT_GT(w0.cwiseAbs().maxCoeff(), 0.8 * bound);
}

TEST(MlpConfig, ExplicitLayersAreReadAndTheirShapesChecked) {
  const nlohmann::json layers = {{{"W", {{1, 2, 3, 4}, {5, 6, 7, 8}}}, {"b", {0.5, -0.5}}},
                                 {{"W", {{1, -1}, {2, -2}}}, {"b", {0, 1}}}};
  const MlpPolicyConfig c = Parse({{"type", "mlp"}, {"layers", layers}});
  EXPECT_EQ(c.shape.hidden, std::vector<int>{2});
  EXPECT_EQ(c.params[4], 5.0);   // W0(1, 0)
  EXPECT_EQ(c.params[8], 0.5);   // b0[0]
  EXPECT_EQ(c.params[12], 2.0);  // W1(1, 0): layer 1 starts after 2 x 4 + 2
  EXPECT_TRUE(c.canonical.contains("layers_fingerprint"));
  auto message = [&](const nlohmann::json& j, MlpEnvShape env = Env(4, 2, 1)) {
    try {
      Parse(j, env);
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  nlohmann::json bad = layers;
  bad[1]["W"] = {{1, -1, 0}, {2, -2, 0}};
  EXPECT_EQ(message({{"type", "mlp"}, {"layers", bad}}),
            "envs[0].policy.layers[1].W: expected 2 x 2 (out x in: layer 1 takes layer 0's 2 "
            "outputs, the last layer gives the env's outputs), got 2 x 3");
  EXPECT_EQ(message({{"type", "mlp"}, {"layers", layers}, {"hidden", {2, 2}}}),
            "envs[0].policy.layers: 2 layers given, but hidden [2, 2] makes 3 (one per hidden "
            "layer and the output layer)");
  EXPECT_EQ(message({{"type", "mlp"}, {"activation", "sigmoid"}}),
            "envs[0].policy.activation: unknown activation \"sigmoid\" (known: tanh, relu)");
  EXPECT_EQ(message({{"type", "mlp"}, {"head", "gaussian"}}, Env(4, 2, 0)),
            "envs[0].policy.head: this env's actions are discrete: the head must be \"softmax\"");
  EXPECT_EQ(message({{"type", "mlp"}, {"hidden", {0}}}).substr(0, 26),
            "envs[0].policy.hidden[0]: ");
  EXPECT_EQ(message({{"type", "mlp"}, {"init", {{"scheme", "he"}}}}),
            "envs[0].policy.init.scheme: unknown init scheme \"he\" (known: orthogonal, glorot)");
  EXPECT_EQ(message({{"type", "mlp"}, {"log_std", 0.5}}),
            "envs[0].policy.log_std: only the gaussian head has a log_std");
  EXPECT_EQ(message({{"type", "linear"}}).substr(0, 21), "envs[0].policy.type: ");
}

// On one-hot states the precomputed scores are the network's own.
TEST(OneHotMlp, TablesAreTheNetworksOnOneHotInputs) {
  const int states = 5, actions = 3;
  const MlpShape shape{.inputs = states, .hidden = {7, 6}, .outputs = actions};
  const auto net = std::make_shared<const Mlp>(shape, RandomParams(shape, 0, 31));
  const OneHotMlpPolicy table(*net);
  using Onehot = std::array<double, states>;
  const MlpSoftmaxPolicy<Onehot> direct(net);
  for (int s = 0; s < states; ++s) {
    Onehot o{};
    o[s] = 1.0;
    for (int a = 0; a < actions; ++a) {
      EXPECT_NEAR(table.Prob(s, a), direct.Prob(o, a), 1e-15);
      Eigen::VectorXd want = Eigen::VectorXd::Zero(net->NumParams());
      Eigen::VectorXd got = want, scattered = want;
      direct.AddScore(o, a, 0.7, want);
      table.AddScore(s, a, 0.7, got);
      EXPECT_NEAR((got - want).norm(), 0.0, 1e-14);
      Eigen::VectorXd cells = Eigen::VectorXd::Zero(table.TableSize());
      cells[table.Index(s, a)] = 0.7;
      table.ScatterToGradient(cells, scattered);
      EXPECT_NEAR((scattered - want).norm(), 0.0, 1e-14);
    }
  }
}

}  // namespace
}  // namespace pgvar
