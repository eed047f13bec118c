// The command-line front end, through the real binary: bad input gets one clear message that
// names the JSON path, exit status 2, and no report written or overwritten.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "testing/binary_test_fixture.h"

namespace {

namespace fs = std::filesystem;

using pgvar::Outcome;

class Cli : public pgvar::BinaryTest {
 protected:
  // Runs a sweep of `config` over an existing report and checks the error and that the report
  // is untouched.
  void ExpectRejected(const std::string& config, const std::string& message) {
    const std::string report = Write("keep.json", "KEEP");
    const Outcome o = Run("sweep " + Write("bad.json", config) + " --out " + report);
    EXPECT_EQ(o.status, 2) << o.err;
    EXPECT_NE(o.err.find(message), std::string::npos) << "stderr was: " << o.err;
    EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << "one message: " << o.err;
    EXPECT_EQ(Read(report), "KEEP");
    EXPECT_TRUE(o.out.empty());
  }
};

const char* kGood = R"({"seed": 3, "replicates": 64, "batch_sizes": [1, 4],
  "reward_offsets": [0, 10], "baselines": ["none", "loo", "optimal", "optimal_batch"],
  "reward_to_go": [false, true],
  "envs": [{"name": "bandit", "means": [0, 0.5, 1], "stddev": [1, 2, 0.5]}]})";

