#include "config/config.h"

#include <fmt/format.h>

#include <algorithm>
#include <set>

#include "config/json_check.h"
#include "core/rng.h"
#include "default_sweep_text.h"
#include "model/baseline_spec.h"
#include "stats/stats.h"

namespace pgvar {
namespace {

// Replicate and episode indices address 32-bit words of a stream's counter (rng.h).
constexpr int64_t kMaxReplicates = 1'000'000'000;
constexpr int64_t kMaxBatchSize = 1'000'000;
static_assert(kMaxReplicates < static_cast<int64_t>(Stream::kIndexLimit) &&
              kMaxBatchSize < static_cast<int64_t>(Stream::kIndexLimit));

Baseline ParseBaseline(const nlohmann::json& j, const std::string& path) {
  std::string name;
  if (j.is_string()) {
    name = j.get<std::string>();
  } else if (j.is_object()) {
    CheckObject(j, path, {"name", "value"});
    if (!j.contains("name")) throw ConfigError(Join(path, "name"), "required");
    name = String(j["name"], Join(path, "name"));
  } else {
    throw ConfigError(
        path, "expected a baseline name or {\"name\": ..., \"value\": ...}, got " + Describe(j));
  }
  const std::optional<BaselineKind> kind = ParseBaselineName(name);
  if (!kind)
    throw ConfigError(j.is_object() ? Join(path, "name") : path,
                      "unknown baseline \"" + name + "\" (known: " + AllBaselineNames() + ")");
  Baseline b{*kind, 0.0};
  if (*kind == BaselineKind::kConstant) {
    if (!j.is_object() || !j.contains("value"))
      throw ConfigError(
          path, "the constant baseline needs a value: {\"name\": \"constant\", \"value\": 2.5}");
    b.value = Number(j["value"], Join(path, "value"));
  } else if (j.is_object() && j.contains("value")) {
    throw ConfigError(Join(path, "value"), "only the constant baseline takes a value");
  }
  return b;
}

std::vector<Baseline> ParseBaselines(const nlohmann::json& a, const std::string& path) {
  if (!a.is_array() || a.empty()) throw ConfigError(path, "expected a non-empty array");
  std::vector<Baseline> out;
  for (size_t i = 0; i < a.size(); ++i) {
    const Baseline b = ParseBaseline(a[i], Index(path, i));
    if (std::find(out.begin(), out.end(), b) != out.end())
      throw ConfigError(Index(path, i), BaselineLabel(b) + " is listed twice");
    out.push_back(b);
  }
  return out;
}

std::vector<bool> ParseRewardToGo(const nlohmann::json& a, const std::string& path) {
  if (!a.is_array() || a.empty()) throw ConfigError(path, "expected a non-empty array of booleans");
  std::vector<bool> out;
  for (size_t i = 0; i < a.size(); ++i) out.push_back(Boolean(a[i], Index(path, i)));
  return out;
}

// "decompose": true, false, or {"method": "exact" | "nested_mc", "outer": n, "actions": M,
// "continuations": L} (src/stats/decomposition.h). Checked against what `env` can do.
DecomposeSpec ParseDecompose(const nlohmann::json& j, const std::string& path,
                             const EnvModel& env) {
  DecomposeSpec d;
  std::string method;
  if (j.is_boolean()) {
    d.on = j.get<bool>();
  } else if (j.is_object()) {
    CheckObject(j, path, {"method", "outer", "actions", "continuations", "total_episodes"});
    d.on = true;
    if (j.contains("method")) {
      method = String(j["method"], Join(path, "method"));
      if (method != "exact" && method != "nested_mc")
        throw ConfigError(Join(path, "method"),
                          "expected \"exact\" or \"nested_mc\", got \"" + method + "\"");
    }
    if (j.contains("outer")) d.outer = Integer(j["outer"], Join(path, "outer"), 2, 10'000'000);
    if (j.contains("actions"))
      d.actions = static_cast<int>(Integer(j["actions"], Join(path, "actions"), 2, 256));
    if (j.contains("total_episodes"))
      d.total_episodes = Integer(j["total_episodes"], Join(path, "total_episodes"), 2, 100'000'000);
    if (j.contains("continuations"))
      d.continuations =
          static_cast<int>(Integer(j["continuations"], Join(path, "continuations"), 2, 256));
  } else {
    throw ConfigError(path,
                      "expected true, false or {\"method\": ..., \"outer\": ..., \"actions\": ..., "
                      "\"continuations\": ...}, got " +
                          Describe(j));
  }
  if (!d.on) return d;
  std::string why;
  bool exact = false;
  if (env.Oracle() != nullptr) {
    const Result<VarianceDecomposition> d = env.Oracle()->EpisodeDecomposition(EpisodeEstimator{});
    exact = d.has_value();
    why = ReasonOf(d);
  }
  const bool nested = env.SupportsNestedDecomposition();
  if (method == "exact" && !exact)
    throw ConfigError(Join(path, "method"),
                      fmt::format("env \"{}\" has no exact decomposition{}", env.Label(),
                                  why.empty() ? "" : ": " + why));
  if (method == "nested_mc" && !nested)
    throw ConfigError(
        Join(path, "method"),
        fmt::format("env \"{}\" cannot restore its state, which the nested Monte Carlo needs",
                    env.Label()));
  if (!exact && !nested)
    throw ConfigError(
        path, fmt::format("env \"{}\" has neither an exact decomposition nor a restorable state "
                          "for the nested Monte Carlo",
                          env.Label()));
  d.force_nested = method == "nested_mc" || !exact;
  // The branch streams' counter word (src/stats/nested_mc.h) must stay below 2^32.
  const double words =
      1.0 + (static_cast<double>(env.Horizon()) * d.actions + d.actions) * (d.continuations + 1);
  if (d.force_nested && words >= static_cast<double>(Stream::kIndexLimit))
    throw ConfigError(
        path,
        fmt::format("horizon {} x actions {} x continuations {} needs more branch streams than "
                    "the 32-bit counter holds",
                    env.Horizon(), d.actions, d.continuations));
  return d;
}

}  // namespace

namespace {

// Builds the document like nlohmann's own DOM parser, while keeping the JSON path of the value
// being read, so that an error inside the text (a number too large to be finite, say) can be
// reported at its path.
class PathTrackingSax {
 public:
  using json = nlohmann::json;
  explicit PathTrackingSax(json& root) : dom_(root, true) {}

