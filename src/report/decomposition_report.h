// The variance decomposition in a report: a cell's `variance.decomposition` and
// `pgvar table --metric decomposition` (src/stats/decomposition.h,
// src/stats/DECOMPOSITION_NOTES.md).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "report/table.h"
#include "stats/decomposition.h"

namespace pgvar {

// A cell's variance.decomposition: one episode's terms over the batch size n (the batch estimate
// of n independent episodes), with their standard errors; `cell_steps` the env steps of the
// cell's group, for the cost of a nested estimate relative to it.
nlohmann::json DecompositionJson(const VarianceDecomposition& d, int n, double cell_steps);

// The shares of the four terms in their sum, per env label, offset, batch size and column.
// Throws ConfigError when no cell has a decomposition, or for an unknown format.
std::string RenderDecompositionTable(const nlohmann::json& report, const TableOptions& options);

}  // namespace pgvar
