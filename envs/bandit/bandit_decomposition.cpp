// The bandit's variance decomposition in closed form (src/stats/decomposition.h). One step and one
// state: E[g | s] = grad J is a constant, so state = 0, and there is no other step, so
// cross_time = 0. Given the arm a, g = s_a (r - b) with r ~ (mu_a + c, sigma_a^2), so
//   E[g | a] = s_a (mu_a + c - b),  tr Var(g | a) = sigma_a^2 |s_a|^2,
//   trajectory = sum_a pi_a sigma_a^2 |s_a|^2,
//   action     = sum_a pi_a (mu_a + c - b)^2 |s_a|^2 - |grad J|^2,
// which add up to the trace of EpisodeCovariance (bandit.h).
#include "envs/bandit/bandit.h"

namespace pgvar {

Result<VarianceDecomposition> BanditOracle::EpisodeDecomposition(const EpisodeEstimator& e) const {
  const double c = e.offset;
  const double b = BaselineOf(e);
  const int k = static_cast<int>(pi_.size());
  const double pi2 = pi_.squaredNorm();
  VarianceDecomposition d;
  d.method = "exact";
  d.conditioning = Conditioning::kState;
  d.action = -Gradient(c).squaredNorm();
  for (int a = 0; a < k; ++a) {
    const double s2 = 1.0 - 2.0 * pi_[a] + pi2;  // |e_a - pi|^2
    const double m = mu_[a] + c - b;
    d.action += pi_[a] * m * m * s2;
    d.trajectory += pi_[a] * var_[a] * s2;
  }
  return d;
}

}  // namespace pgvar