  bool null() { return Counted(), dom_.null(); }
  bool boolean(bool v) { return Counted(), dom_.boolean(v); }
  bool number_integer(json::number_integer_t v) { return Counted(), dom_.number_integer(v); }
  bool number_unsigned(json::number_unsigned_t v) { return Counted(), dom_.number_unsigned(v); }
  bool number_float(json::number_float_t v, const std::string& s) {
    return Counted(), dom_.number_float(v, s);
  }
  bool string(std::string& v) { return Counted(), dom_.string(v); }
  bool binary(json::binary_t& v) { return Counted(), dom_.binary(v); }
  bool start_object(size_t n) {
    std::string path = Here();
    Counted();
    frames_.push_back({.path = std::move(path), .array = false, .next = 0, .key = ""});
    return dom_.start_object(n);
  }
  bool key(std::string& k) {
    frames_.back().key = k;
    return dom_.key(k);
  }
  bool end_object() {
    frames_.pop_back();
    return dom_.end_object();
  }
  bool start_array(size_t n) {
    std::string path = Here();
    Counted();
    frames_.push_back({.path = std::move(path), .array = true, .next = 0, .key = ""});
    return dom_.start_array(n);
  }
  bool end_array() {
    frames_.pop_back();
    return dom_.end_array();
  }
  bool parse_error(size_t, const std::string&, const nlohmann::detail::exception& e) {
    std::string what = e.what();
    if (const size_t at = what.find("] "); at != std::string::npos) what = what.substr(at + 2);
    if (e.id == 406) throw ConfigError(Here(), "expected a finite number (" + what + ")");
    throw ConfigError("", "malformed JSON: " + what);
  }

 private:
  struct Frame {
    std::string path;
    bool array;
    size_t next;  // arrays: index of the next element
    std::string key;
  };
  // The path of the value about to be read.
  std::string Here() const {
    if (frames_.empty()) return "";
    const Frame& f = frames_.back();
    return f.array ? Index(f.path, f.next) : Join(f.path, f.key);
  }
  // A value has been read: an array moves on to its next element.
  void Counted() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().next;
  }

  nlohmann::detail::json_sax_dom_parser<json> dom_;
  std::vector<Frame> frames_;
};

}  // namespace

nlohmann::json ParseJsonText(const std::string& text, const std::string& source) {
  nlohmann::json root;
  PathTrackingSax sax(root);
  try {
    nlohmann::json::sax_parse(text, &sax, nlohmann::json::input_format_t::json, /*strict=*/true,
                              /*ignore_comments=*/true);
  } catch (const ConfigError& e) {
    const std::string what = e.what();
    // Paths inside the document stand on their own; other errors are about the file.
    if (what.rfind("malformed JSON", 0) == 0) throw ConfigError(source, what);
    throw;
  }
  return root;
}

