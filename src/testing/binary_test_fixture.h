// A GoogleTest fixture for tests that run the real `pgvar` binary in a scratch directory.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

namespace pgvar {

// A report's cells as text, their wall-clock throughput left out: two runs of the same sweep,
// however it was spread or interrupted, must match in everything else, bit for bit.
inline std::string CellsOf(const std::string& report_text) {
  nlohmann::json r = nlohmann::json::parse(report_text);
  for (nlohmann::json& c : r["cells"]) c.erase("throughput");
  return r["cells"].dump() + r["skipped"].dump();
}

struct Outcome {
  int status;  // exit status, -1 if the binary did not exit normally
  std::string out, err;
};

class BinaryTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = std::filesystem::temp_directory_path() /
           ("pgvar_test_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(dir_);
  }
  void TearDown() override { std::filesystem::remove_all(dir_); }

  // Writes a file in the scratch directory and returns its path.
  std::string Write(const std::string& name, const std::string& text) {
    const std::filesystem::path p = dir_ / name;
    std::ofstream(p) << text;
    return p.string();
  }
  static std::string Read(const std::string& path) {
    std::ifstream in(path);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  // Runs `pgvar ARGS` and collects its exit status, stdout and stderr.
  Outcome Run(const std::string& args) {
    const std::string out = (dir_ / "stdout").string(), err = (dir_ / "stderr").string();
    const std::string cmd = std::string(PGVAR_BINARY) + " " + args + " >" + out + " 2>" + err;
    const int raw = std::system(cmd.c_str());
    return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Read(out), Read(err)};
  }

  std::filesystem::path dir_;
};

}  // namespace pgvar
