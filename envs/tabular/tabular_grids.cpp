#include "envs/tabular/tabular_grids.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace pgvar {
namespace {

[[noreturn]] void Bad(const char* env, const std::string& what) {
  throw std::invalid_argument(std::string(env) + ": " + what);
}

void CheckCommon(const char* env, int horizon, double discount) {
  if (horizon < 1) Bad(env, "horizon must be >= 1, got " + std::to_string(horizon));
  if (!(discount > 0.0 && discount <= 1.0))
    Bad(env, "discount must be in (0, 1], got " + std::to_string(discount));
}

// Row and column steps of the four directions, indexed by each env's own action numbers.
constexpr int kFrozenDr[4] = {0, 1, 0, -1};  // LEFT, DOWN, RIGHT, UP
constexpr int kFrozenDc[4] = {-1, 0, 1, 0};
constexpr int kCliffDr[4] = {-1, 0, 1, 0};  // UP, RIGHT, DOWN, LEFT
constexpr int kCliffDc[4] = {0, 1, 0, -1};

// Both envs list slippery outcomes as directions (a-1)%4, a, (a+1)%4; their action numbers are
// ordered so that these are the two perpendicular directions.
std::vector<int> Directions(int a, bool slippery) {
  if (!slippery) return {a};
  return {(a + 3) % 4, a, (a + 1) % 4};
}

void CheckFrozenLake(const FrozenLakeSpec& spec) {
  const char* env = "FrozenLake";
  if (spec.map.empty() || spec.map[0].empty()) Bad(env, "map is empty");
  const size_t ncol = spec.map[0].size();
  for (size_t r = 0; r < spec.map.size(); ++r) {
    const std::string& row = spec.map[r];
    if (row.size() != ncol)
      Bad(env, "map row " + std::to_string(r) + " has length " + std::to_string(row.size()) +
                   ", row 0 has length " + std::to_string(ncol));
    for (size_t c = 0; c < ncol; ++c) {
      if (std::string_view("SFHG").find(row[c]) == std::string_view::npos)
        Bad(env, "unknown letter '" + std::string(1, row[c]) + "' at row " + std::to_string(r) +
                     ", column " + std::to_string(c) + " (expected S, F, H or G)");
    }
  }
  if (std::none_of(spec.map.begin(), spec.map.end(),
                   [](const std::string& row) { return row.find('S') != std::string::npos; }))
    Bad(env, "map has no 'S' cell");
  if (!(spec.success_rate >= 0.0 && spec.success_rate <= 1.0))
    Bad(env, "success_rate must be in [0, 1], got " + std::to_string(spec.success_rate));
  if (!std::isfinite(spec.goal_reward) || !std::isfinite(spec.hole_reward) ||
      !std::isfinite(spec.frozen_reward))
    Bad(env, "rewards must be finite");
  CheckCommon(env, spec.horizon, spec.discount);
}

}  // namespace

const std::vector<std::string>& FrozenLakeMap(std::string_view name) {
  static const std::vector<std::string> k4x4 = {"SFFF", "FHFH", "FFFH", "HFFG"};
  static const std::vector<std::string> k8x8 = {"SFFFFFFF", "FFFFFFFF", "FFFHFFFF", "FFFFFHFF",
                                                "FFFHFFFF", "FHHFFFHF", "FHFFHFHF", "FFFHFFFG"};
  if (name == "4x4") return k4x4;
  if (name == "8x8") return k8x8;
  Bad("FrozenLake", "unknown map name '" + std::string(name) + "' (expected 4x4 or 8x8)");
}

