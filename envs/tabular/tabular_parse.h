// Reading a finite MDP from its config: Gymnasium's `P` table, dense arrays, a grid map or a
// preset. Every error names the JSON path of what is wrong (ConfigError).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "envs/tabular/tabular_def.h"

namespace pgvar {

struct ParsedTabular {
  TabularDef def;
  // What the table was made from, canonical: the report's env_params and the stream keys. For
  // a preset or a map the description that generates the table, not the table itself.
  nlohmann::json source;
};

// The keys a tabular env spec may have.
ParsedTabular ParseTabularDef(const nlohmann::json& j, const std::string& path);

}  // namespace pgvar
