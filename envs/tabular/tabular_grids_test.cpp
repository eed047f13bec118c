// Checks the generated tables against an independent transcription of Gymnasium's rules
// (frozen_lake.py and cliffwalking.py, Gymnasium 1.4.0 dev / 1.3.0) and hand-written P entries.
#include "envs/tabular/tabular_grids.h"

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

namespace pgvar {
namespace {

using Branches = std::vector<TabularBranch>;

Branches Get(const TabularDef& def, int s, int a) {
  return Branches(def.branches.begin() + def.BranchBegin(s, a),
                  def.branches.begin() + def.BranchEnd(s, a));
}

// --- Independent transcription: named moves and the slippery triples spelled out. ---

struct Cell {
  int r, c;
};

Cell Left(Cell p, int, int) { return {p.r, p.c > 0 ? p.c - 1 : 0}; }
Cell Right(Cell p, int, int ncol) { return {p.r, p.c < ncol - 1 ? p.c + 1 : p.c}; }
Cell Up(Cell p, int, int) { return {p.r > 0 ? p.r - 1 : 0, p.c}; }
Cell Down(Cell p, int nrow, int) { return {p.r < nrow - 1 ? p.r + 1 : p.r, p.c}; }
using Move = Cell (*)(Cell, int, int);

// FrozenLake actions LEFT, DOWN, RIGHT, UP; slippery outcomes for each in Gymnasium's order.
const Move kLakeMove[4] = {Left, Down, Right, Up};
const int kLakeSlip[4][3] = {{3, 0, 1}, {0, 1, 2}, {1, 2, 3}, {2, 3, 0}};
// CliffWalking actions UP, RIGHT, DOWN, LEFT.
const Move kCliffMove[4] = {Up, Right, Down, Left};
const int kCliffSlip[4][3] = {{3, 0, 1}, {0, 1, 2}, {1, 2, 3}, {2, 3, 0}};

std::vector<Branches> ExpectedLake(const std::vector<std::string>& map, bool slippery, double sr,
                                   double goal, double hole, double frozen) {
  const int nrow = map.size(), ncol = map[0].size();
  std::vector<Branches> out;
  for (int s = 0; s < nrow * ncol; ++s) {
    const Cell p{s / ncol, s % ncol};
    for (int a = 0; a < 4; ++a) {
      Branches list;
      if (map[p.r][p.c] == 'H' || map[p.r][p.c] == 'G') {
        list.push_back({1.0, s, 0, true});
      } else {
        std::vector<std::pair<int, double>> outcomes;
        if (slippery) {
          for (int b : kLakeSlip[a]) outcomes.push_back({b, b == a ? sr : (1.0 - sr) / 2.0});
        } else {
          outcomes.push_back({a, 1.0});
        }
        for (auto [b, prob] : outcomes) {
          const Cell q = kLakeMove[b](p, nrow, ncol);
          const char l = map[q.r][q.c];
          const double rew = l == 'G' ? goal : l == 'H' ? hole : frozen;
          list.push_back({prob, q.r * ncol + q.c, rew, l == 'G' || l == 'H'});
        }
      }
      out.push_back(list);
    }
  }
  return out;
}

std::vector<Branches> ExpectedCliff(int nrow, int ncol, bool slippery) {
  std::vector<Branches> out;
  const int start = (nrow - 1) * ncol;
  for (int s = 0; s < nrow * ncol; ++s) {
    for (int a = 0; a < 4; ++a) {
      std::vector<int> dirs =
          slippery ? std::vector<int>(kCliffSlip[a], kCliffSlip[a] + 3) : std::vector<int>{a};
      Branches list;
      for (int b : dirs) {
        const Cell q = kCliffMove[b]({s / ncol, s % ncol}, nrow, ncol);
        const bool cliff = q.r == nrow - 1 && q.c > 0 && q.c < ncol - 1;
        const bool goal = q.r == nrow - 1 && q.c == ncol - 1;
        const double prob = slippery ? 1.0 / 3 : 1.0;
        if (cliff)
          list.push_back({prob, start, -100, false});
        else
          list.push_back({prob, q.r * ncol + q.c, -1, goal});
      }
      out.push_back(list);
    }
  }
  return out;
}

void ExpectTable(const TabularDef& def, const std::vector<Branches>& expected) {
  ASSERT_EQ(def.states * def.actions, static_cast<int>(expected.size()));
  ASSERT_EQ(static_cast<int>(def.first.size()), def.states * def.actions + 1);
  for (int s = 0; s < def.states; ++s)
    for (int a = 0; a < def.actions; ++a)
      EXPECT_EQ(Get(def, s, a), expected[def.Index(s, a)]) << "s=" << s << " a=" << a;
}

// Whole-table properties that hold for any valid table.
void ExpectWellFormed(const TabularDef& def) {
  EXPECT_EQ(def.initial.size(), def.states);
  EXPECT_NEAR(def.initial.sum(), 1.0, 1e-12);
  for (int s = 0; s < def.states; ++s) {
    for (int a = 0; a < def.actions; ++a) {
      double total = 0;
      for (const auto& b : Get(def, s, a)) {
        EXPECT_GE(b.prob, 0.0);
        EXPECT_GE(b.next, 0);
        EXPECT_LT(b.next, def.states);
        total += b.prob;
      }
      EXPECT_NEAR(total, 1.0, 1e-12) << "s=" << s << " a=" << a;
    }
  }
}

const std::vector<std::string> k4x4 = {"SFFF", "FHFH", "FFFH", "HFFG"};
const std::vector<std::string> k8x8 = {"SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF",
                                       "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"};

TEST(FrozenLake, Preset4x4MatchesGymnasiumRules) {
  const TabularDef def = *TabularPreset("FrozenLake-v1");
  EXPECT_EQ(def.states, 16);
  EXPECT_EQ(def.actions, 4);
  EXPECT_EQ(def.horizon, 100);
  EXPECT_EQ(def.discount, 1.0);
  EXPECT_EQ(def.logits.size(), 0);
  EXPECT_EQ(def.initial, Eigen::VectorXd::Unit(16, 0));
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedLake(k4x4, true, 1.0 / 3, 1, 0, 0));
}

TEST(FrozenLake, HandWrittenEntries4x4) {
  const TabularDef def = FrozenLakeTable({.map = k4x4});
  const double f = (1.0 - 1.0 / 3) / 2.0, p = 1.0 / 3;
  // LEFT from the start: slips UP (stays), LEFT (stays), DOWN (to 4); duplicates kept.
  EXPECT_EQ(Get(def, 0, 0), (Branches{{f, 0, 0, false}, {p, 0, 0, false}, {f, 4, 0, false}}));
  // RIGHT from 14: DOWN (stays), RIGHT (goal), UP (to 10).
  EXPECT_EQ(Get(def, 14, 2), (Branches{{f, 14, 0, false}, {p, 15, 1, true}, {f, 10, 0, false}}));
  // DOWN from 1 falls in hole 5 with the intended move.
  EXPECT_EQ(Get(def, 1, 1), (Branches{{f, 0, 0, false}, {p, 5, 0, true}, {f, 2, 0, false}}));
  // The probabilities as Gymnasium 1.4.0 prints P[0][0]: the perpendicular ones round up.
  EXPECT_EQ(Get(def, 0, 0)[0].prob, 0.33333333333333337);
  EXPECT_EQ(Get(def, 0, 0)[1].prob, 0.3333333333333333);
  for (int a = 0; a < 4; ++a) {
    EXPECT_EQ(Get(def, 5, a), (Branches{{1.0, 5, 0, true}}));    // hole
    EXPECT_EQ(Get(def, 15, a), (Branches{{1.0, 15, 0, true}}));  // goal
  }
}

TEST(FrozenLake, NotSlippery4x4) {
  const TabularDef def = FrozenLakeTable({.map = FrozenLakeMap("4x4"), .slippery = false});
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedLake(k4x4, false, 1.0 / 3, 1, 0, 0));
  EXPECT_EQ(Get(def, 14, 2), (Branches{{1.0, 15, 1, true}}));
  EXPECT_EQ(Get(def, 0, 3), (Branches{{1.0, 0, 0, false}}));
  EXPECT_EQ(Get(def, 4, 2), (Branches{{1.0, 5, 0, true}}));
}

