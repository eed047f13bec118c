// The staged sweep through the real binary: shards merged, a run killed at random points and
// resumed, and a run stopped by a signal all give the cells of one uninterrupted process, bit for
// bit; parts and checkpoints of another run are refused with exit status 2.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <spawn.h>
#include <sys/wait.h>

#include <chrono>
#include <csignal>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <thread>

#include "testing/binary_test_fixture.h"

extern char** environ;

namespace {

namespace fs = std::filesystem;
using pgvar::Outcome;

// 18 groups over three envs: a bandit, a chain with the fitted baselines, an lqr with exact
// covariances (its truths computed once for all batch sizes).
const char* kConfig = R"({"seed": 11, "replicates": 600, "batch_sizes": [1, 2, 4, 8, 16, 32],
  "reward_offsets": [0, 10], "reward_to_go": [false, true], "baselines": ["none", "loo"],
  "envs": [
    {"name": "bandit", "label": "b", "means": [0, 0.5, 1], "baselines": ["none", "loo", "optimal"]},
    {"name": "chain", "label": "c", "baselines": ["none", "time", "value", "fitted_value"]},
    {"name": "lqr", "label": "l", "horizon": 10, "replicates": 300,
     "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]], "Q": [[1, 0], [0, 0.1]], "R": [[0.01]],
     "W": [[1e-3, 0], [0, 1e-3]], "x0_mean": [1, 0], "x0_cov": [[0.1, 0], [0, 0.1]],
     "K": [[0.8, 1.2]], "log_std": -1, "baselines": ["none", "optimal"]}]})";

using pgvar::CellsOf;

class SweepStages : public pgvar::BinaryTest {
 protected:
  void SetUp() override {
    BinaryTest::SetUp();
    config_ = Write("config.json", kConfig);
  }
  // The uninterrupted single-process run, once per test.
  const std::string& Whole() {
    if (whole_.empty()) {
      const Outcome o = Run("sweep " + config_ + " --quiet --out " + Path("whole.json"));
      EXPECT_EQ(o.status, 0) << o.err;
      whole_ = CellsOf(Read(Path("whole.json")));
    }
    return whole_;
  }
  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  // Starts `pgvar ARGS` (output discarded) and returns its pid.
  pid_t Spawn(const std::vector<std::string>& args) {
    std::vector<std::string> all = {PGVAR_BINARY};
    all.insert(all.end(), args.begin(), args.end());
    std::vector<char*> argv;
    for (std::string& a : all) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
    posix_spawn_file_actions_addopen(&fa, 2, Path("spawn.err").c_str(),
                                     O_WRONLY | O_CREAT | O_TRUNC, 0644);
    pid_t pid = -1;
    EXPECT_EQ(posix_spawn(&pid, PGVAR_BINARY, &fa, nullptr, argv.data(), environ), 0);
    posix_spawn_file_actions_destroy(&fa);
    return pid;
  }
  static int KeptGroups(const std::string& dir) {
    int n = 0;
    std::error_code ec;
    for (const fs::directory_entry& e : fs::directory_iterator(dir, ec))
      n += e.path().filename().string().rfind("group-", 0) == 0 && e.path().extension() == ".json";
    return n;
  }
  static int WaitFor(pid_t pid) {
    int raw = 0;
    ::waitpid(pid, &raw, 0);
    return WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  }

  std::string config_, whole_;
};

TEST_F(SweepStages, ShardsMergeIntoTheWholeReport) {
  for (int count : {2, 3}) {
    std::string parts;
    for (int i = 0; i < count; ++i) {
      const std::string part = Path("part-" + std::to_string(i) + ".json");
      const Outcome o = Run("sweep " + config_ + " --quiet --shard " + std::to_string(i) + "/" +
                            std::to_string(count) + " --out " + part);
      ASSERT_EQ(o.status, 0) << o.err;
      parts += " " + part;
    }
    const Outcome m = Run("merge" + parts + " --out " + Path("merged.json"));
    ASSERT_EQ(m.status, 0) << m.err;
    EXPECT_EQ(CellsOf(Read(Path("merged.json"))), Whole()) << count << " shards";
    const nlohmann::json meta = nlohmann::json::parse(Read(Path("merged.json")))["meta"];
    EXPECT_EQ(meta["merged"]["shards"], count);
    fs::remove(Path("part-2.json"));
  }
}

