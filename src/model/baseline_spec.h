// Every baseline described once, as data: its name, what it needs from the rollout, when it
// exists, what it asks of the env, which closed form covers it, and what it subtracts from a
// batch's sum. Config parsing, the rollout's needs, the estimate, the skipped cells and the
// exact covariances all read this table, so a new baseline is one row here (baseline_spec.cpp),
// one BaselineKind, and, if it needs a sum the rollout does not gather yet, one BatchNeeds field.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "core/baseline.h"
#include "core/batch_sums.h"
#include "model/oracle.h"
#include "model/result.h"

namespace pgvar {

class EnvModel;

// What every subtraction may use besides the batch's sums.
struct EstimateTerms {
  double offset = 0;        // c
  double episodes = 0;      // N
  double total_return = 0;  // sum_i R_c,i
  double optimal_b = 0;     // the oracle's b* for this variant (optimal only)
};

struct BaselineSpec {
  BaselineKind kind;
  std::string_view name;
  // The sums it needs beyond the basic ones (batch_sums.h), or nullptr.
  bool BatchNeeds::*need = nullptr;
  int min_batch = 1;          // the smallest N for which it is defined
  bool needs_oracle = false;  // the env's exact oracle
  bool per_step = false;      // a different number at each step (needs the stored steps)
  // Beyond the oracle: what the env must provide, for the message when it does not, and the
  // test of it (its error: the env's own reason, or "" when it gives none). nullptr: nothing
  // more.
  std::string_view requirement{};
  Result<void> (*available)(const EnvModel& env) = nullptr;
  // The oracle's closed form of the estimator's covariance with this baseline, if any.
  std::optional<ExactBaseline> exact{};
  // q holds sum_i Q_i (the unbaselined estimate times N); subtracts the baseline's part.
  void (*subtract)(const BatchSums& b, const Variant& v, const EstimateTerms& t,
                   Eigen::VectorXd& q);
};

// Every baseline, in the order of config messages and AllBaselineNames().
std::span<const BaselineSpec> Baselines();
const BaselineSpec& SpecOf(BaselineKind kind);

}  // namespace pgvar
