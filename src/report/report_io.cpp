#include "report/report_io.h"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <stdexcept>

#include "config/config.h"
#include "config/json_check.h"
#include "report/report_checks.h"
#include "report/report_schema.h"

namespace pgvar {
namespace {

// A name beside `path` that no other writer picks: host and PID alone can repeat on a shared
// filesystem (two hosts, the same PID), so 64 random bits follow them. Opened with O_EXCL, so a
// name that exists all the same is never reused, only redrawn.
std::string TempPathFor(const std::string& path) {
  char host[256] = "host";
  if (::gethostname(host, sizeof host) != 0) std::strcpy(host, "host");
  host[sizeof host - 1] = '\0';
  std::random_device rd;
  const uint64_t r = (static_cast<uint64_t>(rd()) << 32) ^ rd();
  return fmt::format("{}.tmp.{}.{}.{:016x}", path, host, ::getpid(), r);
}

// Creates a new temporary file beside `path` (TempPathFor) and returns its descriptor, or -1 with
// errno set; `tmp` receives its name.
int CreateTemp(const std::string& path, std::string& tmp) {
  for (int attempt = 0; attempt < 8; ++attempt) {
    tmp = TempPathFor(path);
    const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
    if (fd >= 0 || errno != EEXIST) return fd;
  }
  return -1;
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

void CheckWritable(const std::string& path) {
  namespace fs = std::filesystem;
  // An --out that cannot be written is bad input (ConfigError), not an internal error.
  if (fs::is_directory(path)) throw ConfigError(path, "is a directory, not a file");
  std::string tmp;
  const int fd = CreateTemp(path, tmp);
  if (fd < 0) throw ConfigError(path, std::string("cannot write here: ") + std::strerror(errno));
  ::close(fd);
  ::unlink(tmp.c_str());
}

void WriteFileAtomically(const std::string& path, const std::string& text) {
  std::string tmp;
  const int fd = CreateTemp(path, tmp);
  if (fd < 0) Fail(path, "cannot create a temporary file");
  size_t written = 0;
  while (written < text.size()) {
    const ssize_t w = ::write(fd, text.data() + written, text.size() - written);
    if (w < 0) {
      if (errno == EINTR) continue;
      const int saved = errno;
      ::close(fd);
      ::unlink(tmp.c_str());
      errno = saved;
      Fail(path, "write failed");
    }
    written += static_cast<size_t>(w);
  }
  // Close even when fsync fails, so that no descriptor leaks; report the first failure.
  const bool synced = ::fsync(fd) == 0;
  const int sync_errno = errno;
  const bool closed = ::close(fd) == 0;
  if (!synced || !closed) {
    const int saved = synced ? errno : sync_errno;
    ::unlink(tmp.c_str());
    errno = saved;
    Fail(path, "flush failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int saved = errno;
    ::unlink(tmp.c_str());
    errno = saved;
    Fail(path, "rename failed");
  }
}

std::string ReportText(const nlohmann::json& report) {
  std::string out = "{";
  bool first = true;
  for (const auto& [key, value] : report.items()) {
    out += (first ? "\n" : ",\n") + nlohmann::json(key).dump() + ": ";
    first = false;
    if (value.is_array() && !value.empty()) {
      out += "[";
      for (size_t i = 0; i < value.size(); ++i) out += (i ? ",\n  " : "\n  ") + value[i].dump();
      out += "\n]";
    } else {
      out += value.dump();
    }
  }
  return out + "\n}\n";
}

nlohmann::json ReadReport(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path, std::string("cannot read: ") + std::strerror(errno));
  std::stringstream ss;
  ss << in.rdbuf();
  return ParseReportText(ss.str(), path);
}

nlohmann::json ParseReportText(const std::string& text, const std::string& source) {
  nlohmann::json j = ParseJsonText(text, source);
  const std::string at = source + ": schema";
  if (!j.is_object() || !j.contains("schema") || !j["schema"].is_string())
    throw ConfigError(
        at, std::string("not a pgvar report (expected \"schema\": \"") + kReportSchema + "\")");
  const std::string schema = j["schema"].get<std::string>();
  if (schema == "pgvar-report/1")
    throw ConfigError(at,
                      "pgvar-report/1 predates the calibrated bias verdicts; re-run `pgvar sweep` "
                      "to get a pgvar-report/2 report");
  if (schema != kReportSchema)
    throw ConfigError(at, "\"" + schema + "\" is not a schema this pgvar reads (it reads \"" +
                              kReportSchema + "\"); a newer pgvar wrote it?");
  ValidateReport(j, source);      // every field table and diff read, with its type
  CheckReportMeaning(j, source);  // and what the types cannot say: ranges, lengths, keys
  return j;
}

}  // namespace pgvar