void CheckBaselinesFor(const EnvModel& env, const std::vector<Baseline>& baselines,
                       const std::string& baselines_path, const std::string& env_path) {
  // A baseline the env cannot provide is an error, never a silent fallback.
  for (size_t b = 0; b < baselines.size(); ++b) {
    const BaselineSpec& spec = SpecOf(baselines[b].kind);
    const std::string at = Index(baselines_path, b);
    if (spec.needs_oracle && env.Oracle() == nullptr)
      throw ConfigError(
          at, fmt::format("\"{}\" needs an exact oracle, which env \"{}\" ({}) does not have",
                          spec.name, env.Label(), env_path));
    if (!spec.available) continue;
    const Result<void> available = spec.available(env);
    if (!available) {
      const std::string& why = available.error();
      throw ConfigError(
          at, why.empty() ? fmt::format("\"{}\" needs {}, which env \"{}\" ({}) does not have",
                                        spec.name, spec.requirement, env.Label(), env_path)
                          : fmt::format("\"{}\" needs {}, which env \"{}\" ({}) cannot compute: {}",
                                        spec.name, spec.requirement, env.Label(), env_path, why));
    }
  }
}

// A group keeps, per block of replicates and per variant, the P x P sum of the estimates' outer
// products (src/core/group.h), and the threads one set each: with a network's thousands of
// parameters that is more memory than the machine has. Refused here, before any work, at the
// policy's path; the count of variants is a lower bound (the estimator axes multiply it).
namespace {

void CheckAccumulatorMemory(const EnvModel& env, const SweepConfig::EnvAxes& axes, size_t offsets,
                            const nlohmann::json& spec, const std::string& path) {
  constexpr double kLimitBytes = 4e9;
  const double p = env.NumParams();
  const double variants = static_cast<double>(axes.baselines.size() * axes.reward_to_go.size() *
                                              std::max<size_t>(1, offsets));
  const int blocks = BlockCount(axes.replicates);
  const double bytes = (blocks + 3.0) * variants * 8.0 * p * p;
  if (bytes <= kLimitBytes) return;
  const bool network = spec.is_object() && spec.contains("policy") && spec["policy"].is_object();
  throw ConfigError(
      network ? Join(Join(path, "policy"), "hidden") : path,
      fmt::format("{} parameters: a cell group's accumulators would hold (blocks + threads) x "
                  "variants x P^2 doubles = ({} + 3) x {:g} x {:g}^2 x 8 bytes = {:.3g} GB, past "
                  "pgvar's limit of {:g} GB; use a smaller network or fewer variants",
                  env.NumParams(), blocks, variants, p, bytes / 1e9, kLimitBytes / 1e9));
}

}  // namespace

void CheckSomeCellRuns(const SweepConfig& c) {
  int largest = 0;
  for (int n : c.batch_sizes) largest = std::max(largest, n);
  bool some_baseline = false;
  for (size_t e = 0; e < c.envs.size(); ++e)
    for (const Baseline& b : c.BaselinesOf(e)) some_baseline |= largest >= MinBatchSize(b.kind);
  if (!some_baseline)
    throw ConfigError(
        "batch_sizes",
        fmt::format("every cell would be skipped: the largest batch size is {}, and every "
                    "baseline of every env needs a larger batch",
                    largest));
  std::string first_reason;
  for (size_t e = 0; e < c.envs.size(); ++e)
    for (int n : c.batch_sizes)
      for (const Baseline& b : c.BaselinesOf(e))
        for (bool rtg : c.RewardToGoOf(e))
          for (const Variant& v :
               ExpandAxes({.baseline = b, .reward_to_go = rtg, .offset = 0.0}, c.AxesOf(e))) {
            const std::string why = WhyImpossible(v, *c.envs[e], n);
            if (why.empty()) return;
            if (first_reason.empty()) first_reason = why;
          }
  throw ConfigError("", "every cell would be skipped; the first: " + first_reason);
}

