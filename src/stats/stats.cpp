#include "stats/stats.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numbers>

namespace pgvar {

GradientAccumulator::GradientAccumulator(int dim, Eigen::VectorXd truth)
    : truth_(std::move(truth)), truth_norm_(truth_.norm()) {
  mean_.setZero(dim);
  m2_.setZero(dim, dim);
  delta_.setZero(dim);
  delta2_.setZero(dim);
}

void GradientAccumulator::Clear() {
  n_ = 0;
  mean_.setZero();
  m2_.setZero();
  cos_sum_ = sq_err_sum_ = 0.0;
  wrong_ = 0;
}

void GradientAccumulator::Add(const Eigen::VectorXd& g) {
  ++n_;
  delta_ = g - mean_;
  mean_ += delta_ / static_cast<double>(n_);
  delta2_ = g - mean_;
  m2_.noalias() += delta_ * delta2_.transpose();
  const double gn = g.norm();
  const double cosine = (gn > 0 && truth_norm_ > 0) ? g.dot(truth_) / (gn * truth_norm_) : 0.0;
  cos_sum_ += cosine;
  wrong_ += cosine < 0;
  sq_err_sum_ += (g - truth_).squaredNorm();
}

void GradientAccumulator::Merge(const GradientAccumulator& o) {
  if (o.n_ == 0) return;
  if (n_ == 0) {
    *this = o;
    return;
  }
  const double na = static_cast<double>(n_), nb = static_cast<double>(o.n_), n = na + nb;
  const Eigen::VectorXd d = o.mean_ - mean_;
  mean_ += d * (nb / n);
  m2_ += o.m2_ + d * d.transpose() * (na * nb / n);
  n_ += o.n_;
  cos_sum_ += o.cos_sum_;
  wrong_ += o.wrong_;
  sq_err_sum_ += o.sq_err_sum_;
}

namespace {

// P(|T| <= t) for Student's t with integer dof, by the finite series of Abramowitz and Stegun
// 26.7.3 (odd dof) and 26.7.4 (even dof), with theta = atan(t / sqrt(dof)).
double TwoSidedTCdf(double t, int dof) {
  const double theta = std::atan(t / std::sqrt(static_cast<double>(dof)));
  const double c2 = std::cos(theta) * std::cos(theta), sn = std::sin(theta);
  double term = 1.0, sum = 1.0;
  if (dof % 2 == 1) {
    if (dof == 1) return 2.0 * theta / std::numbers::pi;
    for (int k = 2; k <= dof - 3; k += 2) sum += (term *= c2 * k / (k + 1.0));
    return 2.0 / std::numbers::pi * (theta + sn * std::cos(theta) * sum);
  }
  for (int k = 1; k <= dof - 3; k += 2) sum += (term *= c2 * k / (k + 1.0));
  return sn * sum;
}

}  // namespace

MeanWithStderr MeanAndStderr(const std::vector<double>& sample) {
  MeanWithStderr m;
  double sum = 0;
  for (double v : sample)
    if (std::isfinite(v)) sum += v, ++m.count;
  if (m.count == 0) return m;
  const double n = static_cast<double>(m.count);
  m.mean = sum / n;
  if (m.count < 2) return m;
  double ss = 0;
  for (double v : sample)
    if (std::isfinite(v)) ss += (v - m.mean) * (v - m.mean);
  m.se = std::sqrt(ss / (n - 1) / n);
  return m;
}

double MeanWithStderr::Ci95HalfWidth() const {
  return count < 2 ? std::numeric_limits<double>::quiet_NaN()
                   : StudentT975(static_cast<int>(count - 1)) * se;
}

double StudentT975(int dof) {
  if (dof <= 0) return std::numeric_limits<double>::infinity();
  double lo = 0.0, hi = 700.0;  // t_{0.975} at 1 dof is 12.7
  for (int i = 0; i < 100; ++i) {
    const double mid = 0.5 * (lo + hi);
    (TwoSidedTCdf(mid, dof) < 0.95 ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

std::optional<Interval> TotalVarianceCI(double total, const std::vector<double>& block_totals) {
  const int b = static_cast<int>(block_totals.size());
  if (b < 2) return std::nullopt;
  double mean = 0.0;
  for (double t : block_totals) mean += t;
  mean /= b;
  double ss = 0.0;
  for (double t : block_totals) ss += (t - mean) * (t - mean);
  const double se = std::sqrt(ss / (b - 1) / b);
  const double half = StudentT975(b - 1) * se;
  return Interval{std::max(0.0, total - half), total + half, se};
}

std::optional<PairedComparison> ComparePaired(double total_a, const std::vector<double>& blocks_a,
                                              double total_b, const std::vector<double>& blocks_b,
                                              double mse_a, const std::vector<double>& mse_blocks_a,
                                              double mse_b,
                                              const std::vector<double>& mse_blocks_b) {
  const size_t b = blocks_a.size();
  if (b < 2 || blocks_b.size() != b || mse_blocks_a.size() != b || mse_blocks_b.size() != b)
    return std::nullopt;
  if (!(total_b > 0) || !(total_a >= 0)) return std::nullopt;
  auto mean = [](const std::vector<double>& x) {
    double m = 0;
    for (double v : x) m += v / static_cast<double>(x.size());
    return m;
  };
  // The standard error of a mean over the blocks, from the blocks' spread.
  auto stderr_of = [&](const std::vector<double>& x) {
    const double m = mean(x);
    double ss = 0;
    for (double v : x) ss += (v - m) * (v - m);
    return std::sqrt(ss / static_cast<double>(b - 1) / static_cast<double>(b));
  };
  const double ma = mean(blocks_a), mb = mean(blocks_b);
  if (!(mb > 0)) return std::nullopt;
  std::vector<double> d(b), e(b);
  for (size_t k = 0; k < b; ++k) {
    d[k] = (ma > 0 ? blocks_a[k] / ma : 0.0) - blocks_b[k] / mb;
    e[k] = mse_blocks_a[k] - mse_blocks_b[k];
  }
  const double t = StudentT975(static_cast<int>(b) - 1);
  const double ratio = total_a / total_b;
  const double se_log = stderr_of(d);
  const double diff = mse_a - mse_b;
  const double se_diff = stderr_of(e);
  return PairedComparison{
      .ratio = ratio,
      .ratio_ci = {ratio * std::exp(-t * se_log), ratio * std::exp(t * se_log), se_log},
      .difference = diff,
      .difference_ci = {diff - t * se_diff, diff + t * se_diff, se_diff}};
}

std::optional<Slope> LogLogSlope(const std::vector<double>& x, const std::vector<double>& y) {
  const size_t n = x.size();
  if (n < 3) return std::nullopt;
  double mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) mx += std::log(x[i]) / n, my += std::log(y[i]) / n;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    const double dx = std::log(x[i]) - mx;
    sxx += dx * dx;
    sxy += dx * (std::log(y[i]) - my);
  }
  if (sxx <= 0) return std::nullopt;
  const double slope = sxy / sxx, intercept = my - slope * mx;
  double rss = 0;
  for (size_t i = 0; i < n; ++i) {
    const double r = std::log(y[i]) - intercept - slope * std::log(x[i]);
    rss += r * r;
  }
  return Slope{slope, std::sqrt(rss / (n - 2) / sxx), static_cast<int>(n)};
}

std::optional<Slope> WeightedLogLogSlope(const std::vector<double>& x, const std::vector<double>& y,
                                         const std::vector<double>& se_y) {
  const size_t n = x.size();
  if (n < 3) return std::nullopt;
  std::vector<double> lx(n), ly(n), w(n);
  double sw = 0, mx = 0, my = 0;
  for (size_t i = 0; i < n; ++i) {
    lx[i] = std::log(x[i]);
    ly[i] = std::log(y[i]);
    const double rel = se_y[i] / y[i];
    w[i] = 1.0 / (rel * rel);
    sw += w[i];
    mx += w[i] * lx[i];
    my += w[i] * ly[i];
  }
  mx /= sw;
  my /= sw;
  double sxx = 0, sxy = 0;
  for (size_t i = 0; i < n; ++i) {
    sxx += w[i] * (lx[i] - mx) * (lx[i] - mx);
    sxy += w[i] * (lx[i] - mx) * (ly[i] - my);
  }
  if (!(sxx > 0)) return std::nullopt;
  const double slope = sxy / sxx;
  double chi2 = 0;
  for (size_t i = 0; i < n; ++i) {
    const double r = ly[i] - my - slope * (lx[i] - mx);
    chi2 += w[i] * r * r;
  }
  const double inflate = std::max(1.0, chi2 / static_cast<double>(n - 2));
  return Slope{slope, std::sqrt(inflate / sxx), static_cast<int>(n)};
}

int BlockCount(int64_t replicates) {
  // At least 8 replicates a block, at most 32 blocks.
  return static_cast<int>(std::clamp<int64_t>(replicates / 8, 1, 32));
}

int64_t BlockBegin(int64_t replicates, int blocks, int b) { return replicates * b / blocks; }

}  // namespace pgvar
