// Truths on one Eigen thread.
#pragma once

#include <Eigen/Core>

namespace pgvar {

// Eigen splits its large products (the lqr oracle's) over OpenMP's threads, in partial sums whose
// order follows the thread count: every truth is computed on one, so that no report depends on
// it, whether or not the caller is main() (which sets one for the whole process).
template <class F>
auto OnOneEigenThread(F f) {
  const int eigen_threads = Eigen::nbThreads();
  Eigen::setNbThreads(1);
  auto result = f();
  Eigen::setNbThreads(eigen_threads);
  return result;
}

}  // namespace pgvar
