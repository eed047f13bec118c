#include "stats/verdict.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <boost/math/distributions/fisher_f.hpp>
#include <boost/math/distributions/non_central_f.hpp>
#include <cmath>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <vector>

namespace pgvar {
namespace {

constexpr double kEps = std::numeric_limits<double>::epsilon();

// Eigenvalues below this are a null direction: rounding noise of the estimates (delta^2 / R for
// the mean of R of them) or the eigen-solver's own error (a few p eps lambda_max).
double NullCutoff(const Eigen::VectorXd& eigenvalues, double rounding, int64_t replicates) {
  const double lmax = std::max(0.0, eigenvalues.maxCoeff());
  return std::max(rounding * rounding / static_cast<double>(replicates),
                  64.0 * eigenvalues.size() * kEps * lmax);
}

// Whether some direction of the null space `vn` (columns: orthonormal directions in which the
// estimates had no spread) carries a bias the oracle's exact covariance cannot explain: the
// exact covariance restricted to the null space is diagonalised, and a direction w is a
// structural zero with a certain bias when |w . b| > delta + 6 sqrt(w^T Sigma w / R). A direction
// the estimator can vary in, however rarely (an arm of probability 1e-15), has its exact variance
// there, so its missing spread stays a sampling zero; the sum-to-zero direction of a softmax has
// none. Diagonalising inside the null space keeps a structural direction from hiding behind an
// unvisited state.
bool StructuralBiasWithin(const Eigen::MatrixXd& vn, const Eigen::VectorXd& bias,
                          const Eigen::MatrixXd& exact, double rounding, int64_t replicates) {
  const Eigen::MatrixXd e = vn.transpose() * exact * vn;
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(e);
  const Eigen::VectorXd beta = es.eigenvectors().transpose() * (vn.transpose() * bias);
  for (int k = 0; k < beta.size(); ++k) {
    const double sd = std::sqrt(std::abs(es.eigenvalues()[k]) / static_cast<double>(replicates));
    if (std::abs(beta[k]) > rounding + 6.0 * sd) return true;
  }
  return false;
}

}  // namespace

double RoundingTolerance(int batch_size, int horizon, int params, double scale, double truth_norm) {
  const double terms = static_cast<double>(batch_size) * std::max(1, horizon) + params + 1;
  return 4.0 * terms * kEps * (scale + truth_norm);
}

BiasTest TestBias(const BiasTestInput& in) {
  BiasTest t;
  const int p = static_cast<int>(in.bias.size());
  if (in.deterministic && !in.truth_stderr) {
    // Every direction is a structural zero: the estimate is the same number for any batch, so
    // against an exact truth its bias is certain from one replicate. (Against a reference truth,
    // the reference's own error is what is left to test: the general path below.)
    const bool biased = in.bias.norm() > in.rounding;
    t.p_value = biased ? 0.0 : 1.0;
    t.statistic = biased ? std::optional<double>() : 0.0;
    t.method = biased ? kStructuralBias : kWithinRounding;
    return t;
  }
  const double r = static_cast<double>(in.replicates);
  Eigen::MatrixXd c = in.covariance / r;
  if (in.truth_covariance)
    c += *in.truth_covariance;
  else if (in.truth_stderr)
    c.diagonal() += in.truth_stderr->cwiseAbs2();
  Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(c);
  const Eigen::VectorXd& lambda = es.eigenvalues();
  const Eigen::MatrixXd& v = es.eigenvectors();
  const double cut = NullCutoff(lambda, in.rounding, in.replicates);

  const Eigen::VectorXd coords = v.transpose() * in.bias;  // bias in the eigenbasis
  const double truth_norm = in.truth.norm();
  const Eigen::VectorXd u =
      truth_norm > 0 ? Eigen::VectorXd(in.truth / truth_norm) : Eigen::VectorXd::Zero(p);
  const Eigen::VectorXd u_coords = v.transpose() * u;
  double t2 = 0.0, info = 0.0, null_bias2 = 0.0;
  std::vector<int> null_dirs;
  int rank = 0;
  for (int k = 0; k < p; ++k) {
    if (lambda[k] > cut) {
      ++rank;
      t2 += coords[k] * coords[k] / lambda[k];
      info += u_coords[k] * u_coords[k] / lambda[k];
    } else {
      null_bias2 += coords[k] * coords[k];
      null_dirs.push_back(k);
    }
  }
  const bool null_biased = std::sqrt(null_bias2) > in.rounding;
  if (null_biased) {
    Eigen::MatrixXd vn(p, static_cast<int>(null_dirs.size()));
    for (size_t j = 0; j < null_dirs.size(); ++j) vn.col(static_cast<int>(j)) = v.col(null_dirs[j]);
    const bool structural =
        in.deterministic ||
        (in.exact_covariance &&
         StructuralBiasWithin(vn, in.bias, *in.exact_covariance, in.rounding, in.replicates));
    if (structural) {
      // The estimator cannot vary along `dir`, yet its mean misses the truth there: a
      // deterministic bias, certain from any number of replicates.
      t.p_value = 0.0;
      t.method = kStructuralBias;
      t.df = rank;
      return t;
    }
    t.untested = p - rank;
  }
  t.df = rank;
  t.information = info;
  if (rank == 0) {
    if (null_biased) {
      t.method = kInconclusive;
    } else {
      t.method = kWithinRounding;  // no spread, and the mean is the truth to rounding
      t.statistic = 0.0;
      t.p_value = 1.0;
    }
    return t;
  }
  // The support is estimated from the same replicates: with R <= rank + 1 it is the span of the
  // sample itself and the F distribution no longer holds.
  if (!in.truth_stderr && in.replicates < rank + 2) {
    t.method = kTooFewReplicates;
    t.information = 0.0;
    return t;
  }
  const int df2 = static_cast<int>(std::max<int64_t>(1, in.replicates - rank));
  t.df_denominator = df2;
  t.statistic = t2;
  const double f = t2 * df2 / (rank * std::max(1.0, r - 1.0));
  const boost::math::fisher_f_distribution<double> dist(rank, df2);
  t.p_value = boost::math::cdf(boost::math::complement(dist, f));
  t.method = null_biased ? kPartial : (in.truth_stderr ? kHotellingWithReference : kHotelling);
  return t;
}

nlohmann::json BiasTestJson(const BiasTest& t) {
  auto opt = [](const std::optional<double>& x) {
    return x && std::isfinite(*x) ? nlohmann::json(*x) : nlohmann::json();
  };
  return {{"statistic", opt(t.statistic)},
          {"df", t.df},
          {"df_denominator",
           t.df_denominator > 0 ? nlohmann::json(t.df_denominator) : nlohmann::json()},
          {"p_value", opt(t.p_value)},
          {"method", t.method},
          {"untested_directions", t.untested},
          {"information", t.information}};
}

std::optional<double> DetectableBias(int df, int df2, double information, double truth_norm,
                                     double level, double power) {
  if (df <= 0 || df2 <= 0 || !(information > 0) || !(truth_norm > 0)) return std::nullopt;
  // Boost's noncentral F gives up past a noncentrality of about 2^31 (tiny df2 at a tiny level):
  // a bias that needs more than kMaxNoncentrality is reported as not reachable (nullopt).
  constexpr double kMaxNoncentrality = 1e9;
  try {
    const boost::math::fisher_f_distribution<double> central(df, df2);
    const double crit = boost::math::quantile(boost::math::complement(central, level));
    auto power_at = [&](double nc) {
      const boost::math::non_central_f_distribution<double> d(df, df2, nc);
      return boost::math::cdf(boost::math::complement(d, crit));
    };
    double lo = 0.0, hi = 1.0;
    while (power_at(hi) < power) {
      if (hi >= kMaxNoncentrality) return std::nullopt;
      hi *= 2.0;
    }
    for (int i = 0; i < 60; ++i) {
      const double mid = 0.5 * (lo + hi);
      (power_at(mid) < power ? lo : hi) = mid;
    }
    // Under a bias b, (R - d) / (d (R - 1)) T^2 is noncentral F(d, R - d) with noncentrality
    // R b^T Sigma^-1 b = b^T C^-1 b, which for b = delta u is delta^2 * information.
    return std::sqrt(hi / information) / truth_norm;
  } catch (const std::exception&) {  // Boost's evaluation_error or overflow_error
    return std::nullopt;
  }
}

std::vector<bool> HolmReject(const std::vector<double>& p, double alpha) {
  const size_t m = p.size();
  std::vector<size_t> order(m);
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] < p[b]; });
  std::vector<bool> reject(m, false);
  for (size_t k = 0; k < m; ++k) {
    if (!(p[order[k]] <= alpha / static_cast<double>(m - k))) break;
    reject[order[k]] = true;
  }
  return reject;
}

