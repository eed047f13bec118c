// The variance decomposition through the sweep: the config flag and its errors, the cell's
// variance.decomposition (its terms add up to the exact total), that turning it on changes no
// other number of any cell, that it is the same for any thread count, and the table.
#include <gtest/gtest.h>

#include <string>

#include "config/config.h"
#include "config/json_check.h"
#include "report/table.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

std::string Config(const std::string& chain_decompose, const std::string& lqr_decompose) {
  return R"({"seed": 3, "replicates": 200, "batch_sizes": [1, 4], "reward_offsets": [0, 10],
    "reward_to_go": [false, true],
    "envs": [
      {"name": "bandit", "label": "b", "means": [0, 0.5, 1], "stddev": [1, 0.5, 2], "reward_to_go": [false],
       "baselines": ["none", "optimal", {"name": "constant", "value": 1}, "loo"])" +
         (chain_decompose.empty() ? std::string() : ", \"decompose\": " + chain_decompose) + R"(},
      {"name": "chain", "label": "c", "horizon": 6, "states": 3, "baselines": ["none", "value", "batch_mean"])" +
         (chain_decompose.empty() ? std::string() : ", \"decompose\": " + chain_decompose) + R"(},
      {"name": "lqr", "label": "di", "horizon": 5, "A": [[1, 0.1], [0, 1]], "B": [[0], [0.1]],
       "Q": [[1, 0], [0, 0.1]], "R": [[0.01]], "W": [[1e-3, 0], [0, 1e-3]], "x0_mean": [1, 0],
       "x0_cov": [[0.1, 0], [0, 0.1]], "K": [[0.8, 1.2]], "log_std": -1, "baselines": ["none", "value"])" +
         (lqr_decompose.empty() ? std::string() : ", \"decompose\": " + lqr_decompose) + "}]}";
}

nlohmann::json Cells(const std::string& config, int threads, bool strip_decomposition) {
  const SweepConfig c = ParseConfig(nlohmann::json::parse(config));
  nlohmann::json r = RunSweep(c, SweepOptions{.threads = threads});
  nlohmann::json cells = r["cells"];
  for (auto& cell : cells) {
    cell.erase("throughput");
    if (strip_decomposition) {
      cell["variance"].erase("decomposition");
      cell["variance"].erase("decomposition_note");
    }
  }
  return cells;
}

constexpr const char* kNested = R"({"outer": 200, "actions": 2, "continuations": 2})";

TEST(Decomposition, TurningItOnChangesNoOtherNumber) {
  const nlohmann::json off = Cells(Config("", ""), 2, false);
  const nlohmann::json on = Cells(Config("true", kNested), 2, true);
  EXPECT_EQ(off.dump(), on.dump());
}

TEST(Decomposition, SameForAnyThreadCount) {
  EXPECT_EQ(Cells(Config("true", kNested), 1, false).dump(),
            Cells(Config("true", kNested), 2, false).dump());
}

TEST(Decomposition, CellsCarryTermsThatAddUpToTheExactTotal) {
  const nlohmann::json cells = Cells(Config("true", kNested), 2, false);
  int exact = 0, nested = 0, none = 0;
  for (const auto& c : cells) {
    const auto& v = c["variance"];
    ASSERT_TRUE(v.contains("decomposition")) << c.dump();
    const std::string baseline = c["baseline"];
    if (baseline == "loo" || baseline == "batch_mean") {
      EXPECT_TRUE(v["decomposition"].is_null());
      EXPECT_NE(v["decomposition_note"].get<std::string>().find("not a fixed function"),
                std::string::npos);
      ++none;
      continue;
    }
    const auto& d = v["decomposition"];
    const double sum = d["state"].get<double>() + d["action"].get<double>() +
                       d["trajectory"].get<double>() + d["cross_time"].get<double>();
    EXPECT_NEAR(sum, d["sum"].get<double>(), 1e-12 * std::abs(sum));
    if (d["method"] == "exact") {
      ++exact;
      EXPECT_NEAR(sum, v["exact_total"].get<double>(), 1e-9 * v["exact_total"].get<double>())
          << c.dump();
      EXPECT_EQ(d["stderr"]["action"], 0.0);
    } else {
      ++nested;
      EXPECT_EQ(d["method"], "nested_mc");
      EXPECT_GT(d["stderr"]["sum"].get<double>(), 0.0);
      EXPECT_GT(d["cost"]["env_steps"].get<double>(), 0.0);
    }
    if (c["label"] == "b") {
      EXPECT_EQ(d["state"], 0.0);
      EXPECT_EQ(d["cross_time"], 0.0);
    }
  }
  EXPECT_GT(exact, 0);
  EXPECT_GT(nested, 0);
  EXPECT_GT(none, 0);
}

TEST(Decomposition, BadConfigIsOneErrorAtItsPath) {
  auto error = [](const std::string& chain, const std::string& lqr) {
    try {
      ParseConfig(nlohmann::json::parse(Config(chain, lqr)));
    } catch (const ConfigError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(error("3", ""),
            "envs[0].decompose: expected true, false or {\"method\": ..., \"outer\": ..., "
            "\"actions\": ..., \"continuations\": ...}, got a number");
  EXPECT_NE(error("", R"({"method": "exact"})")
                .find("envs[2].decompose.method: env \"di\" has no exact decomposition"),
            std::string::npos);
  EXPECT_NE(error(R"({"method": "fast"})", "").find("envs[0].decompose.method: expected"),
            std::string::npos);
  EXPECT_NE(error("", R"({"actions": 1})").find("envs[2].decompose.actions"), std::string::npos);
  EXPECT_NE(error("", R"({"outer": 10, "depth": 2})").find("envs[2].decompose"), std::string::npos);
}

TEST(Decomposition, TableShowsTheShares) {
  const SweepConfig c = ParseConfig(nlohmann::json::parse(Config("true", kNested)));
  const nlohmann::json r = RunSweep(c, SweepOptions{.threads = 2});
  const std::string md =
      RenderTable(r, {.metric = "decomposition", .format = "md", .env = "c", .offset = 10.0});
  EXPECT_NE(md.find("### c · offset 10 · decomposition"), std::string::npos) << md;
  EXPECT_NE(md.find("| 4 | value+rtg |"), std::string::npos) << md;
  const std::string csv =
      RenderTable(r, {.metric = "decomposition", .format = "csv", .env = {}, .offset = {}});
  EXPECT_NE(csv.find("di,0,1,none,"), std::string::npos) << csv;
  EXPECT_NE(csv.find("nested_mc"), std::string::npos);
  const SweepConfig plain = ParseConfig(nlohmann::json::parse(Config("", "")));
  EXPECT_THROW(
      RenderTable(RunSweep(plain, SweepOptions{.threads = 2}), {.metric = "decomposition"}),
      ConfigError);
}

}  // namespace
}  // namespace pgvar
