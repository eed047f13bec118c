// The safety net under the direct path (rollout.h, DirectEstimates): every estimator off the sums
// path (gae_lambda, estimator_discount, discount_weighting, normalize_advantages, all_action;
// src/core/ESTIMATOR_NOTES.md) computed NAIVELY, step by step, from stored trajectories, against
// the production estimates of the same batches, to rounding. The variants with every axis at its
// default are estimator_equivalence_test.cpp's, whose replay this reuses: each episode on the
// stream the rollout gives it, (key, kBatch or kFitBatch, replicate, episode). With r_t the
// reward plus the offset c and gamma' the estimator's discount (the env's own when unset):
//   G_t = sum_{k>=t} gamma'^{k-t} r_k, term by term; b_t from its definition, in from-t units
//     (none 0; constant b; loo the others' mean G_0; time the others' mean G_t, 0 once over; value
//     the oracle's V_t(s_t); fitted: refitted here on their batch, of the env-discounted G_t);
//   A_t = G_t - b_t, or GAE sum_{k>=t} (gamma' lambda)^{k-t} delta_k, term by term,
//     delta_k = r_k + gamma' b_{k+1} - b_k, b = 0 past the episode's end;
//   normalised: (A - mean) / (sd + 1e-8) over the batch's steps, sd with n - 1;
//   g = (1/N) sum_{i,t} s_t f_t A_t, f_t = gamma'^t (textbook) or 1 (common);
//   all_action (chain): (1/N) sum_{i,t} sum_a pi(a|s_t) s(s_t, a) gamma^t Q_t(s_t, a), Q built
//     here from the chain's rules and the oracle's V_{t+1} at offset c (production tabulates Q at
//     offset 0: the sum over a must cancel c).
// The naive side calls no production helper: only the policy's Sample and AddScore, and the
// oracle's V. The chain runs through the sweep itself (MeasureGroup: its key, tables and
// DirectEstimators; the kept estimates are the production numbers); the cart-pole, whose truth is
// a Monte Carlo reference of thousands of episodes, through BatchRollout with every variant at
// once, and on one batch each alone.
// Tolerance as estimator_equivalence_test.cpp's: kRelTol * max(1, scale) per component, scale
// the summed term magnitudes (1/N) sum |s_t|_inf f_t |A|_t, |A|_t the sum of A_t's terms'
// absolute values (with the mean's and / (sd + 1e-8) when normalised: 1/sd magnifies rounding).
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/QR>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/group.h"
#include "core/rollout.h"
#include "core/softmax.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/linear_policy.h"
#include "envs/chain/chain.h"
#include "envs/chain/chain_oracle.h"
#include "model/env_model.h"
#include "sweep/sweep.h"
#include "testing/naive_replay.h"

