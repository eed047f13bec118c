#include "model/baseline_spec.h"

#include <array>
#include <stdexcept>

#include "model/env_model.h"

namespace pgvar {
namespace {

// The subtractions. With R_c = R + c D and Q = sum_i sum_t s_t u_t (u_t = R_c, or w_t for
// reward-to-go; rollout.h): sum_i Q_i = a_r + c a_d [- (x + c y)]. A baseline that is one number
// per episode, b_i, subtracts sum_i b_i S_i; a per-step one subtracts sum_{i,t} s_t b_t, gathered
// by the rollout as a channel. Each is evaluated in place: this runs once per variant per batch.

void Nothing(const BatchSums&, const Variant&, const EstimateTerms&, Eigen::VectorXd&) {}

void Constant(const BatchSums& b, const Variant& v, const EstimateTerms&, Eigen::VectorXd& q) {
  q -= v.baseline.value * b.a1;
}

void BatchMean(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  q -= (t.total_return / t.episodes) * b.a1;
}

// b_i = (sum_j R_j - R_i) / (N - 1)
void LeaveOneOut(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  const double c = t.offset;
  q -= (t.total_return * b.a1 - (b.a_r + c * b.a_d)) / (t.episodes - 1);
}

void Optimal(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  q -= t.optimal_b * b.a1;
}

// b = sum_i S_i . Q_i / sum_i |S_i|^2 over this batch.
void OptimalBatch(const BatchSums& b, const Variant& v, const EstimateTerms& t,
                  Eigen::VectorXd& q) {
  const double c = t.offset;
  double num = b.nn_r + c * b.nn_d;
  if (v.reward_to_go) num -= b.sx + c * b.sy;
  const double bhat = b.nn > 0 ? num / b.nn : 0.0;
  q -= bhat * b.a1;
}

// b_t for episode i = (M_t - w_t^i) / (N - 1): the batch total without the episode itself;
// sum_{i,t} s_t w_t^i = a_r + c a_d - (x + c y).
void Time(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  const double c = t.offset;
  q -= (b.time0 + c * b.time1 - (b.a_r + c * b.a_d - (b.x + c * b.y))) / (t.episodes - 1);
}

void Value(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  q -= b.value0 + t.offset * b.value1;
}

void Fitted(const BatchSums& b, const Variant&, const EstimateTerms& t, Eigen::VectorXd& q) {
  q -= b.fitted0 + t.offset * b.fitted1;
}

void FittedSameBatch(const BatchSums& b, const Variant&, const EstimateTerms& t,
                     Eigen::VectorXd& q) {
  q -= b.fitted_same_batch0 + t.offset * b.fitted_same_batch1;
}

// A test with no reason of its own: the config's message says what is missing.
Result<void> Unless(bool ok) { return ok ? Result<void>() : Missing(""); }

Result<void> HasValue(const EnvModel& env) { return Unless(env.SupportsValue()); }
Result<void> HasOptimal(const EnvModel& env) { return env.Oracle()->HasOptimalBaseline(); }
Result<void> HasFit(const EnvModel& env) { return Unless(env.SupportsFittedValue()); }

constexpr std::string_view kFitRequirement = "tabular states or dense value features";

const std::array<BaselineSpec, 10> kBaselines = {{
    {.kind = BaselineKind::kNone,
     .name = "none",
     .exact = ExactBaseline::kNone,
     .subtract = Nothing},
    {.kind = BaselineKind::kConstant,
     .name = "constant",
     .exact = ExactBaseline::kConstant,
     .subtract = Constant},
    {.kind = BaselineKind::kBatchMean, .name = "batch_mean", .subtract = BatchMean},
    {.kind = BaselineKind::kLoo, .name = "loo", .min_batch = 2, .subtract = LeaveOneOut},
    {.kind = BaselineKind::kOptimal,
     .name = "optimal",
     .needs_oracle = true,
     .requirement = "the oracle's b*",
     .available = HasOptimal,
     .exact = ExactBaseline::kOptimal,
     .subtract = Optimal},
    {.kind = BaselineKind::kOptimalBatch,
     .name = "optimal_batch",
     .need = &BatchNeeds::norms,
     .subtract = OptimalBatch},
    {.kind = BaselineKind::kTime,
     .name = "time",
     .need = &BatchNeeds::time,
     .min_batch = 2,
     .per_step = true,
     .subtract = Time},
    {.kind = BaselineKind::kValue,
     .name = "value",
     .need = &BatchNeeds::value,
     .needs_oracle = true,
     .per_step = true,
     .requirement =
         "the oracle's V_t(s) (tabulated by integer state, or quadratic in a vector state)",
     .available = HasValue,
     .exact = ExactBaseline::kValue,
     .subtract = Value},
    {.kind = BaselineKind::kFittedValue,
     .name = "fitted_value",
     .need = &BatchNeeds::fitted,
     .per_step = true,
     .requirement = kFitRequirement,
     .available = HasFit,
     .subtract = Fitted},
    {.kind = BaselineKind::kFittedValueSameBatch,
     .name = "fitted_value_same_batch",
     .need = &BatchNeeds::fitted_same_batch,
     .per_step = true,
     .requirement = kFitRequirement,
     .available = HasFit,
     .subtract = FittedSameBatch},
}};

}  // namespace

std::span<const BaselineSpec> Baselines() { return kBaselines; }

const BaselineSpec& SpecOf(BaselineKind kind) {
  for (const BaselineSpec& s : kBaselines)
    if (s.kind == kind) return s;
  throw std::logic_error("SpecOf: a BaselineKind with no row in kBaselines");
}

}  // namespace pgvar