TEST_F(Cli, MalformedJson) {
  ExpectRejected("{\"seed\": 3,\n \"envs\": [}", "malformed JSON: parse error at line 2");
}
TEST_F(Cli, UnknownTopLevelKey) {
  ExpectRejected(R"({"replicate": 5, "envs": []})", "replicate: unknown key");
}
TEST_F(Cli, UnknownEnvKey) {
  ExpectRejected(R"({"envs": [{"name": "bandit", "means": [0, 1], "mean": 3}]})",
                 "envs[0].mean: unknown key");
}
TEST_F(Cli, UnknownEnvName) {
  ExpectRejected(R"({"envs": [{"name": "bandits"}]})", "envs[0].name: unknown env \"bandits\"");
}
TEST_F(Cli, UnknownBaseline) {
  ExpectRejected(R"({"baselines": ["none", "lo"], "envs": [{"name": "bandit", "means": [0, 1]}]})",
                 "baselines[1]: unknown baseline \"lo\"");
}
TEST_F(Cli, ConstantBaselineWithoutValue) {
  ExpectRejected(
      R"({"baselines": [{"name": "constant"}], "envs": [{"name": "bandit", "means": [0, 1]}]})",
      "baselines[0]: the constant baseline needs a value");
}
TEST_F(Cli, NonPositiveBatchSize) {
  ExpectRejected(R"({"batch_sizes": [4, 0], "envs": [{"name": "bandit", "means": [0, 1]}]})",
                 "batch_sizes[1]: expected an integer in [1, 1000000], got 0");
}
TEST_F(Cli, RepeatedOffset) {
  ExpectRejected(R"({"reward_offsets": [0, 10, 0], "envs": [{"name": "bandit", "means": [0, 1]}]})",
                 "reward_offsets[2]: 0 is listed twice");
}
TEST_F(Cli, NonPositiveReplicates) {
  ExpectRejected(R"({"replicates": -5, "envs": [{"name": "bandit", "means": [0, 1]}]})",
                 "replicates: expected an integer in [2,");
}
TEST_F(Cli, NonFiniteNumber) {
  ExpectRejected(R"({"envs": [{"name": "bandit", "means": [0, 1e999]}]})",
                 "envs[0].means[1]: expected a finite number");
}
TEST_F(Cli, MismatchedLengths) {
  ExpectRejected(R"({"envs": [{"name": "bandit", "means": [0, 1, 2], "logits": [0, 1]}]})",
                 "envs[0].logits: expected 3 numbers (one per arm), got 2");
  ExpectRejected(R"({"envs": [{"name": "bandit", "means": [0, 1, 2], "stddev": [1, 1]}]})",
                 "envs[0].stddev: expected 3 numbers (one per arm), got 2");
}
TEST_F(Cli, WrongType) {
  ExpectRejected(R"({"envs": [{"name": "bandit", "means": "high"}]})",
                 "envs[0].means: expected an array of numbers, got a string");
}
TEST_F(Cli, UnwritableOut) {
  const Outcome o = Run("sweep " + Write("good.json", kGood) + " --out " +
                        (dir_ / "no/such/dir/r.json").string());
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find("cannot write here"), std::string::npos) << o.err;
}
TEST_F(Cli, OptimalPastTheOracleLimitIsAConfigError) {
  // 1000 states at horizon 1000: horizon * branches * (actions + 3) * parameters = 4e10 is past
  // the second-moment program's work limit, so b* cannot be computed; this used to pass
  // validation and fail mid-sweep.
  ExpectRejected(R"({"replicates": 2, "batch_sizes": [1],
    "envs": [{"name": "chain", "states": 1000, "horizon": 1000, "baselines": ["none", "optimal"]}]})",
                 "envs[0].baselines[1]: \"optimal\" needs the oracle's b*");
  ExpectRejected(R"({"replicates": 2, "batch_sizes": [1], "baselines": ["value", "optimal"],
    "envs": [{"name": "chain", "states": 1000, "horizon": 1000}]})",
                 "baselines[1]: \"optimal\" needs the oracle's b*");
}
TEST_F(Cli, ChainPastItsTableLimitIsAConfigError) {
  // 1000 x 100000 would have the oracle allocate 3.2 GB while the config is parsed.
  ExpectRejected(R"({"envs": [{"name": "chain", "states": 1000, "horizon": 100000}]})",
                 "envs[0].horizon: states * horizon = 1000 * 100000 is past the chain's limit");
}
TEST_F(Cli, EverySkippedCellIsAConfigErrorBeforeAnythingIsWritten) {
  const char* config = R"({"replicates": 2, "batch_sizes": [1], "baselines": ["loo", "time"],
    "envs": [{"name": "bandit", "means": [0, 1]}]})";
  ExpectRejected(config, "batch_sizes: every cell would be skipped");
  const std::string report = (dir_ / "new.json").string();
  const Outcome o = Run("sweep " + Write("skip.json", config) + " --out " + report);
  EXPECT_EQ(o.status, 2) << o.err;
  EXPECT_FALSE(fs::exists(report));
}
TEST_F(Cli, ReportRecordsTheSeedActuallyUsed) {
  const std::string config = Write("good.json", kGood);
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  ASSERT_EQ(Run("sweep " + config + " --out " + a).status, 0);
  ASSERT_EQ(Run("sweep " + config + " --seed 11 --out " + b).status, 0);
  const nlohmann::json ma = nlohmann::json::parse(Read(a))["meta"];
  const nlohmann::json mb = nlohmann::json::parse(Read(b))["meta"];
  EXPECT_EQ(ma["seed"], 3);
  EXPECT_EQ(ma["config"]["seed"], 3);
  EXPECT_EQ(mb["seed"], 11);
  EXPECT_EQ(mb["config"]["seed"], 11) << "meta.config is the config that ran";
}
TEST_F(Cli, BadFlags) {
  EXPECT_EQ(Run("sweep --threads 0").status, 2);
  EXPECT_EQ(Run("frobnicate").status, 2);
  EXPECT_EQ(Run("sweep " + (dir_ / "missing.json").string()).status, 2);
}
TEST_F(Cli, HelpOnEveryCommand) {
  for (const char* args : {"--help", "sweep --help", "table --help"}) {
    const Outcome o = Run(args);
    EXPECT_EQ(o.status, 0) << args;
    EXPECT_NE(o.out.find("Usage"), std::string::npos) << args;
  }
}

nlohmann::json WithoutTimings(nlohmann::json report) {
  for (auto& c : report["cells"]) c.erase("throughput");
  return report["cells"];
}

TEST_F(Cli, MetricsAreBitIdenticalForOneAndTwoThreads) {
  const std::string config = Write("good.json", kGood);
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  ASSERT_EQ(Run("sweep " + config + " --threads 1 --out " + a).status, 0);
  ASSERT_EQ(Run("sweep " + config + " --threads 2 --out " + b).status, 0);
  const nlohmann::json ra = nlohmann::json::parse(Read(a)), rb = nlohmann::json::parse(Read(b));
  EXPECT_EQ(ra["meta"]["threads"], 1);
  EXPECT_EQ(rb["meta"]["threads"], 2);
  EXPECT_EQ(WithoutTimings(ra).dump(), WithoutTimings(rb).dump());
  EXPECT_EQ(ra["cells"].size(), 28u);   // 2 N x 2 offsets x 4 baselines x 2, less loo at N = 1
  EXPECT_EQ(ra["skipped"].size(), 4u);  // loo at N = 1: 2 offsets x 2 return weightings
}