// An env's cells are its own: swept alone, or after other envs, its trajectories and every number
// measured from them come out bit for bit the same. Only what Holm's step-down takes from the
// whole report (the flag, and the detectable bias at level alpha/m) may differ with m.
TEST_F(SweepStages, AnEnvsCellsDoNotDependOnTheRestOfTheSweep) {
  nlohmann::json alone = nlohmann::json::parse(kConfig);
  alone["envs"] = nlohmann::json::array({alone["envs"][2]});
  const Outcome o = Run("sweep " + Write("alone.json", alone.dump()) + " --quiet --out " +
                        Path("alone-report.json"));
  ASSERT_EQ(o.status, 0) << o.err;
  auto own_numbers = [](const std::string& report_text, const std::string& label) {
    const nlohmann::json report = nlohmann::json::parse(report_text);
    nlohmann::json cells = nlohmann::json::array();
    for (nlohmann::json c : report["cells"]) {
      if (c["label"] != label) continue;
      c.erase("throughput");
      c["bias"].erase("significant");
      c["bias"].erase("detectable");
      cells.push_back(c);
    }
    return cells;
  };
  Whole();
  const nlohmann::json in_whole = own_numbers(Read(Path("whole.json")), "l");
  ASSERT_FALSE(in_whole.empty());
  EXPECT_EQ(own_numbers(Read(Path("alone-report.json")), "l").dump(), in_whole.dump());
}

TEST_F(SweepStages, MergeRefusesMissingRepeatedAndForeignShards) {
  std::string parts;
  for (int i = 0; i < 3; ++i) {
    const std::string part = Path("part-" + std::to_string(i) + ".json");
    ASSERT_EQ(Run("sweep " + config_ + " --quiet --shard " + std::to_string(i) + "/3 --out " + part)
                  .status,
              0);
  }
  const std::string out = Write("out.json", "KEEP");
  auto refused = [&](const std::string& args, const std::string& message) {
    const Outcome o = Run("merge " + args + " --out " + out);
    EXPECT_EQ(o.status, 2) << o.err;
    EXPECT_NE(o.err.find(message), std::string::npos) << "stderr was: " << o.err;
    EXPECT_EQ(Read(out), "KEEP");
  };
  refused(Path("part-0.json") + " " + Path("part-1.json"), "shard 2/3 is missing");
  refused(Path("part-0.json") + " " + Path("part-1.json") + " " + Path("part-1.json"),
          "shard 1/3 is given twice");
  // A shard of the same grid with another seed: another run.
  ASSERT_EQ(
      Run("sweep " + config_ + " --quiet --seed 12 --shard 2/3 --out " + Path("p2.json")).status,
      0);
  refused(Path("part-0.json") + " " + Path("part-1.json") + " " + Path("p2.json"),
          "they differ in the seed: 11 there, 12 here");
  // A part whose cells were changed after it was written (still valid JSON, the same
  // fingerprint): one cell's total variance times 1.5.
  nlohmann::json tampered = nlohmann::json::parse(Read(Path("part-1.json")));
  ASSERT_FALSE(tampered["groups"].empty());
  nlohmann::json& total = tampered["groups"][0]["cells"][0]["variance"]["total"];
  total = total.get<double>() * 1.5;
  Write("part-1t.json", tampered.dump());
  refused(Path("part-0.json") + " " + Path("part-1t.json") + " " + Path("part-2.json"),
          "groups[0]: the cells of group " + tampered["groups"][0]["id"].get<std::string>() +
              " do not match their checksum: the part was changed after pgvar wrote it; run shard "
              "1 again");
}

TEST_F(SweepStages, KilledAtRandomPointsThenResumedGivesTheSameCells) {
  const std::string whole = Whole();
  std::mt19937 rng(20261214);
  int resumed = 0;  // groups taken from a checkpoint, over all rounds: the kills must have hit work
  for (int round = 0; round < 4; ++round) {
    const std::string ckpt = Path("ckpt-" + std::to_string(round));
    const std::string out = Path("resumed.json");
    // Kill it 1, 2 or 3 times at random moments, resuming each time, then let it finish.
    const int kills = 1 + round % 3;
    for (int k = 0; k < kills; ++k) {
      std::vector<std::string> args = {"sweep", config_, "--quiet", "--checkpoint",
                                       ckpt,    "--out", out};
      if (k > 0) args.push_back("--resume");
      // A random point in the work, not in time (a sanitizer build starts ten times slower): once
      // `target` groups are kept, then a random few milliseconds more, mid-group or mid-write.
      const int target = std::uniform_int_distribution<int>(1, 16)(rng);
      const pid_t pid = Spawn(args);
      bool finished = false;  // before the target: reaped here, not killed
      for (int i = 0; i < 12000 && !finished && KeptGroups(ckpt) < target; ++i) {
        int raw = 0;
        finished = ::waitpid(pid, &raw, WNOHANG) == pid;
        if (!finished) std::this_thread::sleep_for(std::chrono::milliseconds(5));
      }
      if (finished) continue;
      std::this_thread::sleep_for(
          std::chrono::milliseconds(std::uniform_int_distribution<int>(0, 30)(rng)));
      ::kill(pid, SIGKILL);
      WaitFor(pid);
    }
    const Outcome o =
        Run("sweep " + config_ + " --quiet --checkpoint " + ckpt + " --resume --out " + out);
    ASSERT_EQ(o.status, 0) << o.err;
    EXPECT_EQ(CellsOf(Read(out)), whole) << "round " << round;
    resumed += nlohmann::json::parse(Read(out))["meta"]["checkpoint"]["resumed_groups"].get<int>();
  }
  EXPECT_GT(resumed, 0) << "every kill landed before the first group was kept: nothing was resumed";
}

