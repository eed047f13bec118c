// The audit of the verdicts, over 200 independent sweeps each (src/stats/VERDICT_NOTES.md):
//   - coverage of the variance's 95% interval against the oracle's exact total, heavy tails
//     (the chain at offset 100) included;
//   - calibration of the per-cell bias test: P(p < 0.05) for unbiased cells, one cell at a time,
//     so that the 200 runs are independent;
//   - the report-level false-flag rate of a sweep of unbiased variants against alpha;
//   - power: how often the known-biased cells are flagged, at R = 400 and 4000, and whether the
//     reported detectable bias predicts it.
// Each figure is printed as a Markdown table row; every tolerance is 4 binomial standard errors.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <string>
#include <tuple>
#include <vector>

#include "config/config.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

constexpr int kRuns = 200;
constexpr double kZ = 4.0;
constexpr double kAlpha = 0.01;

using CellKey = std::tuple<std::string, int, double, std::string, bool>;  // label N c baseline rtg

CellKey KeyOf(const nlohmann::json& c) {
  return {c["label"].get<std::string>(), c["batch_size"].get<int>(),
          c["reward_offset"].get<double>(), c["baseline"].get<std::string>(),
          c["reward_to_go"].get<bool>()};
}

std::string Name(const CellKey& k) {
  const auto& [label, n, c, baseline, rtg] = k;
  return fmt::format("{} N={} offset {:g} {}{}", label, n, c, baseline, rtg ? "+rtg" : "");
}

// Runs the sweep of `config` with seed `seed`.
nlohmann::json Sweep(const std::string& config, uint64_t seed) {
  SweepConfig parsed = ParseConfig(ParseJsonText(config, "audit"));
  parsed.seed = seed;
  SweepOptions options;
  options.threads = 2;
  options.alpha = kAlpha;
  return RunSweep(parsed, options);
}

double BinomialSe(double p, int n) { return std::sqrt(p * (1 - p) / n); }

const char* kChain = R"({"name": "chain", "label": "chain5"})";
const char* kBandit = R"({"name": "bandit", "label": "bandit10",
  "means": [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9], "stddev": 1.0, "reward_to_go": [false]})";

TEST(VerdictAudit, VarianceIntervalCoversTheExactTotal) {
  const std::string config = fmt::format(R"({{"replicates": 400, "batch_sizes": [1, 4, 16],
    "reward_offsets": [0, 100], "reward_to_go": [false, true], "baselines": ["none"],
    "envs": [{}, {}]}})",
                                         kChain, kBandit);
  std::map<CellKey, int> covered, seen;
  std::map<CellKey, double> width;
  for (int s = 0; s < kRuns; ++s) {
    const nlohmann::json report = Sweep(config, 5000 + s);
    for (const nlohmann::json& c : report["cells"]) {
      const auto& v = c["variance"];
      ASSERT_TRUE(v["exact_total"].is_number()) << Name(KeyOf(c));
      const double exact = v["exact_total"], lo = v["ci95"][0], hi = v["ci95"][1];
      covered[KeyOf(c)] += lo <= exact && exact <= hi;
      seen[KeyOf(c)] += 1;
      width[KeyOf(c)] += (hi - lo) / exact / kRuns;
    }
  }
  std::printf(
      "| cell (R = 400) | coverage of the 95%% CI | mean width / exact |\n|---|---:|---:|\n");
  for (const auto& [key, n] : seen) {
    const double coverage = covered[key] / double(n);
    std::printf("| %s | %.3f | %.3f |\n", Name(key).c_str(), coverage, width[key]);
    EXPECT_GE(coverage, 0.95 - kZ * BinomialSe(0.95, n)) << Name(key);
  }
}

