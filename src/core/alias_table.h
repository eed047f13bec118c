// Walker's alias method, Vose's construction: draws from a discrete distribution in O(1) from
// one 64-bit random number, branch-free. Shared by the tabular softmax (actions) and the tabular
// env (next-state branches).
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

namespace pgvar {

// Column a of a table of n keeps itself with probability threshold[a] / 2^32 and gives alias[a]
// otherwise; a draw picks the column from the high 32 bits and decides with the low 32
// (AliasPick). `p` sums to 1 (within rounding); the probabilities are exact to about 2^-32.
inline void BuildAliasTable(const double* p, int n, uint32_t* threshold, int* alias) {
  std::vector<double> scaled(n);
  std::vector<int> small, large;
  for (int a = 0; a < n; ++a) {
    scaled[a] = p[a] * n;
    (scaled[a] < 1.0 ? small : large).push_back(a);
  }
  auto set = [&](int a, double keep, int other) {
    threshold[a] = keep >= 1.0 ? UINT32_MAX : static_cast<uint32_t>(std::ldexp(keep, 32));
    alias[a] = keep >= 1.0 ? a : other;
  };
  while (!small.empty() && !large.empty()) {
    const int lo = small.back(), hi = large.back();
    small.pop_back();
    set(lo, scaled[lo], hi);
    scaled[hi] -= 1.0 - scaled[lo];
    if (scaled[hi] < 1.0) {
      large.pop_back();
      small.push_back(hi);
    }
  }
  for (int a : large) set(a, 1.0, a);
  for (int a : small) set(a, 1.0, a);  // only rounding leaves a column here
}

// The column of a table of n that the 64-bit draw `bits` picks (before its alias is considered).
inline int AliasColumn(uint64_t bits, int n) {
  return static_cast<int>(((bits >> 32) * static_cast<uint64_t>(n)) >> 32);
}

}  // namespace pgvar
