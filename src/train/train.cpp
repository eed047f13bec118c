#include "train/train.h"

#include <fmt/format.h>
#include <omp.h>

#include <cmath>
#include <exception>
#include <memory>

#include "core/group.h"
#include "model/baseline_spec.h"
#include "model/stream_key.h"
#include "stats/stats.h"
#include "sweep/sweep_plan.h"

namespace pgvar {
namespace {

// Adam's usual defaults (Kingma and Ba 2015).
constexpr double kAdamBeta1 = 0.9, kAdamBeta2 = 0.999, kAdamEpsilon = 1e-8;

// The step an optimizer takes on an estimate of grad J: ascent, since J is a reward.
class Stepper {
 public:
  Stepper(Optimizer o, double learning_rate, int dim)
      : optimizer_(o),
        lr_(learning_rate),
        m_(Eigen::VectorXd::Zero(dim)),
        v_(Eigen::VectorXd::Zero(dim)) {}
  Eigen::VectorXd Step(const Eigen::VectorXd& g) {
    if (optimizer_ == Optimizer::kSgd) return lr_ * g;
    ++t_;
    m_ = kAdamBeta1 * m_ + (1 - kAdamBeta1) * g;
    v_ = kAdamBeta2 * v_ + (1 - kAdamBeta2) * g.cwiseAbs2();
    const double c1 = 1 - std::pow(kAdamBeta1, t_), c2 = 1 - std::pow(kAdamBeta2, t_);
    return (lr_ * (m_ / c1).array() / ((v_ / c2).array().sqrt() + kAdamEpsilon)).matrix();
  }