TEST_F(Cli, SeedFlagChangesTheNumbers) {
  const std::string config = Write("good.json", kGood);
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string();
  ASSERT_EQ(Run("sweep " + config + " --out " + a).status, 0);
  ASSERT_EQ(Run("sweep " + config + " --seed 4 --out " + b).status, 0);
  EXPECT_NE(WithoutTimings(nlohmann::json::parse(Read(a))).dump(),
            WithoutTimings(nlohmann::json::parse(Read(b))).dump());
}

TEST_F(Cli, ReportHasTheSchemaAndTheTableReadsIt) {
  const std::string report = (dir_ / "r.json").string();
  const Outcome sweep = Run("sweep " + Write("good.json", kGood) + " --out " + report);
  ASSERT_EQ(sweep.status, 0) << sweep.err;
  EXPECT_NE(sweep.out.find("| N |"), std::string::npos);  // the table on stdout
  const nlohmann::json r = nlohmann::json::parse(Read(report));
  EXPECT_EQ(r["schema"], "pgvar-report/2");
  for (const char* key : {"version", "git_commit", "compiler", "flags", "cpu", "threads",
                          "start_time", "seconds", "config", "bias_test"})
    EXPECT_TRUE(r["meta"].contains(key)) << key;
  const nlohmann::json& c = r["cells"][0];
  for (const char* ptr : {"/env",
                          "/label",
                          "/env_params",
                          "/batch_size",
                          "/reward_offset",
                          "/baseline",
                          "/reward_to_go",
                          "/replicates",
                          "/truth/source",
                          "/truth/objective",
                          "/truth/gradient",
                          "/mean_gradient",
                          "/bias/vector",
                          "/bias/norm",
                          "/bias/max_z",
                          "/bias/test/p_value",
                          "/bias/test/method",
                          "/bias/test/df",
                          "/bias/significant",
                          "/bias/detectable",
                          "/variance/degenerate",
                          "/variance/total",
                          "/variance/ci95",
                          "/variance/per_component",
                          "/variance/exact_total",
                          "/relative_variance",
                          "/cosine/mean",
                          "/cosine/wrong_direction_fraction",
                          "/mse",
                          "/throughput/seconds",
                          "/throughput/episodes_per_second",
                          "/throughput/steps_per_second"})
    EXPECT_TRUE(c.contains(nlohmann::json::json_pointer(ptr))) << ptr;

  for (const char* fmt : {"md", "csv", "json"}) {
    const Outcome t = Run("table " + report + " --format " + fmt + " --metric relative_variance");
    EXPECT_EQ(t.status, 0) << fmt << t.err;
    EXPECT_FALSE(t.out.empty());
  }
  // The paired comparison with the no-baseline variant: its value and interval as the report has
  // them.
  const Outcome ratio = Run("table " + report + " --metric variance_ratio --format csv");
  EXPECT_EQ(ratio.status, 0) << ratio.err;
  EXPECT_NE(ratio.out.find("variance_ratio,ci95_lo,ci95_hi"), std::string::npos) << ratio.out;
  bool found = false;
  for (const nlohmann::json& cell : r["cells"])
    if (cell["variance"].contains("vs_reference") && cell["variance"]["vs_reference"].is_object()) {
      const nlohmann::json& p = cell["variance"]["vs_reference"];
      // Ordered around the ratio (a point, [0, 0], for an estimator that is identically zero).
      EXPECT_LE(p["ratio_ci95"][0].get<double>(), p["ratio"].get<double>());
      EXPECT_GE(p["ratio_ci95"][1].get<double>(), p["ratio"].get<double>());
      EXPECT_NE(ratio.out.find(fmt::format("{:.17g},{:.17g},{:.17g}", p["ratio"].get<double>(),
                                           p["ratio_ci95"][0].get<double>(),
                                           p["ratio_ci95"][1].get<double>())),
                std::string::npos);
      found = true;
    }
  EXPECT_TRUE(found);
  const Outcome md = Run("table " + report + " --metric variance_ratio");
  EXPECT_NE(md.out.find("variance_ratio: tr Cov of the cell over tr Cov of the same estimator"),
            std::string::npos);
  const Outcome against = Run("table " + report + " --metric variance_ratio --against loo");
  EXPECT_EQ(against.status, 2);
  EXPECT_NE(against.err.find("--against: \"loo\": a report holds"), std::string::npos)
      << against.err;
  const Outcome bad = Run("table " + report + " --metric speed");
  EXPECT_EQ(bad.status, 2);
  EXPECT_NE(bad.err.find("--metric: unknown metric \"speed\""), std::string::npos) << bad.err;
  const Outcome notreport = Run("table " + Write("x.json", "{\"a\": 1}"));
  EXPECT_EQ(notreport.status, 2);
  EXPECT_NE(notreport.err.find("not a pgvar report"), std::string::npos) << notreport.err;
  // A report from before the calibrated verdicts, and one from a newer pgvar.
  const Outcome old =
      Run("table " + Write("old.json", R"({"schema": "pgvar-report/1", "cells": []})"));
  EXPECT_EQ(old.status, 2);
  EXPECT_NE(old.err.find("schema: pgvar-report/1 predates the calibrated bias verdicts"),
            std::string::npos)
      << old.err;
  const Outcome newer =
      Run("table " + Write("new.json", R"({"schema": "pgvar-report/3", "cells": []})"));
  EXPECT_EQ(newer.status, 2);
  EXPECT_NE(newer.err.find("a newer pgvar wrote it?"), std::string::npos) << newer.err;
}

}  // namespace

