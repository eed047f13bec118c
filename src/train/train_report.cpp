#include "train/train_report.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "config/json_check.h"
#include "report/markdown_table.h"
#include "stats/stats.h"

namespace pgvar {
namespace {

nlohmann::json Num(double x) { return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json(); }

struct MeanCi {
  double mean = NAN, ci95 = NAN;
  int count = 0;
};

// Mean and the half-width of its 95% Student-t interval, over the finite values.
MeanCi MeanAndCi(const std::vector<double>& x) {
  const MeanWithStderr m = MeanAndStderr(x);
  return {m.mean, m.Ci95HalfWidth(), static_cast<int>(m.count)};
}

double Median(std::vector<double> x) {  // +inf counts (a training that never reached the target)
  if (x.empty()) return NAN;
  std::sort(x.begin(), x.end());
  const size_t n = x.size();
  return n % 2 ? x[n / 2] : 0.5 * (x[n / 2 - 1] + x[n / 2]);
}

std::string VariantColumn(const Variant& v) {
  return BaselineLabel(v.baseline) + (v.reward_to_go ? "+rtg" : "");
}

// Per env: J(theta_0), J* and the target J(theta_0) + target (J* - J(theta_0)).
struct EnvTarget {
  double start = NAN, best = NAN, value = NAN;
  std::string why;  // when there is no J*
};

// B at theta_0 from the seeds' first estimates, where the oracle has no closed form:
// N tr Cov / (|mean|^2 - tr Cov / S), |mean|^2 less its own noise estimating |grad J|^2.
double NoiseScaleFromSeeds(const std::vector<TrainCurve>& seeds, int n) {
  const int s = static_cast<int>(seeds.size());
  if (s < 2 || seeds[0].first_estimate.size() == 0) return NAN;
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(seeds[0].first_estimate.size());
  for (const TrainCurve& c : seeds) mean += c.first_estimate;
  mean /= s;
  double tr = 0;
  for (const TrainCurve& c : seeds) tr += (c.first_estimate - mean).squaredNorm();
  tr /= (s - 1);
  const double g2 = mean.squaredNorm() - tr / s;
  return g2 > 0 ? n * tr / g2 : NAN;
}

// Two-sided exact sign test: P(|X - n/2| >= |k - n/2|) for X ~ Binomial(n, 1/2).
double SignTestP(int k, int n) {
  if (n == 0) return 1.0;
  const int lo = std::min(k, n - k);
  double tail = 0;
  for (int i = 0; i <= lo; ++i)
    tail += std::exp(std::lgamma(n + 1.0) - std::lgamma(i + 1.0) - std::lgamma(n - i + 1.0) -
                     n * std::log(2.0));
  return std::min(1.0, 2 * tail);
}

// Iterations to target per seed, +inf for a seed that never reached it.
std::vector<double> Censored(const nlohmann::json& per_seed) {
  std::vector<double> out;
  for (const auto& k : per_seed)
    out.push_back(k.is_number() ? k.get<double>() : std::numeric_limits<double>::infinity());
  return out;
}

// Adds `vs_none` to each run with a baseline: paired by seed against the run with no baseline and
// otherwise the same keys (the two share their first batch), how many seeds reached the target
// sooner and later (never reaching it counts as later than any iteration), and the exact sign
// test of that split.
void CompareWithNone(nlohmann::json& runs) {
  for (nlohmann::json& r : runs) {
    if (r["baseline"] == "none") continue;
    for (const nlohmann::json& o : runs) {
      if (o["baseline"] != "none" || o["label"] != r["label"] ||
          o["batch_size"] != r["batch_size"] || o["reward_offset"] != r["reward_offset"] ||
          o["reward_to_go"] != r["reward_to_go"] || o["learning_rate"] != r["learning_rate"])
        continue;
      const std::vector<double> a = Censored(r["iterations_to_target"]["per_seed"]),
                                b = Censored(o["iterations_to_target"]["per_seed"]);
      int sooner = 0, later = 0;
      for (size_t s = 0; s < a.size() && s < b.size(); ++s)
        sooner += a[s]<b[s], later += a[s]> b[s];
      r["vs_none"] = {{"sooner", sooner},
                      {"later", later},
                      {"ties", static_cast<int>(a.size()) - sooner - later},
                      {"sign_test_p", SignTestP(sooner, sooner + later)}};
    }
  }
}

// The budget mode's answer, per env, offset and variant: at each N the learning rate whose median
// training reaches the target in the fewest episodes; the N with the fewest of all; and
// McCandlish et al.'s (2018) empirical critical batch from those points, E(N) = S_min (N + B_crit)
// fitted by least squares (E episodes and S = E / N iterations to target: S = S_min (1 + B_crit /
// N)), next to the noise scale B at theta_0 and along the curve before the target.
nlohmann::json CriticalBatch(const std::vector<TrainRun>& runs, const nlohmann::json& jruns) {
  using Key = std::tuple<std::string, double, std::string>;
  std::map<Key, std::vector<size_t>> by;
  std::vector<Key> order;
  for (size_t r = 0; r < runs.size(); ++r) {
    const Key key{jruns[r]["label"].get<std::string>(), runs[r].variant.offset,
                  VariantColumn(runs[r].variant)};
    if (!by.count(key)) order.push_back(key);
    by[key].push_back(r);
  }
  const double inf = std::numeric_limits<double>::infinity();
  nlohmann::json out = nlohmann::json::array();
  for (const Key& key : order) {
    std::map<int, size_t> best_at;  // N -> its best run
    auto episodes = [&](size_t r) {
      const nlohmann::json& m = jruns[r]["iterations_to_target"]["episodes_median"];
      return m.is_number() ? m.get<double>() : inf;
    };
    for (size_t r : by[key]) {
      const auto it = best_at.find(runs[r].batch_size);
      if (it == best_at.end() || episodes(r) < episodes(it->second))
        best_at[runs[r].batch_size] = r;
    }
    nlohmann::json per_n = nlohmann::json::array();
    std::vector<double> ns, es;
    int best_n = -1;
    double best = inf;
    for (const auto& [n, r] : best_at) {
      const nlohmann::json& j = jruns[r];
      const double target = j["iterations_to_target"]["target_value"].is_number()
                                ? j["iterations_to_target"]["target_value"].get<double>()
                                : inf;
      std::vector<double> before;  // B at the curve's points below the target (it grows without
                                   // bound at the optimum)
      for (size_t p = 0; p < j["curve"]["iteration"].size(); ++p) {
        const nlohmann::json &b = j["curve"]["noise_scale_median"][p],
                             &o = j["curve"]["objective_mean"][p];
        if (b.is_number() && o.is_number() && o.get<double>() < target)
          before.push_back(b.get<double>());
      }
      const double e = episodes(r);
      per_n.push_back({{"batch_size", n},
                       {"learning_rate", runs[r].learning_rate},
                       {"iterations", runs[r].iterations},
                       {"episodes_to_target_median", Num(e)},
                       {"reached_fraction", j["iterations_to_target"]["reached_fraction"]},
                       {"noise_scale_start", j["noise_scale_start"]["value"]},
                       {"noise_scale_before_target_median", Num(Median(before))}});
      if (std::isfinite(e)) ns.push_back(n), es.push_back(e);
      if (e < best) best = e, best_n = n;
    }
    nlohmann::json
        fit;  // null with fewer than 3 points or a fit that is not S_min (N + B), both > 0
    if (ns.size() >= 3) {
      double mn = 0, me = 0, sxx = 0, sxy = 0;
      for (size_t i = 0; i < ns.size(); ++i) mn += ns[i] / ns.size(), me += es[i] / ns.size();
      for (size_t i = 0; i < ns.size(); ++i)
        sxx += (ns[i] - mn) * (ns[i] - mn), sxy += (ns[i] - mn) * (es[i] - me);
      const double slope = sxx > 0 ? sxy / sxx : NAN, intercept = me - slope * mn;
      if (slope > 0 && intercept > 0)
        fit = {{"steps_min", slope}, {"critical_batch", intercept / slope}, {"points", ns.size()}};
    }
    const nlohmann::json& first = jruns[best_at.begin()->second];
    out.push_back(
        {{"label", std::get<0>(key)},
         {"reward_offset", std::get<1>(key)},
         {"variant", std::get<2>(key)},
         {"fewest_episodes_batch_size", best_n > 0 ? nlohmann::json(best_n) : nlohmann::json()},
         {"fewest_episodes_median", Num(best)},
         {"critical_batch_fit", fit},
         {"noise_scale_start", first["noise_scale_start"]},
         {"per_batch_size", per_n}});
  }
  return out;
}

}  // namespace

int FirstReaching(const std::vector<int>& iteration, const std::vector<double>& objective,
                  double target) {
  for (size_t i = 0; i < iteration.size(); ++i)
    if (objective[i] >= target) return iteration[i];
  return -1;
}

std::string TrainReportText(const nlohmann::json& report) {
  nlohmann::json head = report;
  head.erase("runs");
  std::string text = head.dump();
  text.pop_back();  // the closing brace: the runs follow
  text += std::string(head.empty() ? "" : ",") + "\n\"runs\": [\n";
  const nlohmann::json& runs = report.at("runs");
  for (size_t r = 0; r < runs.size(); ++r)
    text += runs[r].dump() + (r + 1 < runs.size() ? ",\n" : "\n");
  return text + "]}\n";
}

bool IsTrainReport(const nlohmann::json& report) {
  return report.is_object() && report.contains("schema") && report["schema"] == kTrainSchema;
}

nlohmann::json TrainReport(const TrainConfig& config, const std::vector<TrainRun>& runs,
                           const std::vector<std::vector<TrainCurve>>& curves,
                           nlohmann::json meta) {
  const TrainSettings& ts = config.train;
  // The targets: J(theta_0) is the same in every run of an env (its evaluation streams do not
  // depend on the run), so the first run of each env gives it.
  std::vector<EnvTarget> targets(config.sweep.envs.size());
  std::vector<bool> have(config.sweep.envs.size(), false);
  for (size_t r = 0; r < runs.size(); ++r) {
    const size_t e = runs[r].env;
    if (have[e]) continue;
    have[e] = true;
    std::vector<double> j0;
    for (const TrainCurve& c : curves[r]) j0.push_back(c.objective[0]);
    EnvTarget& t = targets[e];
    t.start = MeanAndCi(j0).mean;
    if (const Result<double> best = config.sweep.envs[e]->BestObjective()) {
      t.best = *best;
      t.value = t.start + ts.target * (t.best - t.start);
    } else {
      t.why = best.error();
    }
  }
  nlohmann::json envs = nlohmann::json::array();
  for (size_t e = 0; e < config.sweep.envs.size(); ++e) {
    const EnvModel& env = *config.sweep.envs[e];
    nlohmann::json je = {{"env", env.Name()},
                         {"label", env.Label()},
                         {"env_params", env.Params()},
                         {"evaluation", env.Oracle() ? "exact" : "monte_carlo"},
                         {"objective_start", Num(targets[e].start)},
                         {"objective_best", Num(targets[e].best)},
                         {"target_value", Num(targets[e].value)}};
    if (!env.Oracle()) je["eval_episodes"] = ts.eval_episodes;
    if (!std::isfinite(targets[e].best)) je["objective_best_note"] = targets[e].why;
    envs.push_back(je);
  }

  nlohmann::json jruns = nlohmann::json::array();
  for (size_t r = 0; r < runs.size(); ++r) {
    const TrainRun& run = runs[r];
    const EnvModel& env = *config.sweep.envs[run.env];
    const std::vector<TrainCurve>& seeds = curves[r];
    nlohmann::json j = {{"env", env.Name()},
                        {"label", env.Label()},
                        {"batch_size", run.batch_size},
                        {"reward_offset", run.variant.offset},
                        {"baseline", BaselineName(run.variant.baseline.kind)},
                        {"reward_to_go", run.variant.reward_to_go},
                        {"learning_rate", run.learning_rate},
                        {"optimizer", OptimizerName(ts.optimizer)},
                        {"iterations", run.iterations},
                        {"eval_every", run.eval_every},
                        {"seeds", seeds.size()}};
    if (run.variant.baseline.kind == BaselineKind::kConstant)
      j["baseline_value"] = run.variant.baseline.value;
    // The curve, point by point over the seeds.
    nlohmann::json curve = {{"iteration", seeds[0].iteration},
                            {"episodes", nlohmann::json::array()},
                            {"objective_mean", nlohmann::json::array()},
                            {"objective_ci95", nlohmann::json::array()},
                            {"entropy_mean", nlohmann::json::array()},
                            {"step_norm_mean", nlohmann::json::array()},
                            {"noise_scale_mean", nlohmann::json::array()},
                            {"noise_scale_median", nlohmann::json::array()}};
    if (!env.Oracle()) curve["objective_eval_se_mean"] = nlohmann::json::array();
    // Each seed's own curve, which its iterations to target come from.
    nlohmann::json per_seed_curves = nlohmann::json::array();
    for (const TrainCurve& c : seeds) per_seed_curves.push_back(c.objective);
    for (size_t p = 0; p < seeds[0].iteration.size(); ++p) {
      std::vector<double> obj, se, ent, step, b;
      for (const TrainCurve& c : seeds) {
        obj.push_back(c.objective[p]);
        se.push_back(c.objective_se[p]);
        ent.push_back(c.entropy[p]);
        step.push_back(c.step_norm[p]);
        b.push_back(c.noise_scale[p]);
      }
      const MeanCi o = MeanAndCi(obj);
      curve["episodes"].push_back(static_cast<int64_t>(seeds[0].iteration[p]) * run.batch_size);
      curve["objective_mean"].push_back(Num(o.mean));
      curve["objective_ci95"].push_back(Num(o.ci95));
      curve["entropy_mean"].push_back(Num(MeanAndCi(ent).mean));
      curve["step_norm_mean"].push_back(Num(MeanAndCi(step).mean));
      curve["noise_scale_mean"].push_back(Num(MeanAndCi(b).mean));
      std::vector<double>
          finite_b;  // a seed stuck on a worse arm has grad J ~ 0 and B ~ inf: the median
      for (double x : b)
        if (std::isfinite(x)) finite_b.push_back(x);
      curve["noise_scale_median"].push_back(
          Num(finite_b.size() == b.size() ? Median(finite_b) : NAN));
      if (!env.Oracle()) curve["objective_eval_se_mean"].push_back(Num(MeanAndCi(se).mean));
    }
    curve["objective_per_seed"] = per_seed_curves;
    j["curve"] = curve;
    // Iterations to target, per seed from its own curve (evaluated points only).
    const double target = targets[run.env].value;
    std::vector<double> reached, episodes_all;
    nlohmann::json per_seed = nlohmann::json::array();
    for (const TrainCurve& c : seeds) {
      const int k = std::isfinite(target) ? FirstReaching(c.iteration, c.objective, target) : -1;
      per_seed.push_back(k >= 0 ? nlohmann::json(k) : nlohmann::json());
      if (k >= 0) reached.push_back(k);
      episodes_all.push_back(k >= 0 ? static_cast<double>(k) * run.batch_size
                                    : std::numeric_limits<double>::infinity());
    }
    const MeanCi it = MeanAndCi(reached);
    j["iterations_to_target"] = {
        {"target_value", Num(target)},
        {"mean", Num(it.mean)},
        {"ci95", Num(it.ci95)},
        {"reached_fraction", static_cast<double>(reached.size()) / seeds.size()},
        {"per_seed", per_seed},
        {"episodes_median", Num(Median(episodes_all))}};
    std::vector<double> final_obj;
    int diverged = 0;
    int64_t episodes = 0;
    for (const TrainCurve& c : seeds) {
      final_obj.push_back(c.objective.back());
      diverged += c.diverged;
      episodes += c.train_episodes;
    }
    const MeanCi f = MeanAndCi(final_obj);
    j["final_objective"] = {{"mean", Num(f.mean)}, {"ci95", Num(f.ci95)}};
    const double b0 = seeds[0].noise_scale[0];
    j["noise_scale_start"] =
        std::isfinite(b0)
            ? nlohmann::json({{"value", b0}, {"source", "exact"}})
            : nlohmann::json({{"value", Num(NoiseScaleFromSeeds(seeds, run.batch_size))},
                              {"source", "the seeds' first estimates"}});
    j["train_episodes_per_seed"] = episodes / static_cast<int64_t>(seeds.size());
    j["diverged_seeds"] = diverged;
    jruns.push_back(j);
  }

  CompareWithNone(jruns);
  nlohmann::json report = {
      {"schema", kTrainSchema}, {"meta", std::move(meta)}, {"envs", envs}, {"runs", jruns}};
  if (ts.budget_episodes)
    report["budget"] = {{"episodes", *ts.budget_episodes},
                        {"critical_batch", CriticalBatch(runs, jruns)}};
  return report;
}

std::string RenderTrainTable(const nlohmann::json& report, const std::string& format) {
  if (format != "md" && format != "csv")
    throw ConfigError("--format",
                      "unknown format \"" + format + "\" for a train report (known: md, csv)");
  if (!report.contains("runs") || !report["runs"].is_array())
    throw ConfigError("runs", "a train report needs its runs");
  struct Block {
    std::string label;
    double offset, lr;
    std::vector<std::string> columns;
    std::map<int, std::map<std::string, std::string>> rows;
  };
  std::vector<Block> blocks;
  std::string csv =
      "label,reward_offset,learning_rate,batch_size,variant,iterations_to_target_mean,ci95,reached_"
      "fraction,"
      "seeds_reached,seeds,iterations_to_target_median,final_objective,final_objective_ci95,vs_"
      "none_sooner,"
      "vs_none_later,vs_none_sign_test_p\n";
  for (const nlohmann::json& r : report["runs"]) {
    const std::string label = r.at("label").get<std::string>();
    const double offset = r.at("reward_offset").get<double>(),
                 lr = r.at("learning_rate").get<double>();
    std::string col = r.at("baseline").get<std::string>();
    if (r.contains("baseline_value"))
      col = fmt::format("constant({:g})", r["baseline_value"].get<double>());
    if (r.at("reward_to_go").get<bool>()) col += "+rtg";
    auto it = std::find_if(blocks.begin(), blocks.end(), [&](const Block& b) {
      return b.label == label && b.offset == offset && b.lr == lr;
    });
    Block& b = it != blocks.end() ? *it : blocks.emplace_back(Block{label, offset, lr, {}, {}});
    if (std::find(b.columns.begin(), b.columns.end(), col) == b.columns.end())
      b.columns.push_back(col);
    const nlohmann::json& t = r.at("iterations_to_target");
    const double frac = t.at("reached_fraction").get<double>();
    // Seeds that never reached the target count as beyond the budget, so a variant that reached
    // it in fewer seeds cannot look faster: the median over all seeds, censored.
    std::vector<double> per_seed;
    int reached = 0;
    if (t.contains("per_seed"))
      for (const nlohmann::json& x : t["per_seed"]) {
        per_seed.push_back(x.is_number() ? x.get<double>() : INFINITY);
        reached += x.is_number();
      }
    const int seeds = static_cast<int>(per_seed.size());
    std::sort(per_seed.begin(), per_seed.end());
    const double median = seeds == 0  ? NAN
                          : seeds % 2 ? per_seed[seeds / 2]
                                      : 0.5 * (per_seed[seeds / 2 - 1] + per_seed[seeds / 2]);
    const double budget = r.value("iterations", 0.0);
    // Half the seeds or more never reached it: the median is beyond the budget, or, with exactly
    // half and an even count, above the mean of the last to reach it and the budget.
    std::string median_text = fmt::format("{:.4g}", median);
    if (!std::isfinite(median)) {
      const bool half = seeds % 2 == 0 && seeds > 0 && std::isfinite(per_seed[seeds / 2 - 1]);
      median_text = half ? fmt::format("> {:.4g}", 0.5 * (per_seed[seeds / 2 - 1] + budget))
                         : fmt::format("> {:g}", budget);
    }
    const nlohmann::json& fin =
        r.contains("final_objective") ? r["final_objective"] : nlohmann::json();
    const bool have_final = fin.is_object() && fin.value("mean", nlohmann::json()).is_number();
    std::string text = fmt::format("{}/{} · median {}", reached, seeds, median_text);
    if (have_final) {
      text += fmt::format(" · J {:.4g}", fin["mean"].get<double>());
      if (fin.value("ci95", nlohmann::json()).is_number())
        text += fmt::format(" ± {:.2g}", fin["ci95"].get<double>());
    }
    const nlohmann::json& vs = r.contains("vs_none") ? r["vs_none"] : nlohmann::json();
    const bool have_vs = vs.is_object() && vs.value("sign_test_p", nlohmann::json()).is_number();
    if (have_vs)
      text += fmt::format(" · vs none {}↑ {}↓ p {:.2g}", vs.value("sooner", 0),
                          vs.value("later", 0), vs["sign_test_p"].get<double>());
    const int n = r.at("batch_size").get<int>();
    b.rows[n][col] = text;
    auto number = [](const nlohmann::json& x) {
      return x.is_number() ? fmt::format("{:.17g}", x.get<double>()) : std::string();
    };
    csv += fmt::format("{},{:g},{:g},{},{},{},{},{},{},{},{},{},{},{},{},{}\n", label, offset, lr,
                       n, col, number(t["mean"]), number(t["ci95"]), frac, reached, seeds,
                       std::isfinite(median) ? fmt::format("{:.17g}", median) : std::string(),
                       have_final ? number(fin["mean"]) : "",
                       have_final ? number(fin.value("ci95", nlohmann::json())) : "",
                       have_vs ? std::to_string(vs.value("sooner", 0)) : "",
                       have_vs ? std::to_string(vs.value("later", 0)) : "",
                       have_vs ? number(vs["sign_test_p"]) : "");
  }
  if (format == "csv") return csv;
  std::string out;
  for (const Block& b : blocks) {
    out += fmt::format("### {} · offset {:g} · learning rate {:g} · iterations to target\n\n",
                       b.label, b.offset, b.lr);
    if (report.contains("envs") && report["envs"].is_array())
      for (const nlohmann::json& e : report["envs"])
        if (e.value("label", "") == b.label &&
            e.value("objective_start", nlohmann::json()).is_number()) {
          out += fmt::format("J(θ₀) = {:.4g}", e["objective_start"].get<double>());
          if (e.value("objective_best", nlohmann::json()).is_number())
            out += fmt::format(" · J* = {:.4g}", e["objective_best"].get<double>());
          if (e.value("target_value", nlohmann::json()).is_number())
            out += fmt::format(" · target {:.4g}", e["target_value"].get<double>());
          out += fmt::format(" ({} J, at offset 0)\n\n", e.value("evaluation", "?"));
        }
    std::vector<MarkdownTable::Column> columns{{"N"}};
    for (const auto& c : b.columns) columns.push_back({c});
    MarkdownTable table(std::move(columns));
    for (const auto& [n, entries] : b.rows) {
      std::vector<std::string> row{std::to_string(n)};
      for (const auto& c : b.columns) {
        const auto e = entries.find(c);
        row.push_back(e != entries.end() ? e->second : std::string());
      }
      table.AddRow(std::move(row));
    }
    out += table.Render() + "\n";
  }
  out +=
      "k/S: seeds that reached the target of S; median: iterations to target over all S seeds, "
      "those "
      "that never reached it counted as beyond the budget (> budget when half or more never did), "
      "so "
      "that a variant that reached it in fewer seeds never looks faster; J: the final J (at offset "
      "0) "
      "± the half-width of its 95% interval over the seeds; vs none: seeds that reached it sooner "
      "↑ "
      "and later ↓ than with no baseline, paired by seed, and the sign test's p. The mean over the "
      "seeds that reached it is in the csv and the report.\n";
  return out;
}

}  // namespace pgvar
