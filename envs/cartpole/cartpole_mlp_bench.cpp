// Network policies (src/policy/mlp_policy.h), 64 x 64 tanh over the cart-pole's observation (in the
// cart-pole's folder: its bench.json states the floor ratio's target):
//   BM_MlpSampleScore/head:H      Sample then AddScore of one step (H: 0 softmax, 1 Gaussian);
//   BM_MlpSampleScoreChannels     the same with the rollout's three weights (1, Rb_t, Db_t) in one
//                                 backward pass, as BatchRollout scores every step;
//   BM_MlpFloor                   the floor: the same matrix-vector products written out bare
//                                 (forward: three products and two tanh; backward: two transposed
//                                 products and the outer products into one gradient), softmax;
//   BM_CartpoleMlpRolloutScore    BatchRollout::Run on the Box2D cart-pole, N = 64, 1 thread;
//   BM_CartpoleMlpGroup           the cell group (none and loo, N = 64), 1 and 2 threads.
// The weights: orthogonal init with output gain 1, so that the policy is not near uniform.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "bench/bench_common.h"
#include "core/rollout.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_groups.h"
#include "policy/mlp_config.h"
#include "policy/mlp_policy.h"

namespace pgvar::bench {
namespace {

MlpPolicyConfig Config(const char* head) {
  const nlohmann::json j = {
      {"type", "mlp"}, {"hidden", {64, 64}}, {"head", head}, {"init", {{"output_gain", 1.0}}}};
  return ParseMlpPolicy(
      j, "bench",
      {.inputs = 4, .actions = 2, .action_dims = 1, .inputs_are = "[x, x_dot, theta, theta_dot]"});
}

// Seconds per step (or per sample-and-score), what the floor ratio is stated in.
void ReportPerStep(benchmark::State& state, double steps) {
  state.counters["seconds_per_step"] =
      benchmark::Counter(steps, benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

std::vector<CartpoleObs> RandomObservations() {
  Stream rng(StreamKey{1, Hash64("mlp bench observations")}, Purpose::kTest, 0, 0);
  std::vector<CartpoleObs> obs(256);
  for (CartpoleObs& o : obs)
    o = {0.5 * rng.Normal(), 0.5 * rng.Normal(), 0.05 * rng.Normal(), 0.5 * rng.Normal()};
  return obs;
}

template <class P>
void SampleScore(benchmark::State& state, const P& policy, int weights) {
  const std::vector<CartpoleObs> obs = RandomObservations();
  Stream rng(StreamKey{1, Hash64("mlp bench")}, Purpose::kTest, 0, 0);
  Eigen::VectorXd s = Eigen::VectorXd::Zero(policy.NumParams()), xi = s, yi = s;
  Eigen::VectorXd* outs[3] = {&s, &xi, &yi};
  size_t k = 0;
  for (auto _ : state) {
    const CartpoleObs& o = obs[k];
    const auto a = policy.Sample(o, rng);
    const double w[3] = {1.0, static_cast<double>(k), 0.5 * static_cast<double>(k)};
    policy.AddScores(o, a, w, outs, weights);
    if (++k == obs.size()) k = 0;
  }
  benchmark::DoNotOptimize(s.data());
  benchmark::DoNotOptimize(xi.data());
  ReportRates(state, static_cast<double>(state.iterations()), 0.0);
  ReportPerStep(state, static_cast<double>(state.iterations()));
}

void BM_MlpSampleScore(benchmark::State& state) {
  if (state.range(0) == 0) {
    const MlpPolicyConfig c = Config("softmax");
    SampleScore(state, MlpSoftmaxPolicy<CartpoleObs>(c.Net()), 1);
  } else {
    const MlpPolicyConfig c = Config("gaussian");
    SampleScore(state, MlpGaussianPolicy<CartpoleObs>(c.Net(), c.LogStd()), 1);
  }
}

void BM_MlpSampleScoreChannels(benchmark::State& state) {
  const MlpPolicyConfig c = Config("softmax");
  SampleScore(state, MlpSoftmaxPolicy<CartpoleObs>(c.Net()), 3);
}

void BM_MlpFloor(benchmark::State& state) {
  const MlpPolicyConfig c = Config("softmax");
  const auto net = c.Net();
  const Eigen::MatrixXd w0 = net->W(0), w1 = net->W(1), w2 = net->W(2);
  const Eigen::VectorXd b0 = net->B(0), b1 = net->B(1), b2 = net->B(2);
  Eigen::MatrixXd g0 = Eigen::MatrixXd::Zero(64, 4), g1 = Eigen::MatrixXd::Zero(64, 64),
                  g2 = Eigen::MatrixXd::Zero(2, 64);
  Eigen::VectorXd gb0 = Eigen::VectorXd::Zero(64), gb1 = gb0, gb2 = Eigen::VectorXd::Zero(2);
  Eigen::VectorXd x(4), h1(64), h2(64), z(2), d2(2), d1(64), d0(64);
  const std::vector<CartpoleObs> obs = RandomObservations();
  Stream rng(StreamKey{1, Hash64("mlp bench")}, Purpose::kTest, 0, 0);
  size_t k = 0;
  for (auto _ : state) {
    const CartpoleObs& o = obs[k];
    x << o[0], o[1], o[2], o[3];
    h1.noalias() = w0 * x;
    h1 = (h1 + b0).array().tanh();
    h2.noalias() = w1 * h1;
    h2 = (h2 + b1).array().tanh();
    z.noalias() = w2 * h2;
    z += b2;
    const double p1 = 1.0 / (1.0 + std::exp(z[0] - z[1]));
    const int a = rng.Uniform() > 1.0 - p1 ? 1 : 0;
    d2 << (a == 0) - (1.0 - p1), (a == 1) - p1;
    g2.noalias() += d2 * h2.transpose();
    gb2 += d2;
    d1.noalias() = w2.transpose() * d2;
    d1.array() *= 1.0 - h2.array().square();
    g1.noalias() += d1 * h1.transpose();
    gb1 += d1;
    d0.noalias() = w1.transpose() * d1;
    d0.array() *= 1.0 - h1.array().square();
    g0.noalias() += d0 * x.transpose();
    gb0 += d0;
    if (++k == obs.size()) k = 0;
  }
  benchmark::DoNotOptimize(g0.data());
  benchmark::DoNotOptimize(g1.data());
  benchmark::DoNotOptimize(g2.data());
  ReportRates(state, static_cast<double>(state.iterations()), 0.0);
  ReportPerStep(state, static_cast<double>(state.iterations()));
}

void BM_CartpoleMlpRolloutScore(benchmark::State& state) {
  const MlpPolicyConfig c = Config("softmax");
  const MlpSoftmaxPolicy<CartpoleObs> policy(c.Net());
  Cartpole env;
  const double steps = RunRolloutLayer(state, env, policy, static_cast<int>(state.range(0)),
                                       "pgvar_bench|cartpole mlp rollout");
  ReportPerStep(state, steps);
}

void BM_CartpoleMlpGroup(benchmark::State& state) {
  const MlpPolicyConfig c = Config("softmax");
  const MlpSoftmaxPolicy<CartpoleObs> policy(c.Net());
  const Eigen::VectorXd truth = Eigen::VectorXd::Constant(policy.NumParams(), 0.01);
  GroupBody(state, "cartpole mlp", kGroupEpisodes / 8, truth, [&](const GroupPlan& plan) {
    return RunGroup<Cartpole>(plan, policy, std::function<Cartpole()>([] { return Cartpole(); }));
  });
}

}  // namespace

void RegisterMlpBenchmarks(const Options& o) {
  Iters(benchmark::RegisterBenchmark("BM_MlpSampleScore", BM_MlpSampleScore), o, 1 << 12)
      ->ArgName("head")
      ->Arg(0)
      ->Arg(1);
  Iters(benchmark::RegisterBenchmark("BM_MlpSampleScoreChannels", BM_MlpSampleScoreChannels), o,
        1 << 12);
  Iters(benchmark::RegisterBenchmark("BM_MlpFloor", BM_MlpFloor), o, 1 << 12);
  Iters(benchmark::RegisterBenchmark("BM_CartpoleMlpRolloutScore", BM_CartpoleMlpRolloutScore), o,
        4)
      ->ArgName("batch")
      ->Arg(64);
  Iters(benchmark::RegisterBenchmark("BM_CartpoleMlpGroup", BM_CartpoleMlpGroup), o, 1)
      ->ArgNames({"rtg", "baseline", "batch", "threads"})
      ->ArgsProduct({{0}, {0, 1}, {64}, {1, 2}})
      ->UseRealTime()
      ->Unit(benchmark::kMillisecond);
}
PGVAR_BENCHMARKS(10, RegisterMlpBenchmarks);

}  // namespace pgvar::bench
