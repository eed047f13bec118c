// Comparing two reports cell by cell: did an estimator's variance or bias change?
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace pgvar {

struct DiffResult {
  std::string text;       // the printed comparison
  int significant = 0;    // cells whose variance or bias changed significantly
  int matched = 0;        // cells present in both reports
};

// Matches cells by (label, batch_size, reward_offset, baseline, reward_to_go). A change is
// significant when |z| > z_threshold, with z = (B - A) / sqrt(SE_A^2 + SE_B^2): for the total
// variance, from both reports' standard errors; for the bias, the largest such z over components.
DiffResult DiffReports(const nlohmann::json& a, const nlohmann::json& b, double z_threshold = 4.0);

}  // namespace pgvar
