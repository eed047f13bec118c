// The safety net under the closed-form estimators: every variant computed NAIVELY, step by step,
// from stored trajectories, against the production path (BatchRollout::Run reducing a batch to
// BatchSums, then Estimate), to rounding.
//
// The naive side replays each episode of a batch on the stream the rollout gives it, (key,
// kBatch, replicate, episode), in the rollout's order of draws (Reset, then Sample and Step per
// step), and stores states, actions, rewards and the scores s_t = grad log pi(a_t | s_t) (the
// policy's AddScore into a zero vector). From those it evaluates the textbook formulas of
// src/model/oracle.h and README.md ("Baselines"), with offset c added to every reward:
//   R = sum_k gamma^k (r_k + c),  w_t = sum_{k>=t} gamma^k (r_k + c)  (both from t = 0),
//   g = (1/N) sum_i sum_t s_t (u_t - b_t),  u_t = R_i (full return) or w_t (reward-to-go),
// each baseline b_t from its definition, with no use of the production sums. The fitted value
// baselines refit from their own trajectories: one-hot (s, t) as the mean target per cell, dense
// (the cart-pole) as the ridge least-squares problem solved by QR of the augmented system, not
// through normal equations. fitted_value's independent batch is replayed from its own streams
// (key, kFitBatch, replicate, episode).
//
// Each variant's production estimate is taken twice, from a rollout gathering every need and from
// one gathering only the variant's own (NeedsOf({v}), a group of that variant alone), and, for the
// chain and the bandit, a third time through the sweep itself (MeasureGroup's kept estimates).
//
// Tolerance: |naive - production| <= kRelTol * max(1, scale) per component, scale the summed
// magnitude of the terms, (1/N) sum_{i,t} |s_t|_inf (|u_t| + |b_t|). The worst ratio seen is
// printed, the dense fits (whose coefficients carry the conditioning of their normal equations)
// apart from the closed forms.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include "core/baseline.h"
#include "core/estimator.h"
#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/bandit/bandit.h"
#include "envs/bandit/bandit_groups.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/linear_policy.h"
#include "envs/chain/chain.h"
#include "envs/chain/chain_groups.h"
#include "envs/chain/chain_oracle.h"
#include "model/env_model.h"
#include "sweep/sweep.h"
#include "testing/naive_replay.h"

