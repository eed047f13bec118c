// The chain through the sweep machinery: Monte Carlo estimates of every baseline against the
// exact oracle. Fixed seeds; every tolerance is 4 standard errors measured in the same run.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <iostream>
#include <nlohmann/json.hpp>

#include "config/json_check.h"
#include "envs/chain/chain_oracle.h"
#include "model/env_model.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

constexpr double kZ = 4.0;

std::unique_ptr<EnvModel> DefaultChain() { return MakeEnv({{"name", "chain"}}, "env"); }

TEST(ChainSweep, MonteCarloMatchesTheOracle) {
  const auto env =
      MakeEnv({{"name", "chain"},
               {"horizon", 10},
               {"logits", {{0.3, -0.2}, {0, 0.5}, {-0.4, 0.1}, {0.2, 0.2}, {0, -0.6}}}},
              "env");
  std::vector<Variant> variants;
  for (double c : {0.0, 10.0})
    for (BaselineKind k : {BaselineKind::kNone, BaselineKind::kValue, BaselineKind::kOptimal})
      for (bool rtg : {false, true}) variants.push_back({{k}, rtg, c});
  for (int n : {1, 8}) {
    const auto cells = MeasureGroup(*env, n, 20000, 21, 2, variants);
    for (const CellMeasurement& m : cells) {
      SCOPED_TRACE(fmt::format("N={} {}{} c={}", n, BaselineLabel(m.variant.baseline),
                               m.variant.reward_to_go ? "+rtg" : "", m.variant.offset));
      EXPECT_LT(m.MaxZ().value(), kZ);
      ASSERT_TRUE(m.exact_total && m.ci95);
      EXPECT_LT(std::abs(m.stats.TotalVariance() - *m.exact_total), kZ * m.ci95->se)
          << m.stats.TotalVariance() << " vs exact " << *m.exact_total;
    }
  }
}

TEST(ChainSweep, RewardToGoHasLowerVarianceAtEveryBatchSize) {
  const auto env = DefaultChain();
  for (int n : {1, 2, 4, 8, 16, 32, 64}) {
    const auto cells =
        MeasureGroup(*env, n, 4000, 5, 2,
                     {{{BaselineKind::kNone}, false, 0.0}, {{BaselineKind::kNone}, true, 0.0}});
    const double full = cells[0].stats.TotalVariance(), rtg = cells[1].stats.TotalVariance();
    std::cout << "N=" << n << " rtg/full total variance " << rtg / full << " (exact "
              << *cells[1].exact_total / *cells[0].exact_total << ")\n";
    RecordProperty("rtg_over_full_N" + std::to_string(n), std::to_string(rtg / full));
    EXPECT_GT(full - rtg, kZ * std::hypot(cells[0].ci95->se, cells[1].ci95->se));
  }
}

TEST(ChainSweep, UnbiasedBaselinesShowNoBiasAndTheSameBatchFitDoes) {
  const auto env = DefaultChain();
  std::vector<Variant> variants;
  for (BaselineKind k : {BaselineKind::kLoo, BaselineKind::kTime, BaselineKind::kValue,
                         BaselineKind::kFittedValue, BaselineKind::kFittedValueSameBatch})
    for (bool rtg : {false, true}) variants.push_back({{k}, rtg, 0.0});
  for (int n : {2, 4}) {
    const auto cells = MeasureGroup(*env, n, 10000, 8, 2, variants);
    for (const CellMeasurement& m : cells) {
      const std::string name = fmt::format("N={} {}{}", n, BaselineLabel(m.variant.baseline),
                                           m.variant.reward_to_go ? "+rtg" : "");
      std::cout << name << " max_z " << m.MaxZ().value() << "\n";
      if (m.variant.baseline.kind == BaselineKind::kFittedValueSameBatch)
        EXPECT_GT(m.MaxZ().value(), kZ) << name << ": its bias should be detectable";
      else
        EXPECT_LT(m.MaxZ().value(), kZ) << name;
    }
  }
}

TEST(ChainSweep, OffsetTrapWithoutBaselineButNotWithValueOrTime) {
  const auto env = DefaultChain();
  std::vector<Variant> variants;
  for (BaselineKind k : {BaselineKind::kNone, BaselineKind::kValue, BaselineKind::kTime})
    for (double c : {0.0, 10.0, 100.0}) variants.push_back({{k}, true, c});
  const auto cells = MeasureGroup(*env, 8, 8000, 4, 2, variants);
  auto total = [&](int i) { return cells[i].stats.TotalVariance(); };
  auto se = [&](int i) { return cells[i].ci95->se; };
  EXPECT_GT(total(1) - total(0), kZ * std::hypot(se(0), se(1)));
  EXPECT_GT(total(2) - total(1), kZ * std::hypot(se(1), se(2)));
  for (int base : {3, 6})
    for (int i : {base + 1, base + 2})
      EXPECT_LT(std::abs(total(i) - total(base)), kZ * std::hypot(se(i), se(base)))
          << BaselineLabel(cells[i].variant.baseline) << " c=" << cells[i].variant.offset;
}

TEST(ChainSweep, ConfigErrorsNameThePath) {
  EXPECT_THROW(MakeEnv({{"name", "chain"}, {"slip", 1.5}}, "envs[0]"), std::exception);
  try {
    MakeEnv({{"name", "chain"}, {"states", 3}, {"logits", {{0, 0}, {0, 0}}}}, "envs[0]");
    FAIL();
  } catch (const std::exception& e) {
    EXPECT_STREQ(e.what(), "envs[0].logits: expected 3 rows, got 2");
  }
}

// The oracle's tables grow with states * horizon: the limit is checked before anything is
// allocated, at config time with the path.
TEST(ChainSweep, TablesPastTheLimitAreRejectedBeforeAllocating) {
  try {
    MakeEnv({{"name", "chain"}, {"states", 1000}, {"horizon", 100000}}, "envs[0]");
    FAIL() << "accepted a chain whose oracle needs 3.2 GB";
  } catch (const ConfigError& e) {
    EXPECT_EQ(std::string(e.what()).rfind("envs[0].horizon: states * horizon = 1000 * 100000", 0),
              0u)
        << e.what();
  }
  EXPECT_THROW(MakeEnv({{"name", "chain"}, {"states", 1000}, {"horizon", 1001}}, "envs[0]"),
               ConfigError);
  EXPECT_NO_THROW(MakeEnv({{"name", "chain"}, {"states", 1000}, {"horizon", 1000}}, "envs[0]"));
  EXPECT_THROW(ChainOracle(ChainDef{.states = 1000, .horizon = 1001}), std::length_error);
}

// Past the second-moment limits b* cannot be computed; the oracle says so, for the config to ask.
TEST(ChainSweep, OracleSaysWhetherItCanComputeTheOptimalBaseline) {
  EXPECT_TRUE(ChainOracle(ChainDef{}).HasOptimalBaseline());
  const ChainOracle big(ChainDef{.states = 1000, .horizon = 1000});
  const Result<void> b = big.HasOptimalBaseline();
  ASSERT_FALSE(b);
  EXPECT_NE(b.error().find("exceeds the exact second-moment limits"), std::string::npos)
      << b.error();
  EXPECT_THROW(big.OptimalBaseline(false, 0.0), std::length_error);
}

}  // namespace
}  // namespace pgvar
