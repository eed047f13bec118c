// Whether batching pays for a 64 x 64 tanh network (the question of issue 30, measured here,
// not yet used by the rollout):
//   BM_MlpStepwiseChannels    the rollout's way: per step a forward pass, the deltas, and the
//                             outer products into the three sums S, X, Y (weights 1, Rb_t, Db_t);
//   BM_MlpBatchedChannels     per step the forward pass and the deltas only, kept in matrices;
//                             the three sums at the end of the batch as matrix-matrix products,
//                             sum_t w_t delta_t h_t^T = (Delta diag(w)) H^T, one per layer and sum;
//   BM_MlpLockStepForward     the forward pass of 64 states at once (episodes stepped in
//                             lock-step), per state, against BM_MlpStepwiseForward, one at a time.
// All per step, on the same 1024 random observations and actions.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <cmath>
#include <vector>

#include "bench/bench_common.h"
#include "policy/mlp_config.h"

namespace pgvar::bench {
namespace {

constexpr int kSteps = 1024, kHidden = 64, kIn = 4;

struct Net {
  Eigen::MatrixXd w0, w1, w2;
  Eigen::VectorXd b0, b1, b2;
};

Net MakeNet() {
  const MlpPolicyConfig c = ParseMlpPolicy(
      {{"type", "mlp"}, {"hidden", {kHidden, kHidden}}, {"init", {{"output_gain", 1.0}}}}, "bench",
      {.inputs = kIn, .actions = 2, .action_dims = 1, .inputs_are = ""});
  const auto m = c.Net();
  return {m->W(0), m->W(1), m->W(2), m->B(0), m->B(1), m->B(2)};
}

struct Batch {
  Eigen::MatrixXd x;  // kIn x kSteps
  std::vector<int> a;
  Eigen::VectorXd rb, db;
};

Batch MakeBatch() {
  Stream rng(StreamKey{1, Hash64("mlp batched bench")}, Purpose::kTest, 0, 0);
  Batch b{Eigen::MatrixXd(kIn, kSteps), std::vector<int>(kSteps), Eigen::VectorXd(kSteps),
          Eigen::VectorXd(kSteps)};
  for (int t = 0; t < kSteps; ++t) {
    for (int i = 0; i < kIn; ++i) b.x(i, t) = 0.5 * rng.Normal();
    b.a[t] = static_cast<int>(rng.Bits() & 1);
    b.rb[t] = t % 21;
    b.db[t] = 0.5 * (t % 21);
  }
  return b;
}

// Eigen splits matrix-matrix products over OpenMP's threads unless told not to: the batched
// products here run on one, as the rollout's thread would (main() of pgvar sets one for all).
class OneEigenThread {
 public:
  OneEigenThread() : before_(Eigen::nbThreads()) { Eigen::setNbThreads(1); }
  ~OneEigenThread() { Eigen::setNbThreads(before_); }
  OneEigenThread(const OneEigenThread&) = delete;
  OneEigenThread& operator=(const OneEigenThread&) = delete;

