// The table of environments a config can name. An env adds one line here.
#include <functional>
#include <string>
#include <vector>

#include "config/json_check.h"
#include "model/env_model.h"

namespace pgvar {

std::unique_ptr<EnvModel> ParseBandit(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseChain(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseCartpole(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseCartpoleAnalytic(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseLqr(const nlohmann::json& j, const std::string& path);
std::unique_ptr<EnvModel> ParseTabular(const nlohmann::json& j, const std::string& path);

namespace {

using Parser = std::unique_ptr<EnvModel> (*)(const nlohmann::json&, const std::string&);
struct Registration {
  const char* name;
  Parser parse;
  // The smallest spec that builds the env (beside its name): what lists of envs with a capability
  // are made from, so that no such list is kept by hand.
  const char* example;
};
constexpr Registration kEnvs[] = {
    {"bandit", &ParseBandit, R"({"means": [0, 1]})"},
    {"chain", &ParseChain, "{}"},
    {"cartpole", &ParseCartpole, "{}"},
    {"cartpole_analytic", &ParseCartpoleAnalytic, "{}"},
    {"lqr", &ParseLqr, R"({"A": [[1]], "B": [[1]], "Q": [[1]], "R": [[1]]})"},
    {"tabular", &ParseTabular, R"({"preset": "FrozenLake-v1"})"},
};

std::string Join(const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& name : names) out += (out.empty() ? "" : ", ") + name;
  return out;
}

}  // namespace

std::vector<std::string> EnvNames(const std::function<bool(const EnvModel&)>& has_capability) {
  std::vector<std::string> out;
  for (const Registration& r : kEnvs) {
    if (has_capability) {  // only a capability needs the env built
      nlohmann::json spec = nlohmann::json::parse(r.example);
      spec["name"] = r.name;
      if (!has_capability(*r.parse(spec, "example"))) continue;
    }
    out.emplace_back(r.name);
  }
  return out;
}

std::string KnownEnvNames() { return Join(EnvNames()); }

std::string EnvNamesWhere(const std::function<bool(const EnvModel&)>& has_capability) {
  return Join(EnvNames(has_capability));
}

std::unique_ptr<EnvModel> MakeEnv(const nlohmann::json& spec, const std::string& path) {
  if (!spec.is_object()) throw ConfigError(path, "expected an env object, got " + Describe(spec));
  if (!spec.contains("name"))
    throw ConfigError(Join(path, "name"), "required (one of: " + KnownEnvNames() + ")");
  const std::string name = String(spec["name"], Join(path, "name"));
  for (const Registration& r : kEnvs) {
    if (name != r.name) continue;
    std::unique_ptr<EnvModel> env = r.parse(spec, path);
    env->SetLabel(spec.contains("label") ? String(spec["label"], Join(path, "label")) : name);
    return env;
  }
  throw ConfigError(Join(path, "name"),
                    "unknown env \"" + name + "\" (known: " + KnownEnvNames() + ")");
}

}  // namespace pgvar