SweepConfig ParseConfig(const nlohmann::json& j) {
  std::vector<std::string> keys = {
      "seed",      "replicates",   "batch_sizes",      "reward_offsets",
      "baselines", "reward_to_go", "sample_estimates", "envs"};
  for (const EstimatorAxis& a : EstimatorAxes()) keys.emplace_back(a.key);  // an axis is one row
  CheckObject(j, "", keys);
  SweepConfig c;
  c.given = j;
  if (j.contains("seed")) c.seed = static_cast<uint64_t>(Integer(j["seed"], "seed", 0, INT64_MAX));
  if (j.contains("replicates"))
    c.replicates = Integer(j["replicates"], "replicates", 2, kMaxReplicates);
  if (j.contains("sample_estimates"))
    c.sample_estimates = Integer(j["sample_estimates"], "sample_estimates", 0, 100000);
  if (j.contains("batch_sizes")) {
    const auto& a = j["batch_sizes"];
    if (!a.is_array() || a.empty())
      throw ConfigError("batch_sizes", "expected a non-empty array of positive integers");
    c.batch_sizes.clear();
    for (size_t i = 0; i < a.size(); ++i) {
      const int n = static_cast<int>(Integer(a[i], Index("batch_sizes", i), 1, kMaxBatchSize));
      if (std::find(c.batch_sizes.begin(), c.batch_sizes.end(), n) != c.batch_sizes.end())
        throw ConfigError(Index("batch_sizes", i), fmt::format("{} is listed twice", n));
      c.batch_sizes.push_back(n);
    }
  }
  if (j.contains("reward_offsets")) {
    c.reward_offsets = NumberArray(j["reward_offsets"], "reward_offsets");
    if (c.reward_offsets.empty())
      throw ConfigError("reward_offsets", "expected at least one offset");
    for (size_t i = 0; i < c.reward_offsets.size(); ++i)  // the same cells twice, under one key
      if (std::find(c.reward_offsets.begin(), c.reward_offsets.begin() + i, c.reward_offsets[i]) !=
          c.reward_offsets.begin() + i)
        throw ConfigError(Index("reward_offsets", i),
                          fmt::format("{} is listed twice", c.reward_offsets[i]));
  }
  if (j.contains("baselines")) c.baselines = ParseBaselines(j["baselines"], "baselines");
  if (j.contains("reward_to_go"))
    c.reward_to_go = ParseRewardToGo(j["reward_to_go"], "reward_to_go");
  {
    nlohmann::json top = j;
    ParseAxisValues(top, "", false, c.axes);
  }
  if (!j.contains("envs")) throw ConfigError("envs", "required: a non-empty array of envs");
  const auto& envs = j["envs"];
  if (!envs.is_array() || envs.empty())
    throw ConfigError("envs", "expected a non-empty array of envs");
  std::set<std::string> labels;
  for (size_t i = 0; i < envs.size(); ++i) {
    const std::string path = Index("envs", i);
    // The env's own "replicates" and "baselines" (SweepConfig::EnvAxes) are taken out before its
    // parser sees the object.
    nlohmann::json spec = envs[i];
    SweepConfig::EnvAxes axes{.replicates = c.replicates,
                              .baselines = c.baselines,
                              .sample_estimates = c.sample_estimates,
                              .reward_to_go = c.reward_to_go,
                              .axes = c.axes};
    // The estimator axes an env gives replace the top-level ones, key by key; `axis_paths` says
    // where each came from, for the messages of CheckAxesFor.
    std::vector<std::string> axis_paths;
    for (const EstimatorAxis& a : EstimatorAxes()) {
      const std::string key(a.key);
      axis_paths.push_back(spec.is_object() && spec.contains(key) ? Join(path, key) : key);
    }
    ParseAxisValues(spec, path, true, axes.axes);
    if (spec.is_object() && spec.contains("reward_to_go")) {
      axes.reward_to_go = ParseRewardToGo(spec["reward_to_go"], Join(path, "reward_to_go"));
      spec.erase("reward_to_go");
    }
    if (spec.is_object() && spec.contains("sample_estimates")) {
      axes.sample_estimates =
          Integer(spec["sample_estimates"], Join(path, "sample_estimates"), 0, 100000);
      spec.erase("sample_estimates");
    }
    nlohmann::json decompose;
    if (spec.is_object() && spec.contains("decompose")) {
      decompose = spec["decompose"];
      spec.erase("decompose");
    }
    std::string baselines_path = "baselines";
    if (spec.is_object() && spec.contains("replicates")) {
      axes.replicates = Integer(spec["replicates"], Join(path, "replicates"), 2, kMaxReplicates);
      spec.erase("replicates");
    }
    if (spec.is_object() && spec.contains("baselines")) {
      baselines_path = Join(path, "baselines");
      axes.baselines = ParseBaselines(spec["baselines"], baselines_path);
      spec.erase("baselines");
    }
    std::unique_ptr<EnvModel> env = MakeEnv(spec, path);
    if (!labels.insert(env->Label()).second)
      throw ConfigError(Join(path, "label"),
                        "label \"" + env->Label() + "\" is used by another env");
    CheckBaselinesFor(*env, axes.baselines, baselines_path, path);
    if (!decompose.is_null())
      axes.decompose = ParseDecompose(decompose, Join(path, "decompose"), *env);
    CheckAxesFor(*env, axes.axes, axis_paths, path);
    CheckAccumulatorMemory(*env, axes, c.reward_offsets.size(), spec, path);
    c.envs.push_back(std::move(env));
    c.env_axes.push_back(std::move(axes));
  }
  return c;
}

const char* DefaultSweepConfig() { return detail::kDefaultSweepText; }

}  // namespace pgvar
