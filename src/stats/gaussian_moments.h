// Moments of products of quadratic forms in one Gaussian vector, expanded once, symbolically.
//
// The vector is y = (z, 1), z ~ N(0, I): its mean is mu = e_last and its covariance J = diag(I, 0).
// A product has slots of two kinds: 'L', a low-rank form y'Xy = (a'y)(b'y), X = (a b' + b a') / 2,
// and 'D', a dense symmetric form y'Yy (the first 'D' of the product is called A, the second B).
// E[q_1 .. q_r] is the sum over the set partitions of the slots of products of joint cumulants,
// each from the cyclic-trace formula for symmetric forms,
//   kappa(F_1..F_r) = 2^{r-1} [ sum_{s in S_{r-1}} tr(F_1 J F_s2 J .. F_sr J)
//                               + sum_{p in S_r} mu' F_p1 J F_p2 J .. J F_pr mu ].
// Every trace and chain through a low-rank form breaks at its two vectors into segments between
// two "ends" (the vectors of the low-rank slots, or mu), passing at most the two dense forms; the
// traces with no low-rank form are tr(A J), tr(B J) and tr(A J B J). So the moment is a polynomial
// in segment values (a MomentProgram), built once per product shape, and evaluated for any forms
// from small tables of segments (SegmentTables). The lqr oracle (envs/lqr/lqr_oracle.cpp) fills the
// tables fast from the structure of its forms; SegmentTablesOf fills them directly, for checks.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string_view>
#include <vector>

namespace pgvar {

// At most 4 slots in a product, of which at most two dense.
constexpr int kMaxMomentSlots = 4;
// An end of a segment: 2 s + 0 is the low-rank slot s's vector a, 2 s + 1 its b; kMuEnd is mu.
constexpr int kMuEnd = 2 * kMaxMomentSlots;

// Which table a factor of a monomial reads.
enum class Segment : uint8_t {
  kDirect,     // u' J v between two vector ends (u' mu with one end mu; mu' mu = 1)
  kThroughA,   // u~' A v~, u~ = J u for a vector end and mu for mu
  kThroughB,   // u~' B v~
  kThroughAB,  // u~' A J B v~ (read backwards, v~' B J A u~ is the same number)
  kTraceA,     // tr(A J): no end
  kTraceB,     // tr(B J)
  kTraceAB,    // tr(A J B J)
};

struct SegmentFactor {
  Segment table = Segment::kDirect;
  uint8_t u = 0, v = 0;  // ends (2 s + o, or kMuEnd)
};

// E[q_1 .. q_r] as sum_i coef[i] prod_{f in monomial i} factor value.
struct MomentProgram {
  std::vector<double> coef;
  std::vector<int> begin;  // the factors of monomial i are factors[begin[i] .. begin[i + 1])
  std::vector<SegmentFactor> factors;

  // The program of a product of slots, `kinds` a string of 'L' and 'D' (at most kMaxMomentSlots
  // slots, at most two 'D'). Throws std::invalid_argument otherwise.
  static MomentProgram Build(std::string_view kinds);
  // Monomials plus factors: the work of one evaluation.
  size_t Size() const { return coef.size() + factors.size(); }
};

// The segment values between k ends, indexed by the caller's end numbers, and the dense traces.
struct SegmentTables {
  Eigen::MatrixXd direct, through_a, through_b, through_ab;
  double trace_a = 0, trace_b = 0, trace_ab = 0;
};

// The program's value for one assignment of ends: end_index[e] is the row/column of end e
// (2 s + o for the low-rank slots, kMuEnd for mu) in the tables.
double EvaluateMoment(const MomentProgram& program, const SegmentTables& tables,
                      const int* end_index);

// The tables for explicit forms, straight from the definitions (O(d^3)): `ends` holds the end
// vectors as columns in y's coordinates, the last of them mu = e_last; A and B are the dense forms
// (d x d, symmetric; either may be empty where the product has fewer dense slots).
SegmentTables SegmentTablesOf(const Eigen::MatrixXd& ends, const Eigen::MatrixXd& A,
                              const Eigen::MatrixXd& B);

}  // namespace pgvar
