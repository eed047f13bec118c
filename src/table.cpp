#include "table.h"

#include <cmath>
#include <map>
#include <vector>

#include <fmt/format.h>

#include "json_check.h"

namespace pgvar {
namespace {

struct Metric {
  const char* name;
  const char* pointer;     // JSON pointer into a cell
  bool higher_is_better;
};

constexpr Metric kMetrics[] = {
    {"total_variance", "/variance/total", false},
    {"relative_variance", "/relative_variance", false},
    {"bias_norm", "/bias/norm", false},
    {"max_z", "/bias/max_z", false},
    {"mse", "/mse", false},
    {"cosine", "/cosine/mean", true},
    {"wrong_direction_fraction", "/cosine/wrong_direction_fraction", false},
    {"noise_scale", "/noise_scale", false},
};

std::string ColumnName(const nlohmann::json& cell) {
  std::string name = cell.at("baseline").get<std::string>();
  if (name == "constant" && cell.contains("baseline_value"))
    name = fmt::format("constant({:g})", cell["baseline_value"].get<double>());
  if (cell.at("reward_to_go").get<bool>()) name += "+rtg";
  return name;
}

struct Block {
  std::string label;
  double offset;
  std::vector<std::string> columns;                 // in first-seen order
  std::map<int, std::map<std::string, double>> rows;  // N -> column -> value (NaN for null)
  std::map<int, std::map<std::string, bool>> biased;  // max_z > 4
};

std::string Format(double x) { return std::isfinite(x) ? fmt::format("{:.4g}", x) : "—"; }

}  // namespace

const char* TableMetrics() {
  return "total_variance, relative_variance, bias_norm, max_z, mse, cosine, "
         "wrong_direction_fraction, noise_scale";
}

std::string RenderTable(const nlohmann::json& report, const TableOptions& o) {
  const Metric* metric = nullptr;
  for (const Metric& m : kMetrics)
    if (o.metric == m.name) metric = &m;
  if (!metric)
    throw ConfigError("--metric", "unknown metric \"" + o.metric + "\" (known: " + TableMetrics() + ")");
  if (o.format != "md" && o.format != "csv" && o.format != "json")
    throw ConfigError("--format", "unknown format \"" + o.format + "\" (known: md, csv, json)");

  std::vector<Block> blocks;
  const nlohmann::json& cells = report.at("cells");
  for (size_t i = 0; i < cells.size(); ++i) {
    const nlohmann::json& c = cells[i];
    const std::string label = c.at("label").get<std::string>();
    const double offset = c.at("reward_offset").get<double>();
    if (o.env && *o.env != label) continue;
    if (o.offset && *o.offset != offset) continue;
    Block* b = nullptr;
    for (Block& x : blocks)
      if (x.label == label && x.offset == offset) b = &x;
    if (!b) b = &blocks.emplace_back(Block{label, offset, {}, {}, {}});
    const std::string col = ColumnName(c);
    if (std::find(b->columns.begin(), b->columns.end(), col) == b->columns.end()) b->columns.push_back(col);
    const nlohmann::json::json_pointer ptr(metric->pointer);
    const double value = c.contains(ptr) && c[ptr].is_number() ? c[ptr].get<double>() : NAN;
    const int n = c.at("batch_size").get<int>();
    b->rows[n][col] = value;
    const auto& z = c.at("/bias/max_z"_json_pointer);
    b->biased[n][col] = !z.is_number() || z.get<double>() > 4.0;
  }
  if (blocks.empty()) throw ConfigError("", "no cells match the filters");

  std::string out;
  nlohmann::json json_out = nlohmann::json::array();
  if (o.format == "csv") out = "label,reward_offset,batch_size,variant," + std::string(metric->name) + ",biased\n";
  for (const Block& b : blocks) {
    if (o.format == "md") {
      out += fmt::format("### {} · offset {:g} · {}\n\n| N |", b.label, b.offset, metric->name);
      for (const auto& col : b.columns) out += " " + col + " |";
      out += "\n|---:|";
      for (size_t k = 0; k < b.columns.size(); ++k) out += "---:|";
      out += "\n";
    }
    nlohmann::json jb = {{"label", b.label}, {"reward_offset", b.offset}, {"metric", metric->name},
                         {"columns", b.columns}, {"rows", nlohmann::json::array()}};
    for (const auto& [n, values] : b.rows) {
      // The best unbiased value of the row is marked; biased cells (max_z > 4) are flagged.
      std::string best;
      double best_value = NAN;
      for (const auto& [col, v] : values) {
        if (!std::isfinite(v) || b.biased.at(n).at(col)) continue;
        const bool better = metric->higher_is_better ? v > best_value : v < best_value;
        if (best.empty() || better) best = col, best_value = v;
      }
      if (o.format == "md") out += fmt::format("| {} |", n);
      nlohmann::json row = {{"batch_size", n}, {"values", nlohmann::json::array()},
                            {"biased", nlohmann::json::array()}, {"best", best}};
      for (const auto& col : b.columns) {
        const auto it = values.find(col);
        const bool have = it != values.end();
        const double v = have ? it->second : NAN;
        const bool biased = have && b.biased.at(n).at(col);
        if (o.format == "md") {
          std::string text = have ? Format(v) : "";
          if (biased) text += " ⚠";
          if (col == best) text = "**" + text + "**";
          out += " " + text + " |";
        } else if (o.format == "csv" && have) {
          out += fmt::format("{},{:g},{},{},{},{}\n", b.label, b.offset, n, col,
                             std::isfinite(v) ? fmt::format("{:.17g}", v) : "", biased ? 1 : 0);
        }
        row["values"].push_back(have && std::isfinite(v) ? nlohmann::json(v) : nlohmann::json());
        row["biased"].push_back(biased);
      }
      if (o.format == "md") out += "\n";
      jb["rows"].push_back(row);
    }
    if (o.format == "md") out += "\n**bold**: best in the row among unbiased cells; ⚠: bias is significant (max_z > 4).\n\n";
    json_out.push_back(jb);
  }
  if (o.format == "json") out = json_out.dump(2) + "\n";
  return out;
}

}  // namespace pgvar
