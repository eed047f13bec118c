// Running a sweep, in stages: a plan of cell groups (sweep_plan.h), the truths, the groups run
// (all, a shard's share, or what a checkpoint lacks), and the report assembled from their cells.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "config/config.h"
#include "model/env_model.h"
#include "stats/stats.h"
#include "stats/verdict.h"
#include "sweep/sweep_plan.h"

namespace pgvar {

// Everything measured for one cell.
struct CellMeasurement {
  Variant variant;
  int batch_size = 0;
  int64_t replicates = 0;
  Truth truth;
  GradientAccumulator stats{0, Eigen::VectorXd()};
  std::optional<Interval> ci95;
  std::optional<double> exact_total;                // tr(Cov) of the batch estimate from the oracle
  std::optional<Eigen::MatrixXd> exact_covariance;  // the oracle's Cov of one batch estimate
  std::string exact_note;                           // why exact_total is null
  bool decompose = false;                           // the env asks for the variance decomposition
  std::optional<VarianceDecomposition> decomposition;  // of one episode (decomposition.h)
  std::string decomposition_note;                      // why decomposition is null
  double rounding = 0;                                 // RoundingTolerance of one batch estimate
  bool deterministic = false;  // IdenticallyZero: the estimate is 0 whatever the batch
  double seconds = 0, episodes = 0, steps = 0;    // of the group's shared rollouts
  int shared_by = 1;                              // cells that share those rollouts
  Eigen::MatrixXd samples;                        // kept replicate estimates, one per column
  std::optional<Eigen::VectorXd> estimator_mean;  // the env's exact E[g] (truth_of_estimator)
  std::string estimator_mean_note;                // why estimator_mean is null
  std::optional<double> all_action_total;         // tr Cov of the group's all_action cell
  std::vector<double> block_totals, block_mse;    // per replicate block (group.h VariantResult)
  // Against the group's variant with no baseline and otherwise the same estimator (reward-to-go,
  // offset, axes), on the same trajectories; nullopt for that variant itself, or where the group
  // has none (vs_reference_note says why).
  std::optional<PairedComparison> vs_reference;
  std::string vs_reference_note;

  // bias = mean - truth; its standard error per component combines the Monte Carlo one with the
  // truth's own (for a reference truth).
  Eigen::VectorXd Bias() const { return stats.Mean() - truth.gradient; }
  Eigen::VectorXd BiasStderr() const;
  // max_k |bias_k| / stderr_k over the components whose standard error is above rounding
  // (descriptive: the verdict is Test()); nullopt where no component has one.
  std::optional<double> MaxZ() const;
  // A variance at rounding level: the estimate did not vary beyond its own rounding.
  bool Degenerate() const;
  // The cell's joint bias test (verdict.h).
  BiasTest Test() const;
};

// The second stage: one env's truths, asked of the env and its oracle once per sweep, however many
// groups (batch sizes) need them: the gradient at each offset, b* per weighting and offset, and
// the oracle's covariance per estimator (Cov(g) and b* do not depend on N; a 40-step lqr's takes
// about a second). Each is computed on one Eigen thread. Not thread-safe.
class EnvTruths {
 public:
  explicit EnvTruths(const EnvModel& env) : env_(env) {}
  const Truth& At(double offset);
  double OptimalBaseline(bool reward_to_go, double offset);
  // The oracle's Cov of one episode's estimate, or the reason there is none.
  const Result<Eigen::MatrixXd>& EpisodeCovariance(const EpisodeEstimator& e);
  // One episode's variance decomposition of each estimator (decomposition.h): the oracle's closed
  // form, or else (or with spec.force_nested) the nested Monte Carlo, run once for every estimator
  // not yet known, on streams keyed by the seed and the env alone: not by N, since a batch's
  // terms are one episode's over N. The reason, where neither exists.
  std::vector<Result<VarianceDecomposition>> Decompositions(const std::vector<EpisodeEstimator>& es,
                                                            const DecomposeSpec& spec,
                                                            uint64_t seed, int threads);