void ApplyFamilyVerdicts(nlohmann::json& report, double alpha) {
  nlohmann::json& cells = report["cells"];
  std::vector<double> p;
  std::vector<size_t> tested;
  for (size_t i = 0; i < cells.size(); ++i) {
    const nlohmann::json& pv = cells[i]["bias"]["test"]["p_value"];
    if (pv.is_number()) {
      p.push_back(pv.get<double>());
      tested.push_back(i);
    }
  }
  const std::vector<bool> reject = HolmReject(p, alpha);
  for (nlohmann::json& c : cells) c["bias"]["significant"] = false;
  int flagged = 0;
  for (size_t k = 0; k < tested.size(); ++k) {
    cells[tested[k]]["bias"]["significant"] = static_cast<bool>(reject[k]);
    flagged += reject[k];
  }
  const double level = p.empty() ? alpha : alpha / static_cast<double>(p.size());
  for (nlohmann::json& c : cells) {
    const nlohmann::json& t = c["bias"]["test"];
    double g2 = 0.0;
    for (const nlohmann::json& x : c["truth"]["gradient"]) g2 += x.get<double>() * x.get<double>();
    const std::optional<double> d =
        t["p_value"].is_number() && t["df_denominator"].is_number()
            ? DetectableBias(t["df"].get<int>(), t["df_denominator"].get<int>(),
                             t["information"].get<double>(), std::sqrt(g2), level)
            : std::nullopt;
    c["bias"]["detectable"] = d ? nlohmann::json(*d) : nlohmann::json();
  }
  report["meta"]["bias_test"] = {
      {"alpha", alpha},
      {"multiplicity", "holm"},
      {"tests", p.size()},
      {"flagged", flagged},
      {"detectable_level", level},
      {"detectable_power", 0.8},
      {"note",
       "bias.significant: Holm's step-down over every cell with a p-value, family-wise "
       "error <= alpha; bias.detectable: the bias along grad J, as a fraction of |grad J|, "
       "detected with power 0.8 at level alpha / tests"}};
}

}  // namespace pgvar
