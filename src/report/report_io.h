// Reading and writing report files.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace pgvar {

// The report schema this build writes and reads. Version 2 added the bias verdicts
// (bias.test, bias.significant, bias.detectable) and variance.degenerate; readers refuse
// version 1, whose max_z > 4 flags were not calibrated (re-run `pgvar sweep`), and any newer one.
inline constexpr const char* kReportSchema = "pgvar-report/2";

// Fails early, before any work, if `path` cannot be written: creates and removes a temporary
// file beside it. Throws ConfigError (bad input: the path is the user's) with the reason.
void CheckWritable(const std::string& path);

// Writes `text` to `path` atomically: a temporary file in the same directory, flushed, then
// renamed over the target. On any failure the target is left as it was. Throws on failure.
void WriteFileAtomically(const std::string& path, const std::string& text);

// A report as text: compact JSON with one cell per line, so that reports stay small and diff
// line by line.
std::string ReportText(const nlohmann::json& report);

// Reads a report; throws ConfigError (with the file as the path) if it is not one.
nlohmann::json ReadReport(const std::string& path);
// The same for report text read from `source` (a file name, for messages).
nlohmann::json ParseReportText(const std::string& text, const std::string& source);

}  // namespace pgvar
