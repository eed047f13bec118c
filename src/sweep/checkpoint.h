// A sweep's checkpoint: a directory with one file per finished cell group, so that an interrupted
// sweep resumes where it stopped (pgvar sweep --checkpoint DIR --resume) and writes the report an
// uninterrupted run would have.
//   DIR/manifest.json    the run's fingerprint (config, seed, build: RunFingerprint)
//   DIR/group-<k>.json   the cells of plan group k, with its id, the fingerprint's hash and a
//                        checksum of the cells
// Every file is written whole or not at all: a temporary file, fsync, rename, fsync of DIR. A
// group file that does not parse, or whose checksum or id is wrong, is said on stderr and the
// group is run again; it is never used.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace pgvar {

inline constexpr const char* kCheckpointSchema = "pgvar-checkpoint/1";

// The first fact in which two run fingerprints differ, as a phrase ("the seed: 7 there, 8 here"),
// or "" when they agree.
std::string FingerprintMismatch(const nlohmann::json& there, const nlohmann::json& here);

// 16 hex digits of a hash of the cells' JSON text: a checkpoint entry and a shard's group carry it,
// so that cells changed after they were written are noticed (the text round-trips exactly).
std::string CellsChecksum(const nlohmann::json& cells);

// A short hash of a run fingerprint (what checkpoint entries and MPI workers carry).
std::string FingerprintHash(const nlohmann::json& fingerprint);

class Checkpoint {
 public:
  // Opens (creating) DIR for a run with this fingerprint. Throws ConfigError when DIR holds a
  // checkpoint and `resume` is false (it would be overwritten), or when the checkpoint there
  // was made by another config, seed or build (naming the first difference).
  Checkpoint(std::string dir, const nlohmann::json& fingerprint, bool resume);
  // The same checks, writing nothing; true when DIR holds a checkpoint (of this run). For the
  // command line to refuse a bad --checkpoint before anything starts (every MPI rank can call it).
  static bool Check(const std::string& dir, const nlohmann::json& fingerprint, bool resume);

  // The cells kept for plan group `index` with this id, or nullopt: none, or a corrupt entry (said
  // on stderr).
  std::optional<nlohmann::json> Load(size_t index, const std::string& id);
  void Save(size_t index, const std::string& id, const nlohmann::json& cells) const;
  size_t Loaded() const { return loaded_; }
  const std::string& Dir() const { return dir_; }

 private:
  std::string GroupPath(size_t index) const;
  std::string dir_;
  std::string fingerprint_hash_;
  bool resume_;
  size_t loaded_ = 0;
};

}  // namespace pgvar
