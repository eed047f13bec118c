#include "report/table.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <map>
#include <vector>

#include "config/json_check.h"
#include "model/estimator_axes.h"
#include "report/by_block_report.h"
#include "report/decomposition_report.h"
#include "report/markdown_table.h"
#include "stats/stats.h"

namespace pgvar {
namespace {

struct Metric {
  const char* name;
  const char* pointer;  // JSON pointer into a cell
  bool higher_is_better;
  bool ranks = true;  // whether a row's best cell means anything (not for a p-value)
  // Whether the metric is the total variance up to a factor shared by a row (relative variance,
  // noise scale): ties are then judged by the paired variance ratio of the two cells.
  bool variance_like = false;
  const char* interval = nullptr;  // JSON pointer to its 95% interval [lo, hi], if the cell has one
  const char* legend = nullptr;    // what it measures, in which unit, for the legend
};

constexpr Metric kMetrics[] = {
    {"total_variance", "/variance/total", false, true, true, "/variance/ci95",
     "total_variance: tr Cov of the batch estimate over the replicates, in (units of the "
     "gradient)²; "
     "--ci: its batch-means 95% interval"},
    {"relative_variance", "/relative_variance", false, true, true, nullptr,
     "relative_variance: tr Cov / ‖∇J‖², a pure number, relative to the squared norm of the true "
     "gradient; "
     "--ci: the variance's interval over ‖∇J‖² (exact truths only)"},
    {"bias_norm", "/bias/norm", false, true, false, nullptr,
     "bias_norm: ‖mean estimate − ∇J‖, absolute, in the gradient's units (compare with ‖∇J‖ "
     "above)"},
    {"max_z", "/bias/max_z", false, true, false, nullptr,
     "max_z: the largest |bias component| / its standard error, in standard errors (descriptive; ⚠ "
     "is the verdict)"},
    {"bias_p_value", "/bias/test/p_value", true, false, false, nullptr,
     "bias_p_value: the p-value of the cell's joint bias test (bias.test), before the report-wide "
     "correction"},
    {"detectable_bias", "/bias/detectable", false, true, false, nullptr,
     "detectable_bias: the smallest bias along ∇J the report's test finds with power 0.8, as a "
     "fraction of ‖∇J‖"},
    {"mse", "/mse", false, true, false, nullptr,
     "mse: E‖estimate − ∇J‖² over the replicates, in (units of the gradient)²"},
    {"cosine", "/cosine/mean", true, true, false, nullptr,
     "cosine: the mean cosine between one batch estimate and ∇J, in [−1, 1]"},
    {"wrong_direction_fraction", "/cosine/wrong_direction_fraction", false, true, false, nullptr,
     "wrong_direction_fraction: the fraction of batch estimates with a negative cosine to ∇J; "
     "--ci: "
     "Wilson's 95% interval over the replicates"},
    {"noise_scale", "/noise_scale", false, true, true, nullptr,
     "noise_scale: B = N tr Cov / ‖∇J‖², the per-episode variance relative to ‖∇J‖², in episodes; "
     "--ci: the variance's interval times N / ‖∇J‖² (exact truths only)"},
    {"variance_ratio", "/variance/vs_reference/ratio", false, true, false,
     "/variance/vs_reference/ratio_ci95",
     "variance_ratio: tr Cov of the cell over tr Cov of the same estimator without a baseline, on "
     "the "
     "same trajectories (a pure number; below 1: the baseline removes variance), [its 95% "
     "interval, "
     "paired over the replicate blocks]"},
};

double Get(const nlohmann::json& cell, const char* pointer) {
  const nlohmann::json::json_pointer ptr(pointer);
  return cell.contains(ptr) && cell[ptr].is_number() ? cell[ptr].get<double>() : NAN;
}

bool HasInterval(const Metric& m) {
  const std::string name = m.name;
  return m.interval || name == "relative_variance" || name == "noise_scale" ||
         name == "wrong_direction_fraction";
}

// A cell's 95% interval of the metric, (NaN, NaN) where it has none: read from the report, or
// derived from what it holds (the variance's interval scaled by 1/|grad J|^2, times N for the
// noise scale, where the truth is exact; Wilson's interval for a fraction of the replicates).
std::pair<double, double> IntervalOf(const Metric& m, const nlohmann::json& c) {
  auto pair_at = [&](const char* pointer) -> std::pair<double, double> {
    const nlohmann::json::json_pointer ip(pointer);
    if (c.contains(ip) && c[ip].is_array() && c[ip].size() == 2 && c[ip][0].is_number() &&
        c[ip][1].is_number())
      return {c[ip][0].get<double>(), c[ip][1].get<double>()};
    return {NAN, NAN};
  };
  if (m.interval) return pair_at(m.interval);
  const std::string name = m.name;
  if (name == "relative_variance" || name == "noise_scale") {
    if (c.at("truth").value("source", "") != "exact")
      return {NAN, NAN};  // |grad J| has an error of its own
    double g2 = 0;
    for (const nlohmann::json& x : c.at("truth").at("gradient"))
      g2 += x.get<double>() * x.get<double>();
    const auto [lo, hi] = pair_at("/variance/ci95");
    const double k = (name == "noise_scale" ? c.at("batch_size").get<double>() : 1.0) / g2;
    if (!(g2 > 0)) return {NAN, NAN};
    return {lo * k, hi * k};
  }
  if (name == "wrong_direction_fraction") {
    const double p = Get(c, "/cosine/wrong_direction_fraction"), n = Get(c, "/replicates");
    if (!std::isfinite(p) || !(n > 0)) return {NAN, NAN};
    const double z = 1.959963984540054, z2 = z * z;
    const double center = (p + z2 / (2 * n)) / (1 + z2 / n);
    const double half = z * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n);
    return {std::max(0.0, center - half), std::min(1.0, center + half)};
  }
  return {NAN, NAN};
}

std::vector<double> BlockTotals(const nlohmann::json& cell) {
  const nlohmann::json::json_pointer p("/variance/block_totals");
  std::vector<double> out;
  if (cell.contains(p) && cell[p].is_array())
    for (const nlohmann::json& x : cell[p]) out.push_back(x.get<double>());
  return out;
}

struct Entry {
  double value;                      // the metric
  double lo, hi;                     // its 95% interval, NaN if the metric has none
  double variance;                   // tr Cov, for the slope
  double variance_se;                // its standard error, the slope's weight
  bool degenerate;                   // variance at rounding level: no slope point
  bool biased;                       // bias.significant: flagged by the report's family-wise test
  bool inconclusive;                 // the bias test could not test every direction (bias.test)
  std::vector<double> block_totals;  // variance.block_totals: the group's blocks, for paired ties
};

// One table: an env label at one reward offset.
struct Block {
  std::string label;
  double offset;
  double objective = NAN, gradient_norm = NAN;       // the truth's J and ‖∇J‖ at this offset
  std::string truth_source;                          // "exact" or "reference"
  std::vector<std::string> columns;                  // in first-seen order
  std::map<int, std::map<std::string, Entry>> rows;  // N -> column -> entry

