// The estimator axes beyond baseline, reward-to-go and offset, each described once, as
// data: its config key (top level or per env), its report field and default, how a config value
// is checked and applied to a Variant, its column tag in `table` and `diff`, and when a cell of
// it cannot exist. Config parsing, the plan (the grid and the skipped cells), CellJson and the
// table/diff keys all loop over EstimatorAxes(), so a new axis is one row in estimator_axes.cpp
// and one Variant field (baseline.h); src/core/ESTIMATOR_NOTES.md says what each computes.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/baseline.h"

namespace pgvar {

class EnvModel;

struct EstimatorAxis {
  std::string_view key;          // the config key: a non-empty list, at the top level or in an env
  std::string_view field;        // the report cell's field
  std::string_view off_default;  // the axis away from its default, in messages ("all_action")
  // The config list when the key is absent (one value: the default).
  nlohmann::json (*default_list)();
  // Checks one element of the list at `path` (throws ConfigError) and returns it canonical.
  nlohmann::json (*parse)(const nlohmann::json& j, const std::string& path);
  // Sets the axis's field of `v` from a value parse() returned.
  void (*apply)(const nlohmann::json& value, Variant& v);
  // The cell's field: the default where the axis is unused (estimator_discount: the env's own).
  nlohmann::json (*report)(const Variant& v, double env_discount);
  // The tag the axis adds to a report cell's column ("" at the default), from the cell's fields.
  std::string (*tag)(const nlohmann::json& cell);
};

// Every axis, in the order they vary in the grid (the last fastest, after reward_to_go).
std::span<const EstimatorAxis> EstimatorAxes();
// Every axis's off_default, listed: "gae_lambda, ..., normalize_advantages or all_action".
std::string AxesOffDefault();

// One list of canonical values per axis, in EstimatorAxes() order.
using AxisValues = std::vector<std::vector<nlohmann::json>>;
AxisValues DefaultAxisValues();
// Replaces the lists of `values` whose keys `j` (an object at `path`) holds; with `erase`, takes
// them out of `j` (an env spec, before its own parser sees it). Throws ConfigError.
void ParseAxisValues(nlohmann::json& j, const std::string& path, bool erase, AxisValues& values);
// Throws ConfigError (at the value's JSON path, under axis_paths[a], the list axis a came from)
// for a value the env cannot provide: all_action without the oracle's Q_t(s, a); an
// estimator_discount listed both as null and as the env's own discount (two names of one cell).
// Then writes an estimator_discount equal to the env's own as null, the name of that cell.
void CheckAxesFor(const EnvModel& env, AxisValues& values,
                  const std::vector<std::string>& axis_paths, const std::string& env_path);

// `base` with every combination of the axes' values, the last axis varying fastest.
std::vector<Variant> ExpandAxes(const Variant& base, const AxisValues& values);

// Why the cell (v at batch size n on env) cannot exist, or "" when it can: the baseline's
// smallest batch, and the estimator axes' own rules (ESTIMATOR_NOTES.md).
std::string WhyImpossible(const Variant& v, const EnvModel& env, int n);

// Writes every axis's field of `v` into a cell (or a skipped entry).
void WriteAxisFields(const Variant& v, double env_discount, nlohmann::json& cell);
// The column tags of a report cell's axes ("+gae0.9+norm"; "" for a default cell).
std::string AxisColumnTags(const nlohmann::json& cell);

// Whether a baseline is a per-step value estimate, the b of GAE's delta_t.
bool IsValueSource(BaselineKind k);

}  // namespace pgvar
