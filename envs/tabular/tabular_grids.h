// Gymnasium's FrozenLake and CliffWalking as TabularDef tables, generated so that every branch
// list equals Gymnasium's `env.unwrapped.P[s][a]` entry by entry and in order (Gymnasium 1.4.0
// development snapshot 3f0476a8; the toy-text semantics are unchanged since 1.2.1).
//
// FrozenLake-v1 (toy_text/frozen_lake.py):
//   - states s = row * ncol + col; actions LEFT 0, DOWN 1, RIGHT 2, UP 3; moves off the grid
//     stay in place.
//   - landing on G pays goal_reward and terminates, on H pays hole_reward and terminates, on F or
//     S pays frozen_reward. Out of an H or G cell every action is the single branch
//     (1, s, 0, terminated): reward 0 whatever the schedule.
//   - slippery: branches for directions (a-1)%4, a, (a+1)%4 in that order, with probabilities
//     (1-success_rate)/2, success_rate, (1-success_rate)/2. Branches that reach the same next
//     state stay separate, and so do zero-probability ones (success_rate = 1).
//   - initial distribution uniform over the S cells.
// CliffWalking-v1 (toy_text/cliffwalking.py; v0's P is the same as v1 non-slippery):
//   - states s = row * ncol + col on a 4 x 12 grid; actions UP 0, RIGHT 1, DOWN 2, LEFT 3 (not the
//     FrozenLake order). Start (rows-1, 0), goal (rows-1, cols-1), cliff (rows-1, 1..cols-2).
//   - each step pays -1; landing on the goal terminates. Landing on the cliff pays -100 and moves
//     to the start, not terminated. Cliff and goal cells get ordinary moves too (Gymnasium does
//     not special-case them; the episode never reaches them).
//   - slippery (CliffWalkingSlippery-v1): directions (a-1)%4, a, (a+1)%4, each with probability
//     1/3.
//   - Gymnasium registers no time limit for it, so the horizon here is our choice (100).
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "envs/tabular/tabular_def.h"

namespace pgvar {

// Gymnasium's action numbers.
inline constexpr int kFrozenLakeLeft = 0;
inline constexpr int kFrozenLakeDown = 1;
inline constexpr int kFrozenLakeRight = 2;
inline constexpr int kFrozenLakeUp = 3;
inline constexpr int kCliffUp = 0;
inline constexpr int kCliffRight = 1;
inline constexpr int kCliffDown = 2;
inline constexpr int kCliffLeft = 3;

struct FrozenLakeSpec {
  std::vector<std::string> map;  // rows of S, F, H, G
  bool slippery = true;
  double success_rate = 1.0 / 3;  // only used when slippery
  // Gymnasium's reward_schedule = (goal, hole, frozen); frozen includes S.
  double goal_reward = 1, hole_reward = 0, frozen_reward = 0;
  int horizon = 100;
  double discount = 1;
};

struct CliffWalkingSpec {
  // Gymnasium fixes 4 x 12; other shapes place start, goal and cliff by the same rule.
  int rows = 4, cols = 12;
  bool slippery = false;
  int horizon = 100;  // Gymnasium does not truncate CliffWalking; this is our choice
  double discount = 1;
};

// Gymnasium's MAPS["4x4"] and MAPS["8x8"]; throws std::invalid_argument for another name.
const std::vector<std::string>& FrozenLakeMap(std::string_view name);

// Throw std::invalid_argument naming the problem (bad map shape or letter, no S, bad
// success_rate, non-finite reward, horizon < 1, discount outside (0, 1]).
TabularDef FrozenLakeTable(const FrozenLakeSpec& spec);
TabularDef CliffWalkingTable(const CliffWalkingSpec& spec);

// "FrozenLake-v1" (4x4, slippery, horizon 100), "FrozenLake8x8-v1" (8x8, slippery, horizon 200),
// "CliffWalking-v1" and "CliffWalkingSlippery-v1" (horizon 100). nullopt for another name.
std::optional<TabularDef> TabularPreset(std::string_view name);
std::vector<std::string> TabularPresetNames();

}  // namespace pgvar
