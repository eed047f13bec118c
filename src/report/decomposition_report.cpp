#include "report/decomposition_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include "config/json_check.h"
#include "report/markdown_table.h"

namespace pgvar {

nlohmann::json DecompositionJson(const VarianceDecomposition& d, int n, double cell_steps) {
  const double k = 1.0 / n;
  nlohmann::json j = {{"state", k * d.state},
                      {"action", k * d.action},
                      {"trajectory", k * d.trajectory},
                      {"cross_time", k * d.cross_time},
                      {"sum", k * d.Sum()},
                      {"method", d.method},
                      {"conditioning", ConditioningName(d.conditioning)},
                      {"stderr",
                       {{"state", k * d.state_se},
                        {"action", k * d.action_se},
                        {"trajectory", k * d.trajectory_se},
                        {"cross_time", k * d.cross_time_se},
                        {"sum", k * d.sum_se}}}};
  if (d.method == "nested_mc") {
    j["outer_total"] = k * d.outer_total;
    j["outer_total_stderr"] = k * d.outer_total_se;
    j["cost"] = {{"outer_episodes", d.outer_episodes},
                 {"total_episodes", d.total_episodes},
                 {"actions", d.actions},
                 {"continuations", d.continuations},
                 {"env_steps", d.env_steps},
                 {"cell_group_env_steps", cell_steps},
                 {"relative_to_cell_group",
                  cell_steps > 0 ? nlohmann::json(d.env_steps / cell_steps) : nlohmann::json()}};
  }
  return j;
}

namespace {

std::string Share(double x) { return std::isfinite(x) ? fmt::format("{:.1f}%", 100 * x) : "—"; }
std::string Num(double x) { return std::isfinite(x) ? fmt::format("{:.4g}", x) : "—"; }

struct Row {
  std::string label;
  double offset;
  int n;
  std::string column, method;
  double state, action, trajectory, cross_time, sum, total;
};

}  // namespace

std::string RenderDecompositionTable(const nlohmann::json& report, const TableOptions& o) {
  std::vector<Row> rows;
  for (const nlohmann::json& c : report.at("cells")) {
    const std::string label = c.at("label").get<std::string>();
    const double offset = c.at("reward_offset").get<double>();
    if ((o.env && *o.env != label) || (o.offset && *o.offset != offset)) continue;
    const nlohmann::json::json_pointer ptr("/variance/decomposition");
    if (!c.contains(ptr) || !c[ptr].is_object()) continue;
    const nlohmann::json& d = c[ptr];
    const double sum = d.at("state").get<double>() + d.at("action").get<double>() +
                       d.at("trajectory").get<double>() + d.at("cross_time").get<double>();
    rows.push_back({.label = label,
                    .offset = offset,
                    .n = c.at("batch_size").get<int>(),
                    .column = TableColumn(c),
                    .method = d.at("method").get<std::string>(),
                    .state = d.at("state").get<double>() / sum,
                    .action = d.at("action").get<double>() / sum,
                    .trajectory = d.at("trajectory").get<double>() / sum,
                    .cross_time = d.at("cross_time").get<double>() / sum,
                    .sum = sum,
                    .total = c.at("variance").at("total").get<double>()});
  }
  if (rows.empty())
    throw ConfigError("",
                      "no cells with a variance decomposition match the filters "
                      "(an env asks for it with \"decompose\": true)");
  // Blocks by (label, offset) in first-seen order, rows by N then column as in the report.
  std::vector<std::pair<std::string, double>> blocks;
  for (const Row& r : rows)
    if (std::find(blocks.begin(), blocks.end(), std::make_pair(r.label, r.offset)) == blocks.end())
      blocks.emplace_back(r.label, r.offset);
  auto in_block = [&](const std::pair<std::string, double>& b) {
    std::vector<Row> out;
    for (const Row& r : rows)
      if (r.label == b.first && r.offset == b.second) out.push_back(r);
    std::stable_sort(out.begin(), out.end(), [](const Row& a, const Row& b) { return a.n < b.n; });
    return out;
  };
  if (o.format == "md") {
    std::string out;
    for (const auto& b : blocks) {
      out += fmt::format("### {} · offset {:g} · decomposition\n\n", b.first, b.second);
      using Align = MarkdownTable::Align;
      MarkdownTable table({{"N"},
                           {"variant", Align::kLeft},
                           {"state"},
                           {"action"},
                           {"trajectory"},
                           {"cross_time"},
                           {"sum"},
                           {"measured total"},
                           {"method", Align::kLeft}});
      for (const Row& r : in_block(b))
        table.AddRow({std::to_string(r.n), r.column, Share(r.state), Share(r.action),
                      Share(r.trajectory), Share(r.cross_time), Num(r.sum), Num(r.total),
                      r.method});
      out += table.Render() + "\n";
    }
    out +=
        "Shares of each term in their sum (state + action + trajectory + cross_time = tr Cov of "
        "the "
        "batch estimate); sum: that total from the decomposition, measured total: variance.total "
        "of "
        "the cell's replicates. action is all that any baseline can change; trajectory none can.\n";
    return out;
  }
  if (o.format == "csv") {
    std::string out =
        "label,reward_offset,batch_size,variant,state,action,trajectory,cross_time,sum,measured_"
        "total,method\n";
    for (const auto& b : blocks)
      for (const Row& r : in_block(b))
        out += fmt::format("{},{:g},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g},{}\n",
                           r.label, r.offset, r.n, r.column, r.state, r.action, r.trajectory,
                           r.cross_time, r.sum, r.total, r.method);
    return out;
  }
  if (o.format == "json") {
    nlohmann::json out = nlohmann::json::array();
    for (const auto& b : blocks) {
      nlohmann::json jb = {{"label", b.first},
                           {"reward_offset", b.second},
                           {"metric", "decomposition"},
                           {"rows", nlohmann::json::array()}};
      for (const Row& r : in_block(b))
        jb["rows"].push_back({{"batch_size", r.n},
                              {"variant", r.column},
                              {"state", r.state},
                              {"action", r.action},
                              {"trajectory", r.trajectory},
                              {"cross_time", r.cross_time},
                              {"sum", r.sum},
                              {"measured_total", r.total},
                              {"method", r.method}});
      out.push_back(jb);
    }
    return out.dump(2) + "\n";
  }
  throw ConfigError("--format", "unknown format \"" + o.format + "\" (known: md, csv, json)");
}

}  // namespace pgvar