  // The best unbiased column of row n, or "" if none.
  std::string Best(int n, bool higher_is_better) const {
    std::string best;
    double best_value = NAN;
    for (const auto& [col, e] : rows.at(n)) {
      if (!std::isfinite(e.value) || e.biased || e.inconclusive) continue;
      if (best.empty() || (higher_is_better ? e.value > best_value : e.value < best_value))
        best = col, best_value = e.value;
    }
    return best;
  }
  // The columns of row n tied with `best`: equal to rounding, or, for a variance-like metric, with
  // a paired 95% interval of their variance ratio that contains 1 (the same replicate blocks).
  // Empty when `best` stands alone.
  std::vector<std::string> TiedWith(int n, const std::string& best, bool variance_like) const {
    std::vector<std::string> tied;
    if (best.empty()) return tied;
    const Entry& b = rows.at(n).at(best);
    for (const auto& [col, e] : rows.at(n)) {
      if (col == best || !std::isfinite(e.value) || e.biased || e.inconclusive) continue;
      bool tie =
          std::abs(e.value - b.value) <= 1e-9 * std::max(std::abs(e.value), std::abs(b.value));
      if (!tie && variance_like && e.variance > 0 && b.variance > 0) {
        const auto p = ComparePaired(e.variance, e.block_totals, b.variance, b.block_totals, 0,
                                     std::vector<double>(e.block_totals.size(), 0.0), 0,
                                     std::vector<double>(b.block_totals.size(), 0.0));
        tie = p && p->ratio_ci.lo <= 1.0 && 1.0 <= p->ratio_ci.hi;
      }
      if (tie) tied.push_back(col);
    }
    if (!tied.empty()) tied.push_back(best);
    return tied;
  }
  // Slope of log tr Cov against log N for a column, weighted by each point's standard error,
  // over the points that have one and are not degenerate.
  std::optional<Slope> VarianceSlope(const std::string& col) const {
    std::vector<double> n, v, se;
    for (const auto& [size, entries] : rows) {
      const auto it = entries.find(col);
      if (it == entries.end()) continue;
      const Entry& e = it->second;
      if (e.degenerate || !(e.variance > 0) || !(e.variance_se > 0) ||
          !std::isfinite(e.variance_se))
        continue;
      n.push_back(size);
      v.push_back(e.variance);
      se.push_back(e.variance_se);
    }
    return WeightedLogLogSlope(n, v, se);
  }
};

std::vector<Block> Collect(const nlohmann::json& report, const TableOptions& o,
                           const Metric& metric) {
  std::vector<Block> blocks;
  const nlohmann::json& cells = report.at("cells");
  for (size_t i = 0; i < cells.size(); ++i) {
    const nlohmann::json& c = cells[i];
    const std::string label = c.at("label").get<std::string>();
    const double offset = c.at("reward_offset").get<double>();
    if ((o.env && *o.env != label) || (o.offset && *o.offset != offset)) continue;
    auto it = std::find_if(blocks.begin(), blocks.end(),
                           [&](const Block& b) { return b.label == label && b.offset == offset; });
    Block& b =
        it != blocks.end() ? *it : blocks.emplace_back(Block{label, offset, NAN, NAN, "", {}, {}});
    if (b.truth_source.empty()) {  // one env and offset: one truth for the whole block
      b.objective = Get(c, "/truth/objective");
      double g2 = 0;
      for (const nlohmann::json& x : c.at("truth").at("gradient"))
        g2 += x.get<double>() * x.get<double>();
      b.gradient_norm = std::sqrt(g2);
      b.truth_source = c.at("truth").value("source", "");
    }
    const std::string col = TableColumn(c);
    if (std::find(b.columns.begin(), b.columns.end(), col) == b.columns.end())
      b.columns.push_back(col);
    const nlohmann::json::json_pointer sig("/bias/significant");
    if (!c.contains(sig) || !c[sig].is_boolean())
      throw ConfigError(fmt::format("cells[{}].bias.significant", i), "expected true or false");
    const bool inconclusive = !std::isfinite(Get(c, "/bias/test/p_value")) ||
                              Get(c, "/bias/test/untested_directions") > 0;
    const nlohmann::json::json_pointer degenerate("/variance/degenerate");
    const auto [lo, hi] = IntervalOf(metric, c);
    b.rows[c.at("batch_size").get<int>()][col] = {
        .value = Get(c, metric.pointer),
        .lo = lo,
        .hi = hi,
        .variance = Get(c, "/variance/total"),
        .variance_se = Get(c, "/variance/stderr"),
        .degenerate = c.contains(degenerate) && c[degenerate] == true,
        .biased = c[sig].get<bool>(),
        .inconclusive = inconclusive,
        .block_totals = BlockTotals(c)};
  }
  return blocks;
}

std::string Format(double x) { return std::isfinite(x) ? fmt::format("{:.4g}", x) : "—"; }

// show_ci: each value with its 95% interval, where the metric has one (variance_ratio always).
std::string Markdown(const std::vector<Block>& blocks, const Metric& metric, bool show_ci) {
  show_ci = show_ci || std::string(metric.name) == "variance_ratio";
  std::string out;
  for (const Block& b : blocks) {
    out += fmt::format("### {} · offset {:g} · {}\n\nJ = {} · ‖∇J‖ = {} ({} truth)\n\n", b.label,
                       b.offset, metric.name, Format(b.objective), Format(b.gradient_norm),
                       b.truth_source);
    std::vector<MarkdownTable::Column> columns{{"N"}};
    for (const auto& col : b.columns) columns.push_back({col});
    MarkdownTable table(std::move(columns));
    for (const auto& [n, entries] : b.rows) {
      const std::string best = (metric.ranks ? b.Best(n, metric.higher_is_better) : std::string());
      const std::vector<std::string> tied = b.TiedWith(n, best, metric.variance_like);
      std::vector<std::string> row{std::to_string(n)};
      for (const auto& col : b.columns) {
        const auto it = entries.find(col);
        std::string text;
        if (it != entries.end()) {
          text = Format(it->second.value);
          if (show_ci && std::isfinite(it->second.lo))
            text += fmt::format(" [{}, {}]", Format(it->second.lo), Format(it->second.hi));
          if (it->second.biased)
            text += " ⚠";
          else if (it->second.inconclusive)
            text += " ?";
          if (std::find(tied.begin(), tied.end(), col) != tied.end())
            text += " ≈";
          else if (col == best)
            text = "**" + text + "**";
        }
        row.push_back(std::move(text));
      }
      table.AddRow(std::move(row));
    }
    std::vector<std::string> slopes{"slope"};
    for (const auto& col : b.columns) {
      const auto slope = b.VarianceSlope(col);
      slopes.push_back(
          slope ? fmt::format("{:.3f} ± {:.3f} ({})", slope->slope, slope->se, slope->points) : "");
    }
    table.AddRow(std::move(slopes));
    out += table.Render();
    out += "\n";
  }
  out +=
      "**bold**: best in the row among cells not flagged, and not tied · ≈: tied for the best "
      "(equal "
      "to rounding, or for a variance the paired 95% interval of the two cells' variance ratio, on "
      "the same replicates, contains 1) · ⚠: bias significant over the whole "
      "report (bias.significant) · ?: bias test inconclusive in some direction · slope: "
      "log–log slope of total variance against N, weighted by the standard errors, ± its "
      "standard error (points used; −1 for independent episodes)\n";
  out += std::string("\n") + metric.legend + "\n";
  return out;
}

std::string Csv(const std::vector<Block>& blocks, const Metric& metric) {
  std::string out = fmt::format(
      "label,reward_offset,batch_size,variant,{},ci95_lo,ci95_hi,biased,inconclusive,best,tied\n",
      metric.name);
  for (const Block& b : blocks)
    for (const auto& [n, entries] : b.rows) {
      const std::string best = (metric.ranks ? b.Best(n, metric.higher_is_better) : std::string());
      const std::vector<std::string> tied = b.TiedWith(n, best, metric.variance_like);
      for (const auto& col : b.columns) {
        const bool is_tied = std::find(tied.begin(), tied.end(), col) != tied.end();
        const auto it = entries.find(col);
        if (it == entries.end()) continue;
        const double v = it->second.value;
        auto number = [](double x) {
          return std::isfinite(x) ? fmt::format("{:.17g}", x) : std::string();
        };
        out += fmt::format("{},{:g},{},{},{},{},{},{},{},{},{}\n", b.label, b.offset, n, col,
                           number(v), number(it->second.lo), number(it->second.hi),
                           it->second.biased ? 1 : 0, it->second.inconclusive ? 1 : 0,
                           col == best && !is_tied ? 1 : 0, is_tied ? 1 : 0);
      }
    }
  return out;
}

std::string Json(const std::vector<Block>& blocks, const Metric& metric) {
  nlohmann::json out = nlohmann::json::array();
  for (const Block& b : blocks) {
    nlohmann::json jb = {{"label", b.label},
                         {"reward_offset", b.offset},
                         {"metric", metric.name},
                         {"legend", metric.legend},
                         {"objective", b.objective},
                         {"gradient_norm", b.gradient_norm},
                         {"truth_source", b.truth_source},
                         {"columns", b.columns},
                         {"rows", nlohmann::json::array()},
                         {"variance_slope", nlohmann::json::array()}};
    for (const auto& [n, entries] : b.rows) {
      const std::string best = metric.ranks ? b.Best(n, metric.higher_is_better) : std::string();
      const std::vector<std::string> tied = b.TiedWith(n, best, metric.variance_like);
      nlohmann::json row = {{"batch_size", n},
                            {"best", tied.empty() ? best : std::string()},
                            {"tied", tied},
                            {"values", nlohmann::json::array()},
                            {"biased", nlohmann::json::array()},
                            {"inconclusive", nlohmann::json::array()}};
      for (const auto& col : b.columns) {
        const auto it = entries.find(col);
        const bool have = it != entries.end() && std::isfinite(it->second.value);
        row["values"].push_back(have ? nlohmann::json(it->second.value) : nlohmann::json());
        if (HasInterval(metric)) {
          const bool ci = it != entries.end() && std::isfinite(it->second.lo);
          row["ci95"].push_back(ci ? nlohmann::json({it->second.lo, it->second.hi})
                                   : nlohmann::json());
        }
        row["biased"].push_back(it != entries.end() && it->second.biased);
        row["inconclusive"].push_back(it != entries.end() && it->second.inconclusive);
      }
      jb["rows"].push_back(row);
    }
    for (const auto& col : b.columns) {
      const auto s = b.VarianceSlope(col);
      jb["variance_slope"].push_back(
          s ? nlohmann::json({{"slope", s->slope}, {"se", s->se}, {"points", s->points}})
            : nlohmann::json());
    }
    out.push_back(jb);
  }
  return out.dump(2) + "\n";
}

}  // namespace

