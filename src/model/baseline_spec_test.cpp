// The baseline table: one row per kind, names that parse back, and needs that reach the rollout.
#include "model/baseline_spec.h"

#include <gtest/gtest.h>

#include <set>

#include "core/group.h"

namespace pgvar {
namespace {

TEST(BaselineSpec, EveryKindHasExactlyOneRowAndANameThatParsesBack) {
  std::set<BaselineKind> kinds;
  std::set<std::string_view> names;
  for (const BaselineSpec& s : Baselines()) {
    EXPECT_TRUE(kinds.insert(s.kind).second) << s.name << ": a kind with two rows";
    EXPECT_TRUE(names.insert(s.name).second) << s.name << ": a name used twice";
    EXPECT_EQ(&SpecOf(s.kind), &s);
    EXPECT_EQ(ParseBaselineName(s.name), s.kind);
    EXPECT_NE(s.subtract, nullptr) << s.name;
    EXPECT_EQ(s.available == nullptr, s.requirement.empty())
        << s.name << ": a test needs its message";
    // A per-step baseline needs a channel the rollout fills from the stored steps.
    if (s.per_step) {
      EXPECT_NE(s.need, nullptr) << s.name;
    }
  }
  // kFittedValueSameBatch is the last enumerator: every kind up to it has its row.
  EXPECT_EQ(kinds.size(), static_cast<size_t>(BaselineKind::kFittedValueSameBatch) + 1);
}

TEST(BaselineSpec, NeedsFollowTheRows) {
  for (const BaselineSpec& s : Baselines()) {
    const BatchNeeds n =
        NeedsOf({Variant{.baseline = {s.kind}, .reward_to_go = true, .offset = 0}});
    const int set = n.norms + n.time + n.value + n.fitted + n.fitted_same_batch;
    EXPECT_EQ(set, s.need ? 1 : 0) << s.name;
    if (s.need) {
      EXPECT_TRUE(n.*s.need) << s.name;
    }
    EXPECT_EQ(n.Steps(), s.per_step) << s.name;
  }
}

}  // namespace
}  // namespace pgvar
