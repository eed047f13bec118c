// A value, or the reason it is missing.
#pragma once

#include <string>
#include <tl/expected.hpp>
#include <utility>

namespace pgvar {

// What an oracle or an env returns where it may have no answer (a closed form not derived, a
// problem past the work limit): the value, or the reason it is missing, as a sentence. The reason
// is shown, not handled: it goes into the report's *_note fields (exact_note, decomposition_note,
// estimator_mean_note, objective_best_note) and into config errors. Result<void> is a yes, or a
// no with its reason. tl::expected (Debian's libexpected-dev) is std::expected's C++20 stand-in.
template <class T>
using Result = tl::expected<T, std::string>;

// The error of a Result: `return Missing("no closed form ...");`.
inline tl::unexpected<std::string> Missing(std::string reason) {
  return tl::unexpected<std::string>(std::move(reason));
}

// The reason a Result holds, or "" where it holds a value.
template <class T>
std::string ReasonOf(const Result<T>& r) {
  return r ? std::string() : r.error();
}

}  // namespace pgvar
