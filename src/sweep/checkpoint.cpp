#include "sweep/checkpoint.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "config/json_check.h"
#include "core/rng.h"
#include "report/report_io.h"

namespace pgvar {
namespace {

namespace fs = std::filesystem;

std::string HashOf(const nlohmann::json& j) { return fmt::format("{:016x}", Hash64(j.dump())); }

std::optional<std::string> ReadWhole(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return std::nullopt;
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// The renames in DIR reach the disk (a rename is a change of the directory).
void SyncDirectory(const std::string& dir) {
  const int fd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

// j[key] if it is a string, else "" (never throws, whatever the file holds).
std::string StringAt(const nlohmann::json& j, const char* key) {
  return j.is_object() && j.contains(key) && j[key].is_string() ? j[key].get<std::string>() : "";
}

std::string Short(const nlohmann::json& j) {
  std::string s = j.dump();
  return s.size() > 60 ? s.substr(0, 57) + "..." : s;
}

}  // namespace

std::string FingerprintHash(const nlohmann::json& fingerprint) { return HashOf(fingerprint); }

std::string CellsChecksum(const nlohmann::json& cells) { return HashOf(cells); }

std::string FingerprintMismatch(const nlohmann::json& there_any, const nlohmann::json& here_any) {
  const nlohmann::json empty = nlohmann::json::object();
  const nlohmann::json& there = there_any.is_object() ? there_any : empty;
  const nlohmann::json& here = here_any.is_object() ? here_any : empty;
  if (there.value("seed", nlohmann::json()) != here.value("seed", nlohmann::json()))
    return fmt::format("the seed: {} there, {} here", Short(there.value("seed", nlohmann::json())),
                       Short(here.value("seed", nlohmann::json())));
  const nlohmann::json a = there.value("config", nlohmann::json()),
                       b = here.value("config", nlohmann::json());
  if (a != b) {
    const nlohmann::json patch = nlohmann::json::diff(a, b);
    const std::string at = patch.empty() ? "" : patch[0].value("path", "");
    return fmt::format("the config (first difference at \"{}\")", at.empty() ? "/" : at);
  }
  nlohmann::json ba = there.value("build", nlohmann::json::object()),
                 bb = here.value("build", nlohmann::json::object());
  if (!ba.is_object()) ba = nlohmann::json::object();
  if (!bb.is_object()) bb = nlohmann::json::object();
  for (const char* k : {"stream_version", "version", "git_commit", "compiler", "flags", "binary"})
    if (ba.value(k, nlohmann::json()) != bb.value(k, nlohmann::json()))
      return fmt::format("the build's {}: {} there, {} here", k,
                         Short(ba.value(k, nlohmann::json())),
                         Short(bb.value(k, nlohmann::json())));
  return there == here ? "" : "the fingerprint";
}

bool Checkpoint::Check(const std::string& dir, const nlohmann::json& fingerprint, bool resume) {
  std::error_code ec;
  if (fs::exists(dir, ec) && !fs::is_directory(dir, ec))
    throw ConfigError(dir, "--checkpoint: is not a directory");
  const std::string manifest = dir + "/manifest.json";
  const std::optional<std::string> text = ReadWhole(manifest);
  if (!text) return false;
  if (!resume)
    throw ConfigError(dir,
                      "--checkpoint: this directory holds a checkpoint already; add --resume "
                      "to continue it, or name an empty directory");
  const nlohmann::json m = nlohmann::json::parse(*text, nullptr, false);
  if (m.is_discarded() || StringAt(m, "schema") != kCheckpointSchema ||
      !m.contains("fingerprint") || !m["fingerprint"].is_object())
    throw ConfigError(manifest, fmt::format("not a {} manifest", kCheckpointSchema));
  const std::string why = FingerprintMismatch(m["fingerprint"], fingerprint);
  if (!why.empty())
    throw ConfigError(dir, "--resume: this checkpoint is from another run; it differs in " + why);
  return true;
}

Checkpoint::Checkpoint(std::string dir, const nlohmann::json& fingerprint, bool resume)
    : dir_(std::move(dir)), fingerprint_hash_(HashOf(fingerprint)), resume_(resume) {
  const std::string manifest = dir_ + "/manifest.json";
  if (Check(dir_, fingerprint, resume)) {
    CheckWritable(manifest);  // now, not after the first group has run
    // The temporary files of writes that a kill cut short: never renamed, so never entries.
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir_, ec))
      if (e.path().filename().string().find(".json.tmp.") != std::string::npos)
        fs::remove(e.path(), ec);
    return;
  }
  std::error_code ec;
  fs::create_directories(dir_, ec);
  if (ec) throw ConfigError(dir_, "--checkpoint: cannot create the directory: " + ec.message());
  CheckWritable(manifest);
  WriteFileAtomically(
      manifest,
      nlohmann::json{{"schema", kCheckpointSchema}, {"fingerprint", fingerprint}}.dump(1) + "\n");
  SyncDirectory(dir_);
}

std::string Checkpoint::GroupPath(size_t index) const {
  return fmt::format("{}/group-{}.json", dir_, index);
}

std::optional<nlohmann::json> Checkpoint::Load(size_t index, const std::string& id) {
  if (!resume_) return std::nullopt;
  const std::string path = GroupPath(index);
  const std::optional<std::string> text = ReadWhole(path);
  if (!text) return std::nullopt;
  auto corrupt = [&](const std::string& why) {
    fmt::print(stderr, "pgvar: {}: {}; running group {} again\n", path, why, id);
    return std::nullopt;
  };
  nlohmann::json j = nlohmann::json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return corrupt("not whole JSON (truncated?)");
  if (StringAt(j, "schema") != kCheckpointSchema) return corrupt("not a checkpoint entry");
  if (StringAt(j, "id") != id)
    return corrupt("holds another group (" + Short(j.value("id", nlohmann::json())) + ")");
  if (StringAt(j, "fingerprint") != fingerprint_hash_) return corrupt("written by another run");
  if (!j.contains("cells") || !j["cells"].is_array()) return corrupt("has no cells");
  if (StringAt(j, "checksum") != CellsChecksum(j["cells"]))
    return corrupt("its checksum does not match its cells");
  ++loaded_;
  return std::move(j["cells"]);
}

void Checkpoint::Save(size_t index, const std::string& id, const nlohmann::json& cells) const {
  const nlohmann::json entry = {{"schema", kCheckpointSchema},
                                {"id", id},
                                {"fingerprint", fingerprint_hash_},
                                {"checksum", CellsChecksum(cells)},
                                {"cells", cells}};
  WriteFileAtomically(GroupPath(index), entry.dump() + "\n");
  SyncDirectory(dir_);
}

}  // namespace pgvar
