// What a report records of the run and the build (RunFingerprint, RunMeta; sweep.h). The only
// file of the sweep that sees the version and commit definitions (CMakeLists.txt), so a new commit
// recompiles it alone.
#include <fmt/format.h>

#include <ctime>
#include <fstream>
#include <sstream>
#include <string>

#include "core/rng.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

std::string CpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line;
  while (std::getline(in, line))
    if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
  return "unknown";
}

std::string NowIso() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
  return buf;
}

// The code that computes the numbers, as the bytes of this executable: two builds from the same
// commit with other compilers or flags can round differently, and must not be merged.
// Read once per process, in one read: it cost pgvar_bench's BM_Sweep 30-90% when it was read a
// character at a time on every sweep (bench-history caught it).
const std::string& BinaryFingerprint() {
  static const std::string fingerprint = [] {
    std::ifstream in("/proc/self/exe", std::ios::binary);
    if (!in) return std::string("unknown");
    std::ostringstream bytes;
    bytes << in.rdbuf();
    return fmt::format("{:016x}", Hash64(bytes.str()));
  }();
  return fingerprint;
}

}  // namespace

nlohmann::json RunFingerprint(const SweepConfig& config) {
  return {{"config", config.given},
          {"seed", config.seed},
          {"build",
           {{"version", PGVAR_VERSION},
            {"git_commit", PGVAR_GIT_COMMIT},
            {"compiler", PGVAR_COMPILER},
            {"flags", PGVAR_FLAGS},
            {"stream_version", kStreamVersion},
            {"binary", BinaryFingerprint()}}}};
}

nlohmann::json RunMeta(const SweepConfig& config, int threads) {
  return {{"version", PGVAR_VERSION},   {"git_commit", PGVAR_GIT_COMMIT},
          {"compiler", PGVAR_COMPILER}, {"flags", PGVAR_FLAGS},
          {"cpu", CpuModel()},          {"threads", threads},
          {"start_time", NowIso()},     {"seed", config.seed},
          {"config", config.given}};
}

std::string BuildInfoLine() {
  std::string flags = PGVAR_FLAGS;
  flags.erase(0, flags.find_first_not_of(' '));  // CMAKE_CXX_FLAGS, often empty, comes first
  return fmt::format("pgvar {} (commit {}; {}; flags \"{}\"; streams {})", PGVAR_VERSION,
                     PGVAR_GIT_COMMIT, PGVAR_COMPILER, flags, kStreamVersion);
}

}  // namespace pgvar