namespace pgvar {
namespace {

constexpr double kRelTol = 1e-10;
constexpr double kConstantBaseline = 3.5;
// -1 zeroes every cart-pole reward (each is 1).
const std::vector<double> kOffsets = {0.0, 10.0, 100.0, -1.0};
const std::vector<int> kBatchSizes = {1, 2, 5};
const std::vector<uint64_t> kReplicates = {0, 1, 17};

// The largest |naive - production| / scale seen by this binary, per tolerance class.
double g_worst_exact = 0.0;
double g_worst_dense = 0.0;
double g_worst_abs = 0.0;  // the largest |naive - production| itself

// w_t = sum_{k>=t} gamma^k (r_k + c) for every t of an episode, straight from the definition.
template <class Ep>
std::vector<double> RewardsToGo(const Ep& ep, double gamma, double c,
                                bool discount_from_t = false) {
  std::vector<double> w(ep.Steps(), 0.0);
  for (int t = 0; t < ep.Steps(); ++t)
    for (int k = t; k < ep.Steps(); ++k)
      w[t] += std::pow(gamma, discount_from_t ? k - t : k) * (ep.rewards[k] + c);
  return w;
}

// The dense features of the cart-pole's fitted value (value_fit.h, DenseValueFeatures), written out
// again: [1, tau, tau^2, s_1 .. s_K, s_i s_j for i <= j], tau = t / horizon.
template <size_t K>
Eigen::VectorXd DenseFeatures(const std::array<double, K>& s, int t, int horizon) {
  std::vector<double> phi = {1.0, static_cast<double>(t) / horizon};
  phi.push_back(phi[1] * phi[1]);
  for (size_t i = 0; i < K; ++i) phi.push_back(s[i]);
  for (size_t i = 0; i < K; ++i)
    for (size_t j = i; j < K; ++j) phi.push_back(s[i] * s[j]);
  return Eigen::Map<Eigen::VectorXd>(phi.data(), static_cast<Eigen::Index>(phi.size()));
}

// Deliberately wrong naive formulas, to show that the comparison can fail.
enum class Mutation {
  kNone,
  kBatchMeanWithoutSelf,  // batch_mean over the other episodes only
  kDiscountFromT,         // w_t discounted from step t instead of from 0
  kTimeWithSelf,          // time baseline including the episode itself
};

struct Naive {
  Eigen::VectorXd g;
  double scale = 0.0;
};

// The fitted value b(t, s) of one fit batch at offset c.
template <class Obs>
class NaiveFit {
 public:
  template <class Ep>
  NaiveFit(const std::vector<Ep>& batch, double gamma, double c, int horizon) : horizon_(horizon) {
    if constexpr (std::is_same_v<Obs, int>) {
      // One-hot (state, t): the mean target of each visited cell, 0 for the others.
      for (const Ep& ep : batch) {
        const std::vector<double> w = RewardsToGo(ep, gamma, c);
        for (int t = 0; t < ep.Steps(); ++t) {
          auto& [sum, count] = cells_[{t, ep.obs[t]}];
          sum += w[t];
          count += 1;
        }
      }
    } else {
      // Ridge least squares: min |Phi beta - y|^2 + sum_k lambda_k A_kk beta_k^2 with
      // A_kk = sum phi_k^2, lambda_k = 1e-9 for the intercept and time features and
      // 100 / (steps) for the state features (value_fit.h, DenseFit), as an augmented least-squares
      // problem [Phi; diag(sqrt(lambda_k A_kk))] beta = [y; 0], solved by QR.
      std::vector<Eigen::VectorXd> rows;
      std::vector<double> y;
      for (const Ep& ep : batch) {
        const std::vector<double> w = RewardsToGo(ep, gamma, c);
        for (int t = 0; t < ep.Steps(); ++t) {
          rows.push_back(DenseFeatures(ep.obs[t], t, horizon_));
          y.push_back(w[t]);
        }
      }
      const int m = static_cast<int>(rows.size());
      const int f = static_cast<int>(rows.at(0).size());
      Eigen::MatrixXd a = Eigen::MatrixXd::Zero(m + f, f);
      Eigen::VectorXd b = Eigen::VectorXd::Zero(m + f);
      for (int r = 0; r < m; ++r) {
        a.row(r) = rows[r].transpose();
        b[r] = y[r];
      }
      for (int k = 0; k < f; ++k) {
        const double akk = a.col(k).head(m).squaredNorm();
        const double lambda = k < 3 ? 1e-9 : 100.0 / m;
        a(m + k, k) = std::sqrt(lambda * akk);
      }
      beta_ = a.colPivHouseholderQr().solve(b);
    }
  }

  double operator()(int t, const Obs& s) const {
    if constexpr (std::is_same_v<Obs, int>) {
      const auto it = cells_.find({t, s});
      return it == cells_.end() ? 0.0 : it->second.first / it->second.second;
    } else {
      return DenseFeatures(s, t, horizon_).dot(beta_);
    }
  }

