#include "report/report_checks.h"

#include <fmt/format.h>

#include <cmath>
#include <map>

#include "config/json_check.h"
#include "report/table.h"

namespace pgvar {
namespace {

// One cell, or the report's top level, with the path of what is being checked.
class Checker {
 public:
  Checker(const nlohmann::json& node, std::string where, std::string path)
      : node_(node), where_(std::move(where)), path_(std::move(path)) {}

  // The value at the JSON pointer, or nullptr if absent or null (optional fields).
  const nlohmann::json* At(const char* pointer) const {
    const nlohmann::json::json_pointer p(pointer);
    if (!node_.contains(p) || node_[p].is_null()) return nullptr;
    return &node_[p];
  }

  [[noreturn]] void Fail(const char* pointer, const std::string& what) const {
    std::string p = path_;
    for (char c : std::string(pointer)) p += c == '/' ? '.' : c;
    if (path_.empty() && !p.empty() && p[0] == '.') p.erase(0, 1);
    throw ConfigError(where_.empty() ? p : where_ + ": " + p, what);
  }

  // A number in [lo, hi], if present.
  void InRange(const char* pointer, double lo, double hi, const char* what) const {
    if (const nlohmann::json* v = At(pointer)) {
      const double x = v->get<double>();
      if (!(x >= lo && x <= hi))
        Fail(pointer,
             hi == INFINITY
                 ? fmt::format("expected {} >= {:g}, got {}", what, lo, v->dump())
                 : fmt::format("expected {} in [{:g}, {:g}], got {}", what, lo, hi, v->dump()));
    }
  }
  // Every number of an array at least `lo`, if present.
  void EachAtLeast(const char* pointer, double lo, const char* what) const {
    if (const nlohmann::json* v = At(pointer))
      for (size_t k = 0; k < v->size(); ++k)
        if (!((*v)[k].get<double>() >= lo))
          Fail(pointer, fmt::format("expected every {} >= {:g}, got {} at [{}]", what, lo,
                                    (*v)[k].dump(), k));
  }
  // An array as long as the parameter vector, if present.
  void Length(const char* pointer, size_t params) const {
    if (const nlohmann::json* v = At(pointer); v && v->size() != params)
      Fail(pointer, fmt::format("has {} components, but the cell's truth.gradient has {} (one per "
                                "policy parameter)",
                                v->size(), params));
  }