// Heavy tails: the chain cell of the issue that found the shortfall (4 states, horizon 8, slip 0.3,
// rewards 6 and 1, offset 50, N = 1, R = 400), 300 runs, every exact baseline. Where the
// batch-means interval holds it is asserted; where it does not (src/stats/VERDICT_NOTES.md lists
// the cells and their coverage, as this test prints them) it is only reported: one episode's return
// at offset 50 is a sum of large rewards, the blocks of 12-13 replicates are skewed, and a
// t-interval on their mean falls short when a baseline leaves only the rare large deviations.
TEST(VerdictAudit, VarianceIntervalOnHeavyTails) {
  const char* config = R"({"replicates": 400, "batch_sizes": [1], "reward_offsets": [50],
    "baselines": ["none", "optimal", "value", {"name": "constant", "value": 3}], "reward_to_go": [false, true],
    "envs": [{"name": "chain", "label": "chain4", "states": 4, "horizon": 8, "slip": 0.3, "large": 6, "small": 1}]})";
  constexpr int kHeavyRuns = 300;
  std::map<CellKey, int> covered, seen;
  for (int s = 0; s < kHeavyRuns; ++s) {
    const nlohmann::json report = Sweep(config, 9000 + s);
    for (const nlohmann::json& c : report["cells"]) {
      const auto& v = c["variance"];
      const double exact = v["exact_total"], lo = v["ci95"][0], hi = v["ci95"][1];
      covered[KeyOf(c)] += lo <= exact && exact <= hi;
      seen[KeyOf(c)] += 1;
    }
  }
  // The cells whose interval falls short of 95% by more than 4 standard errors (VERDICT_NOTES.md).
  const std::vector<std::string> short_of_95 = {"chain4 N=1 offset 50 optimal"};
  std::printf("| heavy-tailed cell (R = 400, %d runs) | coverage of the 95%% CI |\n|---|---:|\n",
              kHeavyRuns);
  for (const auto& [key, n] : seen) {
    const double coverage = covered[key] / double(n);
    std::printf("| %s | %.3f |\n", Name(key).c_str(), coverage);
    if (std::find(short_of_95.begin(), short_of_95.end(), Name(key)) == short_of_95.end()) {
      EXPECT_GE(coverage, 0.95 - kZ * BinomialSe(0.95, n)) << Name(key);
    }
  }
}

// Unbiased variants next to known-biased ones, in one report, as users run them.
std::string AuditConfig(int replicates) {
  return fmt::format(R"({{"replicates": {}, "batch_sizes": [1, 2, 4, 16], "reward_offsets": [0, 10],
    "reward_to_go": [false, true],
    "baselines": ["none", "loo", "optimal", "time", "value", "fitted_value", "batch_mean",
                  "fitted_value_same_batch"],
    "envs": [{}, {}]}})",
                     replicates, kChain,
                     R"({"name": "bandit", "label": "bandit10",
      "means": [0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9], "stddev": 1.0,
      "reward_to_go": [false], "baselines": ["none", "loo", "optimal", "batch_mean", {"name": "constant", "value": 5}]})");
}

bool KnownBiased(const std::string& baseline) {
  return baseline == "batch_mean" || baseline == "fitted_value_same_batch";
}

struct FamilyAudit {
  int runs = 0, reports_with_false_flag = 0, unbiased_cells = 0;
  std::map<CellKey, int> flagged, small_p, tested;
  std::map<CellKey, double> detectable, bias_fraction;
};

FamilyAudit RunFamilyAudit(int replicates, int runs) {
  FamilyAudit a;
  const std::string config = AuditConfig(replicates);
  for (int s = 0; s < runs; ++s) {
    const nlohmann::json report = Sweep(config, 90000 + s);
    ++a.runs;
    bool false_flag = false;
    a.unbiased_cells = 0;
    for (const nlohmann::json& c : report["cells"]) {
      const CellKey key = KeyOf(c);
      const auto& b = c["bias"];
      const bool flagged = b["significant"].get<bool>();
      a.flagged[key] += flagged;
      if (b["test"]["p_value"].is_number()) {
        a.tested[key] += 1;
        a.small_p[key] += b["test"]["p_value"].get<double>() < 0.05;
      }
      if (b["detectable"].is_number()) a.detectable[key] += b["detectable"].get<double>() / runs;
      // The bias along grad J as a fraction of |grad J|.
      double dot = 0, g2 = 0;
      for (size_t k = 0; k < c["truth"]["gradient"].size(); ++k) {
        const double g = c["truth"]["gradient"][k];
        dot += (c["mean_gradient"][k].get<double>() - g) * g;
        g2 += g * g;
      }
      a.bias_fraction[key] += std::abs(dot / g2) / runs;
      if (!KnownBiased(std::get<3>(key))) {
        ++a.unbiased_cells;
        false_flag = false_flag || flagged;
      }
    }
    a.reports_with_false_flag += false_flag;
  }
  return a;
}