TEST(FrozenLake, Preset8x8) {
  EXPECT_EQ(FrozenLakeMap("8x8"), k8x8);
  const TabularDef def = *TabularPreset("FrozenLake8x8-v1");
  EXPECT_EQ(def.states, 64);
  EXPECT_EQ(def.horizon, 200);
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedLake(k8x8, true, 1.0 / 3, 1, 0, 0));
  for (int s : {19, 29, 35, 41, 42, 46, 49, 52, 54, 59, 63})
    EXPECT_EQ(Get(def, s, 0), (Branches{{1.0, s, 0, true}})) << s;
}

TEST(FrozenLake, CustomRewardScheduleAndSuccessRate) {
  const FrozenLakeSpec spec{.map = k4x4,
                            .success_rate = 0.75,
                            .goal_reward = 10,
                            .hole_reward = -5,
                            .frozen_reward = -0.1,
                            .horizon = 7,
                            .discount = 0.9};
  const TabularDef def = FrozenLakeTable(spec);
  EXPECT_EQ(def.horizon, 7);
  EXPECT_EQ(def.discount, 0.9);
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedLake(k4x4, true, 0.75, 10, -5, -0.1));
  // UP from 14 with success 3/4: RIGHT (goal) 1/8, UP (10) 3/4, LEFT (13) 1/8.
  EXPECT_EQ(Get(def, 14, 3),
            (Branches{{0.125, 15, 10, true}, {0.75, 10, -0.1, false}, {0.125, 13, -0.1, false}}));
  EXPECT_EQ(Get(def, 1, 1).at(1), (TabularBranch{0.75, 5, -5, true}));
  // Out of a hole the reward stays 0 whatever the schedule; landing on S pays the frozen reward.
  EXPECT_EQ(Get(def, 5, 0), (Branches{{1.0, 5, 0, true}}));
  EXPECT_EQ(Get(def, 1, 0).at(1), (TabularBranch{0.75, 0, -0.1, false}));
}

