#include "report/report_schema.h"

#include <fmt/format.h>

#include "config/json_check.h"
#include "report_schema_text.h"

namespace pgvar {
namespace {

bool HasType(const nlohmann::json& v, const std::string& type) {
  if (type == "object") return v.is_object();
  if (type == "array") return v.is_array();
  if (type == "string") return v.is_string();
  if (type == "boolean") return v.is_boolean();
  if (type == "null") return v.is_null();
  if (type == "integer") return v.is_number_integer();
  if (type == "number") return v.is_number();
  return false;
}

// "a number", "a number or null".
std::string Expected(const nlohmann::json& type) {
  auto one = [](const std::string& t) {
    return t == "integer" || t == "array" || t == "object" ? "an " + t : t == "null" ? t : "a " + t;
  };
  if (type.is_string()) return one(type.get<std::string>());
  std::string out;
  for (size_t i = 0; i < type.size(); ++i)
    out += (i == 0 ? "" : i + 1 == type.size() ? " or " : ", ") + one(type[i].get<std::string>());
  return out;
}

// The path as a reader sees it: "cells[3].variance.total", or the top level as "(the report)".
std::string Shown(const std::string& where, const std::string& path) {
  const std::string p = path.empty() ? "(the report)" : path;
  return where.empty() ? p : where + ": " + p;
}

void Check(const nlohmann::json& v, const nlohmann::json& s, const std::string& where,
           const std::string& path) {
  if (s.contains("type")) {
    const nlohmann::json& type = s["type"];
    bool ok = false;
    if (type.is_string())
      ok = HasType(v, type.get<std::string>());
    else
      for (const nlohmann::json& t : type) ok = ok || HasType(v, t.get<std::string>());
    if (!ok)
      throw ConfigError(Shown(where, path),
                        fmt::format("expected {}, got {}", Expected(type), Describe(v)));
  }
  if (s.contains("enum")) {
    bool ok = false;
    for (const nlohmann::json& e : s["enum"]) ok = ok || v == e;
    if (!ok)
      throw ConfigError(Shown(where, path),
                        fmt::format("expected one of {}, got {}", s["enum"].dump(), v.dump()));
  }
  if (v.is_object()) {
    if (s.contains("required"))
      for (const nlohmann::json& key : s["required"])
        if (!v.contains(key.get<std::string>()))
          throw ConfigError(Shown(where, Join(path, key.get<std::string>())), "missing");
    if (s.contains("properties"))
      for (const auto& [key, sub] : s["properties"].items())
        if (v.contains(key)) Check(v[key], sub, where, Join(path, key));
  }
  if (v.is_array() && s.contains("items"))
    for (size_t i = 0; i < v.size(); ++i) Check(v[i], s["items"], where, Index(path, i));
}

}  // namespace

const nlohmann::json& ReportSchema() {
  static const nlohmann::json schema = nlohmann::json::parse(detail::kReportSchemaText);
  return schema;
}

void ValidateAgainst(const nlohmann::json& value, const nlohmann::json& schema,
                     const std::string& where) {
  Check(value, schema, where, "");
}

void ValidateReport(const nlohmann::json& report, const std::string& where) {
  ValidateAgainst(report, ReportSchema(), where);
}

}  // namespace pgvar
