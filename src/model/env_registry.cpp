// The table of environments a config can name. An env adds one line here.
#include <array>
#include <utility>

#include "model/env_model.h"
#include "config/json_check.h"

namespace pgvar {

std::unique_ptr<EnvModel> ParseBandit(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseChain(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseCartpole(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseCartpoleAnalytic(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseLqr(const nlohmann::json& j, const std::string& path);

namespace {

using Parser = std::unique_ptr<EnvModel> (*)(const nlohmann::json&, const std::string&);
constexpr std::pair<const char*, Parser> kEnvs[] = {
    {"bandit", &ParseBandit},
    {"chain", &ParseChain},
    {"cartpole", &ParseCartpole},
    {"cartpole_analytic", &ParseCartpoleAnalytic},
    {"lqr", &ParseLqr},
};

}  // namespace

std::string KnownEnvNames() {
  std::string out;
  for (const auto& [name, parse] : kEnvs) out += (out.empty() ? "" : ", ") + std::string(name);
  return out;
}

std::unique_ptr<EnvModel> MakeEnv(const nlohmann::json& spec, const std::string& path) {
  if (!spec.is_object()) throw ConfigError(path, "expected an env object, got " + Describe(spec));
  if (!spec.contains("name")) throw ConfigError(Join(path, "name"), "required (one of: " + KnownEnvNames() + ")");
  const std::string name = String(spec["name"], Join(path, "name"));
  for (const auto& [known, parse] : kEnvs) {
    if (name != known) continue;
    std::unique_ptr<EnvModel> env = parse(spec, path);
    env->SetLabel(spec.contains("label") ? String(spec["label"], Join(path, "label")) : name);
    return env;
  }
  throw ConfigError(Join(path, "name"), "unknown env \"" + name + "\" (known: " + KnownEnvNames() + ")");
}

}  // namespace pgvar