namespace {

// Reports are read as strictly as configs, in meaning too: what the schema's types allow but no
// sweep writes is refused at its JSON path, by table and by diff, exit 2.
TEST_F(Cli, ReportsOutOfRangeOrOfTheWrongShapeAreRefused) {
  const std::string report = (dir_ / "r.json").string();
  ASSERT_EQ(Run("sweep " + Write("good.json", kGood) + " --quiet --out " + report).status, 0);
  const nlohmann::json good = nlohmann::json::parse(Read(report));
  ASSERT_EQ(Run("table " + report).status, 0);
  struct Case {
    const char* pointer;
    nlohmann::json value;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"/cells/1/batch_size", -4, "cells[1].batch_size: expected a batch size >= 1, got -4"},
      {"/cells/0/replicates", 1,
       "cells[0].replicates: expected a replicate count (a variance needs two) >= 2, got 1"},
      {"/cells/2/mean_gradient",
       {0.1, 0.2},
       "cells[2].mean_gradient: has 2 components, but the cell's truth.gradient has 3"},
      {"/cells/0/variance/total", -1.0,
       "cells[0].variance.total: expected a total variance >= 0, got -1.0"},
      {"/cells/0/variance/stderr", -0.5,
       "cells[0].variance.stderr: expected a standard error >= 0"},
      {"/cells/0/variance/ci95",
       {2.0, 1.0},
       "cells[0].variance.ci95: expected lo <= hi, got [2.0,1.0]"},
      {"/cells/0/bias/test/p_value", 1.5,
       "cells[0].bias.test.p_value: expected a p-value in [0, 1], got 1.5"},
      {"/cells/0/cosine/wrong_direction_fraction", -0.1, "expected a fraction in [0, 1], got -0.1"},
      {"/cells/0/bias/stderr/1", -2.0,
       "cells[0].bias.stderr: expected every standard error >= 0, got -2.0 at [1]"},
      {"/skipped/0/reason", "", "skipped[0].reason: expected why the cell was skipped"},
      {"/skipped/0/batch_size", 0, "skipped[0].batch_size: expected a batch size >= 1, got 0"},
  };
  ASSERT_FALSE(good["skipped"].empty());
  for (const Case& c : cases) {
    nlohmann::json bad = good;
    bad[nlohmann::json::json_pointer(c.pointer)] = c.value;
    const std::string path = Write("bad.json", bad.dump());
    for (const std::string& command :
         {"table " + path, "diff " + report + " " + path, "diff " + path + " " + report}) {
      const Outcome o = Run(command);
      EXPECT_EQ(o.status, 2) << command << ": " << c.pointer;
      EXPECT_NE(o.err.find(c.message), std::string::npos) << c.pointer << ": stderr was: " << o.err;
      EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << "one message: " << o.err;
      EXPECT_TRUE(o.out.empty()) << command;
    }
  }
  // What sweeps do write is read: a cosine that rounds past 1, offsets that differ past 6 digits.
  nlohmann::json rounded = good;
  rounded["cells"][0]["cosine"]["mean"] = 1.0000000000000002;
  EXPECT_EQ(Run("table " + Write("rounded.json", rounded.dump())).status, 0);
  const std::string close = (dir_ / "close.json").string();
  ASSERT_EQ(
      Run("sweep " +
          Write("close.cfg",
                R"({"replicates": 32, "batch_sizes": [2], "reward_offsets": [1000000, 1000001],
    "envs": [{"name": "bandit", "means": [0, 1]}]})") +
          " --quiet --out " + close)
          .status,
      0);
  EXPECT_EQ(Run("table " + close).status, 0);
  // The same cell twice.
  nlohmann::json twice = good;
  twice["cells"].push_back(good["cells"][0]);
  const Outcome o = Run("table " + Write("twice.json", twice.dump()));
  EXPECT_EQ(o.status, 2);
  EXPECT_NE(o.err.find(fmt::format("cells[{}]: is the cell", good["cells"].size())),
            std::string::npos)
      << o.err;
  EXPECT_NE(o.err.find("again (also cells[0])"), std::string::npos) << o.err;
}

