#include "core/estimator.h"

#include "model/baseline_spec.h"

namespace pgvar {

// The unbaselined sum_i Q_i (u_t = R_c, or w_t for reward-to-go; rollout.h), then the
// baseline's own subtraction (baseline_spec.cpp), then / N.
void Estimate(const BatchSums& b, const Variant& v, double optimal_b, Eigen::VectorXd& q) {
  const double c = v.offset;
  q = b.a_r + c * b.a_d;
  if (v.reward_to_go) q -= b.x + c * b.y;
  const EstimateTerms terms{.offset = c,
                            .episodes = static_cast<double>(b.episodes),
                            .total_return = b.sum_r + c * b.sum_d,
                            .optimal_b = optimal_b};
  SpecOf(v.baseline.kind).subtract(b, v, terms, q);
  q /= terms.episodes;
}

}  // namespace pgvar
