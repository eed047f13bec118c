// The paired comparison of two variants of one cell group (stats.h ComparePaired, each cell's
// variance.vs_reference): its formulas on hand-made blocks, and the coverage of its 95% interval
// for the ratio of total variances against the oracle's exact ratio, over 200 independent sweeps,
// beside the width of what two unpaired intervals would say. Tolerances are 4 binomial standard
// errors.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>
#include <vector>

#include "config/config.h"
#include "stats/stats.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

TEST(ComparePaired, RatioAndDifferenceOfBlocksThatMoveTogether) {
  // Every block of A is twice B's: the ratio is 2 with no spread at all, the pairing exact.
  const std::vector<double> b = {1.0, 2.0, 3.0, 2.5}, a = {2.0, 4.0, 6.0, 5.0};
  const std::vector<double> mb = {1.5, 2.5, 3.5, 3.0}, ma = {1.0, 2.0, 3.0, 2.5};
  const auto p = ComparePaired(4.25, a, 2.125, b, 2.125, ma, 2.625, mb);
  ASSERT_TRUE(p.has_value());
  EXPECT_DOUBLE_EQ(p->ratio, 2.0);
  EXPECT_NEAR(p->ratio_ci.se, 0.0, 1e-15);
  EXPECT_NEAR(p->ratio_ci.lo, 2.0, 1e-12);
  EXPECT_NEAR(p->ratio_ci.hi, 2.0, 1e-12);
  EXPECT_DOUBLE_EQ(p->difference, -0.5);  // every block's MSE difference is -0.5
  EXPECT_NEAR(p->difference_ci.se, 0.0, 1e-15);
  // Blocks that do not move together: se(log ratio) = sd(d) / sqrt(B), d_k = a_k/mean(a) -
  // b_k/mean(b).
  const std::vector<double> a2 = {2.0, 1.0, 3.0, 2.0};
  const auto q = ComparePaired(2.0, a2, 2.125, b, 0, ma, 0, ma);
  ASSERT_TRUE(q.has_value());
  std::vector<double> d(4);
  double m = 0;
  for (int k = 0; k < 4; ++k) m += (d[k] = a2[k] / 2.0 - b[k] / 2.125) / 4;
  double ss = 0;
  for (double x : d) ss += (x - m) * (x - m);
  EXPECT_NEAR(q->ratio_ci.se, std::sqrt(ss / 3 / 4), 1e-15);
  EXPECT_NEAR(q->ratio_ci.lo, (2.0 / 2.125) * std::exp(-StudentT975(3) * q->ratio_ci.se), 1e-14);
  // No variance in the reference, or one block: no comparison.
  EXPECT_FALSE(ComparePaired(1, a, 0, {0, 0, 0, 0}, 0, ma, 0, mb).has_value());
  EXPECT_FALSE(ComparePaired(1, {1.0}, 1, {1.0}, 0, {0.0}, 0, {0.0}).has_value());
}

constexpr int kRuns = 200;
constexpr double kZ = 4.0;

double BinomialSe(double p, int n) { return std::sqrt(p * (1 - p) / n); }

using CellKey = std::tuple<std::string, int, double, std::string, bool>;  // label N c baseline rtg

std::string Name(const CellKey& k) {
  const auto& [label, n, c, baseline, rtg] = k;
  return fmt::format("{} N={} offset {:g} {}{}", label, n, c, baseline, rtg ? "+rtg" : "");
}

// The exact ratio is known where both cells have an exact total: the constant, optimal and value
// baselines against none, on a Bernoulli bandit and on a chain with other rewards than the
// default's (offsets 0 and 50, R = 400: 32 blocks of 12 replicates).
TEST(PairedComparisonAudit, RatioIntervalCoversTheExactRatio) {
  const char* config = R"({"replicates": 400, "batch_sizes": [2, 16], "reward_offsets": [0, 50],
    "baselines": ["none", "optimal", "value", {"name": "constant", "value": 3}], "reward_to_go": [false, true],
    "envs": [{"name": "bandit", "label": "bern5", "rewards": "bernoulli", "means": [0.1, 0.3, 0.5, 0.2, 0.9],
              "reward_to_go": [false]},
             {"name": "chain", "label": "chain4", "states": 4, "horizon": 8, "slip": 0.3, "large": 6,
              "small": 1}]})";
  std::map<CellKey, int> covered, seen;
  std::map<CellKey, double> paired_width, unpaired_width;
  for (int s = 0; s < kRuns; ++s) {
    SweepConfig parsed = ParseConfig(ParseJsonText(config, "audit"));
    parsed.seed = 7000 + s;
    SweepOptions options;
    options.threads = 2;
    const nlohmann::json report = RunSweep(parsed, options);
    std::map<std::tuple<std::string, int, double, bool>, const nlohmann::json*> none;
    for (const nlohmann::json& c : report["cells"])
      if (c["baseline"] == "none")
        none[{c["label"], c["batch_size"], c["reward_offset"], c["reward_to_go"]}] = &c;
    for (const nlohmann::json& c : report["cells"]) {
      if (c["baseline"] == "none") continue;
      const nlohmann::json& ref =
          *none.at({c["label"], c["batch_size"], c["reward_offset"], c["reward_to_go"]});
      const nlohmann::json& p = c["variance"]["vs_reference"];
      const CellKey key{c["label"], c["batch_size"], c["reward_offset"], c["baseline"],
                        c["reward_to_go"]};
      ASSERT_TRUE(p.is_object()) << Name(key) << ": " << c["variance"].dump();
      ASSERT_TRUE(c["variance"]["exact_total"].is_number() &&
                  ref["variance"]["exact_total"].is_number());
      const double exact =
          c["variance"]["exact_total"].get<double>() / ref["variance"]["exact_total"].get<double>();
      const double lo = p["ratio_ci95"][0], hi = p["ratio_ci95"][1];
      covered[key] += lo <= exact && exact <= hi;
      seen[key] += 1;
      paired_width[key] += (hi - lo) / exact / kRuns;
      // Unpaired: the two intervals side by side, the ratio's extremes.
      const double a_lo = c["variance"]["ci95"][0], a_hi = c["variance"]["ci95"][1];
      const double b_lo = ref["variance"]["ci95"][0], b_hi = ref["variance"]["ci95"][1];
      unpaired_width[key] += (b_lo > 0 ? a_hi / b_lo - a_lo / b_hi : INFINITY) / exact / kRuns;
    }
  }
  int all_covered = 0, all_seen = 0;
  std::printf(
      "| cell against none (R = 400) | coverage of the paired 95%% CI | its width / exact | "
      "unpaired (two CIs) width / exact |\n|---|---:|---:|---:|\n");
  for (const auto& [key, n] : seen) {
    const double coverage = covered[key] / double(n);
    all_covered += covered[key];
    all_seen += n;
    std::printf("| %s | %.3f | %.3f | %.3f |\n", Name(key).c_str(), coverage, paired_width[key],
                unpaired_width[key]);
    EXPECT_GE(coverage, 0.95 - kZ * BinomialSe(0.95, n)) << Name(key);
  }
  const double overall = all_covered / double(all_seen);
  std::printf("| all %d | %.4f | | |\n", all_seen, overall);
  RecordProperty("paired_ratio_coverage", std::to_string(overall));
  EXPECT_GE(overall, 0.95 - kZ * BinomialSe(0.95, all_seen));
  EXPECT_LE(overall, 0.95 + kZ * BinomialSe(0.95, all_seen));
}

}  // namespace
}  // namespace pgvar