 private:
  Optimizer optimizer_;
  double lr_;
  Eigen::VectorXd m_, v_;
  int t_ = 0;
};

// What the streams of an env's trainings depend on: its spec at theta_0.
uint64_t EnvHash(const EnvModel& env) { return EnvStreamHash("train", env.Name(), env.Params()); }

StreamKey TrainKey(uint64_t seed, uint64_t env_hash, int n, int seed_index, int iteration) {
  const uint64_t base = Hash64(fmt::format("train|N={}|seed={}", n, seed_index), env_hash);
  return {seed, Hash64(fmt::format("|k={}", iteration), base)};
}

// Shared by every run of the env (any N, variant or learning rate): evaluations at the same
// (training, iteration) are paired.
StreamKey EvalKey(uint64_t seed, uint64_t env_hash, int seed_index, int iteration) {
  return {seed, Hash64(fmt::format("train-eval|seed={}|k={}", seed_index, iteration), env_hash)};
}

// B = tr Cov_1 / |grad J|^2 of the variant's single-episode estimator at env's parameters, from
// the oracle's closed form; NaN without one.
double ExactNoiseScale(const EnvModel& env, const Variant& v) {
  const ExactOracle* oracle = env.Oracle();
  const std::optional<ExactBaseline> exact = SpecOf(v.baseline.kind).exact;
  if (!oracle || !exact) return NAN;
  const EpisodeEstimator e{.reward_to_go = v.reward_to_go,
                           .baseline = *exact,
                           .constant = v.baseline.value,
                           .offset = v.offset};
  const Result<Eigen::MatrixXd> cov = oracle->EpisodeCovariance(e);
  if (!cov) return NAN;
  return cov->trace() / oracle->Gradient(v.offset).squaredNorm();
}

// One batch estimate of `variant` at env's parameters, through the sweep's group machinery
// (one replicate, the estimate kept as its sample).
Eigen::VectorXd EstimateOnce(const EnvModel& env, const Variant& variant, int n, StreamKey key) {
  GroupPlan plan;
  plan.key = key;
  plan.batch_size = n;
  plan.replicates = 1;
  plan.threads = 1;
  plan.variants = {variant};
  plan.needs = NeedsOf(plan.variants);
  plan.fit_states = env.TabularStates();
  plan.sample_count = 1;
  plan.purpose = Purpose::kTrain;
  plan.truths = {Eigen::VectorXd::Zero(env.NumParams())};  // no truth along the way: unused
  plan.optimal_b = {variant.baseline.kind == BaselineKind::kOptimal
                        ? env.Oracle()->OptimalBaseline(variant.reward_to_go, variant.offset)
                        : 0.0};
  ValueTable value;
  if (plan.needs.value) {
    value = env.ValueBaseline();
    plan.value = &value;
  }
  return env.Run(plan).variants[0].samples.col(0);
}

// J at offset 0 and the policy entropy: from the oracle, or on `key`'s kEvaluation streams.
Evaluation EvaluateAt(const EnvModel& env, const TrainSettings& settings, StreamKey key) {
  Evaluation out;
  if (const ExactOracle* oracle = env.Oracle()) {
    out.objective = oracle->Objective(0.0);
    out.entropy = env.PolicyEntropy().value_or(NAN);
    return out;
  }
  const EnvModel::EvaluationEpisodes e = env.Evaluate(key, settings.eval_episodes, 1);
  const MeanWithStderr j = MeanAndStderr(e.returns);
  double entropy = 0;
  for (double h : e.entropies) entropy += h;
  out.objective = j.mean;
  out.objective_se = j.se;
  out.entropy = entropy / static_cast<double>(e.entropies.size());
  return out;
}

}  // namespace

std::vector<TrainRun> PlanTraining(const TrainConfig& config) {
  const SweepPlan plan = PlanSweep(config.sweep);
  int largest_n = 1;
  for (int n : config.sweep.batch_sizes) largest_n = std::max(largest_n, n);
  std::vector<TrainRun> runs;
  for (const GroupSpec& g : plan.groups)
    for (const Variant& v : g.variants)
      for (double lr : config.train.LearningRatesOf(g.env))
        runs.push_back({.env = g.env,
                        .batch_size = g.batch_size,
                        .variant = v,
                        .learning_rate = lr,
                        .iterations = config.train.IterationsAt(g.batch_size),
                        .eval_every = config.train.EvalEveryAt(g.batch_size, largest_n)});
  return runs;
}

TrainCurve TrainOnce(const TrainConfig& config, const TrainRun& run, int seed_index) {
  const EnvModel& env0 = *config.sweep.envs[run.env];
  const TrainSettings& settings = config.train;
  const uint64_t seed = config.sweep.seed, env_hash = EnvHash(env0);
  Eigen::VectorXd theta = env0.PolicyParams();
  Stepper stepper(settings.optimizer, run.learning_rate, env0.NumParams());
  std::unique_ptr<EnvModel> current;
  const EnvModel* model = &env0;
  const bool fits =
      NeedsOf({run.variant}).fitted;  // fitted_value trains its fit on N more episodes
  double last_step = NAN;
  TrainCurve c;
  for (int k = 0;; ++k) {
    if (k % run.eval_every == 0 || k == run.iterations) {
      const Evaluation e = EvaluateAt(*model, settings, EvalKey(seed, env_hash, seed_index, k));
      c.iteration.push_back(k);
      c.objective.push_back(e.objective);
      c.objective_se.push_back(e.objective_se);
      c.entropy.push_back(e.entropy);
      c.step_norm.push_back(last_step);
      // Along the curve only where it is asked for (the budget mode's critical batch size): the
      // lqr's closed-form covariance takes up to a second.
      c.noise_scale.push_back(
          settings.budget_episodes || k == 0 ? ExactNoiseScale(*model, run.variant) : NAN);
    }
    if (k == run.iterations) break;
    if (c.diverged) continue;  // theta stays where it last was finite
    const Eigen::VectorXd g = EstimateOnce(*model, run.variant, run.batch_size,
                                           TrainKey(seed, env_hash, run.batch_size, seed_index, k));
    if (k == 0) c.first_estimate = g;
    c.train_episodes += static_cast<int64_t>(run.batch_size) * (fits ? 2 : 1);
    const Eigen::VectorXd step = stepper.Step(g);
    if (!step.allFinite() || !(theta + step).allFinite()) {
      c.diverged = true;
      continue;
    }
    theta += step;
    last_step = step.norm();
    // In place where the env can (its own copy, made at the first step): the same state as a
    // rebuild, without remaking what the parameters do not change.
    if (!current || settings.rebuild_each_step || !current->SetPolicyParams(theta))
      current = env0.WithPolicyParams(theta);
    model = current.get();
  }
  return c;
}

std::vector<std::vector<TrainCurve>> TrainAll(const TrainConfig& config,
                                              const std::vector<TrainRun>& runs, int threads) {
  const int seeds = config.train.seeds;
  std::vector<std::vector<TrainCurve>> out(runs.size(), std::vector<TrainCurve>(seeds));
  const int64_t tasks = static_cast<int64_t>(runs.size()) * seeds;
  std::exception_ptr error;
  // Each (run, seed) is one task writing its own slot: which thread runs it changes nothing.
#pragma omp parallel for schedule(dynamic, 1) num_threads(std::max(1, threads))
  for (int64_t t = 0; t < tasks; ++t) {
    try {
      out[t / seeds][t % seeds] = TrainOnce(config, runs[t / seeds], static_cast<int>(t % seeds));
    } catch (...) {
#pragma omp critical(pgvar_train_error)
      if (!error) error = std::current_exception();
    }
  }
  if (error) std::rethrow_exception(error);
  return out;
}

}  // namespace pgvar
