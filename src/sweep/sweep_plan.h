// The first stage of a sweep: the grid of a config cut into cell groups, each with a stable id
// and an estimated cost, before anything runs. Shards, checkpoints and MPI ranks all deal in
// these groups; a group's cells depend on its spec alone (group.h), so groups run anywhere, in
// any order, and merge into the report the single process would have written.
#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "config/config.h"
#include "core/baseline.h"

namespace pgvar {

struct GroupSpec {
  std::string id;  // "<env index>:<label>/N=<n>": unique in the plan, stable across runs
  size_t env = 0;  // index into SweepConfig::envs
  int batch_size = 1;
  int64_t replicates = 1;
  int64_t sample_count = 0;
  std::vector<Variant> variants;
  double cost = 0;  // estimated env steps (scored and fitted), for balancing and the ETA
};

struct SweepPlan {
  std::vector<GroupSpec> groups;                     // in report order
  nlohmann::json skipped = nlohmann::json::array();  // cells no group runs, with the reason
  size_t cells = 0;                                  // cells of the grid, skipped ones included
  double TotalCost() const;
};

SweepPlan PlanSweep(const SweepConfig& config);

// The groups of shard `index` of `count` (indices into plan.groups, in plan order): longest
// estimated cost first, each to the shard with the least cost so far (ties to the lower
// shard), so shards get near-equal work whatever the mix of cheap and dear groups.
// REQUIRES: 0 <= index < count.
std::vector<size_t> ShardGroups(const SweepPlan& plan, int index, int count);

}  // namespace pgvar
