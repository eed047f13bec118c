#include "cli/fdcheck.h"

#include <fmt/format.h>

#include <chrono>
#include <cmath>
#include <limits>

#include "config/json_check.h"
#include "core/group.h"
#include "model/stream_key.h"
#include "report/json_num.h"
#include "report/markdown_table.h"
#include "stats/stats.h"

namespace pgvar {
namespace {

// A network policy's spec in a few words: "mlp [64, 64] tanh gaussian".
std::string PolicySummary(const nlohmann::json& p) {
  return fmt::format("{} {} {} {}", p.value("type", "?"),
                     p.value("hidden", nlohmann::json()).dump(), p.value("activation", "?"),
                     p.value("head", "?"));
}

double ZScore(double a, double b, double se) {
  if (se > 0) return (a - b) / se;
  return a == b ? 0.0 : std::numeric_limits<double>::infinity();
}

FdCheckEnv CheckOne(const EnvModel& env, uint64_t seed, const FdCheckOptions& o) {
  const auto start = std::chrono::steady_clock::now();
  FdCheckEnv out;
  out.name = env.Name();
  out.label = env.Label();
  out.params = env.Params();
  const int dim = env.NumParams();
  const Eigen::VectorXd theta = env.PolicyParams();
  const std::vector<std::string> names = env.ParamNames();

  // The score-function gradient: the sweep's estimator, reward-to-go with the time baseline.
  GroupPlan plan;
  plan.key = {seed, EnvStreamHash("fdcheck|score", env.Name(), out.params)};
  plan.batch_size =
      static_cast<int>(std::clamp<int64_t>(o.score_batch, 2, std::max<int64_t>(2, o.episodes)));
  plan.replicates = std::max<int64_t>(2, (o.episodes + plan.batch_size - 1) / plan.batch_size);
  plan.threads = o.threads;
  plan.variants = {Variant{.baseline = {BaselineKind::kTime}, .reward_to_go = true, .offset = 0.0}};
  plan.optimal_b = {0.0};
  plan.truths = {Eigen::VectorXd::Zero(dim)};
  plan.needs = NeedsOf(plan.variants);
  plan.fit_states = env.TabularStates();
  const GroupResult score = env.Run(plan);
  const GradientAccumulator& acc = score.variants[0].all;
  const Eigen::VectorXd sf = acc.Mean();
  const Eigen::VectorXd sf_se =
      (acc.Covariance().diagonal() / static_cast<double>(acc.Count())).cwiseSqrt();
  out.score_episodes = plan.replicates * plan.batch_size;

  // Finite differences with common random numbers.
  const StreamKey key{seed, EnvStreamHash("fdcheck|fd", env.Name(), out.params)};
  const MeanWithStderr j = MeanAndStderr(env.ReturnsAt(theta, key, o.episodes, o.threads));
  out.objective = j.mean;
  out.objective_stderr = j.se;
  out.fd_episodes = o.episodes;
  std::vector<double> d(o.episodes);
  for (int k = 0; k < dim; ++k) {
    Eigen::VectorXd plus = theta, minus = theta;
    plus[k] += o.eps;
    minus[k] -= o.eps;
    const std::vector<double> rp = env.ReturnsAt(plus, key, o.episodes, o.threads);
    const std::vector<double> rm = env.ReturnsAt(minus, key, o.episodes, o.threads);
    // The actual step (theta +- eps rounded), so that the quotient is exact about what was run.
    const double h = plus[k] - minus[k];
    for (int64_t i = 0; i < o.episodes; ++i) d[i] = (rp[i] - rm[i]) / h;
    const MeanWithStderr fd = MeanAndStderr(d);
    FdCheckComponent c;
    c.name = k < static_cast<int>(names.size()) ? names[k] : fmt::format("theta[{}]", k);
    c.theta = theta[k];
    c.fd = fd.mean;
    c.fd_stderr = fd.se;
    c.score = sf[k];
    c.score_stderr = sf_se[k];
    c.z = ZScore(c.fd, c.score, std::hypot(c.fd_stderr, c.score_stderr));
    out.max_abs_z = std::max(out.max_abs_z, std::abs(c.z));
    out.components.push_back(c);
  }
  out.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

}  // namespace

std::vector<FdCheckEnv> RunFdCheck(const SweepConfig& config, const FdCheckOptions& o) {
  if (!(o.eps > 0) || !std::isfinite(o.eps))
    throw ConfigError("--eps", fmt::format("expected a positive step, got {}", o.eps));
  if (o.episodes < 2)
    throw ConfigError("--episodes",
                      fmt::format("expected at least 2 episodes, got {}", o.episodes));
  for (size_t e = 0; e < config.envs.size(); ++e)
    if (!config.envs[e]->SupportsFiniteDiff())
      throw ConfigError(
          Index("envs", e),
          fmt::format("env \"{}\" ({}) cannot rerun its episodes at perturbed parameters, "
                      "so fdcheck does not support it (supported: {})",
                      config.envs[e]->Label(), config.envs[e]->Name(),
                      EnvNamesWhere([](const EnvModel& env) { return env.SupportsFiniteDiff(); })));
  std::vector<FdCheckEnv> out;
  for (const auto& env : config.envs) out.push_back(CheckOne(*env, config.seed, o));
  return out;
}

nlohmann::json FdCheckJson(const std::vector<FdCheckEnv>& envs, const FdCheckOptions& o,
                           const SweepConfig& config) {
  nlohmann::json j;
  j["schema"] = "pgvar-fdcheck/1";
  j["meta"] = {{"version", PGVAR_VERSION}, {"git_commit", PGVAR_GIT_COMMIT},
               {"seed", config.seed},      {"eps", o.eps},
               {"episodes", o.episodes},   {"score_batch", o.score_batch},
               {"threads", o.threads},     {"z_limit", o.z_limit},
               {"config", config.given},   {"score_estimator", "reward-to-go, time baseline"},
               {"reward_offset", 0}};
  nlohmann::json list = nlohmann::json::array();
  for (const FdCheckEnv& e : envs) {
    nlohmann::json comps = nlohmann::json::array();
    for (const FdCheckComponent& c : e.components)
      comps.push_back({{"name", c.name},
                       {"theta", c.theta},
                       {"finite_difference", c.fd},
                       {"finite_difference_stderr", c.fd_stderr},
                       {"score_function", c.score},
                       {"score_function_stderr", c.score_stderr},
                       {"z", Num(c.z)}});
    list.push_back({{"env", e.name},
                    {"label", e.label},
                    {"env_params", e.params},
                    {"objective", e.objective},
                    {"objective_stderr", e.objective_stderr},
                    {"finite_difference_episodes", e.fd_episodes},
                    {"score_function_episodes", e.score_episodes},
                    {"components", comps},
                    {"max_abs_z", Num(e.max_abs_z)},
                    {"agree", e.max_abs_z <= o.z_limit},
                    {"seconds", e.seconds}});
  }
  j["envs"] = list;
  return j;
}

std::string FdCheckText(const std::vector<FdCheckEnv>& envs, const FdCheckOptions& o) {
  std::string s;
  for (const FdCheckEnv& e : envs) {
    const std::string policy =
        e.params.contains("policy")
            ? fmt::format(", {} policy", e.params["policy"].is_string()
                                             ? e.params["policy"].get<std::string>()
                                             : PolicySummary(e.params["policy"]))
            : "";
    s += fmt::format("## {} ({}{}): J = {:.4g} ± {:.2g}\n", e.label, e.name, policy, e.objective,
                     e.objective_stderr);
    s += fmt::format(
        "finite differences: eps = {:g}, {} episodes per side (common random numbers); "
        "score function: reward-to-go + time baseline, {} episodes; {:.1f} s\n\n",
        o.eps, e.fd_episodes, e.score_episodes, e.seconds);
    using Align = MarkdownTable::Align;
    MarkdownTable table({{"param", Align::kLeft},
                         {"theta"},
                         {"finite diff"},
                         {"± se"},
                         {"score fn"},
                         {"± se"},
                         {"z"}});
    for (const FdCheckComponent& c : e.components)
      table.AddRow({c.name, fmt::format("{:.4g}", c.theta), fmt::format("{:.4g}", c.fd),
                    fmt::format("{:.2g}", c.fd_stderr), fmt::format("{:.4g}", c.score),
                    fmt::format("{:.2g}", c.score_stderr), fmt::format("{:.2f}", c.z)});
    s += table.Render(MarkdownTable::Layout::kPadded);
    s += fmt::format(
        "\nmax |z| = {:.2f} over {} components: {}\n\n", e.max_abs_z, e.components.size(),
        e.max_abs_z <= o.z_limit ? "agree" : fmt::format("DISAGREE (|z| > {:g})", o.z_limit));
  }
  return s;
}

}  // namespace pgvar