TEST(FrozenLake, SuccessRateOneKeepsZeroBranches) {
  const TabularDef def = FrozenLakeTable({.map = k4x4, .success_rate = 1.0});
  EXPECT_EQ(Get(def, 14, 2), (Branches{{0, 14, 0, false}, {1, 15, 1, true}, {0, 10, 0, false}}));
}

TEST(FrozenLake, InitialUniformOverStartCells) {
  const std::vector<std::string> map = {"SFS", "HFG"};
  const TabularDef def = FrozenLakeTable({.map = map});
  Eigen::VectorXd expected = Eigen::VectorXd::Zero(6);
  expected[0] = expected[2] = 0.5;
  EXPECT_EQ(def.initial, expected);
  ExpectTable(def, ExpectedLake(map, true, 1.0 / 3, 1, 0, 0));
}

TEST(CliffWalking, PresetMatchesGymnasiumRules) {
  const TabularDef def = *TabularPreset("CliffWalking-v1");
  EXPECT_EQ(def.states, 48);
  EXPECT_EQ(def.actions, 4);
  EXPECT_EQ(def.horizon, 100);
  EXPECT_EQ(def.initial, Eigen::VectorXd::Unit(48, 36));
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedCliff(4, 12, false));
}

TEST(CliffWalking, HandWrittenEntries) {
  const TabularDef def = CliffWalkingTable({});
  // From the start (36): UP to 24; RIGHT into the cliff and back; DOWN stays.
  EXPECT_EQ(Get(def, 36, kCliffUp), (Branches{{1, 24, -1, false}}));
  EXPECT_EQ(Get(def, 36, kCliffRight), (Branches{{1, 36, -100, false}}));
  EXPECT_EQ(Get(def, 36, kCliffDown), (Branches{{1, 36, -1, false}}));
  EXPECT_EQ(Get(def, 36, kCliffLeft), (Branches{{1, 36, -1, false}}));
  // Above the cliff: DOWN falls; above the goal: DOWN terminates.
  EXPECT_EQ(Get(def, 30, kCliffDown), (Branches{{1, 36, -100, false}}));
  EXPECT_EQ(Get(def, 35, kCliffDown), (Branches{{1, 47, -1, true}}));
  EXPECT_EQ(Get(def, 46, kCliffRight), (Branches{{1, 47, -1, true}}));  // cliff cell 46
  // The goal cell is not absorbing in Gymnasium's P.
  EXPECT_EQ(Get(def, 47, kCliffUp), (Branches{{1, 35, -1, false}}));
  EXPECT_EQ(Get(def, 47, kCliffRight), (Branches{{1, 47, -1, true}}));
  EXPECT_EQ(Get(def, 47, kCliffLeft), (Branches{{1, 36, -100, false}}));
  // A cliff cell: DOWN stays on the cliff, so it goes back to the start.
  EXPECT_EQ(Get(def, 37, kCliffDown), (Branches{{1, 36, -100, false}}));
  EXPECT_EQ(Get(def, 37, kCliffLeft), (Branches{{1, 36, -1, false}}));
  // No cliff entry ever terminates; the only terminating next state is the goal.
  for (const auto& b : def.branches) {
    if (b.reward == -100) {
      EXPECT_FALSE(b.terminated);
    }
    EXPECT_EQ(b.terminated, b.next == 47);
  }
}

