#include "sweep/sweep.h"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <ctime>
#include <fstream>
#include <map>
#include <sstream>

#include "core/eigen_threads.h"
#include "model/baseline_spec.h"
#include "model/estimator_axes.h"
#include "model/stream_key.h"
#include "report/decomposition_report.h"
#include "report/json_num.h"
#include "report/report_io.h"
#include "sweep/checkpoint.h"
#include "sweep/merge.h"

namespace pgvar {

std::vector<CellMeasurement> MeasureGroup(const EnvModel& env, int n, int64_t replicates,
                                          uint64_t seed, int threads,
                                          const std::vector<Variant>& variants,
                                          int64_t sample_count, const DecomposeSpec& decompose) {
  EnvTruths truths(env);
  return MeasureGroup(env, truths, n, replicates, seed, threads, variants, sample_count, decompose);
}

StreamKey GroupStreamKey(const EnvModel& env, int n, uint64_t seed) {
  return {seed, EnvStreamHash(fmt::format("group|N={}", n), env.Name(), env.Params())};
}

std::vector<CellMeasurement> MeasureGroup(const EnvModel& env, EnvTruths& truths, int n,
                                          int64_t replicates, uint64_t seed, int threads,
                                          const std::vector<Variant>& variants,
                                          int64_t sample_count, const DecomposeSpec& decompose) {
  const ExactOracle* oracle = env.Oracle();
  GroupPlan plan;
  plan.key = GroupStreamKey(env, n, seed);
  plan.batch_size = n;
  plan.replicates = replicates;
  plan.threads = threads;
  plan.variants = variants;
  plan.needs = NeedsOf(variants);
  plan.fit_states = env.TabularStates();
  plan.sample_count = sample_count;
  for (const Variant& v : variants) {
    plan.truths.push_back(truths.At(v.offset).gradient);
    plan.optimal_b.push_back(v.baseline.kind == BaselineKind::kOptimal
                                 ? truths.OptimalBaseline(v.reward_to_go, v.offset)
                                 : 0.0);
  }
  ValueTable value;
  if (plan.needs.value) {
    value = env.ValueBaseline();
    plan.value = &value;
  }
  // The variants off the sums path, computed from the stored steps (rollout.h).
  std::optional<ActionValueTable> action_values;
  const bool any_direct = std::any_of(variants.begin(), variants.end(),
                                      [](const Variant& v) { return !v.OnSumsPath(); });
  for (const Variant& v : variants) {
    if (!any_direct) break;  // direct_index empty: every variant on the sums path
    if (v.OnSumsPath()) {
      plan.direct_index.push_back(-1);
      continue;
    }
    plan.direct_index.push_back(static_cast<int>(plan.direct.size()));
    const bool all_action = v.estimator == EstimatorKind::kAllAction;
    if (all_action && !action_values) action_values = env.ActionValues();
    plan.direct.push_back({.offset = v.offset,
                           .gamma = v.estimator_discount.value_or(env.Discount()),
                           .textbook = v.discount_weighting == DiscountWeighting::kTextbook,
                           .gae = v.gae_lambda.has_value(),
                           .lambda = v.gae_lambda.value_or(1.0),
                           .normalize = v.normalize_advantages,
                           .baseline = v.baseline.kind,
                           .constant = v.baseline.value,
                           .all_action = all_action});
  }
  if (action_values) plan.action_values = &*action_values;
  GroupResult run = env.Run(plan);

  std::vector<CellMeasurement> out;
  for (size_t i = 0; i < variants.size(); ++i) {
    const Variant& v = variants[i];
    CellMeasurement m;
    m.variant = v;
    m.batch_size = n;
    m.replicates = replicates;
    m.truth = truths.At(v.offset);
    m.stats = run.variants[i].all;
    m.ci95 = TotalVarianceCI(m.stats.TotalVariance(), run.variants[i].block_totals);
    const std::optional<ExactBaseline> ek = SpecOf(v.baseline.kind).exact;
    if (!oracle) {
      m.exact_note = "this env has no exact oracle";
    } else if (!v.OnSumsPath()) {
      m.exact_note = "no closed form of the covariance is implemented for " + AxesOffDefault() +
                     " (src/core/ESTIMATOR_NOTES.md)";
    } else if (!ek) {
      m.exact_note = fmt::format("no closed form is implemented for the {} baseline",
                                 BaselineName(v.baseline.kind));
    } else {
      const EpisodeEstimator e{.reward_to_go = v.reward_to_go,
                               .baseline = *ek,
                               .constant = v.baseline.value,
                               .offset = v.offset};
      const Result<Eigen::MatrixXd>& cov = truths.EpisodeCovariance(e);
      if (cov) {
        m.exact_covariance = *cov / n;  // episodes are independent: Cov_N = Cov_1 / N
        m.exact_total = m.exact_covariance->trace();
      } else {
        m.exact_note = cov.error();
      }
    }
    const RawScale& raw = v.reward_to_go ? run.raw_rtg : run.raw_full;
    const double c = v.offset;
    const double raw_scale = std::sqrt(std::max(0.0, raw.uu + 2 * c * raw.uv + c * c * raw.vv)) / n;
    const double r = static_cast<double>(m.stats.Count());
    const double estimate_scale =  // sqrt(E |g|^2): a large constant baseline shows here
        std::sqrt(m.stats.Mean().squaredNorm() +
                  (r > 1 ? m.stats.TotalVariance() * (r - 1) / r : 0.0));
    m.rounding = RoundingTolerance(n, env.Horizon(), env.NumParams(), raw_scale + estimate_scale,
                                   m.truth.gradient.norm());
    m.deterministic =
        v.OnSumsPath() && IdenticallyZero(v.baseline.kind, n, !v.reward_to_go || env.Horizon() == 1,
                                          v.reward_to_go, env.TabularStates() > 0);
    Result<Eigen::VectorXd> mean = OnOneEigenThread([&] { return env.EstimatorMean(v, n); });
    if (mean)
      m.estimator_mean = std::move(*mean);
    else
      m.estimator_mean_note = std::move(mean.error());
    m.seconds = run.seconds;
    m.episodes = run.episodes;
    m.steps = run.steps;
    m.shared_by = static_cast<int>(variants.size());
    m.samples = std::move(run.variants[i].samples);
    m.block_totals = std::move(run.variants[i].block_totals);
    m.block_mse = std::move(run.variants[i].block_mse);
    out.push_back(std::move(m));
  }
  AddPairedComparisons(out);
  // Every cell's distance from the all-action estimator of its offset, on the same trajectories.
  for (CellMeasurement& m : out)
    for (const CellMeasurement& a : out)
      if (a.variant.estimator == EstimatorKind::kAllAction && a.variant.offset == m.variant.offset)
        m.all_action_total = a.Degenerate() ? 0.0 : a.stats.TotalVariance();
  if (decompose.on) AddDecompositions(env, truths, decompose, seed, threads, out);
  return out;
}

void AddPairedComparisons(std::vector<CellMeasurement>& cells) {
  for (CellMeasurement& m : cells) {
    if (m.variant.baseline.kind == BaselineKind::kNone) continue;  // the reference itself
    Variant wanted = m.variant;
    wanted.baseline = Baseline{BaselineKind::kNone};
    const auto ref = std::find_if(cells.begin(), cells.end(), [&](const CellMeasurement& r) {
      const Variant& v = r.variant;
      return v.baseline.kind == BaselineKind::kNone && v.reward_to_go == wanted.reward_to_go &&
             v.offset == wanted.offset && v.gae_lambda == wanted.gae_lambda &&
             v.estimator_discount == wanted.estimator_discount &&
             v.discount_weighting == wanted.discount_weighting &&
             v.normalize_advantages == wanted.normalize_advantages &&
             v.estimator == wanted.estimator;
    });
    if (ref == cells.end()) {
      m.vs_reference_note =
          "the group has no variant without a baseline and otherwise the same estimator";
      continue;
    }
    const double total_a = m.Degenerate() ? 0.0 : m.stats.TotalVariance();
    m.vs_reference = ComparePaired(total_a, m.block_totals, ref->stats.TotalVariance(),
                                   ref->block_totals, m.stats.MeanSquaredError(), m.block_mse,
                                   ref->stats.MeanSquaredError(), ref->block_mse);
    if (!m.vs_reference)
      m.vs_reference_note = "fewer than 2 replicate blocks, or no variance in the reference";
  }
}

nlohmann::json RunPlannedGroup(const SweepConfig& config, const GroupSpec& group, EnvTruths& truths,
                               int threads) {
  const EnvModel& env = *config.envs[group.env];
  nlohmann::json cells = nlohmann::json::array();
  for (const CellMeasurement& m :
       MeasureGroup(env, truths, group.batch_size, group.replicates, config.seed, threads,
                    group.variants, group.sample_count, config.DecomposeOf(group.env)))
    cells.push_back(CellJson(env, m));
  // Through text, as a checkpoint, a part or an MPI message carries it: every path then
  // assembles the same numbers (a NaN, which JSON writes as null, included).
  return nlohmann::json::parse(cells.dump());
}

nlohmann::json AssembleReport(const SweepPlan& plan, const std::vector<nlohmann::json>& group_cells,
                              nlohmann::json meta, double alpha) {
  nlohmann::json cells = nlohmann::json::array();
  for (const nlohmann::json& g : group_cells)
    for (const nlohmann::json& c : g) cells.push_back(c);
  nlohmann::json report;
  report["schema"] = kReportSchema;
  report["meta"] = std::move(meta);
  report["cells"] = std::move(cells);
  report["skipped"] = plan.skipped;
  ApplyFamilyVerdicts(report, alpha);
  return report;
}

SweepGroups::SweepGroups(const SweepConfig& config, int threads)
    : config_(config), plan_(PlanSweep(config)), threads_(threads) {
  for (const auto& env : config.envs) truths_.emplace_back(*env);
}

nlohmann::json SweepGroups::Run(size_t g) {
  const GroupSpec& group = plan_.groups.at(g);
  return RunPlannedGroup(config_, group, truths_[group.env], threads_);
}

bool SerialExecutor::RunAll(const std::vector<size_t>& todo,
                            const std::function<nlohmann::json(size_t)>& run,
                            const std::function<void(size_t, nlohmann::json)>& done,
                            const std::atomic<int>* stop) {
  for (size_t g : todo) {
    if (stop && stop->load() != 0) return false;
    done(g, run(g));
  }
  return true;
}

std::optional<nlohmann::json> RunSweepStages(const SweepConfig& config,
                                             const SweepOptions& options) {
  CheckSomeCellRuns(config);  // a report of skipped cells only would be no report
  const auto start = std::chrono::steady_clock::now();
  SweepGroups groups(config, options.threads);
  const SweepPlan& plan = groups.Plan();
  const bool part = options.part || options.shard_count > 1;
  const std::vector<size_t> mine = ShardGroups(plan, options.shard_index, options.shard_count);
  // Only a checkpoint and a part need the fingerprint (it hashes the executable, once).
  const nlohmann::json fingerprint =
      (part || !options.checkpoint.empty()) ? RunFingerprint(config) : nlohmann::json();
  std::optional<Checkpoint> checkpoint;
  if (!options.checkpoint.empty())
    checkpoint.emplace(options.checkpoint, fingerprint, options.resume);

  std::vector<nlohmann::json> cells(plan.groups.size());
  SweepProgress progress{.groups_done = 0,
                         .groups_total = mine.size(),
                         .cost_done = 0,
                         .cost_total = 0,
                         .cost_resumed = 0};
  std::vector<size_t> todo;  // dearest first: a dynamic queue then ends with the cheap ones
  for (size_t g : mine) {
    const GroupSpec& group = plan.groups[g];
    progress.cost_total += group.cost;
    std::optional<nlohmann::json> kept;
    if (checkpoint) kept = checkpoint->Load(g, group.id);
    if (!kept) {
      todo.push_back(g);
      continue;
    }
    cells[g] = std::move(*kept);
    progress.cost_resumed += group.cost;
    progress.cost_done += group.cost;
    ++progress.groups_done;
  }
  SerialExecutor serial;
  GroupExecutor& executor = options.executor ? *options.executor : serial;
  if (options.executor)
    std::stable_sort(todo.begin(), todo.end(),
                     [&](size_t a, size_t b) { return plan.groups[a].cost > plan.groups[b].cost; });
  // Per env: the cost left, and the cost and seconds of its groups run so far (each cell records
  // its group's seconds), for the ETA.
  std::vector<double> cost_left(config.envs.size(), 0.0), cost_run(config.envs.size(), 0.0),
      seconds_run(config.envs.size(), 0.0);
  for (size_t g : todo) cost_left[plan.groups[g].env] += plan.groups[g].cost;
  auto eta = [&]() -> std::optional<double> {
    double all_cost = 0, all_seconds = 0, left = 0;
    for (size_t e = 0; e < cost_run.size(); ++e)
      all_cost += cost_run[e], all_seconds += seconds_run[e];
    if (all_cost <= 0) return std::nullopt;
    for (size_t e = 0; e < cost_left.size(); ++e)
      left +=
          cost_left[e] * (cost_run[e] > 0 ? seconds_run[e] / cost_run[e] : all_seconds / all_cost);
    return left / executor.Parallelism();
  };
  const bool finished = executor.RunAll(
      todo, [&](size_t g) { return groups.Run(g); },
      [&](size_t g, nlohmann::json c) {
        if (checkpoint) checkpoint->Save(g, plan.groups[g].id, c);
        const GroupSpec& group = plan.groups[g];
        cost_left[group.env] -= group.cost;
        cost_run[group.env] += group.cost;
        if (!c.empty()) seconds_run[group.env] += c[0]["throughput"].value("seconds", 0.0);
        cells[g] = std::move(c);
        ++progress.groups_done;
        progress.cost_done += group.cost;
        progress.eta_seconds = eta();
        if (options.progress) options.progress(progress);
      },
      options.stop);
  if (!finished) return std::nullopt;
  nlohmann::json meta = RunMeta(config, options.threads);
  meta["seconds"] = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (checkpoint)
    meta["checkpoint"] = {{"dir", options.checkpoint}, {"resumed_groups", checkpoint->Loaded()}};
  const nlohmann::json how = executor.Describe();
  if (!how.is_null()) meta["executor"] = how;
  if (!part) return AssembleReport(plan, cells, std::move(meta), options.alpha);
  nlohmann::json part_groups = nlohmann::json::array();
  for (size_t g : mine)
    part_groups.push_back({{"id", plan.groups[g].id},
                           {"checksum", CellsChecksum(cells[g])},
                           {"cells", std::move(cells[g])}});
  nlohmann::json ids = nlohmann::json::array();
  for (const GroupSpec& g : plan.groups) ids.push_back(g.id);
  return nlohmann::json{{"schema", kPartSchema},
                        {"shard", {{"index", options.shard_index}, {"count", options.shard_count}}},
                        {"fingerprint", fingerprint},
                        {"alpha", options.alpha},
                        {"plan", {{"groups", ids}, {"cells", plan.cells}}},
                        {"meta", meta},
                        {"skipped", plan.skipped},
                        {"groups", part_groups}};
}

nlohmann::json RunSweep(const SweepConfig& config, const SweepOptions& options) {
  SweepOptions o = options;  // the whole grid, in one go
  o.stop = nullptr;
  o.shard_index = 0;
  o.shard_count = 1;
  o.part = false;
  return *RunSweepStages(config, o);
}

}  // namespace pgvar
