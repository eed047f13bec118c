// One cell of the report as JSON (CellJson, declared in sweep.h): what a measured cell says,
// every number at full precision. Out of sweep.cpp, which runs the stages.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "model/estimator_axes.h"
#include "report/decomposition_report.h"
#include "report/json_num.h"
#include "sweep/sweep.h"

namespace pgvar {
namespace {

// The angle between the mean estimate and grad J, in degrees, its standard error by the delta
// method (the Monte Carlo covariance of the mean, and the reference truth's own), and the angle
// that Monte Carlo noise alone gives an unbiased mean: sqrt(tr(P C P)) / |mean|, P the projection
// off the mean, C = Cov / R. nullopt where the mean or the truth is 0.
struct Angle {
  double deg, stderr_deg, noise_deg;
};
std::optional<Angle> AngleOf(const Eigen::VectorXd& mean, const Eigen::MatrixXd& cov_of_mean,
                             const Eigen::VectorXd& truth,
                             const std::optional<Eigen::MatrixXd>& truth_cov) {
  const double nm = mean.norm(), ng = truth.norm();
  if (!(nm > 0) || !(ng > 0)) return std::nullopt;
  const Eigen::VectorXd mh = mean / nm, gh = truth / ng;
  const double cos = std::clamp(mh.dot(gh), -1.0, 1.0);
  const double theta = std::acos(cos), sin = std::sqrt(std::max(0.0, 1.0 - cos * cos));
  const Eigen::MatrixXd p =
      Eigen::MatrixXd::Identity(mean.size(), mean.size()) - mh * mh.transpose();
  const double noise = std::sqrt(std::max(0.0, (p * cov_of_mean * p).trace())) / nm;
  double se = noise;  // at theta = 0 the delta method has no direction: the noise scale instead
  if (sin > 1e-9) {
    const Eigen::VectorXd u = (gh - cos * mh) / (nm * sin);
    double var = u.dot(cov_of_mean * u);
    if (truth_cov) {
      const Eigen::VectorXd w = (mh - cos * gh) / (ng * sin);
      var += w.dot(*truth_cov * w);
    }
    se = std::sqrt(std::max(0.0, var));
  }
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  return Angle{.deg = theta * kDeg, .stderr_deg = se * kDeg, .noise_deg = noise * kDeg};
}

// variance.by_block: per named block of the parameters (a network's layers), its part of tr Cov,
// its relative variance tr Cov_block / |grad J_block|^2 and the cosine of the block's mean
// estimate with its true gradient; the oracle's exact figures where it has the covariance.
nlohmann::json ByBlockJson(const std::vector<ParamBlock>& blocks, const Eigen::MatrixXd& cov,
                           const Eigen::VectorXd& mean, const Eigen::VectorXd& truth,
                           const std::optional<Eigen::MatrixXd>& exact) {
  nlohmann::json out = nlohmann::json::array();
  const double total = cov.trace();
  const double exact_total = exact ? exact->trace() : 0.0;
  for (const ParamBlock& b : blocks) {
    const double tr = cov.diagonal().segment(b.begin, b.size).sum();
    const Eigen::VectorXd g = truth.segment(b.begin, b.size), e = mean.segment(b.begin, b.size);
    const double g2 = g.squaredNorm(), en = e.norm();
    nlohmann::json j = {
        {"block", b.name},
        {"params", b.size},
        {"total", tr},
        {"share", total > 0 ? Num(tr / total) : nlohmann::json()},
        {"relative_variance", g2 > 0 ? Num(tr / g2) : nlohmann::json()},
        {"cosine", g2 > 0 && en > 0 ? Num(e.dot(g) / (en * std::sqrt(g2))) : nlohmann::json()}};
    if (exact) {
      const double x = exact->diagonal().segment(b.begin, b.size).sum();
      j["exact_total"] = x;
      j["exact_share"] = exact_total > 0 ? Num(x / exact_total) : nlohmann::json();
      j["exact_relative_variance"] = g2 > 0 ? Num(x / g2) : nlohmann::json();
    }
    out.push_back(j);
  }
  return out;
}

}  // namespace

nlohmann::json CellJson(const EnvModel& env, const CellMeasurement& m) {
  nlohmann::json c;
  c["env"] = env.Name();
  c["label"] = env.Label();
  c["env_params"] = env.Params();
  c["batch_size"] = m.batch_size;
  c["reward_offset"] = m.variant.offset;
  c["baseline"] = BaselineName(m.variant.baseline.kind);
  if (m.variant.baseline.kind == BaselineKind::kConstant)
    c["baseline_value"] = m.variant.baseline.value;
  c["reward_to_go"] = m.variant.reward_to_go;
  WriteAxisFields(m.variant, env.Discount(), c);
  c["replicates"] = m.replicates;
  nlohmann::json truth = {{"source", m.truth.source},
                          {"objective", m.truth.objective},
                          {"gradient", Vec(m.truth.gradient)}};
  if (m.truth.objective_stderr) truth["objective_stderr"] = *m.truth.objective_stderr;
  if (m.truth.gradient_stderr) truth["stderr"] = Vec(*m.truth.gradient_stderr);
  c["truth"] = truth;
  c["mean_gradient"] = Vec(m.stats.Mean());
  const Eigen::VectorXd bias = m.Bias();
  const std::optional<double> max_z = m.MaxZ();
  c["bias"] = {{"vector", Vec(bias)},
               {"norm", bias.norm()},
               {"max_z", max_z ? Num(*max_z) : nlohmann::json()},
               {"stderr", Vec(m.BiasStderr())},
               {"test", BiasTestJson(m.Test())}};
  // significant and detectable are decided over the whole report (ApplyFamilyVerdicts).
  const bool degenerate = m.Degenerate();
  const Eigen::MatrixXd cov =
      degenerate ? Eigen::MatrixXd::Zero(bias.size(), bias.size()) : m.stats.Covariance();
  const double reps = static_cast<double>(std::max<int64_t>(1, m.stats.Count()));
  {
    std::optional<Eigen::MatrixXd> truth_cov = m.truth.gradient_covariance;
    if (!truth_cov && m.truth.gradient_stderr)
      truth_cov = Eigen::MatrixXd(m.truth.gradient_stderr->cwiseAbs2().asDiagonal());
    const std::optional<Angle> a = AngleOf(m.stats.Mean(), cov / reps, m.truth.gradient, truth_cov);
    c["bias"]["angle_deg"] = a ? Num(a->deg) : nlohmann::json();
    c["bias"]["angle_stderr_deg"] = a ? Num(a->stderr_deg) : nlohmann::json();
    c["bias"]["angle_noise_deg"] = a ? Num(a->noise_deg) : nlohmann::json();
  }
  if (m.estimator_mean) {
    // The exact E[g] of this estimator, so that its bias is known exactly; max_z compares the
    // Monte Carlo mean with it (a check of both).
    const Eigen::VectorXd& e = *m.estimator_mean;
    const Eigen::VectorXd exact_bias = e - m.truth.gradient;
    const Eigen::VectorXd se = (cov.diagonal() / reps).cwiseSqrt();
    std::optional<double> z;
    for (int k = 0; k < e.size(); ++k)
      if (se[k] > m.rounding / std::sqrt(reps))
        z = std::max(z.value_or(0.0), std::abs(m.stats.Mean()[k] - e[k]) / se[k]);
    const std::optional<Angle> a =
        AngleOf(e, Eigen::MatrixXd::Zero(e.size(), e.size()), m.truth.gradient, std::nullopt);
    c["truth_of_estimator"] = {{"mean", Vec(e)},
                               {"bias", Vec(exact_bias)},
                               {"bias_norm", exact_bias.norm()},
                               {"angle_deg", a ? Num(a->deg) : nlohmann::json()},
                               {"max_z", z ? Num(*z) : nlohmann::json()}};
  } else {
    c["truth_of_estimator"] = nullptr;
    c["truth_of_estimator_note"] = m.estimator_mean_note;
  }
  const double total = cov.trace();
  nlohmann::json var = {
      {"total", total}, {"per_component", Vec(cov.diagonal())}, {"degenerate", degenerate}};
  if (degenerate) {
    var["ci95"] = {0.0, 0.0};
    var["stderr"] = 0.0;
  } else {
    var["ci95"] = m.ci95 ? nlohmann::json({m.ci95->lo, m.ci95->hi}) : nlohmann::json();
    var["stderr"] = m.ci95 ? nlohmann::json(m.ci95->se) : nlohmann::json();
  }
  var["ci_method"] = "batch means over fixed blocks of replicates, Student t";
  // Every cell of a group has the same blocks of the same replicates: with these, any two cells of
  // one (env, N) can be compared paired (pgvar table's ties), not only each with its reference.
  var["block_totals"] = m.block_totals;
  var["exact_total"] = m.exact_total ? nlohmann::json(*m.exact_total) : nlohmann::json();
  var["by_block"] =
      ByBlockJson(env.ParamBlocks(), cov, m.stats.Mean(), m.truth.gradient, m.exact_covariance);
  if (!m.exact_total) var["exact_note"] = m.exact_note;
  if (m.decompose) {
    var["decomposition"] = m.decomposition
                               ? DecompositionJson(*m.decomposition, m.batch_size, m.steps)
                               : nlohmann::json();
    if (!m.decomposition) var["decomposition_note"] = m.decomposition_note;
  }
  if (m.vs_reference) {
    const PairedComparison& p = *m.vs_reference;
    // The same estimator with no baseline, on the same trajectories (AddPairedComparisons).
    var["vs_reference"] = {
        {"reference", "none"},
        {"ratio", Num(p.ratio)},
        {"ratio_ci95", {Num(p.ratio_ci.lo), Num(p.ratio_ci.hi)}},
        {"log_ratio_stderr", Num(p.ratio_ci.se)},
        {"mse_difference", Num(p.difference)},
        {"mse_difference_ci95", {Num(p.difference_ci.lo), Num(p.difference_ci.hi)}},
        {"method",
         "paired batch means over the same replicate blocks, delta method "
         "on log(ratio), Student t"}};
  } else if (m.variant.baseline.kind != BaselineKind::kNone) {
    var["vs_reference"] = nullptr;
    var["vs_reference_note"] = m.vs_reference_note;
  }
  if (m.all_action_total)
    var["over_all_action"] =
        *m.all_action_total > 0 ? Num(total / *m.all_action_total) : nlohmann::json();
  c["variance"] = var;
  const double g2 = m.truth.gradient.squaredNorm();
  c["relative_variance"] = Num(total / g2);
  // The gradient noise scale B = tr(Cov_1) / |grad J|^2, with Cov_1 = N Cov_N per episode.
  c["noise_scale"] = Num(total * m.batch_size / g2);
  c["cosine"] = {{"mean", m.stats.MeanCosine()},
                 {"wrong_direction_fraction", m.stats.WrongDirectionFraction()}};
  c["mse"] = m.stats.MeanSquaredError();
  c["throughput"] = {{"seconds", m.seconds},
                     {"episodes_per_second", Num(m.episodes / m.seconds)},
                     {"steps_per_second", Num(m.steps / m.seconds)},
                     {"shared_by_cells", m.shared_by}};
  if (m.decomposition) c["throughput"]["decomposition_seconds"] = m.decomposition->seconds;
  if (m.samples.cols() > 0) {
    nlohmann::json samples = nlohmann::json::array();
    // Replicate estimates 0, 1, ... for scatter plots, to 6 significant digits (they are for
    // looking at; every statistic above is computed at full precision).
    for (int r = 0; r < m.samples.cols(); ++r) {
      std::vector<double> g(m.samples.rows());
      for (int k = 0; k < m.samples.rows(); ++k)
        g[k] = std::stod(fmt::format("{:.6g}", m.samples(k, r)));
      samples.push_back(g);
    }
    c["samples"] = samples;
  }
  return c;
}

}  // namespace pgvar
