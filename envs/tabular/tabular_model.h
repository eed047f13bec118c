// The tabular env's model, for the envs built on a table: `tabular` itself, and the chain when its
// config asks for a network policy (the chain's own model runs its own env and tabular softmax).
#pragma once

#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "envs/tabular/tabular_def.h"
#include "model/env_model.h"
#include "policy/mlp_config.h"

namespace pgvar {

// `source` is what Params() reports (with the policy's canonical spec added), `name` the env's
// config name. With `mlp`, def.logits must be its z(s) (ParseOneHotMlp). `best`, if given, is the
// env's own J* (the chain's: the best stationary policy), else the time-dependent optimum.
std::unique_ptr<EnvModel> MakeTabularModel(TabularDef def, nlohmann::json source,
                                           std::optional<MlpPolicyConfig> mlp,
                                           std::string name = "tabular",
                                           std::optional<Result<double>> best = std::nullopt);

}  // namespace pgvar
