#include "core/baseline.h"

#include <fmt/format.h>

#include "model/baseline_spec.h"

namespace pgvar {

std::string_view BaselineName(BaselineKind kind) { return SpecOf(kind).name; }

std::optional<BaselineKind> ParseBaselineName(std::string_view name) {
  for (const BaselineSpec& s : Baselines())
    if (s.name == name) return s.kind;
  return std::nullopt;
}

bool NeedsOracle(BaselineKind k) { return SpecOf(k).needs_oracle; }
bool IsPerStep(BaselineKind k) { return SpecOf(k).per_step; }
int MinBatchSize(BaselineKind k) { return SpecOf(k).min_batch; }

std::string BaselineLabel(const Baseline& b) {
  if (b.kind == BaselineKind::kConstant) return fmt::format("constant({:g})", b.value);
  return std::string(BaselineName(b.kind));
}

std::string AllBaselineNames() {
  std::string out;
  for (const BaselineSpec& s : Baselines()) out += (out.empty() ? "" : ", ") + std::string(s.name);
  return out;
}

}  // namespace pgvar
