#include "config/json_check.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

namespace pgvar {

std::string Join(const std::string& path, const std::string& key) {
  return path.empty() ? key : path + "." + key;
}
std::string Index(const std::string& path, size_t i) { return fmt::format("{}[{}]", path, i); }

std::string Describe(const nlohmann::json& j) {
  switch (j.type()) {
    case nlohmann::json::value_t::null:
      return "null";
    case nlohmann::json::value_t::boolean:
      return "a boolean";
    case nlohmann::json::value_t::string:
      return "a string";
    case nlohmann::json::value_t::array:
      return "an array";
    case nlohmann::json::value_t::object:
      return "an object";
    default:
      return "a number";
  }
}

void CheckObject(const nlohmann::json& j, const std::string& path,
                 std::initializer_list<const char*> allowed) {
  CheckObject(j, path, std::vector<std::string>(allowed.begin(), allowed.end()));
}

void CheckObject(const nlohmann::json& j, const std::string& path,
                 const std::vector<std::string>& allowed) {
  if (!j.is_object()) throw ConfigError(path, "expected an object, got " + Describe(j));
  for (const auto& [key, value] : j.items()) {
    if (std::find(allowed.begin(), allowed.end(), key) == allowed.end()) {
      std::string list;
      for (const std::string& a : allowed) list += (list.empty() ? "" : ", ") + a;
      throw ConfigError(Join(path, key), "unknown key (known keys: " + list + ")");
    }
  }
}

double Number(const nlohmann::json& j, const std::string& path) {
  if (!j.is_number()) throw ConfigError(path, "expected a number, got " + Describe(j));
  const double x = j.get<double>();
  if (!std::isfinite(x)) throw ConfigError(path, "expected a finite number, got " + j.dump());
  return x;
}

int64_t Integer(const nlohmann::json& j, const std::string& path, int64_t lo, int64_t hi) {
  if (!j.is_number_integer() && !(j.is_number_float() && std::isfinite(j.get<double>()) &&
                                  j.get<double>() == std::floor(j.get<double>())))
    throw ConfigError(path, "expected an integer, got " + (j.is_number() ? j.dump() : Describe(j)));
  const double x = j.get<double>();
  // hi = INT64_MAX rounds up to 2^63 as a double; 2^63 itself would not convert back.
  if (x < static_cast<double>(lo) || x > static_cast<double>(hi) || x >= 0x1p63)
    throw ConfigError(path,
                      fmt::format("expected an integer in [{}, {}], got {}", lo, hi, j.dump()));
  return j.is_number_unsigned() ? static_cast<int64_t>(j.get<uint64_t>()) : j.get<int64_t>();
}

bool Boolean(const nlohmann::json& j, const std::string& path) {
  if (!j.is_boolean()) throw ConfigError(path, "expected true or false, got " + Describe(j));
  return j.get<bool>();
}

std::string String(const nlohmann::json& j, const std::string& path) {
  if (!j.is_string()) throw ConfigError(path, "expected a string, got " + Describe(j));
  return j.get<std::string>();
}

std::vector<double> NumberArray(const nlohmann::json& j, const std::string& path, int expected,
                                const std::string& why) {
  if (!j.is_array()) throw ConfigError(path, "expected an array of numbers, got " + Describe(j));
  if (expected >= 0 && static_cast<int>(j.size()) != expected)
    throw ConfigError(path, fmt::format("expected {} numbers{}, got {}", expected,
                                        why.empty() ? "" : " (" + why + ")", j.size()));
  std::vector<double> out;
  for (size_t i = 0; i < j.size(); ++i) out.push_back(Number(j[i], Index(path, i)));
  return out;
}

Eigen::MatrixXd NumberMatrix(const nlohmann::json& j, const std::string& path, int rows, int cols) {
  if (!j.is_array())
    throw ConfigError(path, "expected a nested array of numbers, got " + Describe(j));
  if (rows >= 0 && static_cast<int>(j.size()) != rows)
    throw ConfigError(path, fmt::format("expected {} rows, got {}", rows, j.size()));
  if (j.empty()) throw ConfigError(path, "expected at least one row");
  const int c = cols >= 0 ? cols : (j[0].is_array() ? static_cast<int>(j[0].size()) : -1);
  Eigen::MatrixXd m(j.size(), std::max(c, 0));
  for (size_t r = 0; r < j.size(); ++r) {
    const std::vector<double> row = NumberArray(j[r], Index(path, r), c);
    for (int k = 0; k < c; ++k) m(r, k) = row[k];
  }
  return m;
}

}  // namespace pgvar