 private:
  int before_;
};

void ReportSteps(benchmark::State& state) {
  state.counters["seconds_per_step"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * kSteps,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_MlpStepwiseChannels(benchmark::State& state) {
  const OneEigenThread one;
  const Net n = MakeNet();
  const Batch b = MakeBatch();
  Eigen::MatrixXd g0[3], g1[3], g2[3];
  for (int k = 0; k < 3; ++k) {
    g0[k].setZero(kHidden, kIn);
    g1[k].setZero(kHidden, kHidden);
    g2[k].setZero(2, kHidden);
  }
  Eigen::VectorXd x(kIn), h1(kHidden), h2(kHidden), z(2), d2(2), d1(kHidden), d0(kHidden),
      s(kHidden);
  for (auto _ : state) {
    for (int t = 0; t < kSteps; ++t) {
      x = b.x.col(t);
      h1.noalias() = n.w0 * x;
      h1 = (h1 + n.b0).array().tanh();
      h2.noalias() = n.w1 * h1;
      h2 = (h2 + n.b1).array().tanh();
      z.noalias() = n.w2 * h2;
      z += n.b2;
      const double p1 = 1.0 / (1.0 + std::exp(z[0] - z[1]));
      d2 << (b.a[t] == 0) - (1.0 - p1), (b.a[t] == 1) - p1;
      d1.noalias() = n.w2.transpose() * d2;
      d1.array() *= 1.0 - h2.array().square();
      d0.noalias() = n.w1.transpose() * d1;
      d0.array() *= 1.0 - h1.array().square();
      const double w[3] = {1.0, b.rb[t], b.db[t]};
      for (int k = 0; k < 3; ++k) {
        g2[k].noalias() += (w[k] * d2) * h2.transpose();
        s.noalias() = w[k] * d1;
        g1[k].noalias() += s * h1.transpose();
        s.noalias() = w[k] * d0;
        g0[k].noalias() += s * x.transpose();
      }
    }
  }
  for (int k = 0; k < 3; ++k) benchmark::DoNotOptimize(g1[k].data());
  ReportSteps(state);
}

void BM_MlpBatchedChannels(benchmark::State& state) {
  const OneEigenThread one;
  const Net n = MakeNet();
  const Batch b = MakeBatch();
  Eigen::MatrixXd g0[3], g1[3], g2[3];
  for (int k = 0; k < 3; ++k) {
    g0[k].setZero(kHidden, kIn);
    g1[k].setZero(kHidden, kHidden);
    g2[k].setZero(2, kHidden);
  }
  Eigen::MatrixXd h1(kHidden, kSteps), h2(kHidden, kSteps), d2(2, kSteps), d1(kHidden, kSteps),
      d0(kHidden, kSteps), scaled(kHidden, kSteps), scaled2(2, kSteps);
  Eigen::VectorXd z(2);
  for (auto _ : state) {
    for (int t = 0; t < kSteps; ++t) {  // the forward pass stays per step: the env needs a_t
      h1.col(t).noalias() = n.w0 * b.x.col(t);
      h1.col(t) = (h1.col(t) + n.b0).array().tanh();
      h2.col(t).noalias() = n.w1 * h1.col(t);
      h2.col(t) = (h2.col(t) + n.b1).array().tanh();
      z.noalias() = n.w2 * h2.col(t);
      z += n.b2;
      const double p1 = 1.0 / (1.0 + std::exp(z[0] - z[1]));
      d2(0, t) = (b.a[t] == 0) - (1.0 - p1);
      d2(1, t) = (b.a[t] == 1) - p1;
    }
    d1.noalias() = n.w2.transpose() * d2;  // the deltas of all steps at once
    d1.array() *= 1.0 - h2.array().square();
    d0.noalias() = n.w1.transpose() * d1;
    d0.array() *= 1.0 - h1.array().square();
    for (int k = 0; k < 3; ++k) {
      if (k == 0) {
        g2[k].noalias() += d2 * h2.transpose();
        g1[k].noalias() += d1 * h1.transpose();
        g0[k].noalias() += d0 * b.x.transpose();
        continue;
      }
      const Eigen::VectorXd& w = k == 1 ? b.rb : b.db;
      scaled2.noalias() = d2 * w.asDiagonal();
      g2[k].noalias() += scaled2 * h2.transpose();
      scaled.noalias() = d1 * w.asDiagonal();
      g1[k].noalias() += scaled * h1.transpose();
      scaled.noalias() = d0 * w.asDiagonal();
      g0[k].noalias() += scaled * b.x.transpose();
    }
  }
  for (int k = 0; k < 3; ++k) benchmark::DoNotOptimize(g1[k].data());
  ReportSteps(state);
}

void BM_MlpStepwiseForward(benchmark::State& state) {
  const OneEigenThread one;
  const Net n = MakeNet();
  const Batch b = MakeBatch();
  Eigen::VectorXd h1(kHidden), h2(kHidden), z(2);
  double sum = 0;
  for (auto _ : state) {
    for (int t = 0; t < kSteps; ++t) {
      h1.noalias() = n.w0 * b.x.col(t);
      h1 = (h1 + n.b0).array().tanh();
      h2.noalias() = n.w1 * h1;
      h2 = (h2 + n.b1).array().tanh();
      z.noalias() = n.w2 * h2;
      sum += z[0];
    }
  }
  benchmark::DoNotOptimize(sum);
  ReportSteps(state);
}

void BM_MlpLockStepForward(benchmark::State& state) {
  const OneEigenThread one;
  constexpr int kLanes = 64;  // episodes stepped together
  const Net n = MakeNet();
  const Batch b = MakeBatch();
  Eigen::MatrixXd h1(kHidden, kLanes), h2(kHidden, kLanes), z(2, kLanes);
  double sum = 0;
  for (auto _ : state) {
    for (int t = 0; t < kSteps; t += kLanes) {
      h1.noalias() = n.w0 * b.x.middleCols(t, kLanes);
      h1 = (h1.colwise() + n.b0).array().tanh();
      h2.noalias() = n.w1 * h1;
      h2 = (h2.colwise() + n.b1).array().tanh();
      z.noalias() = n.w2 * h2;
      sum += z(0, 0);
    }
  }
  benchmark::DoNotOptimize(sum);
  ReportSteps(state);
}

}  // namespace

void RegisterMlpBatchedBenchmarks(const Options& o) {
  for (auto [name, fn] : {std::pair{"BM_MlpStepwiseChannels", &BM_MlpStepwiseChannels},
                          std::pair{"BM_MlpBatchedChannels", &BM_MlpBatchedChannels},
                          std::pair{"BM_MlpStepwiseForward", &BM_MlpStepwiseForward},
                          std::pair{"BM_MlpLockStepForward", &BM_MlpLockStepForward}})
    Iters(benchmark::RegisterBenchmark(name, fn), o, 8)->Unit(benchmark::kMicrosecond);
}
PGVAR_BENCHMARKS(10, RegisterMlpBatchedBenchmarks);

}  // namespace pgvar::bench
