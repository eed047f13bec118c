// Comparing two reports cell by cell: did an estimator's variance or bias change?
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace pgvar {

struct DiffResult {
  std::string text;     // the printed comparison
  int significant = 0;  // cells whose variance or bias changed significantly
  int matched = 0;      // cells present in both reports
};

// Matches cells by (label, batch_size, reward_offset, baseline, reward_to_go). A cell changed
// significantly when its total variance moved by |z| > z_threshold, z = (B - A) /
// sqrt(SE_A^2 + SE_B^2) from both reports' standard errors, or when its bias verdict
// (bias.significant, decided over each whole report) differs between A and B and the unflagged
// side has p > alpha (so that a verdict moved only by the size of a report's family does not
// count). The largest
// per-component z of the bias change is printed too, as a description only: over ten components
// and hundreds of cells, a 4 sigma threshold on it would flag unchanged cells.
DiffResult DiffReports(const nlohmann::json& a, const nlohmann::json& b, double z_threshold = 4.0);

}  // namespace pgvar