TEST_F(SweepStages, ATruncatedEntryIsRunAgain) {
  const std::string ckpt = Path("ckpt");
  ASSERT_EQ(
      Run("sweep " + config_ + " --quiet --checkpoint " + ckpt + " --out " + Path("a.json")).status,
      0);
  const std::string entry = ckpt + "/group-5.json";
  const std::string text = Read(entry);
  { std::ofstream(entry) << text.substr(0, text.size() / 3); }
  const Outcome o = Run("sweep " + config_ + " --quiet --checkpoint " + ckpt + " --resume --out " +
                        Path("b.json"));
  ASSERT_EQ(o.status, 0) << o.err;
  EXPECT_NE(o.err.find("group-5.json: not whole JSON (truncated?); running group 0:b/N=32 again"),
            std::string::npos)
      << o.err;
  EXPECT_EQ(CellsOf(Read(Path("b.json"))), Whole());
  // Written again, whole.
  EXPECT_EQ(nlohmann::json::parse(Read(entry), nullptr, false).value("id", ""), "0:b/N=32");
}

TEST_F(SweepStages, AResumeWithAnotherConfigIsRefused) {
  const std::string ckpt = Path("ckpt");
  ASSERT_EQ(
      Run("sweep " + config_ + " --quiet --checkpoint " + ckpt + " --out " + Path("a.json")).status,
      0);
  std::string other = kConfig;
  other.replace(other.find("\"replicates\": 600"), 17, "\"replicates\": 601");
  const std::string out = Write("out.json", "KEEP");
  const Outcome o = Run("sweep " + Write("other.json", other) + " --checkpoint " + ckpt +
                        " --resume --out " + out);
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_NE(o.err.find("--resume: this checkpoint is from another run; it differs in the config "
                       "(first difference at \"/replicates\")"),
            std::string::npos)
      << o.err;
  EXPECT_EQ(Read(out), "KEEP");
  // And a checkpoint is not overwritten by a run that does not say --resume.
  const Outcome again = Run("sweep " + config_ + " --checkpoint " + ckpt + " --out " + out);
  EXPECT_EQ(again.status, 2) << again.err;
  EXPECT_NE(again.err.find("add --resume"), std::string::npos) << again.err;
}

TEST_F(SweepStages, SigtermStopsBetweenGroupsAndSaysHowToResume) {
  const std::string ckpt = Path("ckpt"), out = Path("out.json");
  const pid_t pid = Spawn({"sweep", config_, "--quiet", "--checkpoint", ckpt, "--out", out});
  // Once the first group is kept, stop it.
  for (int i = 0; i < 2000 && !fs::exists(ckpt + "/group-0.json"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  ::kill(pid, SIGTERM);
  const int status = WaitFor(pid);
  const std::string err = Read(Path("spawn.err"));
  // It may finish before the signal arrives; a signal it took must not end in status 0.
  if (status == 0 && err.find("stopping after the groups") == std::string::npos)
    GTEST_SKIP() << "the sweep finished before the signal arrived";
  EXPECT_EQ(status, 143) << err;
  EXPECT_FALSE(fs::exists(out));
  const std::string resume = std::string(PGVAR_BINARY) + " sweep " + config_ +
                             " --quiet --checkpoint " + ckpt + " --out " + out + " --resume";
  EXPECT_NE(err.find("To resume:\n  " + resume + "\n"), std::string::npos) << err;
  const Outcome o = Run(resume.substr(std::string(PGVAR_BINARY).size() + 1));
  ASSERT_EQ(o.status, 0) << o.err;
  EXPECT_EQ(CellsOf(Read(out)), Whole());
}

}  // namespace
