// The report of `pgvar train` (schema pgvar-train/1) and its table. src/train/TRAIN_NOTES.md.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "train/train.h"
#include "train/train_config.h"

namespace pgvar {

inline constexpr const char* kTrainSchema = "pgvar-train/1";

// The report: meta (the sweep's, with `meta` as given), one entry per env (J(theta_0), J*, the
// target), one per run (curve, iterations to target, final objective) and, in budget mode, the
// critical batch size per env, offset, variant and learning rate.
nlohmann::json TrainReport(const TrainConfig& config, const std::vector<TrainRun>& runs,
                           const std::vector<std::vector<TrainCurve>>& curves, nlohmann::json meta);

// The report as text: compact, one run per line, so that reports stay small and diff by run.
std::string TrainReportText(const nlohmann::json& report);

// The first evaluated iteration at which `objective` reaches `target`, or -1.
int FirstReaching(const std::vector<int>& iteration, const std::vector<double>& objective,
                  double target);

// Whether a parsed report is a train report (by its schema).
bool IsTrainReport(const nlohmann::json& report);

// Iterations to target: a block per env label, offset and learning rate, rows N, columns variant
// (md or csv). Throws ConfigError for a report that lacks what it needs, or an unknown format.
std::string RenderTrainTable(const nlohmann::json& report, const std::string& format);

}  // namespace pgvar