TabularDef FrozenLakeTable(const FrozenLakeSpec& spec) {
  CheckFrozenLake(spec);
  const int nrow = static_cast<int>(spec.map.size());
  const int ncol = static_cast<int>(spec.map[0].size());
  TabularDef def;
  def.states = nrow * ncol;
  def.actions = 4;
  def.horizon = spec.horizon;
  def.discount = spec.discount;

  // Gymnasium computes the perpendicular probability exactly this way; keep the same rounding.
  const double fail_rate = (1.0 - spec.success_rate) / 2.0;
  std::vector<std::vector<TabularBranch>> lists(def.states * def.actions);
  def.initial = Eigen::VectorXd::Zero(def.states);
  for (int row = 0; row < nrow; ++row) {
    for (int col = 0; col < ncol; ++col) {
      const int s = row * ncol + col;
      const char letter = spec.map[row][col];
      if (letter == 'S') def.initial[s] = 1;
      for (int a = 0; a < 4; ++a) {
        auto& list = lists[def.Index(s, a)];
        if (letter == 'H' || letter == 'G') {
          list.push_back({1.0, s, 0.0, true});  // absorbing, reward 0 regardless of schedule
          continue;
        }
        for (int b : Directions(a, spec.slippery)) {
          const int r = std::clamp(row + kFrozenDr[b], 0, nrow - 1);
          const int c = std::clamp(col + kFrozenDc[b], 0, ncol - 1);
          const char next = spec.map[r][c];
          const double reward = next == 'G'   ? spec.goal_reward
                                : next == 'H' ? spec.hole_reward
                                              : spec.frozen_reward;
          const double prob = !spec.slippery ? 1.0 : b == a ? spec.success_rate : fail_rate;
          list.push_back({prob, r * ncol + c, reward, next == 'G' || next == 'H'});
        }
      }
    }
  }
  def.initial /= def.initial.sum();
  SetBranches(def, lists);
  return def;
}

TabularDef CliffWalkingTable(const CliffWalkingSpec& spec) {
  const char* env = "CliffWalking";
  if (spec.rows < 2 || spec.cols < 2)
    Bad(env, "grid must be at least 2 x 2, got " + std::to_string(spec.rows) + " x " +
                 std::to_string(spec.cols));
  CheckCommon(env, spec.horizon, spec.discount);
  const int nrow = spec.rows, ncol = spec.cols;
  const int start = (nrow - 1) * ncol;
  const int goal = nrow * ncol - 1;
  auto is_cliff = [&](int r, int c) { return r == nrow - 1 && c >= 1 && c <= ncol - 2; };

  TabularDef def;
  def.states = nrow * ncol;
  def.actions = 4;
  def.horizon = spec.horizon;
  def.discount = spec.discount;
  def.initial = Eigen::VectorXd::Zero(def.states);
  def.initial[start] = 1;

  std::vector<std::vector<TabularBranch>> lists(def.states * def.actions);
  for (int row = 0; row < nrow; ++row) {
    for (int col = 0; col < ncol; ++col) {
      const int s = row * ncol + col;
      for (int a = 0; a < 4; ++a) {
        const std::vector<int> dirs = Directions(a, spec.slippery);
        const double prob = 1.0 / static_cast<double>(dirs.size());  // Gymnasium's 1 / len(deltas)
        for (int b : dirs) {
          const int r = std::clamp(row + kCliffDr[b], 0, nrow - 1);
          const int c = std::clamp(col + kCliffDc[b], 0, ncol - 1);
          const int next = r * ncol + c;
          if (is_cliff(r, c))
            lists[def.Index(s, a)].push_back({prob, start, -100.0, false});
          else
            lists[def.Index(s, a)].push_back({prob, next, -1.0, next == goal});
        }
      }
    }
  }
  SetBranches(def, lists);
  return def;
}

std::optional<TabularDef> TabularPreset(std::string_view name) {
  if (name == "FrozenLake-v1") return FrozenLakeTable({.map = FrozenLakeMap("4x4")});
  if (name == "FrozenLake8x8-v1")
    return FrozenLakeTable({.map = FrozenLakeMap("8x8"), .horizon = 200});
  if (name == "CliffWalking-v1") return CliffWalkingTable({});
  if (name == "CliffWalkingSlippery-v1") return CliffWalkingTable({.slippery = true});
  return std::nullopt;
}

std::vector<std::string> TabularPresetNames() {
  return {"FrozenLake-v1", "FrozenLake8x8-v1", "CliffWalking-v1", "CliffWalkingSlippery-v1"};
}

}  // namespace pgvar
