#include "model/reference.h"

#include <fmt/format.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include "model/stream_key.h"
#include "report/report_io.h"

namespace pgvar {
namespace {

constexpr const char* kSchema = "pgvar-reference/1";

nlohmann::json Vec(const Eigen::VectorXd& v) {
  return std::vector<double>(v.data(), v.data() + v.size());
}

std::optional<Eigen::VectorXd> VecFrom(const nlohmann::json& j) {
  if (!j.is_array()) return std::nullopt;
  Eigen::VectorXd v(j.size());
  for (size_t i = 0; i < j.size(); ++i) {
    if (!j[i].is_number()) return std::nullopt;
    v[i] = j[i].get<double>();
  }
  return v;
}

// A JSON integer in [lo, hi]. get<int>() on 1e20 would be undefined behaviour (a float cast out
// of range, which UBSan reports), and on 2.5 a silent truncation.
std::optional<int64_t> IntegerIn(const nlohmann::json& j, int64_t lo, int64_t hi) {
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    if (u > static_cast<uint64_t>(hi)) return std::nullopt;
    return static_cast<int64_t>(u) >= lo ? std::optional<int64_t>(static_cast<int64_t>(u))
                                         : std::nullopt;
  }
  if (!j.is_number_integer()) return std::nullopt;
  const int64_t v = j.get<int64_t>();
  if (v < lo || v > hi) return std::nullopt;
  return v;
}

}  // namespace

nlohmann::json ReferenceSettings::ToJson() const {
  return {{"estimator", "reward_to_go, time baseline"},
          {"streams", kStreamVersion},  // other random numbers, another reference
          {"seed", seed},
          {"batch_size", batch_size},
          {"chunk", chunk},
          {"min_replicates", min_replicates},
          {"max_episodes", max_episodes},
          {"target_relative_stderr", target_relative_stderr}};
}

// Doubles are written by nlohmann's shortest round-trip form, so a loaded reference is
// bit-identical to the computed one.
nlohmann::json ReferenceToJson(const ReferenceEstimate& r) {
  nlohmann::json cov = nlohmann::json::array();
  for (int i = 0; i < r.gradient_covariance.rows(); ++i)
    cov.push_back(Vec(Eigen::VectorXd(r.gradient_covariance.row(i).transpose())));
  return {{"gradient", Vec(r.gradient)},
          {"stderr", Vec(r.gradient_stderr)},
          {"covariance", cov},
          {"objective", r.objective},
          {"objective_stderr", r.objective_stderr},
          {"batch_size", r.batch_size},
          {"replicates", r.replicates},
          {"episodes", r.episodes},
          {"steps", r.steps},
          {"seconds", r.seconds},
          {"converged", r.converged},
          {"relative_stderr", r.RelativeStderr()}};
}

std::optional<ReferenceEstimate> ReferenceFromJson(const nlohmann::json& j) {
  try {
    ReferenceEstimate r;
    const auto g = VecFrom(j.at("gradient")), se = VecFrom(j.at("stderr"));
    if (!g || !se || g->size() != se->size() || g->size() == 0) return std::nullopt;
    r.gradient = *g;
    r.gradient_stderr = *se;
    // A cache from before the covariance was kept has none: recomputed, like any stale file.
    const nlohmann::json& cov = j.at("covariance");
    if (!cov.is_array() || cov.size() != static_cast<size_t>(g->size())) return std::nullopt;
    r.gradient_covariance.resize(g->size(), g->size());
    for (int i = 0; i < g->size(); ++i) {
      const auto row = VecFrom(cov[i]);
      if (!row || row->size() != g->size()) return std::nullopt;
      r.gradient_covariance.row(i) = row->transpose();
    }
    r.objective = j.at("objective").get<double>();
    r.objective_stderr = j.at("objective_stderr").get<double>();
    const auto batch = IntegerIn(j.at("batch_size"), 1, std::numeric_limits<int>::max());
    const auto replicates = IntegerIn(j.at("replicates"), 1, std::numeric_limits<int64_t>::max());
    const auto episodes = IntegerIn(j.at("episodes"), 1, std::numeric_limits<int64_t>::max());
    if (!batch || !replicates || !episodes) return std::nullopt;
    r.batch_size = static_cast<int>(*batch);
    r.replicates = *replicates;
    r.episodes = *episodes;
    r.steps = j.at("steps").get<double>();
    r.converged = j.at("converged").get<bool>();
    r.seconds = 0;
    return r;
  } catch (const nlohmann::json::exception&) {
    return std::nullopt;
  }
}

std::string ReferenceCacheDir() {
  if (const char* dir = std::getenv("PGVAR_REFERENCE_DIR")) return dir;
  // One per-user place, whatever the working directory (XDG Base Directory: $XDG_CACHE_HOME,
  // which must be absolute, else ~/.cache).
  const char* xdg = std::getenv("XDG_CACHE_HOME");
  if (xdg && xdg[0] == '/') return (std::filesystem::path(xdg) / "pgvar" / "reference").string();
  if (const char* home = std::getenv("HOME"); home && home[0] != '\0')
    return (std::filesystem::path(home) / ".cache" / "pgvar" / "reference").string();
  return "";  // no home to cache in: every reference is computed
}

std::string ReferenceCachePath(const nlohmann::json& key) {
  const std::string dir = ReferenceCacheDir();
  if (dir.empty()) return "";
  return (std::filesystem::path(dir) / fmt::format("{:016x}.json", Hash64(CanonicalEncoding(key))))
      .string();
}

std::optional<ReferenceEstimate> LoadReference(const nlohmann::json& key) {
  const std::string path = ReferenceCachePath(key);
  if (path.empty()) return std::nullopt;
  std::ifstream in(path);
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseCachedReference(ss.str(), key);
}

std::optional<ReferenceEstimate> ParseCachedReference(const std::string& text,
                                                      const nlohmann::json& key) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  // A file that is not exactly this reference (corrupt, another schema, a hash collision) is
  // ignored and will be overwritten.
  if (!j.is_object() || !j.contains("schema") || j["schema"] != kSchema || !j.contains("key") ||
      j["key"] != key || !j.contains("reference"))
    return std::nullopt;
  return ReferenceFromJson(j["reference"]);
}

std::string StoreReference(const nlohmann::json& key, const ReferenceEstimate& r) {
  const std::string path = ReferenceCachePath(key);
  if (path.empty()) return "";
  try {
    std::filesystem::create_directories(std::filesystem::path(path).parent_path());
    const nlohmann::json j = {{"schema", kSchema}, {"key", key}, {"reference", ReferenceToJson(r)}};
    WriteFileAtomically(path, j.dump(1) + "\n");
    return path;
  } catch (const std::exception& e) {
    fmt::print(stderr, "pgvar: warning: reference not cached: {}\n", e.what());
    return "";
  }
}

}  // namespace pgvar
