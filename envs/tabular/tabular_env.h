// A finite MDP given as a table (tabular_def.h), as the rollout steps it.
//
// Every step draws one 64-bit number and picks the branch of (state, action) from an alias table
// built once (core/alias_table.h): O(1) whatever the number of branches, and branch-free, so a
// random next state costs what a random action does. Reset draws one more number only when the
// initial distribution has more than one state.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/alias_table.h"
#include "core/concepts.h"
#include "core/rng.h"
#include "envs/tabular/tabular_def.h"

namespace pgvar {

// The sampling tables of one TabularDef, shared by every copy of the env (the sweep makes one
// env per thread and replicate).
class TabularSampler {
 public:
  // REQUIRES: `def` is valid (ValidateTabularDef).
  explicit TabularSampler(const TabularDef& def)
      : actions_(def.actions), horizon_(def.horizon), discount_(def.discount) {
    const int cells = def.states * def.actions;
    cells_.resize(cells);
    slots_.resize(def.branches.size());
    std::vector<double> p;
    std::vector<uint32_t> threshold;
    std::vector<int> alias;
    for (int k = 0; k < cells; ++k) {
      const int begin = def.first[k], n = def.first[k + 1] - begin;
      cells_[k] = {begin, n};
      p.resize(n), threshold.resize(n), alias.resize(n);
      for (int j = 0; j < n; ++j) p[j] = def.branches[begin + j].prob;
      BuildAliasTable(p.data(), n, threshold.data(), alias.data());
      for (int j = 0; j < n; ++j) {
        const TabularBranch& b = def.branches[begin + j];
        slots_[begin + j] = {threshold[j], begin + alias[j], b.next, b.terminated, b.reward};
      }
    }
    std::vector<int> support;
    for (int s = 0; s < def.states; ++s)
      if (def.initial[s] > 0) support.push_back(s);
    if (support.size() == 1) {
      fixed_start_ = support[0];
    } else {
      start_threshold_.resize(def.states);
      start_alias_.resize(def.states);
      BuildAliasTable(def.initial.data(), def.states, start_threshold_.data(), start_alias_.data());
    }
  }

  int Start(Stream& rng) const {
    if (fixed_start_ >= 0) return fixed_start_;
    const uint64_t bits = rng.Bits();
    const int column = AliasColumn(bits, static_cast<int>(start_threshold_.size()));
    return static_cast<uint32_t>(bits) < start_threshold_[column] ? column : start_alias_[column];
  }

  struct Slot {
    uint32_t threshold;  // keep this branch with probability threshold / 2^32
    int alias;           // else take this one (an index into the slots)
    int next;
    bool terminated;
    double reward;
  };
  const Slot& Pick(int state, int action, Stream& rng) const {
    const Cell c = cells_[state * actions_ + action];
    const uint64_t bits = rng.Bits();
    const int k = c.begin + AliasColumn(bits, c.count);
    const int chosen = static_cast<uint32_t>(bits) < slots_[k].threshold ? k : slots_[k].alias;
    return slots_[chosen];
  }
  int Horizon() const { return horizon_; }
  double Discount() const { return discount_; }

 private:
  struct Cell {
    int begin, count;
  };
  int actions_, horizon_;
  double discount_;
  std::vector<Cell> cells_;
  std::vector<Slot> slots_;
  int fixed_start_ = -1;
  std::vector<uint32_t> start_threshold_;
  std::vector<int> start_alias_;
};

class TabularEnv {
 public:
  using Observation = int;
  using Action = int;

  explicit TabularEnv(std::shared_ptr<const TabularSampler> sampler)
      : sampler_(std::move(sampler)) {}

  int Reset(Stream& rng) {
    state_ = sampler_->Start(rng);
    return state_;
  }
  // Draws exactly one rng.Bits(). Terminal when the branch taken is.
  StepResult<int> Step(int a, Stream& rng) {
    const TabularSampler::Slot& s = sampler_->Pick(state_, a, rng);
    state_ = s.next;
    return {state_, s.reward, s.terminated};
  }
  int MaxSteps() const { return sampler_->Horizon(); }
  double Discount() const { return sampler_->Discount(); }
  int State() const { return state_; }
  using Saved = int;
  Saved Snapshot() const { return state_; }
  void Restore(Saved s) { state_ = s; }

 private:
  std::shared_ptr<const TabularSampler> sampler_;
  int state_ = 0;
};

static_assert(Environment<TabularEnv>);

}  // namespace pgvar
