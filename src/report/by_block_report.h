// `pgvar table --metric variance_by_block`: each cell's variance.by_block (cell_json.cpp), one row
// per (N, variant, parameter block), for the cells whose policy has more than one block (a
// network: layer0.W, layer0.b, ..., log_std).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "report/table.h"

namespace pgvar {

// Throws ConfigError when no matching cell has more than one block, or for an unknown format.
std::string RenderByBlockTable(const nlohmann::json& report, const TableOptions& options);

}  // namespace pgvar
