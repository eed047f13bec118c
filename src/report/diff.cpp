#include "report/diff.h"

#include <fmt/format.h>

#include <cmath>
#include <map>
#include <tuple>
#include <utility>
#include <vector>

#include "report/markdown_table.h"
#include "report/table.h"

namespace pgvar {
namespace {

using Key = std::tuple<std::string, int, double, std::string>;  // label, N, offset, column

Key KeyOf(const nlohmann::json& c) {
  return {c.at("label").get<std::string>(), c.at("batch_size").get<int>(),
          c.at("reward_offset").get<double>(), TableColumn(c)};
}

double Num(const nlohmann::json& j) { return j.is_number() ? j.get<double>() : NAN; }

// z of a change in total variance, from the two standard errors.
double VarianceZ(const nlohmann::json& a, const nlohmann::json& b) {
  const double d = Num(b["variance"]["total"]) - Num(a["variance"]["total"]);
  const double se = std::hypot(Num(a["variance"]["stderr"]), Num(b["variance"]["stderr"]));
  return se > 0 ? d / se : (d == 0 ? 0.0 : INFINITY);
}

// The largest |z| over components of a change in the bias vector.
double BiasZ(const nlohmann::json& a, const nlohmann::json& b) {
  const auto& va = a["bias"]["vector"];
  const auto& vb = b["bias"]["vector"];
  const auto& sa = a["bias"]["stderr"];
  const auto& sb = b["bias"]["stderr"];
  if (va.size() != vb.size() || sa.size() != va.size() || sb.size() != vb.size()) return NAN;
  double z = 0;
  for (size_t k = 0; k < va.size(); ++k) {
    const double d = Num(vb[k]) - Num(va[k]);
    const double se = std::hypot(Num(sa[k]), Num(sb[k]));
    if (se > 0) z = std::max(z, std::abs(d) / se);  // no spread in either: not a z
  }
  return z;
}

// "flagged" or "ok", from bias.significant.
std::string Verdict(const nlohmann::json& c) {
  const nlohmann::json::json_pointer p("/bias/significant");
  return c.contains(p) && c[p] == true ? "flagged" : "ok";
}

// Whether a verdict that differs is a change of the cell, not of the family: each report decides
// bias.significant over its own cells (Holm), so a cell with the same p-value can be flagged in a
// small report and not in a large one. A flip counts only when the unflagged side is clearly
// unbiased, p > alpha even before any correction.
bool VerdictChanged(const nlohmann::json& a, const nlohmann::json& ra, const nlohmann::json& b,
                    const nlohmann::json& rb) {
  if (Verdict(a) == Verdict(b)) return false;
  const nlohmann::json& ok = Verdict(a) == "ok" ? a : b;
  const nlohmann::json& report = Verdict(a) == "ok" ? ra : rb;
  const double p = Num(ok["bias"]["test"]["p_value"]);
  const double alpha = Num(report["meta"]["bias_test"]["alpha"]);
  return p > alpha;
}

}  // namespace

DiffResult DiffReports(const nlohmann::json& a, const nlohmann::json& b, double z_threshold) {
  std::map<Key, const nlohmann::json*> in_a, in_b;
  for (const auto& c : a.at("cells")) in_a[KeyOf(c)] = &c;
  for (const auto& c : b.at("cells")) in_b[KeyOf(c)] = &c;
  DiffResult r;
  std::string& out = r.text;
  using Align = MarkdownTable::Align;
  MarkdownTable table({{"label", Align::kLeft},
                       {"N"},
                       {"offset"},
                       {"variant", Align::kLeft},
                       {"variance A"},
                       {"variance B"},
                       {"change"},
                       {"z"},
                       {"bias A"},
                       {"bias B"},
                       {"bias z"},
                       {"verdict", Align::kLeft},
                       {"", Align::kLeft}});
  for (const auto& [key, ca] : in_a) {
    const auto it = in_b.find(key);
    if (it == in_b.end()) continue;
    const nlohmann::json& cb = *it->second;
    ++r.matched;
    const double va = Num((*ca)["variance"]["total"]), vb = Num(cb["variance"]["total"]);
    const double zv = VarianceZ(*ca, cb), zb = BiasZ(*ca, cb);
    const std::string verdict_a = Verdict(*ca), verdict_b = Verdict(cb);
    const bool sig = std::abs(zv) > z_threshold || VerdictChanged(*ca, a, cb, b);
    r.significant += sig;
    const auto& [label, n, offset, column] = key;
    const std::string verdict = verdict_a == verdict_b ? verdict_a : verdict_a + " → " + verdict_b;
    const std::string change = va > 0 ? fmt::format("{:+.1f}%", 100.0 * (vb - va) / va) : "—";
    table.AddRow({label, std::to_string(n), fmt::format("{:g}", offset), column,
                  fmt::format("{:.4g}", va), fmt::format("{:.4g}", vb), change,
                  fmt::format("{:+.2f}", zv), fmt::format("{:.3g}", Num((*ca)["bias"]["norm"])),
                  fmt::format("{:.3g}", Num(cb["bias"]["norm"])), fmt::format("{:.2f}", zb),
                  verdict, sig ? "**changed**" : ""});
  }
  out += table.Render();
  // The cells of one report only, by their keys, so that a reader can find them.
  auto only = [](const std::map<Key, const nlohmann::json*>& here,
                 const std::map<Key, const nlohmann::json*>& there) {
    std::vector<std::string> keys;
    for (const auto& [key, c] : here)
      if (!there.count(key)) {
        const auto& [label, n, offset, column] = key;
        keys.push_back(fmt::format("{} N={} offset={:g} {}", label, n, offset, column));
      }
    return keys;
  };
  const std::vector<std::string> only_a = only(in_a, in_b), only_b = only(in_b, in_a);
  out += fmt::format(
      "\n{} cells matched, {} changed significantly (variance |z| > {:g}, or a bias verdict that "
      "differs); {} only in A, {} only in B.\n",
      r.matched, r.significant, z_threshold, only_a.size(), only_b.size());
  constexpr size_t kListed = 20;
  for (const auto& [name, keys] : {std::pair{"A", &only_a}, std::pair{"B", &only_b}}) {
    if (keys->empty()) continue;
    out += fmt::format("Only in {}:", name);
    for (size_t k = 0; k < std::min(keys->size(), kListed); ++k)
      out += (k ? "; " : " ") + (*keys)[k];
    out += keys->size() > kListed ? fmt::format("; and {} more.\n", keys->size() - kListed) : ".\n";
  }
  out +=
      "\nColumns: variance A and B, tr Cov of the batch estimate in each report; change, B over A "
      "in "
      "percent; z = (B - A) / sqrt(SE_A^2 + SE_B^2) of the total variance, from the two reports' "
      "standard errors; bias A and B, the norm of the mean estimate minus the truth; bias z, the "
      "largest |z| over the components of the change of the bias vector (a description only: over "
      "many components and cells a 4 sigma line on it would flag unchanged cells); verdict, "
      "bias.significant in A (→ B if it differs); **changed**: |z| above the threshold, or a "
      "verdict that differs where the unflagged side has p > alpha.\n";
  return r;
}

}  // namespace pgvar