// "Best" is never decided by the last bits: on a bandit at the uniform policy the optimal and the
// value baselines are the same estimator (every arm's score has the same norm, so b* = J), and
// the table marks them tied, in no bold, whichever rounds lower.
TEST_F(Cli, TiesAreMarkedNotBolded) {
  const std::string report = (dir_ / "r.json").string();
  ASSERT_EQ(
      Run("sweep " + Write("tie.json", R"({"seed": 5, "replicates": 400, "batch_sizes": [4, 16],
    "reward_offsets": [0, 50], "baselines": ["none", "optimal", "value"],
    "envs": [{"name": "bandit", "label": "b", "means": [0, 0.5, 1, 1.5]}]})") +
          " --quiet --out " + report)
          .status,
      0);
  for (const char* offset : {"0", "50"}) {
    const Outcome t = Run(std::string("table ") + report + " --offset " + offset);
    ASSERT_EQ(t.status, 0) << t.err;
    for (const char* n : {"| 4 |", "| 16 |"}) {
      const size_t at = t.out.find(n);
      ASSERT_NE(at, std::string::npos) << t.out;
      const std::string row = t.out.substr(at, t.out.find('\n', at) - at);
      EXPECT_EQ(row.find("**"), std::string::npos) << row;
      EXPECT_EQ(std::count(row.begin(), row.end(), '|') - 1, 4) << row;
      int marks = 0;
      for (size_t k = row.find("≈"); k != std::string::npos; k = row.find("≈", k + 1)) ++marks;
      EXPECT_EQ(marks, 2) << row;
    }
  }
}

// A config may say why: // and /* */ comments are skipped.
TEST_F(Cli, ConfigsMayHaveComments) {
  const std::string config =
      Write("commented.json", R"({"seed": 3,  // the README's example has these
    /* a block
       comment */ "replicates": 32, "batch_sizes": [2],
    "envs": [{"name": "bandit", "means": [0, 1]}]})");
  const Outcome o = Run("sweep " + config + " --quiet --out " + (dir_ / "r.json").string());
  EXPECT_EQ(o.status, 0) << o.err;
}

TEST_F(Cli, VersionIsOneLineWithTheBuildFacts) {
  const Outcome o = Run("--version");
  EXPECT_EQ(o.status, 0) << o.err;
  EXPECT_EQ(std::count(o.out.begin(), o.out.end(), '\n'), 1) << o.out;
  for (const char* part :
       {"pgvar 0.", "commit ", "flags \"", "-ffp-contract=off", "streams philox4x32-10"})
    EXPECT_NE(o.out.find(part), std::string::npos) << part << " in " << o.out;
}

