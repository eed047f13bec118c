#include "baseline.h"

#include <array>
#include <utility>

#include <fmt/format.h>

namespace pgvar {
namespace {

constexpr std::array<std::pair<BaselineKind, std::string_view>, 10> kNames = {{
    {BaselineKind::kNone, "none"},
    {BaselineKind::kConstant, "constant"},
    {BaselineKind::kBatchMean, "batch_mean"},
    {BaselineKind::kLoo, "loo"},
    {BaselineKind::kOptimal, "optimal"},
    {BaselineKind::kOptimalBatch, "optimal_batch"},
    {BaselineKind::kTime, "time"},
    {BaselineKind::kValue, "value"},
    {BaselineKind::kFittedValue, "fitted_value"},
    {BaselineKind::kFittedValueSameBatch, "fitted_value_same_batch"},
}};

}  // namespace

std::string_view BaselineName(BaselineKind kind) {
  for (const auto& [k, name] : kNames)
    if (k == kind) return name;
  return "?";
}

std::optional<BaselineKind> ParseBaselineName(std::string_view name) {
  for (const auto& [k, n] : kNames)
    if (n == name) return k;
  return std::nullopt;
}

std::string BaselineLabel(const Baseline& b) {
  if (b.kind == BaselineKind::kConstant) return fmt::format("constant({:g})", b.value);
  return std::string(BaselineName(b.kind));
}

std::string AllBaselineNames() {
  std::string out;
  for (const auto& [k, name] : kNames) out += (out.empty() ? "" : ", ") + std::string(name);
  return out;
}

}  // namespace pgvar
