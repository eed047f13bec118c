#include "estimator.h"

namespace pgvar {

// With R_c = R + c D and Q = sum_i sum_t s_t u_t (u_t = R_c, or w_t for reward-to-go):
//   sum_i Q_i = a_r + c a_d                      (full return)
//             = a_r + c a_d - (x + c y)          (reward-to-go, see rollout.h)
// A baseline that is one number per episode, b_i, subtracts sum_i b_i S_i; a per-step one
// subtracts sum_{i,t} s_t b_t, gathered as a channel by the rollout.
// Every expression below is evaluated in place, without temporaries: this runs once per variant
// per batch.
void Estimate(const BatchSums& b, const Variant& v, double optimal_b, Eigen::VectorXd& q) {
  const double c = v.offset;
  const double n = b.episodes;
  q = b.a_r + c * b.a_d;
  if (v.reward_to_go) q -= b.x + c * b.y;
  const double total_return = b.sum_r + c * b.sum_d;  // sum_i R_c,i
  switch (v.baseline.kind) {
    case BaselineKind::kNone:
      break;
    case BaselineKind::kConstant:
      q -= v.baseline.value * b.a1;
      break;
    case BaselineKind::kBatchMean:
      q -= (total_return / n) * b.a1;
      break;
    case BaselineKind::kLoo:
      // b_i = (sum_j R_j - R_i) / (N - 1)
      q -= (total_return * b.a1 - (b.a_r + c * b.a_d)) / (n - 1);
      break;
    case BaselineKind::kOptimal:
      q -= optimal_b * b.a1;
      break;
    case BaselineKind::kOptimalBatch: {
      // b = sum_i S_i . Q_i / sum_i |S_i|^2 over this batch.
      double num = b.nn_r + c * b.nn_d;
      if (v.reward_to_go) num -= b.sx + c * b.sy;
      const double bhat = b.nn > 0 ? num / b.nn : 0.0;
      q -= bhat * b.a1;
      break;
    }
    case BaselineKind::kTime: {
      // b_t for episode i = (M_t - w_t^i) / (N - 1): the batch total without the episode itself.
      // sum_{i,t} s_t w_t^i = a_r + c a_d - (x + c y)
      q -= (b.time0 + c * b.time1 - (b.a_r + c * b.a_d - (b.x + c * b.y))) / (n - 1);
      break;
    }
    case BaselineKind::kValue:
      q -= b.value0 + c * b.value1;
      break;
    case BaselineKind::kFittedValue:
      q -= b.fit0 + c * b.fit1;
      break;
    case BaselineKind::kFittedValueSameBatch:
      q -= b.fitsb0 + c * b.fitsb1;
      break;
  }
  q /= n;
}

}  // namespace pgvar
