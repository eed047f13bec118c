// The value fits of the fitted baselines: one-hot (state, t) for tabular envs, dense least
// squares over DenseValueFeatures for vector observations, and what an observation type supports.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <concepts>
#include <cstddef>
#include <type_traits>
#include <vector>

namespace pgvar {
namespace detail {

// Least squares over one-hot (state, t) features: the fit is the mean target of each visited
// (state, t) cell, and 0 (the minimum-norm solution) for cells never visited.
struct OneHotFit {
  std::vector<double> sum0, sum1, count;
  void Clear(int cells) {
    sum0.assign(cells, 0.0);
    sum1.assign(cells, 0.0);
    count.assign(cells, 0.0);
  }
  void Add(int cell, double y0, double y1) {
    sum0[cell] += y0;
    sum1[cell] += y1;
    count[cell] += 1.0;
  }
  double Fit0(int cell) const { return count[cell] > 0 ? sum0[cell] / count[cell] : 0.0; }
  double Fit1(int cell) const { return count[cell] > 0 ? sum1[cell] / count[cell] : 0.0; }
};

}  // namespace detail

// Dense features for the fitted value baselines on envs whose observation is a vector of K
// numbers (std::array<double, K>, e.g. the cart-pole's (x, x_dot, theta, theta_dot)). With
// tau = t / MaxSteps():
//   phi(s, t) = [1, tau, tau^2, s_1 .. s_K, s_i s_j for i <= j]
// every monomial of degree <= 2 in the state, plus a quadratic in time (3 + K + K(K+1)/2
// features; 17 for K = 4). The quadratic terms matter: under a policy that is symmetric in the
// state (the cart-pole at zero weights) the value is even in s, so linear terms alone would fit
// nothing but the time trend. The first kFree features (1, tau, tau^2) are fitted freely, the
// state ones are shrunk (DenseFit). Other observation types have kCount = 0 (no dense fit).
template <class Obs>
struct DenseValueFeatures {
  static constexpr int kCount = 0;
  static constexpr int kFree = 0;
};
template <size_t K>
struct DenseValueFeatures<std::array<double, K>> {
  static constexpr int kCount = static_cast<int>(3 + K + K * (K + 1) / 2);
  static constexpr int kFree = 3;
  using Vector = Eigen::Matrix<double, kCount, 1>;
  static void Compute(const std::array<double, K>& s, int t, double inv_horizon, Vector& phi) {
    const double tau = t * inv_horizon;
    phi[0] = 1.0;
    phi[1] = tau;
    phi[2] = tau * tau;
    int k = 3;
    for (size_t i = 0; i < K; ++i) phi[k++] = s[i];
    for (size_t i = 0; i < K; ++i)
      for (size_t j = i; j < K; ++j) phi[k++] = s[i] * s[j];
  }
};

// The same features for a fixed-size Eigen vector observation (the lqr's states, lqr_env.h).
template <int K, int Options>
requires(K > 0) struct DenseValueFeatures<Eigen::Matrix<double, K, 1, Options, K, 1>> {
  static constexpr int kCount = 3 + K + K * (K + 1) / 2;
  static constexpr int kFree = 3;
  using Vector = Eigen::Matrix<double, kCount, 1>;
  static void Compute(const Eigen::Matrix<double, K, 1, Options, K, 1>& s, int t,
                      double inv_horizon, Vector& phi) {
    const double tau = t * inv_horizon;
    phi[0] = 1.0;
    phi[1] = tau;
    phi[2] = tau * tau;
    int k = 3;
    for (int i = 0; i < K; ++i) phi[k++] = s[i];
    for (int i = 0; i < K; ++i)
      for (int j = i; j < K; ++j) phi[k++] = s[i] * s[j];
  }
};

// An observation that is a vector of numbers (std::array<double, K>, an Eigen vector): what the
// quadratic value table (batch_sums.h, ValueTable::quadratic) is evaluated on.
template <class Obs>
concept VectorObservation = !std::is_arithmetic_v<Obs> && requires(const Obs& o) {
  { o[0] } -> std::convertible_to<double>;
  { o.size() } -> std::convertible_to<std::ptrdiff_t>;
};

// What the batch rollout can compute beyond the basic sums, from the observation type alone:
// the value baseline and the one-hot fit index their tables by an integer state, the value
// baseline of a vector state is a quadratic form in it, and the dense fit needs
// DenseValueFeatures. EnvModel::Support() reports it for the env its Run() runs, so
// that the config rejects a baseline the rollout cannot compute, and BatchRollout refuses one,
// rather than leave its channel at zero.
struct RolloutSupport {
  bool state_tables = false;  // integer observations 0 .. n-1: the value table, the one-hot fit
  bool dense_fit = false;     // DenseValueFeatures: the dense fitted value
  bool vector_value = false;  // VectorObservation: the value baseline quadratic in the state
};
template <class Obs>
inline constexpr RolloutSupport kRolloutSupportOf{.state_tables = std::is_same_v<Obs, int>,
                                                  .dense_fit = DenseValueFeatures<Obs>::kCount > 0,
                                                  .vector_value = VectorObservation<Obs>};

namespace detail {

// Least squares over dense features, for both targets at once (y0 = w_t at offset 0 and its
// offset part y1 = D - Db_t, as in OneHotFit): the normal equations A beta = b with
// A = sum phi phi^T (over the n steps of the batch), solved by LDLT with a ridge on the diagonal:
//   A_kk += kTinyRidge A_kk                 for the first `Free` features (intercept and time),
//   A_kk += (kPriorSteps / n) A_kk          for the others (the state features),
// scale-free (relative to each feature's own mean square, A_kk / n). The tiny one only settles
// directions the data leave undetermined. The other is a prior worth kPriorSteps steps that
// shrinks the state coefficients to 0: with 17 features and the ~20 steps of one cart-pole
// episode, the plain least-squares fit extrapolates wildly (hold-out error of the fit from 2
// episodes 350x the variance of the targets, 2x with the prior; from 1000 episodes the prior
// changes it by 0.3%). Fixed-size: nothing allocates.
template <int F, int Free>
struct DenseFit {
  static constexpr double kTinyRidge = 1e-9;
  static constexpr double kPriorSteps = 100.0;
  using Vector = Eigen::Matrix<double, F, 1>;
  using Matrix = Eigen::Matrix<double, F, F>;
  Matrix a;  // lower triangle of sum phi phi^T
  Vector b0, b1, beta0, beta1;
  Vector ep, ep_rb, ep_db;  // the episode in progress: sum phi, sum phi Rb_t, sum phi Db_t
  Vector phi;               // scratch
  Eigen::LDLT<Matrix> ldlt;

