// Checkpoint directories: entries round-trip exactly; truncated, altered or foreign entries are
// never used; a checkpoint of another run is refused, naming how it differs.
#include "sweep/checkpoint.h"

#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "config/json_check.h"

namespace pgvar {
namespace {

namespace fs = std::filesystem;

// The id of test group k: "g0", "g1", ... (formatted, not "g" + std::to_string(k): GCC 12 warns
// about that concatenation, -Wrestrict, bug 105651).
std::string GroupId(size_t k) { return fmt::format("g{}", k); }

nlohmann::json Fingerprint(int seed) {
  return {{"config", {{"seed", seed}, {"envs", {{{"name", "bandit"}}}}}},
          {"seed", seed},
          {"build",
           {{"version", "1"},
            {"git_commit", "abc"},
            {"compiler", "gcc"},
            {"flags", "-O3"},
            {"stream_version", "philox"},
            {"binary", "00ff"}}}};
}

class CheckpointTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = (fs::temp_directory_path() /
            ("pgvar_ckpt_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name()))
               .string();
    fs::remove_all(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string ReadGroup(size_t k) const {
    std::ifstream in(dir_ + "/group-" + std::to_string(k) + ".json");
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
  }
  void WriteGroup(size_t k, const std::string& text) const {
    std::ofstream(dir_ + "/group-" + std::to_string(k) + ".json") << text;
  }
  std::string dir_;
};

// Doubles that need all 17 digits, a negative zero, a huge and a tiny number.
const nlohmann::json kCells = nlohmann::json::parse(
    R"([{"a": 0.1, "b": [1.0000000000000002, -0.0, 1e308, 5e-324], "n": 4000}, {"a": 2.5}])");

TEST_F(CheckpointTest, EntriesRoundTripBitForBit) {
  {
    Checkpoint c(dir_, Fingerprint(7), false);
    c.Save(3, "0:b/N=4", kCells);
  }
  Checkpoint c(dir_, Fingerprint(7), true);
  const std::optional<nlohmann::json> got = c.Load(3, "0:b/N=4");
  ASSERT_TRUE(got);
  EXPECT_EQ(got->dump(), kCells.dump());
  EXPECT_EQ(c.Load(4, "0:b/N=8"), std::nullopt);  // never written
  EXPECT_EQ(c.Loaded(), 1u);
}

TEST_F(CheckpointTest, AnExistingCheckpointNeedsResume) {
  { Checkpoint(dir_, Fingerprint(7), false).Save(0, "g", kCells); }
  // An existing checkpoint without --resume is refused: it would be overwritten.
  try {
    Checkpoint(dir_, Fingerprint(7), false);
    FAIL() << "expected a ConfigError";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("add --resume"), std::string::npos) << e.what();
  }
}

TEST_F(CheckpointTest, CorruptEntriesAreRunAgain) {
  {
    Checkpoint c(dir_, Fingerprint(7), false);
    for (size_t k = 0; k < 5; ++k) c.Save(k, GroupId(k), kCells);
  }
  const std::string whole = ReadGroup(0);
  WriteGroup(0, whole.substr(0, whole.size() / 2));  // truncated
  std::string altered = ReadGroup(1);
  altered[altered.find("2.5") + 2] = '6';  // a cell changed (2.5 -> 2.6), the checksum not
  WriteGroup(1, altered);
  WriteGroup(2, "");  // empty
  {
    Checkpoint other(dir_ + "-other", Fingerprint(8), false);
    other.Save(3, "g3", kCells);
    fs::copy_file(dir_ + "-other/group-3.json", dir_ + "/group-3.json",
                  fs::copy_options::overwrite_existing);  // another run's entry
    fs::remove_all(dir_ + "-other");
  }
  Checkpoint c(dir_, Fingerprint(7), true);
  testing::internal::CaptureStderr();
  for (size_t k = 0; k < 4; ++k) EXPECT_EQ(c.Load(k, GroupId(k)), std::nullopt) << k;
  EXPECT_EQ(c.Load(4, "g3"), std::nullopt);  // group 4's file under another id
  const std::string err = testing::internal::GetCapturedStderr();
  EXPECT_NE(err.find("truncated"), std::string::npos) << err;
  EXPECT_NE(err.find("checksum"), std::string::npos) << err;
  EXPECT_NE(err.find("another run"), std::string::npos) << err;
  EXPECT_NE(err.find("holds another group"), std::string::npos) << err;
  EXPECT_EQ(c.Load(4, "g4")->dump(), kCells.dump());  // the intact one is still good
}

TEST_F(CheckpointTest, AnotherRunIsRefusedNamingTheDifference) {
  { Checkpoint(dir_, Fingerprint(7), false); }
  auto refusal = [&](const nlohmann::json& fp) -> std::string {
    try {
      Checkpoint(dir_, fp, true);
    } catch (const ConfigError& e) {
      return e.what();
    }
    return "";
  };
  EXPECT_NE(refusal(Fingerprint(8)).find("the seed: 7 there, 8 here"), std::string::npos);
  nlohmann::json config = Fingerprint(7);
  config["config"]["envs"][0]["name"] = "chain";
  EXPECT_NE(refusal(config).find("the config (first difference at \"/envs/0/name\")"),
            std::string::npos)
      << refusal(config);
  nlohmann::json build = Fingerprint(7);
  build["build"]["binary"] = "0100";
  EXPECT_NE(refusal(build).find("the build's binary"), std::string::npos) << refusal(build);
  EXPECT_EQ(refusal(Fingerprint(7)), "");
}

}  // namespace
}  // namespace pgvar
