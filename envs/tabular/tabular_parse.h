// Reading a finite MDP from its config: Gymnasium's `P` table, dense arrays, a grid map or a
// preset. Every error names the JSON path of what is wrong (ConfigError).
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "envs/tabular/tabular_def.h"
#include "policy/mlp_config.h"

namespace pgvar {

struct ParsedTabular {
  TabularDef def;
  // What the table was made from, canonical: the report's env_params and the stream keys. For
  // a preset or a map the description that generates the table, not the table itself.
  nlohmann::json source;
  // A network over one-hot states ("policy": {"type": "mlp", ...}) instead of the logits table;
  // def.logits then holds the network's z(s).
  std::optional<MlpPolicyConfig> mlp;
};

// The network policy of `policy` (the value of a "policy" key at `path`) over def's one-hot
// states, with def.logits set to its z(s). Throws ConfigError; also where the Jacobian (params x
// states * actions) would pass kMaxOneHotJacobian doubles.
MlpPolicyConfig ParseOneHotMlp(const nlohmann::json& policy, const std::string& path,
                               TabularDef& def);
inline constexpr double kMaxOneHotJacobian = 5e7;

// The keys a tabular env spec may have.
ParsedTabular ParseTabularDef(const nlohmann::json& j, const std::string& path);

}  // namespace pgvar
