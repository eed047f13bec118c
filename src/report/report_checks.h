// What a report must mean, beyond its schema's types: the second check of every report that
// `pgvar table`, `pgvar diff` and `pgvar merge` read, so that a report edited by hand or by a tool
// is refused as strictly as a config would be.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace pgvar {

// REQUIRES: `report` passed ValidateReport (the types are right).
// Throws ConfigError at the JSON path of the first problem (prefixed by `where`, a file name):
//   - ranges: batch_size >= 1, replicates >= 2, variances, standard errors, norms and the mse
//     >= 0, p-values, fractions and the bias test's level in [0, 1], cosines in [-1, 1], a 95%
//     interval [lo, hi] with lo <= hi;
//   - every vector of a cell (truth, mean gradient, bias, its standard errors, per-component
//     variances, samples, the estimator's exact mean) as long as the truth's gradient;
//   - cell keys (label, N, offset, column) unique;
//   - skipped entries with N >= 1 and a reason.
void CheckReportMeaning(const nlohmann::json& report, const std::string& where = "");

}  // namespace pgvar
