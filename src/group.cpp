#include "group.h"

namespace pgvar {

BatchNeeds NeedsOf(const std::vector<Variant>& variants) {
  BatchNeeds n;
  for (const Variant& v : variants) {
    switch (v.baseline.kind) {
      case BaselineKind::kOptimalBatch: n.norms = true; break;
      case BaselineKind::kTime: n.time = true; break;
      case BaselineKind::kValue: n.value = true; break;
      case BaselineKind::kFittedValue: n.fitted = true; break;
      case BaselineKind::kFittedValueSameBatch: n.fitted_same = true; break;
      default: break;
    }
  }
  return n;
}

}  // namespace pgvar
