// The symbolic moments of gaussian_moments.h against an independent computation: every dense form
// written as a sum of squares of linear forms (its eigen-decomposition), every product of linear
// forms in y = mu + z, z ~ N(0, J), taken in expectation by Isserlis' (Wick's) theorem: a sum over
// which factors take their mean and over the perfect matchings of the rest. Also against sampling.
#include "stats/gaussian_moments.h"

#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <cmath>
#include <functional>
#include <random>
#include <string>
#include <vector>

namespace pgvar {
namespace {

// E[prod_k (c_k' y)] for y with mean mu and covariance J, by Isserlis' theorem.
double WickMoment(const std::vector<Eigen::VectorXd>& c, const Eigen::VectorXd& mu,
                  const Eigen::MatrixXd& J) {
  const int r = static_cast<int>(c.size());
  double total = 0.0;
  for (int mean_mask = 0; mean_mask < (1 << r); ++mean_mask) {
    double mean_part = 1.0;
    std::vector<int> rest;
    for (int k = 0; k < r; ++k)
      if (mean_mask >> k & 1)
        mean_part *= c[k].dot(mu);
      else
        rest.push_back(k);
    if (rest.size() % 2 != 0 || mean_part == 0.0) continue;
    // The sum over perfect matchings of `rest` of the products of covariances.
    std::function<double(std::vector<int>)> matchings = [&](std::vector<int> left) -> double {
      if (left.empty()) return 1.0;
      const int first = left[0];
      double sum = 0.0;
      for (size_t j = 1; j < left.size(); ++j) {
        std::vector<int> next;
        for (size_t i = 1; i < left.size(); ++i)
          if (i != j) next.push_back(left[i]);
        sum += c[first].dot(J * c[left[j]]) * matchings(next);
      }
      return sum;
    };
    total += mean_part * matchings(rest);
  }
  return total;
}

struct Forms {
  int d = 0;
  Eigen::VectorXd mu;
  Eigen::MatrixXd J;
  std::vector<Eigen::VectorXd> a, b;  // the low-rank slots' vectors, by slot
  Eigen::MatrixXd A, B;               // the dense forms
};

Forms RandomForms(int d, uint32_t seed) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> normal;
  Forms f;
  f.d = d;
  f.mu = Eigen::VectorXd::Zero(d);
  f.mu[d - 1] = 1.0;
  f.J = Eigen::MatrixXd::Identity(d, d);
  f.J(d - 1, d - 1) = 0.0;
  auto vec = [&] {
    Eigen::VectorXd v(d);
    for (int i = 0; i < d; ++i) v[i] = normal(gen);
    return v;
  };
  auto sym = [&] {
    Eigen::MatrixXd m(d, d);
    for (int i = 0; i < d; ++i)
      for (int j = 0; j < d; ++j) m(i, j) = normal(gen);
    return Eigen::MatrixXd(0.5 * (m + m.transpose()));
  };
  for (int s = 0; s < kMaxMomentSlots; ++s) {
    f.a.push_back(vec());
    f.b.push_back(vec());
  }
  f.A = sym();
  f.B = sym();
  return f;
}

// E[prod over slots] by Wick: a dense form y'My = sum_i lambda_i (e_i' y)^2.
double BruteForce(const std::string& kinds, const Forms& f) {
  std::vector<std::vector<std::pair<double, std::vector<Eigen::VectorXd>>>> slots;
  int dense = 0;
  for (size_t s = 0; s < kinds.size(); ++s) {
    std::vector<std::pair<double, std::vector<Eigen::VectorXd>>> terms;
    if (kinds[s] == 'L') {
      terms.push_back({1.0, {f.a[s], f.b[s]}});
    } else {
      const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> es(dense++ == 0 ? f.A : f.B);
      for (int i = 0; i < f.d; ++i)
        terms.push_back(
            {es.eigenvalues()[i], {es.eigenvectors().col(i), es.eigenvectors().col(i)}});
    }
    slots.push_back(terms);
  }
  double total = 0.0;
  std::function<void(size_t, double, std::vector<Eigen::VectorXd>)> expand =
      [&](size_t s, double coef, std::vector<Eigen::VectorXd> linear) {
        if (s == slots.size()) {
          total += coef * WickMoment(linear, f.mu, f.J);
          return;
        }
        for (const auto& [weight, vs] : slots[s]) {
          std::vector<Eigen::VectorXd> next = linear;
          next.insert(next.end(), vs.begin(), vs.end());
          expand(s + 1, coef * weight, next);
        }
      };
  expand(0, 1.0, {});
  return total;
}

// The program's value with the tables of SegmentTablesOf: ends [a_0, b_0, .., a_3, b_3, mu].
double Symbolic(const std::string& kinds, const Forms& f) {
  Eigen::MatrixXd ends(f.d, 2 * kMaxMomentSlots + 1);
  for (int s = 0; s < kMaxMomentSlots; ++s) {
    ends.col(2 * s) = f.a[s];
    ends.col(2 * s + 1) = f.b[s];
  }
  ends.col(2 * kMaxMomentSlots) = f.mu;
  int end_index[kMuEnd + 1];
  for (int e = 0; e <= kMuEnd; ++e) end_index[e] = e;
  return EvaluateMoment(MomentProgram::Build(kinds), SegmentTablesOf(ends, f.A, f.B), end_index);
}

TEST(GaussianMoments, EveryProductShapeMatchesIsserlisOnRandomForms) {
  for (const std::string kinds :
       {"L", "D", "LL", "LD", "DD", "LLD", "LDD", "LDL", "LDLD", "LLDD", "DLDL", "LLLL", "LLLD"})
    for (uint32_t seed = 1; seed <= 3; ++seed) {
      const Forms f = RandomForms(4, seed);
      const double exact = BruteForce(kinds, f), symbolic = Symbolic(kinds, f);
      EXPECT_NEAR(symbolic, exact, 1e-9 * (1.0 + std::abs(exact)))
          << kinds << " seed " << seed << ": symbolic " << symbolic << ", Isserlis " << exact;
    }
}

// The mean of each product's Monte Carlo estimate is within 4 standard errors of the program's
// value: the Wick computation above shares no code with the engine, and neither does sampling.
TEST(GaussianMoments, MonteCarloAgreesWithin4Sigma) {
  const Forms f = RandomForms(3, 11);
  std::mt19937 gen(5);
  std::normal_distribution<double> normal;
  constexpr int kSamples = 400000;
  for (const std::string kinds : {"LD", "LLD", "LDLD"}) {
    double sum = 0, sum2 = 0;
    for (int i = 0; i < kSamples; ++i) {
      Eigen::VectorXd y = f.mu;
      for (int k = 0; k < f.d - 1; ++k) y[k] = normal(gen);
      double product = 1.0;
      int dense = 0;
      for (size_t s = 0; s < kinds.size(); ++s)
        product *=
            kinds[s] == 'L' ? f.a[s].dot(y) * f.b[s].dot(y) : y.dot((dense++ == 0 ? f.A : f.B) * y);
      sum += product;
      sum2 += product * product;
    }
    const double mean = sum / kSamples;
    const double se = std::sqrt((sum2 / kSamples - mean * mean) / (kSamples - 1));
    EXPECT_NEAR(mean, Symbolic(kinds, f), 4 * se) << kinds;
  }
}

TEST(GaussianMoments, RefusesShapesItCannotExpand) {
  for (const char* kinds : {"", "LDLDL", "DDD", "LX"})
    EXPECT_THROW(MomentProgram::Build(kinds), std::invalid_argument) << kinds;
}

}  // namespace
}  // namespace pgvar