 private:
  int horizon_;
  std::map<std::pair<int, int>, std::pair<double, double>> cells_;
  Eigen::VectorXd beta_;
};

// The batch estimate of `v` by the textbook formula. `fit` is the fit batch for fitted_value;
// `optimal_b` the oracle's b*; `oracle` for the value baseline (may be null otherwise).
template <class Ep>
Naive NaiveEstimate(const std::vector<Ep>& batch, const std::vector<Ep>& fit, const Variant& v,
                    double gamma, int horizon, double optimal_b, const ExactOracle* oracle,
                    Mutation mutation = Mutation::kNone) {
  using Obs = std::decay_t<decltype(batch[0].obs[0])>;
  const int n = static_cast<int>(batch.size());
  const int p = static_cast<int>(batch[0].scores[0].size());
  const double c = v.offset;
  std::vector<std::vector<double>> w(n);
  std::vector<double> ret(n);
  std::vector<Eigen::VectorXd> s_sum(n, Eigen::VectorXd::Zero(p)), q(n, Eigen::VectorXd::Zero(p));
  for (int i = 0; i < n; ++i) {
    w[i] = RewardsToGo(batch[i], gamma, c, mutation == Mutation::kDiscountFromT);
    ret[i] = RewardsToGo(batch[i], gamma, c)[0];
  }
  auto u = [&](int i, int t) { return v.reward_to_go ? w[i][t] : ret[i]; };
  for (int i = 0; i < n; ++i)
    for (int t = 0; t < batch[i].Steps(); ++t) {
      s_sum[i] += batch[i].scores[t];
      q[i] += batch[i].scores[t] * u(i, t);
    }

  double total_return = 0.0;
  for (double r : ret) total_return += r;
  double optimal_batch = 0.0;
  if (v.baseline.kind == BaselineKind::kOptimalBatch) {
    double num = 0.0, den = 0.0;
    for (int i = 0; i < n; ++i) {
      num += s_sum[i].dot(q[i]);
      den += s_sum[i].squaredNorm();
    }
    optimal_batch = den > 0 ? num / den : 0.0;
  }
  std::optional<NaiveFit<Obs>> fitted;
  if (v.baseline.kind == BaselineKind::kFittedValue) fitted.emplace(fit, gamma, c, horizon);
  if (v.baseline.kind == BaselineKind::kFittedValueSameBatch)
    fitted.emplace(batch, gamma, c, horizon);

  auto baseline = [&](int i, int t) -> double {
    switch (v.baseline.kind) {
      case BaselineKind::kNone:
        return 0.0;
      case BaselineKind::kConstant:
        return v.baseline.value;
      case BaselineKind::kBatchMean:
        if (mutation == Mutation::kBatchMeanWithoutSelf) return (total_return - ret[i]) / (n - 1);
        return total_return / n;
      case BaselineKind::kLoo:
        return (total_return - ret[i]) / (n - 1);
      case BaselineKind::kOptimal:
        return optimal_b;
      case BaselineKind::kOptimalBatch:
        return optimal_batch;
      case BaselineKind::kTime: {
        // The other episodes' reward-to-go at step t, 0 for those already over.
        double sum = 0.0;
        for (int j = 0; j < n; ++j)
          if ((j != i || mutation == Mutation::kTimeWithSelf) && t < batch[j].Steps())
            sum += w[j][t];
        return sum / (n - 1);
      }
      case BaselineKind::kValue:
        if constexpr (std::is_same_v<Obs, int>) {
          return std::pow(gamma, t) * oracle->StateValue(t, batch[i].obs[t], c);
        } else {
          ADD_FAILURE() << "value baseline on a non-tabular env";
          return 0.0;
        }
      case BaselineKind::kFittedValue:
      case BaselineKind::kFittedValueSameBatch:
        return (*fitted)(t, batch[i].obs[t]);
    }
    ADD_FAILURE() << "unknown baseline";
    return 0.0;
  };

  Naive out{.g = Eigen::VectorXd::Zero(p), .scale = 0.0};
  for (int i = 0; i < n; ++i)
    for (int t = 0; t < batch[i].Steps(); ++t) {
      const double ut = u(i, t), bt = baseline(i, t);
      out.g += batch[i].scores[t] * (ut - bt);
      out.scale += batch[i].scores[t].cwiseAbs().maxCoeff() * (std::abs(ut) + std::abs(bt));
    }
  out.g /= n;
  out.scale /= n;
  return out;
}

// gamma^t V_t(s) at offset 0 and its offset coefficient (as the sweep builds it for the rollout).
ValueTable MakeValueTable(const ExactOracle& o, int states, int horizon, double gamma) {
  ValueTable v;
  v.states = states;
  double disc = 1.0;
  for (int t = 0; t < horizon; ++t, disc *= gamma)
    for (int s = 0; s < states; ++s) {
      const double v0 = o.StateValue(t, s, 0.0);
      v.v0.push_back(disc * v0);
      v.v1.push_back(disc * (o.StateValue(t, s, 1.0) - v0));
    }
  return v;
}

// The basic sums of a batch, straight from its stored episodes, against the rollout's: the test
// replays the very episodes the rollout ran.
template <class Ep>
void ExpectSameEpisodes(const std::vector<Ep>& batch, double gamma, const BatchSums& sums) {
  const int p = static_cast<int>(batch[0].scores[0].size());
  double steps = 0, sum_r = 0, sum_d = 0, nn = 0, scale_r = 0, scale_d = 0;
  Eigen::VectorXd a1 = Eigen::VectorXd::Zero(p), a_r = a1, x = a1, y = a1;
  for (const Ep& ep : batch) {
    steps += ep.Steps();
    double r = 0, d = 0;
    Eigen::VectorXd s = Eigen::VectorXd::Zero(p);
    for (int t = 0; t < ep.Steps(); ++t) {
      x += ep.scores[t] * r;  // Rb_t, the return before step t
      y += ep.scores[t] * d;
      s += ep.scores[t];
      r += std::pow(gamma, t) * ep.rewards[t];
      d += std::pow(gamma, t);
      scale_r += std::abs(ep.rewards[t]);
      scale_d += 1;
    }
    sum_r += r;
    sum_d += d;
    a1 += s;
    a_r += r * s;
    nn += s.squaredNorm();
  }
  ASSERT_EQ(sums.episodes, static_cast<int>(batch.size()));
  ASSERT_EQ(sums.steps, steps);
  EXPECT_NEAR(sums.sum_r, sum_r, kRelTol * std::max(1.0, scale_r));
  EXPECT_NEAR(sums.sum_d, sum_d, kRelTol * scale_d);
  const double vec_tol = kRelTol * std::max(1.0, scale_r) * std::max(1.0, steps);
  EXPECT_LE((sums.a1 - a1).lpNorm<Eigen::Infinity>(), kRelTol * std::max(1.0, steps));
  EXPECT_LE((sums.a_r - a_r).lpNorm<Eigen::Infinity>(), vec_tol);
  EXPECT_LE((sums.x - x).lpNorm<Eigen::Infinity>(), vec_tol);
  EXPECT_LE((sums.y - y).lpNorm<Eigen::Infinity>(), kRelTol * steps * steps);
  EXPECT_NEAR(sums.nn, nn, kRelTol * std::max(1.0, nn));  // every need is gathered
}

// What an env offers the test.
struct EnvCase {
  std::string name;
  StreamKey key;
  const ExactOracle* oracle = nullptr;  // value and optimal where set
  int fit_states = 0;                   // one-hot fit; 0 for the dense fit
  std::vector<BaselineKind> baselines;
  bool dense_fit = false;  // the fitted baselines are dense (reported apart)
};

std::vector<BaselineKind> AllBaselines() {
  return {BaselineKind::kNone,        BaselineKind::kConstant,
          BaselineKind::kBatchMean,   BaselineKind::kLoo,
          BaselineKind::kOptimal,     BaselineKind::kOptimalBatch,
          BaselineKind::kTime,        BaselineKind::kValue,
          BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch};
}

// Every variant of these baselines: both weightings, every offset of kOffsets.
std::vector<Variant> EveryVariant(const std::vector<BaselineKind>& kinds) {
  std::vector<Variant> variants;
  for (BaselineKind kind : kinds)
    for (bool rtg : {false, true})
      for (double offset : kOffsets)
        variants.push_back(
            {.baseline = {.kind = kind,
                          .value = kind == BaselineKind::kConstant ? kConstantBaseline : 0.0},
             .reward_to_go = rtg,
             .offset = offset});
  return variants;
}

// What a CheckEquivalence run covered.
struct Coverage {
  int compared = 0;     // variant estimates compared (each twice: all needs, own needs)
  int ended_early = 0;  // episodes that terminated before MaxSteps()
  int truncated = 0;    // episodes that ran all MaxSteps() steps
};

// Every variant of `c` at every batch size, replicate and offset: production (with every need
// gathered, and with only the variant's own needs, as a group of that variant alone) against the
// naive estimate.
template <class E, class P>
Coverage CheckEquivalence(const EnvCase& c, const std::function<E()>& make_env, const P& policy) {
  using Obs = typename E::Observation;
  using Action = typename E::Action;
  E env = make_env(), replay_env = make_env();
  const double gamma = env.Discount();
  const int horizon = env.MaxSteps();
  std::optional<ValueTable> table;
  if (c.oracle != nullptr && std::is_same_v<Obs, int>)
    table = MakeValueTable(*c.oracle, c.fit_states, horizon, gamma);
  const ValueTable* value = table ? &*table : nullptr;
  const std::vector<Variant> variants = EveryVariant(c.baselines);
  const BatchRollout<E, P> all(policy, NeedsOf(variants), value, c.fit_states);

  Coverage cov;
  RolloutScratch<Obs, Action> scratch;
  BatchSums sums, own_sums;
  Eigen::VectorXd g;
  for (int n : kBatchSizes)
    for (uint64_t r : kReplicates) {
      all.Run(env, c.key, r, n, scratch, sums);
      const auto batch = Replay(replay_env, policy, c.key, Purpose::kBatch, r, n);
      const auto fit = Replay(replay_env, policy, c.key, Purpose::kFitBatch, r, n);
      ExpectSameEpisodes(batch, gamma, sums);
      for (const auto& ep : batch) ++(ep.Steps() < horizon ? cov.ended_early : cov.truncated);
      for (const Variant& v : variants) {
        if (n < MinBatchSize(v.baseline.kind)) continue;
        const double b_star = v.baseline.kind == BaselineKind::kOptimal
                                  ? c.oracle->OptimalBaseline(v.reward_to_go, v.offset)
                                  : 0.0;
        const Naive naive = NaiveEstimate(batch, fit, v, gamma, horizon, b_star, c.oracle);
        const bool fitted = v.baseline.kind == BaselineKind::kFittedValue ||
                            v.baseline.kind == BaselineKind::kFittedValueSameBatch;
        const bool dense = c.dense_fit && fitted;
        const double tol = kRelTol * std::max(naive.scale, 1.0);
        const std::string what =
            fmt::format("{} N={} replicate={} {} {} c={}", c.name, n, r, BaselineLabel(v.baseline),
                        v.reward_to_go ? "reward-to-go" : "full", v.offset);
        Estimate(sums, v, b_star, g);
        double diff = (g - naive.g).lpNorm<Eigen::Infinity>();
        EXPECT_LE(diff, tol) << what << " (all needs)\n production " << g.transpose()
                             << "\n naive      " << naive.g.transpose();
        // The same variant in a group of its own: only its own sums gathered.
        const BatchRollout<E, P> own(policy, NeedsOf({v}), value, c.fit_states);
        own.Run(env, c.key, r, n, scratch, own_sums);
        Estimate(own_sums, v, b_star, g);
        const double own_diff = (g - naive.g).lpNorm<Eigen::Infinity>();
        EXPECT_LE(own_diff, tol) << what << " (own needs)\n production " << g.transpose()
                                 << "\n naive      " << naive.g.transpose();
        double& worst = dense ? g_worst_dense : g_worst_exact;
        worst = std::max(
            {worst, diff / std::max(naive.scale, 1.0), own_diff / std::max(naive.scale, 1.0)});
        g_worst_abs = std::max({g_worst_abs, diff, own_diff});
        ++cov.compared;
      }
    }
  std::printf(
      "[ %s ] %d variant estimates compared on %d episodes (%d ended early, %d truncated); "
      "worst |naive - production| / scale so far: %.3g (closed forms), %.3g (dense fits); "
      "largest |naive - production| %.3g\n",
      c.name.c_str(), cov.compared, cov.ended_early + cov.truncated, cov.ended_early, cov.truncated,
      g_worst_exact, g_worst_dense, g_worst_abs);
  return cov;
}

ChainDef DiscountedChain() {
  Eigen::MatrixXd logits(4, 2);
  logits << 0.3, -0.2, -0.5, 0.4, 0.1, 0.9, -0.7, 0.2;
  return {.states = 4,
          .slip = 0.15,
          .step_reward = 0.5,
          .large = 8.0,
          .small = 1.5,
          .horizon = 12,
          .discount = 0.9,
          .logits = logits};
}

BanditDef GaussianBandit() {
  return {.means = {0.0, 0.5, 1.0, -0.3},
          .stddev = {1.0, 0.5, 2.0, 1.0},
          .rewards = BanditRewards::kGaussian,
          .logits = {0.2, -0.4, 0.1, 0.6}};
}

EnvCase TabularCase(std::string name, const ExactOracle& oracle, int states) {
  return {.name = name,
          .key = {20240917, Hash64("estimator_equivalence|" + name)},
          .oracle = &oracle,
          .fit_states = states,
          .baselines = AllBaselines()};
}

// The cart-pole's variants: no oracle, so neither value nor optimal.
EnvCase CartpoleCase(std::string name) {
  return {.name = name,
          .key = {20240917, Hash64("estimator_equivalence|" + name)},
          .oracle = nullptr,
          .fit_states = 0,
          .baselines = {BaselineKind::kNone, BaselineKind::kConstant, BaselineKind::kBatchMean,
                        BaselineKind::kLoo, BaselineKind::kOptimalBatch, BaselineKind::kTime,
                        BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch},
          .dense_fit = true};
}

TEST(EstimatorEquivalence, DefaultChainEveryVariant) {
  const ChainDef def;
  const ChainOracle oracle(def);
  const TabularSoftmax policy(ChainLogits(def));
  const Coverage cov = CheckEquivalence<ChainEnv>(
      TabularCase("chain", oracle, def.states), [&] { return ChainEnv(def); }, policy);
  // replicates x offsets x weightings x (10 baselines x 3 batch sizes - loo and time at N = 1)
  EXPECT_EQ(cov.compared,
            static_cast<int>(kReplicates.size() * kOffsets.size()) * 2 * (10 * 3 - 2));
}

TEST(EstimatorEquivalence, DiscountedChainWithLogitsEveryVariant) {
  const ChainDef def = DiscountedChain();
  const ChainOracle oracle(def);
  const TabularSoftmax policy(ChainLogits(def));
  const Coverage cov = CheckEquivalence<ChainEnv>(
      TabularCase("chain_discounted", oracle, def.states), [&] { return ChainEnv(def); }, policy);
  EXPECT_GT(cov.compared, 0);
}

TEST(EstimatorEquivalence, GaussianBanditEveryVariant) {
  const BanditDef def = GaussianBandit();
  const BanditOracle oracle(def);
  const Coverage cov = CheckEquivalence<BanditEnv>(
      TabularCase("bandit", oracle, 1), [&] { return BanditEnv(def); }, BanditPolicy(def));
  EXPECT_GT(cov.compared, 0);
}

TEST(EstimatorEquivalence, BernoulliBanditEveryVariant) {
  const BanditDef def{.means = {0.1, 0.5, 0.9},
                      .stddev = {},
                      .rewards = BanditRewards::kBernoulli,
                      .logits = {0.5, -0.2, 0.0}};
  const BanditOracle oracle(def);
  const Coverage cov = CheckEquivalence<BanditEnv>(
      TabularCase("bandit_bernoulli", oracle, 1), [&] { return BanditEnv(def); },
      BanditPolicy(def));
  EXPECT_GT(cov.compared, 0);
}

TEST(EstimatorEquivalence, CartpoleSoftmax) {
  // Non-zero weights, so that the score depends on the state.
  LinearSoftmaxPolicy::Weights w;
  w << 0.1, -0.2, 0.5, -0.3, 0.05, -0.1, 0.2, -0.5, 0.3, -0.05;
  const LinearSoftmaxPolicy policy(w);
  const Coverage cov = CheckEquivalence<Cartpole>(
      CartpoleCase("cartpole"), [] { return Cartpole(); }, policy);
  EXPECT_GT(cov.ended_early, 0);
}

TEST(EstimatorEquivalence, CartpoleSoftmaxTruncated) {
  // A horizon some episodes reach and some do not: truncated and terminated episodes in one batch
  // (the time baseline counts an episode that is over as 0).
  const LinearSoftmaxPolicy policy;
  const Coverage cov = CheckEquivalence<Cartpole>(
      CartpoleCase("cartpole_short"), [] { return Cartpole(CartpoleDef{.max_steps = 15}); },
      policy);
  EXPECT_GT(cov.ended_early, 0);
  EXPECT_GT(cov.truncated, 0);
}

TEST(EstimatorEquivalence, CartpoleGaussian) {
  CartpoleFeatures w;
  w << 0.5, 1.0, 8.0, 1.5, 0.2;
  const GaussianLinearPolicy policy(w, 1.0);
  const Coverage cov = CheckEquivalence<CartpoleContinuous>(
      CartpoleCase("cartpole_gaussian"), [] { return CartpoleContinuous(); }, policy);
  EXPECT_GT(cov.compared, 0);
}

// The sweep's own path, MeasureGroup (its stream key, its value table, the needs and b* it gives
// each variant, RunGroup on two threads), against the naive estimates of the same batches: the
// kept replicate estimates are the production numbers. `model` and (def, oracle, policy) describe
// the same env.
template <class E>
void CheckSweepPath(const EnvModel& model, const std::function<E()>& make_env,
                    const TabularSoftmax& policy, const ExactOracle& oracle) {
  const std::vector<Variant> variants = EveryVariant(AllBaselines());
  E env = make_env();
  const uint64_t seed = 99;
  const int64_t replicates = 3;
  for (int n : {2, 5}) {
    const std::vector<CellMeasurement> cells =
        MeasureGroup(model, n, replicates, seed, 2, variants, replicates);
    ASSERT_EQ(cells.size(), variants.size());
    const StreamKey key = GroupStreamKey(model, n, seed);
    for (int64_t r = 0; r < replicates; ++r) {
      const auto batch = Replay(env, policy, key, Purpose::kBatch, r, n);
      const auto fit = Replay(env, policy, key, Purpose::kFitBatch, r, n);
      for (size_t k = 0; k < variants.size(); ++k) {
        const Variant& v = variants[k];
        const double b_star = v.baseline.kind == BaselineKind::kOptimal
                                  ? oracle.OptimalBaseline(v.reward_to_go, v.offset)
                                  : 0.0;
        const Naive naive =
            NaiveEstimate(batch, fit, v, env.Discount(), env.MaxSteps(), b_star, &oracle);
        ASSERT_EQ(cells[k].samples.cols(), replicates);
        const double diff = (cells[k].samples.col(r) - naive.g).lpNorm<Eigen::Infinity>();
        EXPECT_LE(diff, kRelTol * std::max(naive.scale, 1.0))
            << model.Name() << " N=" << n << " replicate=" << r << " " << BaselineLabel(v.baseline)
            << (v.reward_to_go ? " reward-to-go" : " full") << " c=" << v.offset;
        g_worst_exact = std::max(g_worst_exact, diff / std::max(naive.scale, 1.0));
        g_worst_abs = std::max(g_worst_abs, diff);
      }
    }
  }
}

TEST(EstimatorEquivalence, SweepPathOnTheChain) {
  const ChainDef def = DiscountedChain();
  nlohmann::json logits = nlohmann::json::array();
  for (int s = 0; s < def.states; ++s) logits.push_back({def.logits(s, 0), def.logits(s, 1)});
  const nlohmann::json spec = {{"name", "chain"},        {"states", def.states},
                               {"slip", def.slip},       {"step_reward", def.step_reward},
                               {"large", def.large},     {"small", def.small},
                               {"horizon", def.horizon}, {"discount", def.discount},
                               {"logits", logits}};
  const std::unique_ptr<EnvModel> model = MakeEnv(spec, "env");
  CheckSweepPath<ChainEnv>(
      *model, [&] { return ChainEnv(def); }, TabularSoftmax(ChainLogits(def)), ChainOracle(def));
}

TEST(EstimatorEquivalence, SweepPathOnTheBandit) {
  const BanditDef def = GaussianBandit();
  const nlohmann::json spec = {{"name", "bandit"},
                               {"means", def.means},
                               {"stddev", def.stddev},
                               {"rewards", "gaussian"},
                               {"logits", def.logits}};
  const std::unique_ptr<EnvModel> model = MakeEnv(spec, "env");
  CheckSweepPath<BanditEnv>(
      *model, [&] { return BanditEnv(def); }, BanditPolicy(def), BanditOracle(def));
}

TEST(EstimatorEquivalence, CartpoleAnalyticSoftmax) {
  LinearSoftmaxPolicy::Weights w;
  w << -0.2, 0.1, 0.4, 0.2, -0.1, 0.3, -0.1, -0.6, 0.1, 0.05;
  const Coverage cov = CheckEquivalence<CartpoleAnalytic>(
      CartpoleCase("cartpole_analytic"), [] { return CartpoleAnalytic(); }, LinearSoftmaxPolicy(w));
  EXPECT_GT(cov.compared, 0);
}

// The comparison has teeth: a deliberately wrong naive formula does not pass it.
TEST(EstimatorEquivalence, WrongNaiveFormulasDoNotMatch) {
  const ChainDef def = DiscountedChain();
  const ChainOracle oracle(def);
  const TabularSoftmax policy(ChainLogits(def));
  ChainEnv env(def);
  const StreamKey key{20240917, Hash64("estimator_equivalence|teeth")};
  const int n = 5;
  const Variant batch_mean{
      .baseline = {.kind = BaselineKind::kBatchMean}, .reward_to_go = false, .offset = 10.0};
  const Variant rtg{.baseline = {.kind = BaselineKind::kNone}, .reward_to_go = true, .offset = 0.0};
  const Variant time_baseline{
      .baseline = {.kind = BaselineKind::kTime}, .reward_to_go = true, .offset = 10.0};
  const BatchRollout<ChainEnv, TabularSoftmax> rollout(
      policy, NeedsOf({batch_mean, rtg, time_baseline}), nullptr, def.states);
  RolloutScratch<int, int> scratch;
  BatchSums sums;
  rollout.Run(env, key, 3, n, scratch, sums);
  const auto batch = Replay(env, policy, key, Purpose::kBatch, 3, n);
  Eigen::VectorXd g;
  for (const auto& [v, mutation] : {std::pair{batch_mean, Mutation::kBatchMeanWithoutSelf},
                                    std::pair{rtg, Mutation::kDiscountFromT},
                                    std::pair{time_baseline, Mutation::kTimeWithSelf}}) {
    Estimate(sums, v, 0.0, g);
    const Naive right = NaiveEstimate(batch, batch, v, def.discount, def.horizon, 0.0, nullptr);
    const Naive wrong =
        NaiveEstimate(batch, batch, v, def.discount, def.horizon, 0.0, nullptr, mutation);
    const double tol = kRelTol * std::max(right.scale, 1.0);
    EXPECT_LE((g - right.g).lpNorm<Eigen::Infinity>(), tol) << static_cast<int>(mutation);
    EXPECT_GT((g - wrong.g).lpNorm<Eigen::Infinity>(), 1e6 * tol) << static_cast<int>(mutation);
  }
}

}  // namespace
}  // namespace pgvar