  double steps = 0;

  void Clear() {
    a.setZero();
    b0.setZero();
    b1.setZero();
    steps = 0;
  }
  // One step whose targets are known (a stored batch).
  void Add(const Vector& x, double y0, double y1) {
    steps += 1;
    a.template selfadjointView<Eigen::Lower>().rankUpdate(x);
    b0 += y0 * x;
    b1 += y1 * x;
  }
  // The steps of an episode in progress: its targets R - Rb_t and D - Db_t are known only at its
  // end, so sum_t phi_t (R - Rb_t) = R sum_t phi_t - sum_t phi_t Rb_t is gathered in parts.
  void BeginEpisode() {
    ep.setZero();
    ep_rb.setZero();
    ep_db.setZero();
  }
  void AddStep(const Vector& x, double rb, double db) {
    steps += 1;
    a.template selfadjointView<Eigen::Lower>().rankUpdate(x);
    ep += x;
    ep_rb += rb * x;
    ep_db += db * x;
  }
  void EndEpisode(double r, double d) {
    b0 += r * ep - ep_rb;
    b1 += d * ep - ep_db;
  }
  void Solve() {
    const double prior = steps > 0 ? kPriorSteps / steps : 0.0;
    for (int k = 0; k < F; ++k) a(k, k) *= 1.0 + (k < Free ? kTinyRidge : prior);
    ldlt.compute(a);  // reads the lower triangle; a zero pivot (a feature never seen) gives 0
    beta0 = ldlt.solve(b0);
    beta1 = ldlt.solve(b1);
  }
  double Fit0(const Vector& x) const { return beta0.dot(x); }
  double Fit1(const Vector& x) const { return beta1.dot(x); }
};

struct NoDenseFit {};

template <class Obs>
using DenseFitFor = std::conditional_t<
    (DenseValueFeatures<Obs>::kCount > 0),
    DenseFit<std::max(DenseValueFeatures<Obs>::kCount, 1), DenseValueFeatures<Obs>::kFree>,
    NoDenseFit>;

}  // namespace detail

}  // namespace pgvar