namespace pgvar {
namespace {

constexpr double kRelTol = 1e-10;
constexpr double kConstantBaseline = 3.5;
const std::vector<double> kOffsets = {0.0, 10.0, -3.0};
const std::vector<double> kLambdas = {0.0, 0.5, 0.95, 1.0};
const std::vector<std::optional<double>> kDiscounts = {std::nullopt, 0.9, 0.99, 1.0};
const std::vector<int> kBatchSizes = {2, 5};
constexpr int64_t kReplicates = 3;

// The largest |naive - production| / max(1, scale) seen by this binary, and |naive - production|.
double g_worst = 0.0;
double g_worst_abs = 0.0;

// G_t = sum_{k>=t} gamma^{k-t} (r_k + c) for every t, term by term.
template <class Ep>
std::vector<double> ReturnsFromT(const Ep& ep, double gamma, double c) {
  std::vector<double> g(ep.Steps(), 0.0);
  for (int t = 0; t < ep.Steps(); ++t)
    for (int k = t; k < ep.Steps(); ++k) g[t] += std::pow(gamma, k - t) * (ep.rewards[k] + c);
  return g;
}

template <class Obs>
using StateValue = std::function<double(int t, const Obs& s)>;

// The one-hot (t, s) fit of a batch: the mean of the env-discounted G_t over the batch's visits of
// the cell, 0 for a cell it never visits.
template <class Ep>
StateValue<int> OneHotFit(const std::vector<Ep>& batch, double gamma, double c) {
  std::map<std::pair<int, int>, std::pair<double, double>> cells;
  for (const Ep& ep : batch) {
    const std::vector<double> g = ReturnsFromT(ep, gamma, c);
    for (int t = 0; t < ep.Steps(); ++t) {
      auto& [sum, count] = cells[{t, ep.obs[t]}];
      sum += g[t];
      count += 1;
    }
  }
  return [cells](int t, const int& s) {
    const auto it = cells.find({t, s});
    return it == cells.end() ? 0.0 : it->second.first / it->second.second;
  };
}

// The cart-pole's dense features [1, tau, tau^2, s_i, s_i s_j (i <= j)], tau = t / horizon, and
// its ridge fit (value_fit.h, DenseFit) as the augmented least-squares problem
// [Phi; diag(sqrt(lambda_k A_kk))] beta = [y; 0] solved by QR, lambda_k = 1e-9 for the first
// three features and 100 / steps for the others (as estimator_equivalence_test.cpp). The targets
// are G_t with the env's discount, which is 1 (so the production's from-0 targets are the same).
Eigen::VectorXd DenseFeatures(const CartpoleObs& s, int t, int horizon) {
  std::vector<double> phi = {1.0, static_cast<double>(t) / horizon};
  phi.push_back(phi[1] * phi[1]);
  for (size_t i = 0; i < s.size(); ++i) phi.push_back(s[i]);
  for (size_t i = 0; i < s.size(); ++i)
    for (size_t j = i; j < s.size(); ++j) phi.push_back(s[i] * s[j]);
  return Eigen::Map<Eigen::VectorXd>(phi.data(), static_cast<Eigen::Index>(phi.size()));
}

template <class Ep>
StateValue<CartpoleObs> DenseFit(const std::vector<Ep>& batch, double c, int horizon) {
  std::vector<Eigen::VectorXd> rows;
  std::vector<double> y;
  for (const Ep& ep : batch) {
    const std::vector<double> g = ReturnsFromT(ep, 1.0, c);
    for (int t = 0; t < ep.Steps(); ++t) {
      rows.push_back(DenseFeatures(ep.obs[t], t, horizon));
      y.push_back(g[t]);
    }
  }
  const int m = static_cast<int>(rows.size()), f = static_cast<int>(rows.at(0).size());
  Eigen::MatrixXd a = Eigen::MatrixXd::Zero(m + f, f);
  Eigen::VectorXd b = Eigen::VectorXd::Zero(m + f);
  for (int r = 0; r < m; ++r) a.row(r) = rows[r].transpose(), b[r] = y[r];
  for (int k = 0; k < f; ++k)
    a(m + k, k) = std::sqrt((k < 3 ? 1e-9 : 100.0 / m) * a.col(k).head(m).squaredNorm());
  const Eigen::VectorXd beta = a.colPivHouseholderQr().solve(b);
  return [beta, horizon](int t, const CartpoleObs& s) {
    return DenseFeatures(s, t, horizon).dot(beta);
  };
}

// Deliberately wrong naive formulas, to show that the comparison can fail.
enum class Mutation {
  kNone,
  kGaeWithoutDiscount,  // delta_t = r_t + b_{t+1} - b_t: gamma' missing
  kSdOverN,             // the normalising sd over n instead of n - 1
};

struct Naive {
  Eigen::VectorXd g;
  double scale = 0.0;
};

// The batch estimate of score-function variant `v` by the textbook formulas. `state_value` gives
// b_t(s) for the value and fitted baselines (from-t units, at v's offset).
template <class Ep, class Obs>
Naive NaiveDirect(const std::vector<Ep>& batch, const Variant& v, double env_gamma,
                  const StateValue<Obs>& state_value, Mutation mutation = Mutation::kNone) {
  const int n = static_cast<int>(batch.size());
  const double c = v.offset, gp = v.estimator_discount.value_or(env_gamma);
  const BaselineKind kind = v.baseline.kind;
  std::vector<std::vector<double>> g(n), b(n);
  for (int i = 0; i < n; ++i) g[i] = ReturnsFromT(batch[i], gp, c);
  for (int i = 0; i < n; ++i)
    for (int t = 0; t < batch[i].Steps(); ++t) {
      double others = 0.0;  // the other episodes' G_0 (loo) or G_t (time; 0 once over)
      for (int j = 0; j < n; ++j)
        if (j != i && (kind == BaselineKind::kLoo || t < batch[j].Steps()))
          others += g[j][kind == BaselineKind::kLoo ? 0 : t];
      b[i].push_back(kind == BaselineKind::kNone       ? 0.0
                     : kind == BaselineKind::kConstant ? v.baseline.value
                     : kind == BaselineKind::kLoo || kind == BaselineKind::kTime
                         ? others / (n - 1)
                         : state_value(t, batch[i].obs[t]));
    }
  // Per step of the batch: A_t, |A|_t (the same sum with every term's absolute value), f_t, s_t.
  std::vector<double> a, mag, f;
  std::vector<const Eigen::VectorXd*> s;
  for (int i = 0; i < n; ++i) {
    const int steps = batch[i].Steps();
    for (int t = 0; t < steps; ++t) {
      double at = 0.0, mt = 0.0;
      if (v.gae_lambda) {
        const double next_discount = mutation == Mutation::kGaeWithoutDiscount ? 1.0 : gp;
        for (int k = t; k < steps; ++k) {
          const double w = std::pow(gp * *v.gae_lambda, k - t), r = batch[i].rewards[k] + c;
          const double b_next = k + 1 < steps ? b[i][k + 1] : 0.0;
          at += w * (r + next_discount * b_next - b[i][k]);
          mt += w * (std::abs(r) + gp * std::abs(b_next) + std::abs(b[i][k]));
        }
      } else {
        at = g[i][t] - b[i][t];
        for (int k = t; k < steps; ++k)
          mt += std::pow(gp, k - t) * std::abs(batch[i].rewards[k] + c);
        mt += std::abs(b[i][t]);
      }
      a.push_back(at);
      mag.push_back(mt);
      f.push_back(v.discount_weighting == DiscountWeighting::kTextbook ? std::pow(gp, t) : 1.0);
      s.push_back(&batch[i].scores[t]);
    }
  }
  const double m = static_cast<double>(a.size());
  if (v.normalize_advantages) {
    double mean = 0, mean_mag = 0, ss = 0;
    for (size_t k = 0; k < a.size(); ++k) mean += a[k] / m, mean_mag += mag[k] / m;
    for (double x : a) ss += (x - mean) * (x - mean);
    const double sd = std::sqrt(ss / (mutation == Mutation::kSdOverN ? m : m - 1));
    for (size_t k = 0; k < a.size(); ++k) {
      a[k] = (a[k] - mean) / (sd + 1e-8);
      mag[k] = (mag[k] + mean_mag) / (sd + 1e-8);
    }
  }
  Naive out{.g = Eigen::VectorXd::Zero(s[0]->size()), .scale = 0.0};
  for (size_t k = 0; k < a.size(); ++k) {
    out.g += *s[k] * (f[k] * a[k]);
    out.scale += s[k]->cwiseAbs().maxCoeff() * f[k] * mag[k];
  }
  out.g /= n;
  out.scale /= n;
  return out;
}

// all_action on the chain: Q_t(s, a) = sum over the applied action (a with probability 1 - slip,
// flipped with slip) of r + c + gamma V_{t+1}(s'), the chain's rules written out (chain.h), and
// pi(a|s) the softmax of the logits; grad pi(a|s) = pi(a|s) s(s, a).
template <class Ep>
Naive NaiveAllAction(const std::vector<Ep>& batch, const ChainDef& def, const ChainOracle& oracle,
                     const TabularSoftmax& policy, double c) {
  const double gamma = def.discount;
  auto q = [&](int t, int s, int a) {
    double sum = 0.0;
    for (int applied : {0, 1}) {
      const double p = applied == a ? 1.0 - def.slip : def.slip;
      const bool end = s == def.states - 1;
      const int next = applied == 1 ? (end ? s : s + 1) : 0;
      const double r = applied == 1 ? (end ? def.large : def.step_reward) : def.small;
      sum += p * (r + c + gamma * oracle.StateValue(t + 1, next, c));
    }
    return sum;
  };
  Naive out{.g = Eigen::VectorXd::Zero(policy.NumParams()), .scale = 0.0};
  Eigen::VectorXd score(policy.NumParams());
  for (const Ep& ep : batch)
    for (int t = 0; t < ep.Steps(); ++t) {
      const int s = ep.obs[t];
      const double z = std::exp(def.logits(s, 0)) + std::exp(def.logits(s, 1));
      for (int a : {0, 1}) {
        const double pi = std::exp(def.logits(s, a)) / z, w = pi * std::pow(gamma, t) * q(t, s, a);
        score.setZero();
        policy.AddScore(s, a, 1.0, score);
        out.g += w * score;
        out.scale += std::abs(w) * score.cwiseAbs().maxCoeff();
      }
    }
  out.g /= static_cast<double>(batch.size());
  out.scale /= static_cast<double>(batch.size());
  return out;
}

// Every variant off the sums path: these baselines with reward-to-go, each offset, GAE (for the
// per-step value sources) at each lambda or none, each gamma', both weightings, with and without
// normalisation; and all_action at each offset.
std::vector<Variant> DirectVariants(const std::vector<BaselineKind>& kinds, bool all_action) {
  std::vector<Variant> out;
  for (BaselineKind k : kinds) {
    std::vector<std::optional<double>> lambdas = {std::nullopt};
    if (k == BaselineKind::kValue || k == BaselineKind::kTime || k == BaselineKind::kFittedValue ||
        k == BaselineKind::kFittedValueSameBatch)
      lambdas.insert(lambdas.end(), kLambdas.begin(), kLambdas.end());
    const Baseline b{.kind = k, .value = k == BaselineKind::kConstant ? kConstantBaseline : 0.0};
    for (double c : kOffsets)
      for (std::optional<double> lambda : lambdas)
        for (std::optional<double> gp : kDiscounts)
          for (DiscountWeighting w : {DiscountWeighting::kTextbook, DiscountWeighting::kCommon})
            for (bool norm : {false, true}) {
              const Variant v{.baseline = b,
                              .reward_to_go = true,
                              .offset = c,
                              .gae_lambda = lambda,
                              .estimator_discount = gp,
                              .discount_weighting = w,
                              .normalize_advantages = norm};
              if (!v.OnSumsPath()) out.push_back(v);  // the sums path: estimator_equivalence_test
            }
  }
  for (double c : all_action ? kOffsets : std::vector<double>{})
    out.push_back({.baseline = {},
                   .reward_to_go = true,
                   .offset = c,
                   .estimator = EstimatorKind::kAllAction});
  return out;
}

std::string VariantText(const Variant& v) {
  if (v.estimator == EstimatorKind::kAllAction) return fmt::format("all_action c={}", v.offset);
  return fmt::format("{} c={} gae={} gamma'={} {}{}", BaselineLabel(v.baseline), v.offset,
                     v.gae_lambda ? fmt::format("{}", *v.gae_lambda) : "-",
                     v.estimator_discount ? fmt::format("{}", *v.estimator_discount) : "env",
                     v.discount_weighting == DiscountWeighting::kTextbook ? "textbook" : "common",
                     v.normalize_advantages ? " normalised" : "");
}

// Checks one production estimate against its naive one and keeps the worst ratio.
void Compare(const Eigen::VectorXd& production, const Naive& naive, const std::string& what) {
  const double scale = std::max(naive.scale, 1.0);
  const double diff = (production - naive.g).lpNorm<Eigen::Infinity>();
  EXPECT_LE(diff, kRelTol * scale) << what << "\n production " << production.transpose()
                                   << "\n naive      " << naive.g.transpose();
  g_worst = std::max(g_worst, diff / scale);
  g_worst_abs = std::max(g_worst_abs, diff);
}

template <class Obs>
using Batch = std::vector<Episode<Obs, int>>;

// Every variant at every batch size and replicate: production(n, r) gives the estimates of batch
// r at size n (in variant order), naive(v, batch, fit) the naive one from the replayed episodes.
template <class E, class P>
void CheckEvery(const std::string& name, E& env, const P& policy,
                const std::vector<Variant>& variants, const std::function<StreamKey(int)>& key_of,
                const std::function<std::vector<Eigen::VectorXd>(int, int64_t)>& production,
                const std::function<Naive(const Variant&, const Batch<typename E::Observation>&,
                                          const Batch<typename E::Observation>&)>& naive) {
  int compared = 0, ended_early = 0, truncated = 0;
  for (int n : kBatchSizes)
    for (int64_t r = 0; r < kReplicates; ++r) {
      const std::vector<Eigen::VectorXd> g = production(n, r);
      ASSERT_EQ(g.size(), variants.size());
      const auto batch = Replay(env, policy, key_of(n), Purpose::kBatch, r, n);
      const auto fit = Replay(env, policy, key_of(n), Purpose::kFitBatch, r, n);
      for (const auto& ep : batch) ++(ep.Steps() < env.MaxSteps() ? ended_early : truncated);
      for (size_t k = 0; k < variants.size(); ++k, ++compared)
        Compare(g[k], naive(variants[k], batch, fit),
                fmt::format("{} N={} replicate={} {}", name, n, r, VariantText(variants[k])));
    }
  std::printf(
      "[ %s ] %d direct estimates compared on %d episodes (%d ended early); worst "
      "|naive - production| / scale so far %.3g, largest |naive - production| %.3g\n",
      name.c_str(), compared, ended_early + truncated, ended_early, g_worst, g_worst_abs);
}

nlohmann::json ChainSpec(const ChainDef& def) {
  nlohmann::json logits = nlohmann::json::array();
  for (int s = 0; s < def.states; ++s) logits.push_back({def.logits(s, 0), def.logits(s, 1)});
  return {{"name", "chain"},        {"states", def.states},
          {"slip", def.slip},       {"step_reward", def.step_reward},
          {"large", def.large},     {"small", def.small},
          {"horizon", def.horizon}, {"discount", def.discount},
          {"logits", logits}};
}

ChainDef SmallChain(double discount) {
  Eigen::MatrixXd logits(4, 2);
  logits << 0.3, -0.2, -0.5, 0.4, 0.1, 0.9, -0.7, 0.2;
  return {.states = 4, .step_reward = 0.5, .horizon = 8, .discount = discount, .logits = logits};
}

StreamKey SweepKey(const EnvModel& model, uint64_t seed, int n) {
  return GroupStreamKey(model, n, seed);
}

// The naive estimate of chain variant `v` on one batch (and its fit batch).
Naive NaiveChain(const Batch<int>& batch, const Batch<int>& fit, const Variant& v,
                 const ChainDef& def, const ChainOracle& oracle, const TabularSoftmax& policy,
                 Mutation mutation = Mutation::kNone) {
  if (v.estimator == EstimatorKind::kAllAction)
    return NaiveAllAction(batch, def, oracle, policy, v.offset);
  StateValue<int> b;
  if (v.baseline.kind == BaselineKind::kValue)
    b = [&](int t, const int& s) { return oracle.StateValue(t, s, v.offset); };
  if (v.baseline.kind == BaselineKind::kFittedValue) b = OneHotFit(fit, def.discount, v.offset);
  if (v.baseline.kind == BaselineKind::kFittedValueSameBatch)
    b = OneHotFit(batch, def.discount, v.offset);
  return NaiveDirect(batch, v, def.discount, b, mutation);
}

// The sweep's own path on the chain, undiscounted and discounted: MeasureGroup's kept estimates.
TEST(EstimatorDirectEquivalence, ChainsEveryDirectVariant) {
  for (double discount : {1.0, 0.9}) {
    const ChainDef def = SmallChain(discount);
    const ChainOracle oracle(def);
    const TabularSoftmax policy(ChainLogits(def));
    ChainEnv env(def);
    const std::unique_ptr<EnvModel> model = MakeEnv(ChainSpec(def), "env");
    const std::vector<Variant> variants = DirectVariants(
        {BaselineKind::kNone, BaselineKind::kConstant, BaselineKind::kLoo, BaselineKind::kTime,
         BaselineKind::kValue, BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch},
        true);
    std::map<int, std::vector<CellMeasurement>> cells;  // per N, all its replicates at once
    CheckEvery(
        fmt::format("chain discount={}", discount), env, policy, variants,
        [&](int n) { return SweepKey(*model, 7, n); },
        [&](int n, int64_t r) {
          if (!cells.contains(n))
            cells[n] = MeasureGroup(*model, n, kReplicates, 7, 2, variants, kReplicates);
          std::vector<Eigen::VectorXd> g;
          for (const CellMeasurement& m : cells[n]) g.push_back(m.samples.col(r));
          return g;
        },
        [&](const Variant& v, const Batch<int>& batch, const Batch<int>& fit) {
          return NaiveChain(batch, fit, v, def, oracle, policy);
        });
  }
}

// The cart-pole through BatchRollout, its DirectEstimators built as the sweep builds them
// (sweep.cpp, MeasureGroup): every variant in one rollout, and, on the first batch, each alone
// (only its own channels recorded), which must give the same bits.
TEST(EstimatorDirectEquivalence, CartpoleSoftmaxEveryDirectVariant) {
  LinearSoftmaxPolicy::Weights w;
  w << 0.1, -0.2, 0.5, -0.3, 0.05, -0.1, 0.2, -0.5, 0.3, -0.05;
  const LinearSoftmaxPolicy policy(w);
  const CartpoleDef def{.max_steps = 15};  // some episodes end early, some are truncated
  Cartpole env(def), replay_env(def);
  ASSERT_EQ(env.Discount(), 1.0);  // DenseFit's targets
  const std::vector<Variant> variants = DirectVariants(
      {BaselineKind::kNone, BaselineKind::kConstant, BaselineKind::kLoo, BaselineKind::kTime,
       BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch},
      false);
  std::vector<DirectEstimator> direct;
  for (const Variant& v : variants)
    direct.push_back({.offset = v.offset,
                      .gamma = v.estimator_discount.value_or(env.Discount()),
                      .textbook = v.discount_weighting == DiscountWeighting::kTextbook,
                      .gae = v.gae_lambda.has_value(),
                      .lambda = v.gae_lambda.value_or(1.0),
                      .normalize = v.normalize_advantages,
                      .baseline = v.baseline.kind,
                      .constant = v.baseline.value,
                      .all_action = false});
  using Rollout = BatchRollout<Cartpole, LinearSoftmaxPolicy>;
  const Rollout all(policy, NeedsOf(variants), nullptr, 0, Purpose::kBatch, &direct);
  const StreamKey key{20240917, Hash64("estimator_direct_equivalence|cartpole")};
  RolloutScratch<CartpoleObs, int> scratch;
  BatchSums sums;
  CheckEvery(
      "cartpole", replay_env, policy, variants, [&](int) { return key; },
      [&](int n, int64_t r) {
        all.Run(env, key, r, n, scratch, sums);
        std::vector<Eigen::VectorXd> g;
        for (size_t k = 0; k < variants.size(); ++k) {
          g.push_back(sums.direct.at(k) / n);
          if (n != kBatchSizes[0] || r != 0) continue;
          const std::vector<DirectEstimator> own = {direct[k]};
          BatchSums own_sums;
          Rollout(policy, NeedsOf({variants[k]}), nullptr, 0, Purpose::kBatch, &own)
              .Run(env, key, r, n, scratch, own_sums);
          // The same arithmetic on the same steps: the same bits.
          EXPECT_EQ(own_sums.direct.at(0) / n, g.back()) << "alone: " << VariantText(variants[k]);
        }
        return g;
      },
      [&](const Variant& v, const Batch<CartpoleObs>& batch, const Batch<CartpoleObs>& fit) {
        StateValue<CartpoleObs> b;
        if (v.baseline.kind == BaselineKind::kFittedValue)
          b = DenseFit(fit, v.offset, def.max_steps);
        if (v.baseline.kind == BaselineKind::kFittedValueSameBatch)
          b = DenseFit(batch, v.offset, def.max_steps);
        return NaiveDirect(batch, v, 1.0, b);
      });
}

// The comparison has teeth: a naive formula with a planted bug does not pass it.
TEST(EstimatorDirectEquivalence, WrongNaiveFormulasDoNotMatch) {
  const ChainDef def = SmallChain(0.9);
  const ChainOracle oracle(def);
  const TabularSoftmax policy(ChainLogits(def));
  ChainEnv env(def);
  const std::unique_ptr<EnvModel> model = MakeEnv(ChainSpec(def), "env");
  const Variant gae{.baseline = {.kind = BaselineKind::kValue},
                    .reward_to_go = true,
                    .offset = 10.0,
                    .gae_lambda = 0.5,
                    .estimator_discount = 0.99};
  const Variant norm{.baseline = {.kind = BaselineKind::kTime},
                     .reward_to_go = true,
                     .normalize_advantages = true};
  const int n = 5;
  const auto cells =
      MeasureGroup(*model, n, 2, 3, 1, {gae, norm}, 1);  // R = 2, the least a config allows
  const auto batch = Replay(env, policy, SweepKey(*model, 3, n), Purpose::kBatch, 0, n);
  for (const auto& [k, mutation] :
       {std::pair{0, Mutation::kGaeWithoutDiscount}, std::pair{1, Mutation::kSdOverN}}) {
    const Variant& v = k == 0 ? gae : norm;
    const Naive right = NaiveChain(batch, batch, v, def, oracle, policy);
    const Naive wrong = NaiveChain(batch, batch, v, def, oracle, policy, mutation);
    const double tol = kRelTol * std::max(right.scale, 1.0);
    const Eigen::VectorXd& g = cells[k].samples.col(0);
    EXPECT_LE((g - right.g).lpNorm<Eigen::Infinity>(), tol) << VariantText(v);
    EXPECT_GT((g - wrong.g).lpNorm<Eigen::Infinity>(), 1e6 * tol) << VariantText(v);
  }
}

}  // namespace
}  // namespace pgvar
