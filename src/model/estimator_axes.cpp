#include "model/estimator_axes.h"

#include <fmt/format.h>

#include <array>
#include <cmath>

#include "config/json_check.h"
#include "model/env_model.h"

namespace pgvar {
namespace {

nlohmann::json NullList() { return nlohmann::json::array({nullptr}); }

double NumberIn(const nlohmann::json& j, const std::string& path, double lo, bool lo_open,
                double hi) {
  const double x = Number(j, path);
  if (x > hi || x < lo || (lo_open && x == lo))
    throw ConfigError(path, fmt::format("expected a number in {}{:g}, {:g}] or null, got {}",
                                        lo_open ? "(" : "[", lo, hi, x));
  return x;
}

std::string Tag(const char* prefix, double x) { return fmt::format("+{}{:g}", prefix, x); }

// ---- gae_lambda: a number in [0, 1], or null (unused) ----
nlohmann::json ParseLambda(const nlohmann::json& j, const std::string& path) {
  if (j.is_null()) return nullptr;
  return NumberIn(j, path, 0.0, false, 1.0);
}
void ApplyLambda(const nlohmann::json& x, Variant& v) {
  v.gae_lambda = x.is_null() ? std::nullopt : std::optional<double>(x.get<double>());
}
nlohmann::json ReportLambda(const Variant& v, double) {
  return v.gae_lambda ? nlohmann::json(*v.gae_lambda) : nlohmann::json();
}
std::string TagLambda(const nlohmann::json& c) {
  const auto it = c.find("gae_lambda");
  return it != c.end() && it->is_number() ? Tag("gae", it->get<double>()) : "";
}

// ---- estimator_discount: gamma' in (0, 1], or null (the env's own) ----
nlohmann::json ParseDiscount(const nlohmann::json& j, const std::string& path) {
  if (j.is_null()) return nullptr;
  return NumberIn(j, path, 0.0, true, 1.0);
}
void ApplyDiscount(const nlohmann::json& x, Variant& v) {
  v.estimator_discount = x.is_null() ? std::nullopt : std::optional<double>(x.get<double>());
}
nlohmann::json ReportDiscount(const Variant& v, double env_discount) {
  return v.estimator_discount.value_or(env_discount);
}
// Tagged when it differs from the env's discount (which CheckAxesFor keeps from being listed
// under two names).
std::string TagDiscount(const nlohmann::json& c) {
  const auto it = c.find("estimator_discount");
  if (it == c.end() || !it->is_number()) return "";
  double own = 1.0;
  if (c.contains("env_params") && c["env_params"].is_object() &&
      c["env_params"].contains("discount") && c["env_params"]["discount"].is_number())
    own = c["env_params"]["discount"].get<double>();
  return it->get<double>() == own ? "" : Tag("disc", it->get<double>());
}

// ---- discount_weighting: "textbook" or "common" ----
nlohmann::json ParseWeighting(const nlohmann::json& j, const std::string& path) {
  const std::string s = j.is_string() ? j.get<std::string>() : "";
  if (s != "textbook" && s != "common")
    throw ConfigError(path, "expected \"textbook\" or \"common\", got " + Describe(j));
  return s;
}
void ApplyWeighting(const nlohmann::json& x, Variant& v) {
  v.discount_weighting = x == "common" ? DiscountWeighting::kCommon : DiscountWeighting::kTextbook;
}
nlohmann::json ReportWeighting(const Variant& v, double) {
  return v.discount_weighting == DiscountWeighting::kCommon ? "common" : "textbook";
}
std::string TagWeighting(const nlohmann::json& c) {
  return c.value("discount_weighting", std::string("textbook")) == "common" ? "+common" : "";
}

// ---- normalize_advantages: true or false ----
nlohmann::json ParseNormalize(const nlohmann::json& j, const std::string& path) {
  return Boolean(j, path);
}
void ApplyNormalize(const nlohmann::json& x, Variant& v) { v.normalize_advantages = x.get<bool>(); }
nlohmann::json ReportNormalize(const Variant& v, double) { return v.normalize_advantages; }
std::string TagNormalize(const nlohmann::json& c) {
  return c.value("normalize_advantages", false) ? "+norm" : "";
}

// ---- estimators: "score_function" or "all_action" ----
nlohmann::json ParseEstimator(const nlohmann::json& j, const std::string& path) {
  const std::string s = j.is_string() ? j.get<std::string>() : "";
  if (s != "score_function" && s != "all_action")
    throw ConfigError(path, "expected \"score_function\" or \"all_action\", got " + Describe(j));
  return s;
}
void ApplyEstimator(const nlohmann::json& x, Variant& v) {
  v.estimator = x == "all_action" ? EstimatorKind::kAllAction : EstimatorKind::kScoreFunction;
}
nlohmann::json ReportEstimator(const Variant& v, double) {
  return v.estimator == EstimatorKind::kAllAction ? "all_action" : "score_function";
}
std::string TagEstimator(const nlohmann::json& c) {
  return c.value("estimator", std::string("score_function")) == "all_action" ? "+all_action" : "";
}

const std::array<EstimatorAxis, 5> kAxes = {{
    {.key = "gae_lambda",
     .field = "gae_lambda",
     .off_default = "gae_lambda",
     .default_list = NullList,
     .parse = ParseLambda,
     .apply = ApplyLambda,
     .report = ReportLambda,
     .tag = TagLambda},
    {.key = "estimator_discount",
     .field = "estimator_discount",
     .off_default = "estimator_discount",
     .default_list = NullList,
     .parse = ParseDiscount,
     .apply = ApplyDiscount,
     .report = ReportDiscount,
     .tag = TagDiscount},
    {.key = "discount_weighting",
     .field = "discount_weighting",
     .off_default = "discount_weighting \"common\"",
     .default_list = [] { return nlohmann::json::array({"textbook"}); },
     .parse = ParseWeighting,
     .apply = ApplyWeighting,
     .report = ReportWeighting,
     .tag = TagWeighting},
    {.key = "normalize_advantages",
     .field = "normalize_advantages",
     .off_default = "normalize_advantages",
     .default_list = [] { return nlohmann::json::array({false}); },
     .parse = ParseNormalize,
     .apply = ApplyNormalize,
     .report = ReportNormalize,
     .tag = TagNormalize},
    {.key = "estimators",
     .field = "estimator",
     .off_default = "all_action",
     .default_list = [] { return nlohmann::json::array({"score_function"}); },
     .parse = ParseEstimator,
     .apply = ApplyEstimator,
     .report = ReportEstimator,
     .tag = TagEstimator},
}};

size_t AxisIndex(std::string_view key) {
  for (size_t a = 0; a < kAxes.size(); ++a)
    if (kAxes[a].key == key) return a;
  return kAxes.size();
}

}  // namespace

std::span<const EstimatorAxis> EstimatorAxes() { return kAxes; }

std::string AxesOffDefault() {
  std::string out;
  for (size_t a = 0; a < kAxes.size(); ++a)
    out += std::string(a == 0                  ? ""
                       : a + 1 == kAxes.size() ? " or "
                                               : ", ") +
           std::string(kAxes[a].off_default);
  return out;
}

bool IsValueSource(BaselineKind k) {
  return k == BaselineKind::kValue || k == BaselineKind::kFittedValue ||
         k == BaselineKind::kFittedValueSameBatch || k == BaselineKind::kTime;
}

AxisValues DefaultAxisValues() {
  AxisValues out;
  for (const EstimatorAxis& a : kAxes) {
    std::vector<nlohmann::json> list;
    for (const auto& x : a.default_list()) list.push_back(x);
    out.push_back(std::move(list));
  }
  return out;
}

void ParseAxisValues(nlohmann::json& j, const std::string& path, bool erase, AxisValues& values) {
  if (!j.is_object()) return;
  for (size_t a = 0; a < kAxes.size(); ++a) {
    const std::string key(kAxes[a].key);
    if (!j.contains(key)) continue;
    const std::string at = Join(path, key);
    const nlohmann::json& list = j[key];
    if (!list.is_array() || list.empty()) throw ConfigError(at, "expected a non-empty array");
    std::vector<nlohmann::json> out;
    for (size_t i = 0; i < list.size(); ++i) {
      nlohmann::json x = kAxes[a].parse(list[i], Index(at, i));
      for (const auto& y : out)
        if (y == x) throw ConfigError(Index(at, i), x.dump() + " is listed twice");
      out.push_back(std::move(x));
    }
    values[a] = std::move(out);
    if (erase) j.erase(key);
  }
}

void CheckAxesFor(const EnvModel& env, AxisValues& values,
                  const std::vector<std::string>& axis_paths, const std::string& env_path) {
  const size_t est = AxisIndex("estimators"), disc = AxisIndex("estimator_discount");
  for (size_t i = 0; i < values[est].size(); ++i)
    if (values[est][i] == "all_action" && !env.ActionValues())
      throw ConfigError(
          Index(axis_paths[est], i),
          fmt::format("\"all_action\" needs the oracle's Q_t(s, a) ({}), "
                      "which env \"{}\" ({}) does not have",
                      EnvNamesWhere([](const EnvModel& e) { return e.ActionValues().has_value(); }),
                      env.Label(), env_path));
  bool null_listed = false;
  for (const auto& x : values[disc]) null_listed |= x.is_null();
  for (size_t i = 0; i < values[disc].size(); ++i)
    if (null_listed && values[disc][i].is_number() &&
        values[disc][i].get<double>() == env.Discount())
      throw ConfigError(Index(axis_paths[disc], i),
                        fmt::format("{:g} is the discount of env \"{}\" ({}), which null already "
                                    "means: the two would be one cell",
                                    env.Discount(), env.Label(), env_path));
  // The env's own discount is written null: one estimator, one cell, on the batch sums. (Taken
  // as a gamma' of the direct path, it would subtract a constant or loo baseline from the return
  // from t, gamma^t (G_t - b), where the sums subtract it from the return from 0, gamma^t G_t - b:
  // a different estimator under the same label.)
  for (nlohmann::json& x : values[disc])
    if (x.is_number() && x.get<double>() == env.Discount()) x = nullptr;
}

std::vector<Variant> ExpandAxes(const Variant& base, const AxisValues& values) {
  std::vector<Variant> out = {base};
  for (size_t a = 0; a < kAxes.size(); ++a) {
    std::vector<Variant> next;
    for (const Variant& v : out)
      for (const nlohmann::json& x : values[a]) {
        Variant w = v;
        kAxes[a].apply(x, w);
        next.push_back(w);
      }
    out = std::move(next);
  }
  return out;
}

std::string WhyImpossible(const Variant& v, const EnvModel& env, int n) {
  const BaselineKind k = v.baseline.kind;
  const std::string_view name = BaselineName(k);
  if (n < MinBatchSize(k))
    return fmt::format("{} needs a batch of at least {} episodes", name, MinBatchSize(k));
  if (v.OnSumsPath()) return "";
  if (v.estimator == EstimatorKind::kAllAction) {
    if (k != BaselineKind::kNone || !v.reward_to_go || v.gae_lambda || v.estimator_discount ||
        v.discount_weighting != DiscountWeighting::kTextbook || v.normalize_advantages)
      return "all_action marginalises the action with the oracle's Q_t: it takes no baseline, "
             "discount or normalisation, and its one cell is baseline none with reward_to_go true";
    return "";
  }
  if (!v.reward_to_go)
    return "gae_lambda, estimator_discount, discount_weighting \"common\" and "
           "normalize_advantages are per-step weightings: they apply to reward-to-go cells";
  if (k == BaselineKind::kBatchMean || k == BaselineKind::kOptimal ||
      k == BaselineKind::kOptimalBatch)
    return fmt::format(
        "the {} baseline is not implemented with gae_lambda, estimator_discount, "
        "discount_weighting \"common\" or normalize_advantages",
        name);
  if (v.gae_lambda && !IsValueSource(k))
    return fmt::format(
        "gae_lambda needs a per-step value baseline (value, fitted_value, "
        "fitted_value_same_batch or time), not {}",
        name);
  if (v.normalize_advantages && static_cast<double>(n) * env.Horizon() < 2)
    return "normalize_advantages standardises the weights over the batch's steps: with a single "
           "step (N = 1 on a one-step env) the standard deviation is 0/0";
  return "";
}

void WriteAxisFields(const Variant& v, double env_discount, nlohmann::json& cell) {
  for (const EstimatorAxis& a : kAxes) cell[std::string(a.field)] = a.report(v, env_discount);
}

std::string AxisColumnTags(const nlohmann::json& cell) {
  std::string out;
  for (const EstimatorAxis& a : kAxes) out += a.tag(cell);
  return out;
}

}  // namespace pgvar
