// The estimator variants a cell can measure: a baseline, full return or reward-to-go, and a
// reward offset. README.md ("Baselines") says which are unbiased and why.
#pragma once

#include <optional>
#include <string>
#include <string_view>

namespace pgvar {

enum class BaselineKind {
  kNone,
  kConstant,              // a fixed number b
  kBatchMean,             // mean return of the batch, the episode itself included (biased)
  kLoo,                   // leave-one-out mean return of the other N-1 episodes
  kOptimal,               // b* from the environment's exact oracle
  kOptimalBatch,          // b* estimated from the same batch (biased)
  kTime,                  // per step: leave-one-out mean reward-to-go at step t
  kValue,                 // per step: the oracle's exact V_t(s)
  kFittedValue,           // per step: least-squares V over one-hot (s, t), fitted on its own batch
  kFittedValueSameBatch,  // the same fit, on the batch being scored (biased)
};

struct Baseline {
  BaselineKind kind = BaselineKind::kNone;
  double value = 0.0;  // only for kConstant
  bool operator==(const Baseline&) const = default;
};

// The name used in configs and reports ("loo", "constant", ...).
std::string_view BaselineName(BaselineKind kind);
// nullopt for an unknown name.
std::optional<BaselineKind> ParseBaselineName(std::string_view name);
// A column heading that tells constants apart: "constant(5)"; otherwise the name.
std::string BaselineLabel(const Baseline& b);
// A list of every name, for error messages.
std::string AllBaselineNames();

// From the baseline's row in baseline_spec.cpp: whether it needs the env's exact oracle, whether
// it subtracts a different number at each step, and the smallest batch for which it is defined
// (leave-one-out needs another episode).
bool NeedsOracle(BaselineKind k);
bool IsPerStep(BaselineKind k);
int MinBatchSize(BaselineKind k);

// Whether the batch estimate is identically 0, whatever the episodes:
//   - with one episode, the batch mean return is the episode's own return R, and so is the batch
//     b* when the estimator is S R (full return, or reward-to-go on a one-step env): S (R - R) = 0;
//   - a one-hot (state, t) fit on one episode sees each of its cells once, so it reproduces every
//     reward-to-go target: sum_t s_t (w_t - w_t) = 0.
inline bool IdenticallyZero(BaselineKind k, int batch_size, bool full_return, bool reward_to_go,
                            bool one_hot_fit) {
  if (batch_size != 1) return false;
  if (full_return && (k == BaselineKind::kBatchMean || k == BaselineKind::kOptimalBatch))
    return true;
  return reward_to_go && one_hot_fit && k == BaselineKind::kFittedValueSameBatch;
}

// How step t's weight is discounted inside the estimator (src/core/ESTIMATOR_NOTES.md):
// textbook multiplies it by gamma'^t (the gradient of the gamma'-discounted objective), common
// does not (what most implementations do; the gradient of no objective, Nota & Thomas 2020).
enum class DiscountWeighting { kTextbook, kCommon };

// The score-function estimator, or the all-action one, sum_t sum_a grad pi(a|s_t) Q_t(s_t, a),
// which marginalises the action with the oracle's Q_t.
enum class EstimatorKind { kScoreFunction, kAllAction };

// One estimator variant of a cell. The fields after `offset` are the estimator axes of
// estimator_axes.h; at their defaults the variant is computed from the batch sums
// (estimator.h), otherwise from the stored steps (rollout.h, the direct path).
struct Variant {
  Baseline baseline;
  bool reward_to_go = false;
  double offset = 0.0;
  std::optional<double> gae_lambda = std::nullopt;  // GAE(lambda); nullopt: unused
  std::optional<double> estimator_discount =
      std::nullopt;  // gamma' in the estimator; nullopt: the env's own
  DiscountWeighting discount_weighting = DiscountWeighting::kTextbook;
  bool normalize_advantages = false;  // per-batch standardised weights
  EstimatorKind estimator = EstimatorKind::kScoreFunction;

  // Whether every estimator axis is at its default: the variant is one of the batch-sums path.
  bool OnSumsPath() const {
    return !gae_lambda && !estimator_discount &&
           discount_weighting == DiscountWeighting::kTextbook && !normalize_advantages &&
           estimator == EstimatorKind::kScoreFunction;
  }
};

}  // namespace pgvar
