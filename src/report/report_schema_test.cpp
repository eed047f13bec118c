// The report schema: what the writer writes keeps to it, and a reader refuses what does not,
// with the JSON path named.
#include "report/report_schema.h"

#include <gtest/gtest.h>

#include <fstream>
#include <sstream>
#include <string>

#include "config/config.h"
#include "config/json_check.h"
#include "sweep/sweep.h"
#include "testing/binary_test_fixture.h"

namespace pgvar {
namespace {

nlohmann::json CommittedStudy() {
  std::ifstream in(std::string(PGVAR_SOURCE_DIR) + "/results/sweep-default.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

std::string ErrorOf(const nlohmann::json& report) {
  try {
    ValidateReport(report);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(ReportSchema, TheCommittedStudyAndAFreshSweepKeepToIt) {
  EXPECT_EQ(ErrorOf(CommittedStudy()), "");
  SweepConfig config = ParseConfig(ParseJsonText(R"({"replicates": 50, "batch_sizes": [1, 2],
    "baselines": ["none", "loo", "batch_mean", "optimal"], "sample_estimates": 3,
    "envs": [{"name": "bandit", "means": [0, 1]}, {"name": "chain", "states": 3, "horizon": 5}]})",
                                                 "test"));
  SweepOptions o;
  EXPECT_EQ(ErrorOf(RunSweep(config, o)), "");
}

TEST(ReportSchema, NamesThePathOfTheFirstViolation) {
  nlohmann::json r = CommittedStudy();
  r["cells"][3]["variance"]["total"] = "12";
  EXPECT_EQ(ErrorOf(r), "cells[3].variance.total: expected a number, got a string");
  r = CommittedStudy();
  r["cells"][0]["label"] = 1;
  EXPECT_EQ(ErrorOf(r), "cells[0].label: expected a string, got a number");
  r = CommittedStudy();
  r["cells"][7]["bias"].erase("significant");
  EXPECT_EQ(ErrorOf(r), "cells[7].bias.significant: missing");
  r = CommittedStudy();
  r["cells"][2]["bias"]["max_z"] = true;
  EXPECT_EQ(ErrorOf(r), "cells[2].bias.max_z: expected a number or null, got a boolean");
  r = CommittedStudy();
  r["cells"][1]["truth"]["source"] = "guess";
  EXPECT_EQ(ErrorOf(r),
            "cells[1].truth.source: expected one of [\"exact\",\"reference\"], got \"guess\"");
  EXPECT_EQ(ErrorOf(nlohmann::json::array()), "(the report): expected an object, got an array");
  // Fields the schema does not name are allowed: a newer writer may add some.
  r = CommittedStudy();
  r["cells"][0]["something_new"] = {1, 2};
  EXPECT_EQ(ErrorOf(r), "");
}

class ReportReaders : public BinaryTest {};

TEST_F(ReportReaders, TableDiffAndTheScriptsRefuseABadReportWithItsPath) {
  nlohmann::json r = CommittedStudy();
  r["cells"][3]["variance"]["total"] = "12";
  const std::string bad = Write("bad.json", r.dump());
  const std::string good = std::string(PGVAR_SOURCE_DIR) + "/results/sweep-default.json";
  const std::string want = "cells[3].variance.total: expected a number, got a string";
  for (const std::string& cmd :
       {"table " + bad, "diff " + good + " " + bad, "diff " + bad + " " + good}) {
    const Outcome o = Run(cmd);
    EXPECT_EQ(o.status, 2) << cmd;
    EXPECT_NE(o.err.find(want), std::string::npos) << cmd << ": " << o.err;
    EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << o.err;
  }
  // The scripts read the same schema file.
  // Debian's python3, which has the scripts' packages (scripts/setup.sh), whatever is on PATH.
  const std::string findings = "/usr/bin/python3 " + std::string(PGVAR_SOURCE_DIR) +
                               "/scripts/findings.py " + bad + " > /dev/null 2> " +
                               (dir_ / "err.txt").string();
  EXPECT_EQ(WEXITSTATUS(std::system(findings.c_str())), 2);
  EXPECT_NE(Read((dir_ / "err.txt").string()).find(want), std::string::npos);
}

}  // namespace
}  // namespace pgvar