TEST_F(Cli, DiffFlagsSignificantChangesOnly) {
  const char* base =
      R"({"seed": 3, "replicates": 2000, "batch_sizes": [4, 16], "baselines": ["none", "loo"],
    "envs": [{"name": "bandit", "label": "b", "means": [0, 0.5, MEAN]}]})";
  auto config = [&](const std::string& mean, const std::string& name) {
    std::string text = base;
    text.replace(text.find("MEAN"), 4, mean);
    return Write(name, text);
  };
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string(),
                    c = (dir_ / "c.json").string();
  ASSERT_EQ(Run("sweep " + config("1", "a.cfg") + " --out " + a).status, 0);
  ASSERT_EQ(Run("sweep " + config("1", "a.cfg") + " --seed 99 --out " + b).status, 0);
  ASSERT_EQ(Run("sweep " + config("4", "c.cfg") + " --out " + c).status, 0);
  // Same estimator, other random numbers: nothing significant.
  const Outcome same = Run("diff " + a + " " + b + " --fail-on-change");
  EXPECT_EQ(same.status, 0) << same.out;
  EXPECT_NE(same.out.find("4 cells matched, 0 changed significantly"), std::string::npos)
      << same.out;
  // A different bandit: the no-baseline variance changes by far more than the noise.
  const Outcome changed = Run("diff " + a + " " + c + " --fail-on-change");
  EXPECT_EQ(changed.status, 1) << changed.out;
  EXPECT_NE(changed.out.find("**changed**"), std::string::npos);
  EXPECT_EQ(Run("diff " + a + " " + c).status, 0);  // without the flag it only reports
  EXPECT_EQ(Run("diff " + a + " " + Write("x.json", "{}")).status, 2);
  // The cells of one report only are named, and the columns explained.
  const std::string d = (dir_ / "d.json").string();
  ASSERT_EQ(
      Run("sweep " + Write("d.cfg", R"({"seed": 3, "replicates": 2000, "batch_sizes": [4, 16, 32],
    "baselines": ["none", "loo"], "envs": [{"name": "bandit", "label": "b", "means": [0, 0.5, 1]}]})") +
          " --quiet --out " + d)
          .status,
      0);
  const Outcome extra = Run("diff " + a + " " + d);
  EXPECT_EQ(extra.status, 0) << extra.err;
  EXPECT_NE(extra.out.find("0 only in A, 2 only in B."), std::string::npos) << extra.out;
  EXPECT_NE(extra.out.find("Only in B: b N=32 offset=0 loo; b N=32 offset=0 none."),
            std::string::npos)
      << extra.out;
  EXPECT_NE(extra.out.find("Columns: variance A and B"), std::string::npos);
}

// Flags that do what they say: a filter that matches nothing lists what there is; a flag that does
// not apply to a train report is an error; --quiet prints nothing but errors and warnings.
TEST_F(Cli, FlagsThatDoNotApplyOrMatchAreErrors) {
  const std::string report = (dir_ / "r.json").string();
  const Outcome quiet = Run("sweep " + Write("good.json", kGood) + " --quiet --out " + report);
  EXPECT_EQ(quiet.status, 0) << quiet.err;
  EXPECT_TRUE(quiet.out.empty()) << quiet.out;
  EXPECT_TRUE(quiet.err.empty()) << quiet.err;
  const Outcome loud = Run("sweep " + Write("good.json", kGood) + " --out " + report);
  EXPECT_NE(loud.out.find("| N |"), std::string::npos);
  EXPECT_NE(loud.err.find("wrote "), std::string::npos);
  const Outcome none = Run("table " + report + " --env bandit10");
  EXPECT_EQ(none.status, 2);
  EXPECT_NE(
      none.err.find(
          "--env: no cells match --env bandit10 (the report has labels bandit; offsets 0, 10)"),
      std::string::npos)
      << none.err;
  const Outcome offset = Run("table " + report + " --offset 5");
  EXPECT_NE(
      offset.err.find(
          "--offset: no cells match --offset 5 (the report has labels bandit; offsets 0, 10)"),
      std::string::npos)
      << offset.err;
  const std::string train = Write("train.json", R"({"schema": "pgvar-train/1", "runs": []})");
  const Outcome metric = Run("table " + train + " --metric mse");
  EXPECT_EQ(metric.status, 2);
  EXPECT_NE(metric.err.find("--metric: " + train + " is a train report"), std::string::npos)
      << metric.err;
  const Outcome diff = Run("diff " + train + " " + report);
  EXPECT_EQ(diff.status, 2);
  EXPECT_NE(diff.err.find("is a train report (pgvar-train/1): pgvar diff compares sweep reports"),
            std::string::npos)
      << diff.err;
}

}  // namespace
