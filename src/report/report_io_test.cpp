// Atomic report writes: a unique temporary file beside the target, renamed over it, and nothing
// left behind, whether the write succeeds or fails.
#include "report/report_io.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

namespace pgvar {
namespace {

namespace fs = std::filesystem;

class ReportIo : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("pgvar_report_io_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  static std::string Read(const fs::path& p) {
    std::ifstream in(p);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  size_t Files() const {
    size_t n = 0;
    for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir_)) ++n;
    return n;
  }
  fs::path dir_;
};

// Another writer (another host with the same PID, on a shared filesystem) is using the name
// path + ".tmp." + PID: a write here must neither truncate nor rename its file.
TEST_F(ReportIo, TheTemporaryNameIsNotPathPlusPid) {
  const fs::path target = dir_ / "r.json";
  const fs::path other = dir_ / ("r.json.tmp." + std::to_string(::getpid()));
  std::ofstream(other) << "another host's report";
  WriteFileAtomically(target.string(), "mine\n");
  EXPECT_EQ(Read(target), "mine\n");
  ASSERT_TRUE(fs::exists(other));
  EXPECT_EQ(Read(other), "another host's report");
  EXPECT_EQ(Files(), 2u) << "no temporary file left";
  CheckWritable(target.string());
  EXPECT_EQ(Read(other), "another host's report");
  EXPECT_EQ(Files(), 2u);
}

TEST_F(ReportIo, AFailedWriteLeavesNothingBehind) {
  const fs::path target = dir_ / "taken";
  fs::create_directories(target / "inside");  // rename over a non-empty directory fails
  EXPECT_THROW(WriteFileAtomically(target.string(), "text"), std::exception);
  EXPECT_EQ(Files(), 1u) << "the temporary file is removed";
}

}  // namespace
}  // namespace pgvar
