#include "core/group.h"

#include "model/baseline_spec.h"

namespace pgvar {

BatchNeeds NeedsOf(const std::vector<Variant>& variants) {
  BatchNeeds n;
  for (const Variant& v : variants) {
    if (bool BatchNeeds::*need = SpecOf(v.baseline.kind).need) n.*need = true;
    if (!v.OnSumsPath()) n.direct = true;
  }
  return n;
}

}  // namespace pgvar
