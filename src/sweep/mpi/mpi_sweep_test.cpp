// pgvar sweep under mpirun: 2 and 3 ranks give the cells of one process bit for bit, and a
// checkpoint written by ranks resumes like any other.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdlib>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "testing/binary_test_fixture.h"

namespace {

using pgvar::Outcome;

// A bandit, a chain and a short cart-pole: groups of very different costs for the queue.
const char* kConfig = R"({"seed": 5, "replicates": 400, "batch_sizes": [1, 2, 4, 8, 16],
  "reward_offsets": [0, 10], "reward_to_go": [false, true], "baselines": ["none", "loo"],
  "envs": [{"name": "bandit", "label": "b", "means": [0, 0.5, 1]},
           {"name": "chain", "label": "c", "baselines": ["none", "time", "value"]},
           {"name": "cartpole", "label": "cp", "max_steps": 40, "replicates": 100}]})";

using pgvar::CellsOf;

class MpiSweep : public pgvar::BinaryTest {
 protected:
  void SetUp() override {
    BinaryTest::SetUp();
    // CI runs as root, which mpirun refuses unless told; only this test's processes are told.
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT", "1", 1);
    ::setenv("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1", 1);
    config_ = Write("config.json", kConfig);
    // The reference truth of the cart-pole is cached under the working directory.
    ::chdir(dir_.c_str());
  }
  Outcome Mpi(int ranks, const std::string& args) {
    const std::string out = (dir_ / "mpi.out").string(), err = (dir_ / "mpi.err").string();
    // timeout: a rank that waits forever for another fails the test instead of hanging it.
    const std::string cmd = "timeout 300 mpirun --allow-run-as-root --oversubscribe -n " +
                            std::to_string(ranks) + " " + PGVAR_BINARY + " " + args + " >" + out +
                            " 2>" + err;
    const int raw = std::system(cmd.c_str());
    return {WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, Read(out), Read(err)};
  }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  std::string config_;
};

TEST_F(MpiSweep, RanksGiveTheCellsOfOneProcess) {
  const Outcome one = Run("sweep " + config_ + " --quiet --threads 1 --out " + P("one.json"));
  ASSERT_EQ(one.status, 0) << one.err;
  const std::string whole = CellsOf(Read(P("one.json")));
  for (int ranks : {2, 3}) {
    const Outcome o =
        Mpi(ranks, "sweep " + config_ + " --quiet --threads 1 --out " + P("ranks.json"));
    ASSERT_EQ(o.status, 0) << o.err;
    const std::string text = Read(P("ranks.json"));
    EXPECT_EQ(CellsOf(text), whole) << ranks << " ranks";
    const nlohmann::json how = nlohmann::json::parse(text)["meta"]["executor"];
    EXPECT_EQ(how["kind"], "mpi");
    EXPECT_EQ(how["ranks"], ranks);
    int groups = 0;
    for (int g : how["groups_by_rank"]) groups += g;
    EXPECT_EQ(groups, 15);  // 3 envs x 5 batch sizes, each run once
  }
}

TEST_F(MpiSweep, ACheckpointOfRanksResumes) {
  const Outcome one = Run("sweep " + config_ + " --quiet --threads 1 --out " + P("one.json"));
  ASSERT_EQ(one.status, 0) << one.err;
  const std::string ckpt = P("ckpt");
  ASSERT_EQ(Mpi(2, "sweep " + config_ + " --quiet --threads 1 --checkpoint " + ckpt + " --out " +
                       P("a.json"))
                .status,
            0);
  // Lose a third of the groups, then resume under two ranks again.
  for (int g : {0, 4, 7, 9, 13})
    std::filesystem::remove(ckpt + "/group-" + std::to_string(g) + ".json");
  const Outcome o = Mpi(2, "sweep " + config_ + " --quiet --threads 1 --checkpoint " + ckpt +
                               " --resume --out " + P("b.json"));
  ASSERT_EQ(o.status, 0) << o.err;
  EXPECT_EQ(CellsOf(Read(P("b.json"))), CellsOf(Read(P("one.json"))));
  EXPECT_EQ(nlohmann::json::parse(Read(P("b.json")))["meta"]["checkpoint"]["resumed_groups"], 10);
}

TEST_F(MpiSweep, ARefusedResumeEndsEveryRankWithStatus2) {
  const std::string ckpt = P("ckpt");
  ASSERT_EQ(Mpi(2, "sweep " + config_ + " --quiet --threads 1 --checkpoint " + ckpt + " --out " +
                       P("a.json"))
                .status,
            0);
  const Outcome o = Mpi(2, "sweep " + config_ + " --quiet --threads 1 --seed 6 --checkpoint " +
                               ckpt + " --resume --out " + P("b.json"));
  EXPECT_EQ(o.status, 2) << o.err;
  const std::string message =
      "--resume: this checkpoint is from another run; it differs in the seed: 5 there, 6 here";
  const size_t first = o.err.find(message);
  EXPECT_NE(first, std::string::npos) << o.err;
  EXPECT_EQ(o.err.find(message, first + 1), std::string::npos) << "said once, by rank 0: " << o.err;
  EXPECT_FALSE(std::filesystem::exists(P("b.json")));
}

TEST_F(MpiSweep, ARankWithAnotherConfigEndsTheRun) {
  std::string other = kConfig;
  other.replace(other.find("\"replicates\": 400"), 17, "\"replicates\": 401");
  const std::string b = Write("other.json", other);
  // mpirun's MPMD form: rank 0 reads one config, rank 1 another.
  const std::string out = (dir_ / "mpmd.out").string(), err = (dir_ / "mpmd.err").string();
  const std::string cmd = "timeout 300 mpirun --allow-run-as-root --oversubscribe -n 1 " +
                          std::string(PGVAR_BINARY) + " sweep " + config_ +
                          " --quiet --threads 1 --out " + P("r.json") + " : -n 1 " + PGVAR_BINARY +
                          " sweep " + b + " --quiet --threads 1 --out " + P("r.json") + " >" + out +
                          " 2>" + err;
  const int raw = std::system(cmd.c_str());
  const std::string text = Read(err);
  EXPECT_EQ(WIFEXITED(raw) ? WEXITSTATUS(raw) : -1, 2) << text;
  EXPECT_NE(text.find("rank 1: runs another config, seed or build than rank 0"), std::string::npos)
      << text;
  EXPECT_FALSE(std::filesystem::exists(P("r.json")));
}

}  // namespace