TEST(CliffWalking, Slippery) {
  const TabularDef def = *TabularPreset("CliffWalkingSlippery-v1");
  ExpectWellFormed(def);
  ExpectTable(def, ExpectedCliff(4, 12, true));
  const double p = 1.0 / 3;
  // UP from the start: LEFT (stays), UP (24), RIGHT (cliff).
  EXPECT_EQ(Get(def, 36, kCliffUp),
            (Branches{{p, 36, -1, false}, {p, 24, -1, false}, {p, 36, -100, false}}));
}

TEST(CliffWalking, OtherShape) {
  const TabularDef def = CliffWalkingTable({.rows = 3, .cols = 5, .slippery = true});
  EXPECT_EQ(def.initial, Eigen::VectorXd::Unit(15, 10));
  ExpectTable(def, ExpectedCliff(3, 5, true));
}

TEST(Presets, NamesAllResolve) {
  EXPECT_EQ(TabularPresetNames(),
            (std::vector<std::string>{"FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1",
                                      "CliffWalkingSlippery-v1"}));
  for (const auto& name : TabularPresetNames()) EXPECT_TRUE(TabularPreset(name)) << name;
  EXPECT_FALSE(TabularPreset("CliffWalking-v0"));
  EXPECT_FALSE(TabularPreset("Taxi-v3"));
}

// The message of the std::invalid_argument that `f` throws, or "" if it throws none.
template <class F>
std::string Error(F f) {
  try {
    f();
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "";
}

TEST(Errors, FrozenLakeMessages) {
  auto lake = [](FrozenLakeSpec spec) { return Error([&] { FrozenLakeTable(spec); }); };
  EXPECT_EQ(lake({}), "FrozenLake: map is empty");
  EXPECT_EQ(lake({.map = {"SFF", "FH"}}), "FrozenLake: map row 1 has length 2, row 0 has length 3");
  EXPECT_EQ(lake({.map = {"SFF", "FXG"}}),
            "FrozenLake: unknown letter 'X' at row 1, column 1 (expected S, F, H or G)");
  EXPECT_EQ(lake({.map = {"FFF", "FHG"}}), "FrozenLake: map has no 'S' cell");
  EXPECT_EQ(lake({.map = k4x4, .success_rate = 1.5}),
            "FrozenLake: success_rate must be in [0, 1], got 1.500000");
  EXPECT_EQ(lake({.map = k4x4, .success_rate = NAN}).substr(0, 36),
            "FrozenLake: success_rate must be in ");
  EXPECT_EQ(lake({.map = k4x4, .goal_reward = INFINITY}), "FrozenLake: rewards must be finite");
  EXPECT_EQ(lake({.map = k4x4, .horizon = 0}), "FrozenLake: horizon must be >= 1, got 0");
  EXPECT_EQ(lake({.map = k4x4, .discount = 0}),
            "FrozenLake: discount must be in (0, 1], got 0.000000");
  EXPECT_EQ(Error([] { FrozenLakeMap("5x5"); }),
            "FrozenLake: unknown map name '5x5' (expected 4x4 or 8x8)");
}

TEST(Errors, CliffWalkingMessages) {
  EXPECT_EQ(Error([] { CliffWalkingTable({.rows = 1}); }),
            "CliffWalking: grid must be at least 2 x 2, got 1 x 12");
  EXPECT_EQ(Error([] { CliffWalkingTable({.horizon = -3}); }),
            "CliffWalking: horizon must be >= 1, got -3");
}

}  // namespace
}  // namespace pgvar
