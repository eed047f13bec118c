#include "report_io.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>

#include <fcntl.h>
#include <unistd.h>

#include "config.h"
#include "json_check.h"

namespace pgvar {
namespace {

std::string TempPathFor(const std::string& path) {
  return path + ".tmp." + std::to_string(::getpid());
}

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what + ": " + std::strerror(errno));
}

}  // namespace

void CheckWritable(const std::string& path) {
  namespace fs = std::filesystem;
  // An --out that cannot be written is bad input (ConfigError), not an internal error.
  if (fs::is_directory(path)) throw ConfigError(path, "is a directory, not a file");
  const std::string tmp = TempPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL, 0644);
  if (fd < 0) throw ConfigError(path, std::string("cannot write here: ") + std::strerror(errno));
  ::close(fd);
  ::unlink(tmp.c_str());
}

void WriteFileAtomically(const std::string& path, const std::string& text) {
  const std::string tmp = TempPathFor(path);
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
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
  if (::fsync(fd) != 0 || ::close(fd) != 0) {
    ::unlink(tmp.c_str());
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
  nlohmann::json j = ParseJsonText(ss.str(), path);
  if (!j.is_object() || !j.contains("schema") || j["schema"] != "pgvar-report/1")
    throw ConfigError(path, "not a pgvar report (expected \"schema\": \"pgvar-report/1\")");
  if (!j.contains("cells") || !j["cells"].is_array())
    throw ConfigError(Join(path, "cells"), "expected an array of cells");
  return j;
}

}  // namespace pgvar
