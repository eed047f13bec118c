// Reading a JSON config strictly: every error names the JSON path of what is wrong.
#pragma once

#include <Eigen/Core>
#include <initializer_list>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace pgvar {

// A bad config: `what()` is "PATH: message", ready to print.
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& path, const std::string& message)
      : std::runtime_error(path.empty() ? message : path + ": " + message) {}
};

// "envs[0]" + "means" -> "envs[0].means"; index 2 -> "envs[0].means[2]".
std::string Join(const std::string& path, const std::string& key);
std::string Index(const std::string& path, size_t i);

// REQUIRES nothing; throws ConfigError unless `j` is an object whose keys are all in `allowed`.
void CheckObject(const nlohmann::json& j, const std::string& path,
                 std::initializer_list<const char*> allowed);
void CheckObject(const nlohmann::json& j, const std::string& path,
                 const std::vector<std::string>& allowed);

// A finite number.
double Number(const nlohmann::json& j, const std::string& path);
// An integer in [lo, hi].
int64_t Integer(const nlohmann::json& j, const std::string& path, int64_t lo, int64_t hi);
bool Boolean(const nlohmann::json& j, const std::string& path);
std::string String(const nlohmann::json& j, const std::string& path);
// An array of finite numbers; with expected >= 0, exactly that many.
std::vector<double> NumberArray(const nlohmann::json& j, const std::string& path, int expected = -1,
                                const std::string& why = "");
// A rows x cols nested array of finite numbers (rows, cols < 0: any, but rectangular).
Eigen::MatrixXd NumberMatrix(const nlohmann::json& j, const std::string& path, int rows, int cols);

// The JSON type of `j` in words, for messages ("a string").
std::string Describe(const nlohmann::json& j);

}  // namespace pgvar