 private:
  struct Cov {
    EpisodeEstimator e;
    Result<Eigen::MatrixXd> cov;
  };
  const EnvModel& env_;
  std::map<double, Truth> truths_;
  std::map<std::pair<bool, double>, double> optimal_b_;
  std::vector<Cov> covariances_;
  struct Decomp {
    EpisodeEstimator e;
    Result<VarianceDecomposition> d;
  };
  std::vector<Decomp> decompositions_;
};

// Sets the decomposition of every cell of a group (or the reason it has none), from `truths`.
void AddDecompositions(const EnvModel& env, EnvTruths& truths, const DecomposeSpec& spec,
                       uint64_t seed, int threads, std::vector<CellMeasurement>& cells);

// The key of a group's trajectories: they depend on the env's parameters and the batch size, and on
// nothing else (model/stream_key.h).
StreamKey GroupStreamKey(const EnvModel& env, int n, uint64_t seed);

// Measures every variant of `env` at batch size n over `replicates` batches.
// REQUIRES: n >= MinBatchSize of every variant's baseline.
// The estimates of the first `sample_count` replicates are kept.
// Fills each cell's vs_reference (the paired comparison with its group's no-baseline variant).
void AddPairedComparisons(std::vector<CellMeasurement>& cells);
std::vector<CellMeasurement> MeasureGroup(const EnvModel& env, EnvTruths& truths, int n,
                                          int64_t replicates, uint64_t seed, int threads,
                                          const std::vector<Variant>& variants,
                                          int64_t sample_count = 0,
                                          const DecomposeSpec& decompose = {});
// The same with truths of its own.
std::vector<CellMeasurement> MeasureGroup(const EnvModel& env, int n, int64_t replicates,
                                          uint64_t seed, int threads,
                                          const std::vector<Variant>& variants,
                                          int64_t sample_count = 0,
                                          const DecomposeSpec& decompose = {});

// One cell of the report (schema pgvar-report/2).
nlohmann::json CellJson(const EnvModel& env, const CellMeasurement& m);

// The third stage: one planned group run, as the report's cells (JSON, which round-trips every
// double exactly, so a group's cells can be stored, sent and merged without changing a bit).
nlohmann::json RunPlannedGroup(const SweepConfig& config, const GroupSpec& group, EnvTruths& truths,
                               int threads);

// Stages one to three for one process: the plan and every env's truths, able to run any planned
// group. Under MPI every rank holds one, so that any rank can run any group.
class SweepGroups {
 public:
  SweepGroups(const SweepConfig& config, int threads);
  const SweepPlan& Plan() const { return plan_; }
  // The cells of plan group g. Not thread-safe (the truths are filled in as asked).
  nlohmann::json Run(size_t g);

 private:
  const SweepConfig& config_;
  SweepPlan plan_;
  int threads_;
  std::vector<EnvTruths> truths_;
};

// Where the groups run: in this process, one after the other (SerialExecutor), or spread over MPI
// ranks (mpi_executor.h). RunAll runs `run` on each of `todo` somewhere and calls `done` with its
// cells on the calling thread; it starts no group once *stop is nonzero and then returns false.
class GroupExecutor {
 public:
  virtual ~GroupExecutor() = default;
  virtual bool RunAll(const std::vector<size_t>& todo,
                      const std::function<nlohmann::json(size_t)>& run,
                      const std::function<void(size_t, nlohmann::json)>& done,
                      const std::atomic<int>* stop) = 0;
  // For the report's meta: how the groups were spread (null for one process).
  virtual nlohmann::json Describe() const { return nullptr; }
  // How many groups run at once (for the ETA).
  virtual int Parallelism() const { return 1; }
};

class SerialExecutor final : public GroupExecutor {
 public:
  bool RunAll(const std::vector<size_t>& todo, const std::function<nlohmann::json(size_t)>& run,
              const std::function<void(size_t, nlohmann::json)>& done,
              const std::atomic<int>* stop) override;
};

struct SweepProgress {
  size_t groups_done = 0, groups_total = 0;  // of this run (a shard's share), resumed ones too
  double cost_done = 0, cost_total = 0;      // estimated steps (sweep_plan.h)
  double cost_resumed = 0;                   // of the groups taken from the checkpoint
  // The groups left, each at the seconds per estimated step its env's finished groups took (a
  // cart-pole step costs fifty bandit steps), over the executor's parallelism; nullopt before
  // any group has run.
  std::optional<double> eta_seconds{};
};

struct SweepOptions {
  int threads = 1;
  double alpha = 0.01;  // family-wise level of the bias verdicts (ApplyFamilyVerdicts)
  // Run only shard `shard_index` of `shard_count` (ShardGroups); with more than one shard the
  // result is a part (MergeParts), not a report.
  int shard_index = 0, shard_count = 1;
  bool part = false;  // write a part even for one shard (--shard 0/1), so that merge takes it
  std::string checkpoint{};  // directory where each finished group is kept (checkpoint.h)
  bool resume = false;       // take the groups already kept there
  // Polled between groups: once nonzero, no further group starts (SIGINT, SIGTERM).
  const std::atomic<int>* stop = nullptr;
  // Where the groups run; nullptr: here, one after the other. Given one, the groups are handed
  // out dearest first, so that a dynamic queue ends on cheap groups.
  GroupExecutor* executor = nullptr;
  // Called after each group.
  std::function<void(const SweepProgress&)> progress{};
};

// The fourth stage: a report from every group's cells (in plan order), with the family-wise
// verdicts over all of them. `meta` goes into the report as it is.
nlohmann::json AssembleReport(const SweepPlan& plan, const std::vector<nlohmann::json>& group_cells,
                              nlohmann::json meta, double alpha);

// What a build and a config are: the facts that must agree for groups to be merged or resumed.
nlohmann::json RunFingerprint(const SweepConfig& config);
// The report's meta for this run (build facts, machine, threads, seed, config).
nlohmann::json RunMeta(const SweepConfig& config, int threads);
// What `pgvar --version` prints: the build facts meta records (version, commit, compiler, flags,
// random-stream version), on one line.
std::string BuildInfoLine();

// Runs the sweep, or the shard of it, and returns the report (or part); nullopt when options.stop
// ended it early, every group finished by then kept in the checkpoint.
std::optional<nlohmann::json> RunSweepStages(const SweepConfig& config,
                                             const SweepOptions& options);
// Runs the whole grid and returns the report.
nlohmann::json RunSweep(const SweepConfig& config, const SweepOptions& options);

}  // namespace pgvar
