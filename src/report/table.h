// Variance-versus-batch-size tables from a report: one block per env label and reward offset,
// rows = batch size, columns = baseline x reward-to-go.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace pgvar {

struct TableOptions {
  std::string metric = "total_variance";
  std::string format = "md";         // md, csv or json
  std::optional<std::string> env{};  // only this label
  std::optional<double> offset{};    // only this reward offset
  std::string against = "none";      // variance_ratio: the reference variant (only "none" is kept)
  bool ci = false;                   // md: each value with its 95% interval, where there is one
};

// A cell's column name: its baseline ("constant(5)" for a constant), "+rtg" for reward-to-go.
std::string TableColumn(const nlohmann::json& cell);

// The metric names `pgvar table --metric` takes.
const char* TableMetrics();

// Renders the table. Throws ConfigError for an unknown metric or format, or a report that
// lacks what the table needs.
std::string RenderTable(const nlohmann::json& report, const TableOptions& options);

}  // namespace pgvar
