#include "report/by_block_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

#include "config/json_check.h"
#include "report/markdown_table.h"

namespace pgvar {
namespace {

double NumberOr(const nlohmann::json& j, const char* key) {
  return j.contains(key) && j[key].is_number() ? j[key].get<double>() : NAN;
}
std::string Share(double x) { return std::isfinite(x) ? fmt::format("{:.1f}%", 100 * x) : "—"; }
std::string Num(double x) { return std::isfinite(x) ? fmt::format("{:.4g}", x) : "—"; }

struct Row {
  std::string label;
  double offset;
  int n;
  std::string column, block;
  int params;
  double share, relative, cosine, exact_share, exact_relative;
};

}  // namespace

std::string RenderByBlockTable(const nlohmann::json& report, const TableOptions& o) {
  std::vector<Row> rows;
  for (const nlohmann::json& c : report.at("cells")) {
    const std::string label = c.at("label").get<std::string>();
    const double offset = c.at("reward_offset").get<double>();
    if ((o.env && *o.env != label) || (o.offset && *o.offset != offset)) continue;
    const nlohmann::json::json_pointer ptr("/variance/by_block");
    if (!c.contains(ptr) || !c[ptr].is_array() || c[ptr].size() < 2) continue;
    for (const nlohmann::json& b : c[ptr])
      rows.push_back({.label = label,
                      .offset = offset,
                      .n = c.at("batch_size").get<int>(),
                      .column = TableColumn(c),
                      .block = b.at("block").get<std::string>(),
                      .params = b.at("params").get<int>(),
                      .share = NumberOr(b, "share"),
                      .relative = NumberOr(b, "relative_variance"),
                      .cosine = NumberOr(b, "cosine"),
                      .exact_share = NumberOr(b, "exact_share"),
                      .exact_relative = NumberOr(b, "exact_relative_variance")});
  }
  if (rows.empty())
    throw ConfigError(o.env ? "--env" : "--metric",
                      "no cells whose policy has more than one parameter block match the filters "
                      "(a network policy has one per layer: \"policy\": {\"type\": \"mlp\"})");
  std::vector<std::pair<std::string, double>> tables;
  for (const Row& r : rows)
    if (std::find(tables.begin(), tables.end(), std::make_pair(r.label, r.offset)) == tables.end())
      tables.emplace_back(r.label, r.offset);
  auto in_table = [&](const std::pair<std::string, double>& t) {
    std::vector<Row> out;
    for (const Row& r : rows)
      if (r.label == t.first && r.offset == t.second) out.push_back(r);
    std::stable_sort(out.begin(), out.end(), [](const Row& a, const Row& b) { return a.n < b.n; });
    return out;
  };
  if (o.format == "md") {
    std::string out;
    for (const auto& t : tables) {
      out += fmt::format("### {} · offset {:g} · variance by block\n\n", t.first, t.second);
      using Align = MarkdownTable::Align;
      MarkdownTable table({{"N"},
                           {"variant", Align::kLeft},
                           {"block", Align::kLeft},
                           {"params"},
                           {"share"},
                           {"relative variance"},
                           {"cosine"},
                           {"exact share"},
                           {"exact relative variance"}});
      for (const Row& r : in_table(t))
        table.AddRow({std::to_string(r.n), r.column, r.block, std::to_string(r.params),
                      Share(r.share), Num(r.relative), Num(r.cosine), Share(r.exact_share),
                      Num(r.exact_relative)});
      out += table.Render() + "\n";
    }
    out +=
        "share: the block's part of tr Cov of the batch estimate; relative variance: tr Cov of the "
        "block over ‖∇J of the block‖²; cosine: of the block's mean estimate with its true "
        "gradient; exact: from the oracle's covariance, where it has one.\n";
    return out;
  }
  if (o.format == "csv") {
    std::string out =
        "label,reward_offset,batch_size,variant,block,params,share,relative_variance,cosine,"
        "exact_share,exact_relative_variance\n";
    for (const auto& t : tables)
      for (const Row& r : in_table(t))
        out += fmt::format("{},{:g},{},{},{},{},{:.17g},{:.17g},{:.17g},{:.17g},{:.17g}\n", r.label,
                           r.offset, r.n, r.column, r.block, r.params, r.share, r.relative,
                           r.cosine, r.exact_share, r.exact_relative);
    return out;
  }
  if (o.format == "json") {
    auto num = [](double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); };
    nlohmann::json out = nlohmann::json::array();
    for (const auto& t : tables)
      for (const Row& r : in_table(t))
        out.push_back({{"label", r.label},
                       {"reward_offset", r.offset},
                       {"batch_size", r.n},
                       {"variant", r.column},
                       {"block", r.block},
                       {"params", r.params},
                       {"share", num(r.share)},
                       {"relative_variance", num(r.relative)},
                       {"cosine", num(r.cosine)},
                       {"exact_share", num(r.exact_share)},
                       {"exact_relative_variance", num(r.exact_relative)}});
    return out.dump(2) + "\n";
  }
  throw ConfigError("--format", "unknown format \"" + o.format + "\" (known: md, csv, json)");
}

}  // namespace pgvar