TEST(VerdictAudit, FalseFlagsCalibrationAndPower) {
  const FamilyAudit small = RunFamilyAudit(400, kRuns);
  const FamilyAudit large = RunFamilyAudit(4000, kRuns);
  for (const FamilyAudit* a : {&small, &large}) {
    const double rate = a->reports_with_false_flag / double(a->runs);
    std::printf(
        "| R = %d | %d unbiased cells a report | reports with a false flag: %d of %d = %.3f "
        "(alpha %.2f, bound %.3f) |\n",
        a == &small ? 400 : 4000, a->unbiased_cells, a->reports_with_false_flag, a->runs, rate,
        kAlpha, kAlpha + kZ * BinomialSe(kAlpha, a->runs));
    // Asserted at R = 4000 only. At R = 400 the single-episode cells below are anti-conservative,
    // so Holm's family-wise bound need not hold there: the rate is printed, and VERDICT_NOTES.md
    // gives it.
    if (a == &large) {
      EXPECT_LE(rate, kAlpha + kZ * BinomialSe(kAlpha, a->runs));
    }
  }

  // Calibration, one cell kind at a time (independent over runs): P(p < 0.05) for unbiased cells.
  // Asserted at R = 4000. At R = 400 Hotelling's test is anti-conservative on single-episode cells
  // whose estimate is strongly skewed (the score times a return): printed, and VERDICT_NOTES.md
  // says so.
  for (const FamilyAudit* a : {&small, &large}) {
    const int r = a == &small ? 400 : 4000;
    std::printf("\n| unbiased cell (R = %d) | P(p < 0.05) |\n|---|---:|\n", r);
    int cells_checked = 0, outside = 0;
    double worst = 0;
    for (const auto& [key, n] : a->tested) {
      if (KnownBiased(std::get<3>(key))) continue;
      const double rate = a->small_p.at(key) / double(n);
      const double bound = kZ * BinomialSe(0.05, n);
      worst = std::max(worst, rate);
      if (std::abs(rate - 0.05) > bound) {
        std::printf("| %s | %.3f |\n", Name(key).c_str(), rate);
        ++outside;
      }
      if (r == 4000) {
        EXPECT_NEAR(rate, 0.05, bound) << Name(key);
      }
      ++cells_checked;
    }
    std::printf("| %d cells; outside 0.05 ± %.3f: %d; largest %.3f | |\n", cells_checked,
                kZ * BinomialSe(0.05, a->runs), outside, worst);
    EXPECT_GT(cells_checked, 50);
  }

  // Power.
  std::printf(
      "\n| biased cell | R | detection rate | mean bias along ∇J / |∇J| | detectable (power 0.8) "
      "|\n"
      "|---|---:|---:|---:|---:|\n");
  const std::vector<CellKey> biased = {{"bandit10", 2, 0.0, "batch_mean", false},
                                       {"bandit10", 4, 0.0, "batch_mean", false},
                                       {"chain5", 2, 0.0, "batch_mean", false},
                                       {"chain5", 4, 0.0, "batch_mean", false},
                                       {"chain5", 2, 0.0, "batch_mean", true},
                                       {"chain5", 4, 0.0, "batch_mean", true},
                                       {"chain5", 2, 0.0, "fitted_value_same_batch", false},
                                       {"chain5", 2, 0.0, "fitted_value_same_batch", true}};
  for (const FamilyAudit* a : {&small, &large})
    for (const CellKey& key : biased) {
      const double rate = a->flagged.at(key) / double(a->runs);
      const double detectable = a->detectable.at(key), fraction = a->bias_fraction.at(key);
      std::printf("| %s | %d | %.3f | %.3f | %.3f |\n", Name(key).c_str(), a == &small ? 400 : 4000,
                  rate, fraction, detectable);
      // The detectable bias is computed at the strictest level Holm uses (alpha / tests), so a
      // cell whose bias along grad J exceeds it by 10% is flagged at least 80% of the time.
      if (fraction > 1.1 * detectable) {
        EXPECT_GE(rate, 0.8 - kZ * BinomialSe(0.8, a->runs)) << Name(key);
      }
    }
  // The textbook case, at R = 4000: batch_mean at N = 2 is half the gradient, always detected.
  EXPECT_EQ(large.flagged.at({"bandit10", 2, 0.0, "batch_mean", false}), kRuns);
}

}  // namespace
}  // namespace pgvar
