#include "train/train_config.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "config/json_check.h"
#include "model/estimator_axes.h"

namespace pgvar {
namespace {

// Past these a training is no longer "a few seconds to a minute" and is surely a typo.
constexpr int64_t kMaxIterations = 10'000'000;
constexpr int64_t kMaxSeeds = 100'000;
constexpr int64_t kMaxEvalEpisodes = 10'000'000;

std::vector<double> ParseLearningRates(const nlohmann::json& a, const std::string& path) {
  std::vector<double> out = NumberArray(a, path);
  if (out.empty()) throw ConfigError(path, "expected at least one learning rate");
  for (size_t i = 0; i < out.size(); ++i) {
    const std::string at = Index(path, i);
    if (!(out[i] > 0)) throw ConfigError(at, fmt::format("expected a number > 0, got {}", out[i]));
    if (std::find(out.begin(), out.begin() + i, out[i]) != out.begin() + i)
      throw ConfigError(at, fmt::format("{} is listed twice", out[i]));
  }
  return out;
}

TrainSettings ParseSettings(const nlohmann::json& t, int largest_n) {
  const std::string path = "train";
  if (!t.is_object()) throw ConfigError(path, "expected an object, got " + Describe(t));
  CheckObject(t, path,
              {"iterations", "learning_rates", "optimizer", "seeds", "target", "eval_every",
               "eval_episodes", "budget_episodes"});
  TrainSettings s;
  if (t.contains("budget_episodes")) {
    if (t.contains("iterations"))
      throw ConfigError(
          "train.iterations",
          "not with budget_episodes, which sets the iterations at each N (budget / N)");
    s.budget_episodes = Integer(t["budget_episodes"], "train.budget_episodes", largest_n,
                                kMaxIterations * largest_n);
  }
  if (t.contains("iterations"))
    s.iterations =
        static_cast<int>(Integer(t["iterations"], "train.iterations", 1, kMaxIterations));
  if (t.contains("learning_rates"))
    s.learning_rates = ParseLearningRates(t["learning_rates"], "train.learning_rates");
  if (t.contains("optimizer")) {
    const std::string o = String(t["optimizer"], "train.optimizer");
    if (o == "adam")
      s.optimizer = Optimizer::kAdam;
    else if (o != "sgd")
      throw ConfigError("train.optimizer", "expected \"sgd\" or \"adam\", got \"" + o + "\"");
  }
  if (t.contains("seeds"))  // two at least: the curves carry a confidence interval over seeds
    s.seeds = static_cast<int>(Integer(t["seeds"], "train.seeds", 2, kMaxSeeds));
  if (t.contains("target")) {
    s.target = Number(t["target"], "train.target");
    if (!(s.target > 0 && s.target <= 1))
      throw ConfigError("train.target",
                        fmt::format("expected a fraction in (0, 1], got {}", s.target));
  }
  const int longest = s.budget_episodes ? s.IterationsAt(1) : s.iterations;
  if (t.contains("eval_every"))
    s.eval_every =
        static_cast<int>(Integer(t["eval_every"], "train.eval_every", 1, std::max(1, longest)));
  s.eval_every = std::min(
      s.eval_every, std::max(1, s.budget_episodes ? s.IterationsAt(largest_n) : s.iterations));
  if (t.contains("eval_episodes"))
    s.eval_episodes = Integer(t["eval_episodes"], "train.eval_episodes", 2, kMaxEvalEpisodes);
  return s;
}

}  // namespace

const char* OptimizerName(Optimizer o) { return o == Optimizer::kAdam ? "adam" : "sgd"; }

int TrainSettings::EvalEveryAt(int n, int largest_n) const {
  if (!budget_episodes) return eval_every;
  return std::max(1,
                  static_cast<int>(std::lround(static_cast<double>(eval_every) * largest_n / n)));
}

namespace {

// Training follows the score-function estimators of the batch-sums path only (the rollout's
// direct path, for the estimator axes, is not wired into a training step), and the variance
// decomposition belongs to the sweep: a config asking for either is refused, not ignored.
void RefuseWhatTrainingDoesNotFollow(const nlohmann::json& sweep, const SweepConfig& c) {
  const AxisValues defaults = DefaultAxisValues();
  const auto axes = EstimatorAxes();
  for (size_t e = 0; e < c.envs.size(); ++e) {
    const nlohmann::json& spec = sweep["envs"][e];
    if (spec.contains("decompose"))
      throw ConfigError(Join(Index("envs", e), "decompose"),
                        "pgvar train does not decompose the variance (pgvar sweep does)");
    const AxisValues& values = c.AxesOf(e);
    for (size_t a = 0; a < axes.size(); ++a) {
      if (values[a] == defaults[a]) continue;
      const std::string key(axes[a].key);
      std::string keys;
      for (const EstimatorAxis& x : axes) keys += (keys.empty() ? "" : ", ") + std::string(x.key);
      throw ConfigError(
          spec.contains(key) ? Join(Index("envs", e), key) : key,
          "pgvar train follows the score-function estimator with every estimator axis at "
          "its default (" +
              keys + ": src/train/TRAIN_NOTES.md); sweep it instead");
    }
  }
}

}  // namespace

TrainConfig ParseTrainConfig(const nlohmann::json& j) {
  if (!j.is_object()) throw ConfigError("", "expected a config object, got " + Describe(j));
  if (!j.contains("train"))
    throw ConfigError("train",
                      "required: {\"iterations\": ..., \"learning_rates\": [...], ...} "
                      "(src/train/TRAIN_NOTES.md)");
  nlohmann::json sweep = j;
  sweep.erase("train");
  // An env's own learning rates are the training's: taken out before the sweep's parser sees it.
  std::vector<std::vector<double>> env_rates;
  if (sweep.contains("envs") && sweep["envs"].is_array())
    for (size_t e = 0; e < sweep["envs"].size(); ++e) {
      nlohmann::json& spec = sweep["envs"][e];
      env_rates.emplace_back();
      if (!spec.is_object() || !spec.contains("learning_rates")) continue;
      env_rates.back() =
          ParseLearningRates(spec["learning_rates"], Join(Index("envs", e), "learning_rates"));
      spec.erase("learning_rates");
    }
  TrainConfig c{ParseConfig(sweep), {}};
  RefuseWhatTrainingDoesNotFollow(sweep, c.sweep);
  c.sweep.given = j;
  CheckSomeCellRuns(c.sweep);
  const int largest_n = *std::max_element(c.sweep.batch_sizes.begin(), c.sweep.batch_sizes.end());
  c.train = ParseSettings(j["train"], largest_n);
  c.train.env_learning_rates = std::move(env_rates);
  for (size_t e = 0; e < c.sweep.envs.size(); ++e) {
    const EnvModel& env = *c.sweep.envs[e];
    const std::string at = Index("envs", e);
    if (!env.WithPolicyParams(env.PolicyParams()))
      throw ConfigError(
          at, fmt::format("env \"{}\" ({}) cannot be trained: it cannot change its policy "
                          "parameters",
                          env.Label(), env.Name()));
    if (!env.Oracle() && !env.SupportsEvaluate())
      throw ConfigError(at,
                        fmt::format("env \"{}\" ({}) has neither an exact oracle nor a Monte Carlo "
                                    "evaluation of J",
                                    env.Label(), env.Name()));
  }
  return c;
}

}  // namespace pgvar
