// Shards: `pgvar sweep CONFIG --shard I/N --out part-I.json` runs its share of the plan's groups
// (ShardGroups) and writes a part; `pgvar merge part-*.json --out report.json` joins the parts
// into the report one process would have written, its cells bit for bit.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace pgvar {

inline constexpr const char* kPartSchema = "pgvar-part/1";

// Parses "I/N" (0 <= I < N); throws ConfigError naming --shard otherwise.
std::pair<int, int> ParseShard(const std::string& text);

// The report from every part of one sharded sweep. Throws ConfigError, naming the file and the
// problem, when a file is not a part, when parts come from different runs (config, seed, build:
// FingerprintMismatch), different shard counts or verdict levels, or when a shard or a group is
// missing or appears twice.
nlohmann::json MergeParts(const std::vector<std::string>& paths);

}  // namespace pgvar