std::string TableColumn(const nlohmann::json& cell) {
  std::string name = cell.at("baseline").get<std::string>();
  if (name == "constant" && cell.contains("baseline_value"))
    name = fmt::format("constant({:g})", cell["baseline_value"].get<double>());
  if (cell.at("reward_to_go").get<bool>()) name += "+rtg";
  return name + AxisColumnTags(cell);  // the estimator axes away from their defaults
}

const char* TableMetrics() {
  return "total_variance, relative_variance, bias_norm, max_z, bias_p_value, detectable_bias, mse, "
         "cosine, wrong_direction_fraction, noise_scale, variance_ratio, decomposition, "
         "variance_by_block";
}

std::string RenderTable(const nlohmann::json& report, const TableOptions& o) {
  if (o.metric == "decomposition")
    return RenderDecompositionTable(report, o);  // a layout of its own
  if (o.metric == "variance_by_block") return RenderByBlockTable(report, o);
  const Metric* metric = nullptr;
  for (const Metric& m : kMetrics)
    if (o.metric == m.name) metric = &m;
  if (!metric)
    throw ConfigError("--metric",
                      "unknown metric \"" + o.metric + "\" (known: " + TableMetrics() + ")");
  if (o.against != "none")
    throw ConfigError("--against",
                      "\"" + o.against +
                          "\": a report holds each cell's paired comparison "
                          "with the same estimator without a baseline only (--against none)");
  const std::vector<Block> blocks = Collect(report, o, *metric);
  if (blocks.empty()) {
    // Say what there is, so that the next try can match.
    std::vector<std::string> labels;
    std::vector<double> offsets;
    for (const nlohmann::json& c : report.at("cells")) {
      const std::string l = c.at("label").get<std::string>();
      const double off = c.at("reward_offset").get<double>();
      if (std::find(labels.begin(), labels.end(), l) == labels.end()) labels.push_back(l);
      if (std::find(offsets.begin(), offsets.end(), off) == offsets.end()) offsets.push_back(off);
    }
    std::string have_labels, have_offsets;
    for (const std::string& l : labels) have_labels += (have_labels.empty() ? "" : ", ") + l;
    for (double off : offsets)
      have_offsets += fmt::format("{}{:g}", have_offsets.empty() ? "" : ", ", off);
    throw ConfigError(o.env ? "--env" : "--offset",
                      fmt::format("no cells match{}{} (the report has labels {}; offsets {})",
                                  o.env ? " --env " + *o.env : "",
                                  o.offset ? fmt::format(" --offset {:g}", *o.offset) : "",
                                  have_labels.empty() ? "none" : have_labels,
                                  have_offsets.empty() ? "none" : have_offsets));
  }
  if (o.format == "md") return Markdown(blocks, *metric, o.ci);
  if (o.format == "csv") return Csv(blocks, *metric);
  if (o.format == "json") return Json(blocks, *metric);
  throw ConfigError("--format", "unknown format \"" + o.format + "\" (known: md, csv, json)");
}

}  // namespace pgvar