 private:
  const nlohmann::json& node_;
  std::string where_, path_;
};

void CheckCell(const nlohmann::json& c, const std::string& where, const std::string& path) {
  const Checker k(c, where, path);
  k.InRange("/batch_size", 1, INFINITY, "a batch size");
  k.InRange("/replicates", 2, INFINITY, "a replicate count (a variance needs two)");
  const size_t params = c["truth"]["gradient"].size();
  if (params == 0)
    k.Fail("/truth/gradient", "expected one component per policy parameter, got none");
  for (const char* v :
       {"/mean_gradient", "/truth/stderr", "/bias/vector", "/bias/stderr",
        "/variance/per_component", "/truth_of_estimator/mean", "/truth_of_estimator/bias"})
    k.Length(v, params);
  if (const nlohmann::json* samples = k.At("/samples"))
    for (size_t s = 0; s < samples->size(); ++s)
      if ((*samples)[s].size() != params)
        k.Fail("/samples",
               fmt::format("[{}] has {} components, but the cell's truth.gradient has {}", s,
                           (*samples)[s].size(), params));
  k.InRange("/truth/objective_stderr", 0, INFINITY, "a standard error");
  k.EachAtLeast("/truth/stderr", 0, "standard error");
  k.EachAtLeast("/bias/stderr", 0, "standard error");
  k.InRange("/bias/norm", 0, INFINITY, "a norm");
  k.InRange("/bias/detectable", 0, INFINITY,
            "a detectable bias (a fraction of the norm of the gradient)");
  k.InRange("/bias/test/p_value", 0, 1, "a p-value");
  k.InRange("/bias/test/df", 0, INFINITY, "degrees of freedom");
  k.InRange("/bias/test/untested_directions", 0, INFINITY, "a count");
  k.InRange("/variance/total", 0, INFINITY, "a total variance");
  k.EachAtLeast("/variance/per_component", 0, "variance");
  k.EachAtLeast("/variance/block_totals", 0, "block's total variance");
  k.InRange("/variance/stderr", 0, INFINITY, "a standard error");
  k.InRange("/variance/exact_total", 0, INFINITY, "a total variance");
  if (const nlohmann::json* ci = k.At("/variance/ci95")) {
    if (ci->size() != 2)
      k.Fail("/variance/ci95", fmt::format("expected [lo, hi], got {} numbers", ci->size()));
    if (!((*ci)[0].get<double>() <= (*ci)[1].get<double>()))
      k.Fail("/variance/ci95", fmt::format("expected lo <= hi, got {}", ci->dump()));
    if (!((*ci)[0].get<double>() >= 0))
      k.Fail("/variance/ci95", fmt::format("expected lo >= 0, got {}", ci->dump()));
  }
  k.InRange("/variance/vs_reference/ratio", 0, INFINITY, "a variance ratio");
  for (const char* ci :
       {"/variance/vs_reference/ratio_ci95", "/variance/vs_reference/mse_difference_ci95"})
    if (const nlohmann::json* v = k.At(ci))
      if (v->size() != 2 || ((*v)[0].is_number() && (*v)[1].is_number() &&
                             !((*v)[0].get<double>() <= (*v)[1].get<double>())))
        k.Fail(ci, fmt::format("expected [lo, hi] with lo <= hi, got {}", v->dump()));
  k.InRange("/relative_variance", 0, INFINITY, "a relative variance");
  k.InRange("/noise_scale", 0, INFINITY, "a noise scale");
  k.InRange("/mse", 0, INFINITY, "a mean squared error");
  // A cosine of an estimate parallel to the gradient rounds to 1 + 2^-52 at times.
  k.InRange("/cosine/mean", -1 - 1e-12, 1 + 1e-12, "a cosine");
  k.InRange("/cosine/wrong_direction_fraction", 0, 1, "a fraction");
  k.InRange("/throughput/seconds", 0, INFINITY, "a time");
}

// What makes a cell this cell: its label, N, offset and estimator, every number exact (as JSON
// writes it: shortest round trip), so that offsets 1e6 and 1e6 + 1 are two cells.
std::string KeyText(const nlohmann::json& c) {
  nlohmann::json key = nlohmann::json::object();
  for (const char* k : {"label", "batch_size", "reward_offset", "baseline", "baseline_value",
                        "reward_to_go", "gae_lambda", "estimator_discount", "discount_weighting",
                        "normalize_advantages", "estimator"})
    if (c.contains(k)) key[k] = c[k];
  return fmt::format("{} N={} offset={} {} ({})", c["label"].get<std::string>(),
                     c["batch_size"].get<int64_t>(), c["reward_offset"].dump(), TableColumn(c),
                     key.dump());
}

}  // namespace

void CheckReportMeaning(const nlohmann::json& report, const std::string& where) {
  const Checker top(report, where, "");
  top.InRange("/meta/threads", 1, INFINITY, "a thread count");
  top.InRange("/meta/seconds", 0, INFINITY, "a time");
  top.InRange("/meta/bias_test/alpha", 0, 1, "a level");
  top.InRange("/meta/bias_test/detectable_power", 0, 1, "a power");
  top.InRange("/meta/bias_test/tests", 0, INFINITY, "a count");
  top.InRange("/meta/bias_test/flagged", 0, INFINITY, "a count");
  std::map<std::string, size_t> seen;
  const nlohmann::json& cells = report["cells"];
  for (size_t i = 0; i < cells.size(); ++i) {
    const std::string path = Index("cells", i);
    CheckCell(cells[i], where, path);
    const std::string key = KeyText(cells[i]);
    if (const auto [it, fresh] = seen.emplace(key, i); !fresh)
      Checker(cells[i], where, path)
          .Fail("", fmt::format("is the cell {} again (also cells[{}])", key, it->second));
  }
  const nlohmann::json& skipped = report["skipped"];
  for (size_t i = 0; i < skipped.size(); ++i) {
    const Checker k(skipped[i], where, Index("skipped", i));
    k.InRange("/batch_size", 1, INFINITY, "a batch size");
    if (skipped[i]["reason"].get<std::string>().empty())
      k.Fail("/reason", "expected why the cell was skipped");
  }
}

}  // namespace pgvar
