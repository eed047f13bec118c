#include "sweep/merge.h"

#include <fmt/format.h>

#include <fstream>
#include <map>
#include <sstream>

#include "config/config.h"
#include "config/json_check.h"
#include "sweep/checkpoint.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

nlohmann::json ReadPart(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, "cannot read the file");
  std::stringstream ss;
  ss << in.rdbuf();
  nlohmann::json j = ParseJsonText(ss.str(), path);
  if (!j.is_object() || j.value("schema", nlohmann::json()) != kPartSchema)
    throw ConfigError(path + ": schema", fmt::format("not a shard of a sweep (expected \"{}\"; a "
                                                     "whole report needs no merge)",
                                                     kPartSchema));
  for (const char* k : {"shard", "fingerprint", "alpha", "plan", "meta", "skipped", "groups"})
    if (!j.contains(k)) throw ConfigError(path + ": " + k, "missing");
  const nlohmann::json& shard = j["shard"];
  auto small_int = [](const nlohmann::json& x) {
    return x.is_number_integer() && x.get<int64_t>() >= 0 && x.get<int64_t>() <= 1'000'000;
  };
  if (!shard.is_object() || !shard.contains("index") || !small_int(shard["index"]) ||
      !shard.contains("count") || !small_int(shard["count"]))
    throw ConfigError(path + ": shard", "expected {\"index\": I, \"count\": N}");
  if (!j["plan"].is_object() || !j["plan"].contains("groups") || !j["plan"]["groups"].is_array())
    throw ConfigError(path + ": plan.groups", "expected the plan's group ids");
  for (size_t g = 0; g < j["plan"]["groups"].size(); ++g)
    if (!j["plan"]["groups"][g].is_string())
      throw ConfigError(fmt::format("{}: plan.groups[{}]", path, g), "expected a group id");
  if (!j["alpha"].is_number()) throw ConfigError(path + ": alpha", "expected a number");
  if (!j["meta"].is_object()) throw ConfigError(path + ": meta", "expected an object");
  if (!j["skipped"].is_array()) throw ConfigError(path + ": skipped", "expected an array");
  if (!j["groups"].is_array()) throw ConfigError(path + ": groups", "expected an array");
  for (size_t i = 0; i < j["groups"].size(); ++i) {
    const nlohmann::json& g = j["groups"][i];
    const std::string at = fmt::format("{}: groups[{}]", path, i);
    if (!g.is_object() || !g.contains("id") || !g["id"].is_string() || !g.contains("cells") ||
        !g["cells"].is_array() || !g.contains("checksum") || !g["checksum"].is_string())
      throw ConfigError(at, "expected {\"id\": ..., \"checksum\": ..., \"cells\": [...]}");
    // Cells edited after the shard wrote them would enter the report as if measured.
    if (g["checksum"].get<std::string>() != CellsChecksum(g["cells"]))
      throw ConfigError(
          at, fmt::format("the cells of group {} do not match their checksum: the part was "
                          "changed after pgvar wrote it; run shard {} again",
                          g["id"].get<std::string>(), j["shard"]["index"].dump()));
  }
  return j;
}

}  // namespace

std::pair<int, int> ParseShard(const std::string& text) {
  int i = -1, n = 0;
  char slash = 0, rest = 0;
  std::istringstream in(text);
  if (!(in >> i >> slash >> n) || slash != '/' || (in >> rest) || n < 1 || i < 0 || i >= n)
    throw ConfigError("--shard",
                      fmt::format("expected I/N with 0 <= I < N (as 0/4), got \"{}\"", text));
  return {i, n};
}

nlohmann::json MergeParts(const std::vector<std::string>& paths) {
  if (paths.empty()) throw ConfigError("merge", "no parts given");
  std::vector<nlohmann::json> parts;
  for (const std::string& p : paths) parts.push_back(ReadPart(p));
  const nlohmann::json& first = parts[0];
  const int count = first["shard"]["count"].get<int>();
  std::map<int, std::string> shard_file;
  for (size_t k = 0; k < parts.size(); ++k) {
    const nlohmann::json& p = parts[k];
    const std::string why = FingerprintMismatch(first["fingerprint"], p["fingerprint"]);
    if (!why.empty())
      throw ConfigError(
          paths[k],
          fmt::format("is a shard of another run than {}: they differ in {}", paths[0], why));
    if (p["shard"]["count"] != count)
      throw ConfigError(
          paths[k] + ": shard.count",
          fmt::format("{} shards, {} has {}", p["shard"]["count"].dump(), paths[0], count));
    if (p["alpha"] != first["alpha"] || p["plan"] != first["plan"])
      throw ConfigError(paths[k],
                        fmt::format("was run with another --alpha or plan than {}", paths[0]));
    const int index = p["shard"]["index"].get<int>();
    if (index < 0 || index >= count)
      throw ConfigError(paths[k] + ": shard.index",
                        fmt::format("{} is not a shard of {}", index, count));
    if (const auto [it, fresh] = shard_file.emplace(index, paths[k]); !fresh)
      throw ConfigError(
          paths[k], fmt::format("shard {}/{} is given twice (also {})", index, count, it->second));
  }
  for (int i = 0; i < count; ++i)
    if (!shard_file.count(i))
      throw ConfigError("merge", fmt::format("shard {}/{} is missing", i, count));

  const nlohmann::json& ids = first["plan"]["groups"];
  std::map<std::string, size_t> index_of;
  for (size_t g = 0; g < ids.size(); ++g) index_of[ids[g].get<std::string>()] = g;
  std::vector<nlohmann::json> cells(ids.size());
  std::vector<std::string> from(ids.size());
  double seconds = 0;
  nlohmann::json sources = nlohmann::json::array();
  for (size_t k = 0; k < parts.size(); ++k) {
    for (nlohmann::json& g : parts[k]["groups"]) {
      const std::string id = g["id"].get<std::string>();
      const auto it = index_of.find(id);
      if (it == index_of.end())
        throw ConfigError(paths[k], "holds group " + id + ", which is not in the plan");
      if (!from[it->second].empty())
        throw ConfigError(paths[k],
                          fmt::format("holds group {}, which {} holds too", id, from[it->second]));
      from[it->second] = paths[k];
      cells[it->second] = std::move(g["cells"]);
    }
    const nlohmann::json& m = parts[k]["meta"];
    auto field = [&](const char* key) { return m.contains(key) ? m[key] : nlohmann::json(); };
    if (field("seconds").is_number()) seconds += field("seconds").get<double>();
    sources.push_back({{"file", paths[k]},
                       {"shard", parts[k]["shard"]},
                       {"seconds", field("seconds")},
                       {"threads", field("threads")},
                       {"cpu", field("cpu")},
                       {"start_time", field("start_time")},
                       {"executor", field("executor")}});
  }
  for (size_t g = 0; g < ids.size(); ++g)
    if (from[g].empty())
      throw ConfigError("merge",
                        fmt::format("group {} is in no part (a shard that did not finish?)",
                                    ids[g].get<std::string>()));
  SweepPlan plan;
  plan.skipped = first["skipped"];
  nlohmann::json meta = first["meta"];
  // What differs between parts is in merged.parts, not here as if it held for the whole run.
  for (const char* k : {"checkpoint", "executor", "start_time", "cpu"}) meta.erase(k);
  meta["seconds"] = seconds;  // the shards' own times, added: the work, not the wall clock
  meta["merged"] = {{"shards", count}, {"parts", sources}};
  return AssembleReport(plan, cells, std::move(meta), first["alpha"].get<double>());
}

}  // namespace pgvar
