// The cart-pole envs as the sweep sees them: `cartpole` (Box2D, cartpole.h) and
// `cartpole_analytic` (the classic equations, cartpole_analytic.h), each with a linear softmax
// or Gaussian policy (linear_policy.h). There is no closed-form truth: TruthAt is a reference
// estimate (src/model/reference.h), computed once per model and cached on disk.
#include <fmt/format.h>
#include <omp.h>

#include <cmath>
#include <cstring>
#include <mutex>

#include "cli/quiet.h"
#include "config/json_check.h"
#include "core/episode.h"
#include "core/replicates.h"
#include "envs/cartpole/cartpole.h"
#include "envs/cartpole/cartpole_analytic.h"
#include "envs/cartpole/cartpole_groups.h"
#include "envs/cartpole/linear_policy.h"
#include "model/env_model_for.h"
#include "model/reference.h"
#include "model/stream_key.h"
#include "policy/mlp_config.h"
#include "policy/mlp_policy.h"

namespace pgvar {
namespace {

enum class PolicyKind { kSoftmax, kGaussian };

// The entropy of a normal distribution with this log standard deviation.
double GaussianEntropy(double log_std) { return 0.5 * std::log(2 * M_PI * M_E) + log_std; }

constexpr const char* kFeatureNames[kCartpoleFeatures] = {"x", "x_dot", "theta", "theta_dot",
                                                          "bias"};

struct CartpoleSpec {
  PolicyKind policy = PolicyKind::kSoftmax;
  Eigen::VectorXd params;  // softmax: W row by row (10); gaussian: [w (5), log_std]; mlp: mlp.h
  // A network over [x, x_dot, theta, theta_dot] instead of the linear policy; `policy` is then its
  // head and `params` its parameters.
  std::optional<MlpPolicyConfig> mlp;
  int max_steps = cartpole::kDefaultMaxSteps;
  int velocity_iterations = CartpoleDef{}.velocity_iterations;  // Box2D only
  int position_iterations = CartpoleDef{}.position_iterations;
  CartpoleIntegrator integrator =
      CartpoleIntegrator::kSemiImplicitEuler;  // the classic equations only
};

// The config's names of the integrators: Gymnasium's values of CartPoleEnv.kinematics_integrator.
constexpr const char* IntegratorName(CartpoleIntegrator i) {
  return i == CartpoleIntegrator::kExplicitEuler ? "euler" : "semi_implicit_euler";
}

template <class Physics>
struct PhysicsTraits;
template <>
struct PhysicsTraits<Box2DCartpole> {
  static constexpr const char* kName = "cartpole";
  static constexpr bool kIterations = true;
  static CartpoleDef Def(const CartpoleSpec& s) {
    return {.max_steps = s.max_steps,
            .velocity_iterations = s.velocity_iterations,
            .position_iterations = s.position_iterations};
  }
};
template <>
struct PhysicsTraits<AnalyticCartpole> {
  static constexpr const char* kName = "cartpole_analytic";
  static constexpr bool kIterations = false;
  static CartpoleAnalyticDef Def(const CartpoleSpec& s) {
    return {.max_steps = s.max_steps, .integrator = s.integrator};
  }
};

template <class Physics>
class CartpoleModel final : public EnvModelFor<CartpoleModel<Physics>> {
  using Traits = PhysicsTraits<Physics>;

 public:
  explicit CartpoleModel(CartpoleSpec spec) : spec_(std::move(spec)) {}

  std::string_view Name() const override { return Traits::kName; }
  nlohmann::json Params() const override {
    nlohmann::json j;
    const Eigen::VectorXd& p = spec_.params;
    if (spec_.mlp) {
      j["policy"] = spec_.mlp->canonical;
    } else if (spec_.policy == PolicyKind::kSoftmax) {
      j["policy"] = "softmax";
      j["weights"] = {
          std::vector<double>(p.data(), p.data() + kCartpoleFeatures),
          std::vector<double>(p.data() + kCartpoleFeatures, p.data() + 2 * kCartpoleFeatures)};
    } else {
      j["policy"] = "gaussian";
      j["weights"] = std::vector<double>(p.data(), p.data() + kCartpoleFeatures);
      j["log_std"] = p[kCartpoleFeatures];
    }
    j["max_steps"] = spec_.max_steps;
    if constexpr (Traits::kIterations) {
      j["velocity_iterations"] = spec_.velocity_iterations;
      j["position_iterations"] = spec_.position_iterations;
    } else {
      j["integrator"] = IntegratorName(spec_.integrator);
    }
    return j;
  }
  int NumParams() const override { return static_cast<int>(spec_.params.size()); }
  int Horizon() const override { return spec_.max_steps; }
  double Discount() const override { return 1.0; }

  // Calls f(policy, make_env) with the concrete policy at `params` and its env factory.
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    const auto def = Traits::Def(spec_);
    if (spec_.mlp) {
      const MlpShape& shape = spec_.mlp->shape;
      auto net = std::make_shared<const Mlp>(shape, params.head(shape.NumParams()));
      if (spec_.policy == PolicyKind::kSoftmax) {
        using E = CartpoleTask<Physics, CartpoleActions::kDiscrete>;
        const MlpSoftmaxPolicy<CartpoleObs> policy(std::move(net));
        return f(policy, std::function<E()>([def] { return E(def); }));
      }
      using E = CartpoleTask<Physics, CartpoleActions::kContinuous>;
      const MlpGaussianPolicy<CartpoleObs> policy(std::move(net),
                                                  params.tail(params.size() - shape.NumParams()));
      return f(policy, std::function<E()>([def] { return E(def); }));
    }
    if (spec_.policy == PolicyKind::kSoftmax) {
      using E = CartpoleTask<Physics, CartpoleActions::kDiscrete>;
      const LinearSoftmaxPolicy policy(params);
      return f(policy, std::function<E()>([def] { return E(def); }));
    }
    using E = CartpoleTask<Physics, CartpoleActions::kContinuous>;
    const GaussianLinearPolicy policy(params);
    return f(policy, std::function<E()>([def] { return E(def); }));
  }

  // Every reward is 1 + c and an episode of T steps returns (1 + c) T, so J_c = (1 + c) E[T] and
  // grad J_c = (1 + c) grad E[T]: the reference at c = 0 scales exactly, standard errors with it.
  Truth TruthAt(double offset) const override {
    const ReferenceEstimate& r = Reference();
    const double k = 1.0 + offset;
    return {.source = "reference",
            .objective = k * r.objective,
            .objective_stderr = std::abs(k) * r.objective_stderr,
            .gradient = k * r.gradient,
            .gradient_stderr = Eigen::VectorXd(std::abs(k) * r.gradient_stderr),
            .gradient_covariance = Eigen::MatrixXd(k * k * r.gradient_covariance)};
  }

  // Every reward is 1 + c, so the past return (1 + c) t is a function of the state being alive at
  // t: conditioning on the history is conditioning on the state.
  std::vector<VarianceDecomposition> NestedDecomposition(const std::vector<NestedVariant>& variants,
                                                         const DecomposeSpec& spec, StreamKey key,
                                                         int threads) const override {
    std::vector<VarianceDecomposition> ds =
        EnvModelFor<CartpoleModel>::NestedDecomposition(variants, spec, key, threads);
    for (VarianceDecomposition& d : ds) d.conditioning = Conditioning::kState;
    return ds;
  }

  bool SupportsFiniteDiff() const override { return true; }
  Eigen::VectorXd PolicyParams() const override { return spec_.params; }
  std::vector<ParamBlock> ParamBlocks() const override {
    if (spec_.mlp) return spec_.mlp->Blocks();
    return EnvModel::ParamBlocks();
  }
  std::vector<std::string> ParamNames() const override {
    if (spec_.mlp) return spec_.mlp->ParamNames();
    std::vector<std::string> names;
    if (spec_.policy == PolicyKind::kSoftmax) {
      for (const char* action : {"left", "right"})
        for (const char* f : kFeatureNames) names.push_back(fmt::format("{}.{}", action, f));
    } else {
      for (const char* f : kFeatureNames) names.push_back(fmt::format("w.{}", f));
      names.push_back("log_std");
    }
    return names;
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    CartpoleSpec spec = spec_;
    spec.params = params;
    if (spec.mlp) spec.mlp = spec.mlp->WithParams(params);
    auto out = std::make_unique<CartpoleModel>(std::move(spec));
    out->SetLabel(this->Label());
    return out;
  }
  bool SetPolicyParams(const Eigen::VectorXd& params) override {
    spec_.params = params;
    if (spec_.mlp) spec_.mlp = spec_.mlp->WithParams(params);
    std::lock_guard<std::mutex> lock(mu_);
    reference_.reset();
    return true;
  }
  // Every step pays 1, so no policy does better than lasting max_steps.
  Result<double> BestObjective() const override { return spec_.max_steps; }
  // The Gaussian's entropy, 1/2 log(2 pi e) + log_std, the same in every state; the softmax's
  // depends on the state, and only Evaluate() measures it.
  std::optional<double> PolicyEntropy() const override {
    if (spec_.policy != PolicyKind::kGaussian) return std::nullopt;
    return GaussianEntropy(spec_.params[spec_.params.size() - 1]);
  }
  bool SupportsEvaluate() const override { return true; }
  EnvModel::EvaluationEpisodes Evaluate(StreamKey key, int64_t episodes,
                                        int threads) const override {
    return WithPolicy(spec_.params, [&](const auto& policy, const auto& make_env) {
      using E = typename std::decay_t<decltype(make_env)>::result_type;
      EnvPool<E> envs(threads, make_env);
      EnvModel::EvaluationEpisodes out{std::vector<double>(episodes),
                                       std::vector<double>(episodes)};
      const std::optional<double> constant_entropy = PolicyEntropy();
      ForEachOnPool(
          envs, episodes, 16, [] { return 0; },
          [&](E& env, int&, int64_t i) {
            Stream rng(key, Purpose::kEvaluation, 0, static_cast<uint64_t>(i));
            double entropy_sum = 0;
            const EpisodeEnd end = RunEpisode(
                env, policy, rng, env.MaxSteps(),
                [&](int, const auto& obs, const auto&, double, double) {
                  if constexpr (requires { policy.ProbRight(obs); }) {
                    // The binary entropy -p log p - (1 - p) log(1 - p), from the stable log-probs.
                    const double p = policy.ProbRight(obs);
                    entropy_sum -= p * policy.LogProb(obs, 1) + (1 - p) * policy.LogProb(obs, 0);
                  } else if constexpr (requires { policy.Prob(obs, 1); }) {
                    const double p = policy.Prob(obs, 1);
                    entropy_sum -= p * policy.LogProb(obs, 1) + (1 - p) * policy.LogProb(obs, 0);
                  }
                });
            out.returns[i] = end.r;
            out.entropies[i] =
                constant_entropy ? *constant_entropy : entropy_sum / std::max(1, end.steps);
          });
      return out;
    });
  }

 private:
  // The reference at offset 0: from the cache if it holds this very one, else computed (with
  // OpenMP's default thread count; the result does not depend on it) and cached.
  const ReferenceEstimate& Reference() const {
    std::lock_guard<std::mutex> lock(mu_);
    if (reference_) return *reference_;
    // The reference keeps every replicate's estimate and their full covariance: past this many
    // parameters (a 64 x 64 network has 4,610) that is gigabytes. Training, fdcheck and the
    // benchmarks do not need it.
    constexpr int kMaxReferenceParams = 1024;
    if (NumParams() > kMaxReferenceParams)
      throw std::length_error(fmt::format(
          "the reference gradient of \"{}\" would hold a {} x {} covariance ({} parameters, "
          "pgvar's limit for a reference is {}): sweep a smaller network here (\"hidden\": "
          "[16, 16] has 386), or study this one with pgvar train and fdcheck",
          this->Label(), NumParams(), NumParams(), NumParams(), kMaxReferenceParams));
    const ReferenceSettings settings;
    const nlohmann::json params = Params();
    // The key also holds a fingerprint of the code the episodes run on (random streams, physics,
    // policy sampling), so that a cache written by another build of any of them is not reused.
    const nlohmann::json cache_key = {{"env", Name()},
                                      {"params", params},
                                      {"reference", settings.ToJson()},
                                      {"fingerprint", Fingerprint(settings.seed)}};
    if (std::optional<ReferenceEstimate> cached = LoadReference(cache_key)) {
      reference_ = std::move(cached);
      if (!Quiet())
        fmt::print(stderr, "pgvar: reference gradient of {} \"{}\" read from the cache, {}\n",
                   Name(), this->Label(), ReferenceCachePath(cache_key));
      return *reference_;
    }
    const StreamKey key{settings.seed, EnvStreamHash("reference", Name(), params)};
    reference_ = WithPolicy(spec_.params, [&](const auto& policy, const auto& make_env) {
      return EstimateReference(policy, make_env, key, settings, omp_get_max_threads());
    });
    const std::string path = StoreReference(cache_key, *reference_);
    if (!Quiet())
      fmt::print(stderr,
                 "pgvar: reference gradient of {} \"{}\": {} episodes, |stderr|/|grad| = {:.2f}%, "
                 "{:.1f} s{}\n",
                 Name(), this->Label(), reference_->episodes, 100 * reference_->RelativeStderr(),
                 reference_->seconds, path.empty() ? "" : ", cached in " + path);
    if (!reference_->converged)
      fmt::print(stderr,
                 "pgvar: warning: the reference of \"{}\" stopped at {} episodes above its target "
                 "(|stderr|/|grad| <= {}%): its stderr is reported and enters every max_z\n",
                 this->Label(), reference_->episodes, 100 * settings.target_relative_stderr);
    return *reference_;
  }

  // FNV-1a over the bits of every observation and action of 4 episodes (at most 100 steps each)
  // of this env and policy, on streams no estimate uses.
  std::string Fingerprint(uint64_t seed) const {
    const uint64_t h = WithPolicy(spec_.params, [&](const auto& policy, const auto& make_env) {
      auto env = make_env();
      uint64_t hash = Hash64("fingerprint");
      auto mix = [&hash](const auto& value) {
        unsigned char bytes[sizeof(value)];
        std::memcpy(bytes, &value, sizeof(value));
        for (unsigned char c : bytes) hash = (hash ^ c) * 0x100000001b3ULL;
      };
      for (uint64_t i = 0; i < 4; ++i) {
        // Replicate 2^32 - 1: the counter word this always was (it was ~0, truncated).
        Stream rng({seed, Hash64("fingerprint")}, Purpose::kReference, Stream::kIndexLimit - 1, i);
        // obs_0, a_0, obs_1, a_1, ..., a_{T-1}, obs_T.
        RunEpisode(
            env, policy, rng, std::min(env.MaxSteps(), 100),
            [&](int, const auto& obs, const auto& a, double, double) {
              mix(obs);
              mix(a);
            },
            [&](const auto& last) { mix(last); });
      }
      return hash;
    });
    return fmt::format("{:016x}", h);
  }

  CartpoleSpec spec_;
  mutable std::mutex mu_;
  mutable std::optional<ReferenceEstimate> reference_;
};

// Names the JSON shape of `j` for messages about nested arrays.
std::string Shape(const nlohmann::json& j) {
  if (!j.is_array()) return Describe(j);
  if (!j.empty() && j[0].is_array()) return fmt::format("a nested array of {} rows", j.size());
  return fmt::format("an array of {} numbers", j.size());
}

template <class Physics>
std::unique_ptr<EnvModel> ParseCartpoleWith(const nlohmann::json& j, const std::string& path) {
  using Traits = PhysicsTraits<Physics>;
  if constexpr (!Traits::kIterations)
    for (const char* key : {"velocity_iterations", "position_iterations"})
      if (j.contains(key))
        throw ConfigError(Join(path, key),
                          std::string("only the Box2D \"cartpole\" has solver iterations (") +
                              Traits::kName + " integrates the classic equations)");
  if constexpr (Traits::kIterations)
    if (j.contains("integrator"))
      throw ConfigError(Join(path, "integrator"),
                        "only \"cartpole_analytic\" has an integrator (the Box2D "
                        "\"cartpole\" steps with Box2D's own semi-implicit Euler)");
  std::vector<std::string> known = {"name", "label", "policy", "weights", "log_std", "max_steps"};
  if constexpr (Traits::kIterations)
    known.insert(known.end(), {"velocity_iterations", "position_iterations"});
  else
    known.push_back("integrator");
  CheckObject(j, path, known);
  CartpoleSpec s;
  if (j.contains("policy") && j["policy"].is_object()) {
    for (const char* key : {"weights", "log_std"})
      if (j.contains(key))
        throw ConfigError(Join(path, key), std::string("a network policy takes its \"") + key +
                                               "\" inside \"policy\" (\"layers\", \"log_std\")");
    s.mlp = ParseMlpPolicy(j["policy"], Join(path, "policy"),
                           {.inputs = 4,
                            .actions = 2,
                            .action_dims = 1,
                            .inputs_are = "[x, x_dot, theta, theta_dot]"});
    s.policy = s.mlp->head == MlpHead::kSoftmax ? PolicyKind::kSoftmax : PolicyKind::kGaussian;
    s.params = s.mlp->params;
  } else if (j.contains("policy")) {
    const std::string p = String(j["policy"], Join(path, "policy"));
    if (p == "gaussian")
      s.policy = PolicyKind::kGaussian;
    else if (p != "softmax")
      throw ConfigError(Join(path, "policy"),
                        "unknown policy \"" + p + "\" (known: softmax, gaussian)");
  }
  const std::string wpath = Join(path, "weights");
  if (s.mlp) {
    // the network's parameters are set above
  } else if (s.policy == PolicyKind::kSoftmax) {
    s.params.setZero(LinearSoftmaxPolicy::kNumParams);
    if (j.contains("log_std"))
      throw ConfigError(Join(path, "log_std"), "only the gaussian policy has a log_std");
    if (j.contains("weights")) {
      const auto& w = j["weights"];
      if (!w.is_array() || w.empty() || !w[0].is_array())
        throw ConfigError(wpath,
                          "expected a 2x5 nested array (one row of weights for [x, x_dot, theta, "
                          "theta_dot, 1] per action: left, right), got " +
                              Shape(w));
      if (w.size() != 2)
        throw ConfigError(
            wpath, fmt::format("expected 2 rows (one per action: left, right), got {}", w.size()));
      for (size_t a = 0; a < 2; ++a) {
        const std::vector<double> row = NumberArray(w[a], Index(wpath, a), kCartpoleFeatures);
        for (int f = 0; f < kCartpoleFeatures; ++f) s.params[a * kCartpoleFeatures + f] = row[f];
      }
    }
  } else {
    s.params.setZero(GaussianLinearPolicy::kNumParams);
    if (j.contains("weights")) {
      const auto& w = j["weights"];
      if (w.is_array() && !w.empty() && w[0].is_array())
        throw ConfigError(wpath,
                          "the gaussian policy takes 5 weights for [x, x_dot, theta, theta_dot, 1] "
                          "(a flat array), got " +
                              Shape(w));
      const std::vector<double> row = NumberArray(w, wpath, kCartpoleFeatures);
      for (int f = 0; f < kCartpoleFeatures; ++f) s.params[f] = row[f];
    }
    if (j.contains("log_std")) {
      const double ls = Number(j["log_std"], Join(path, "log_std"));
      if (std::abs(ls) > 20)
        throw ConfigError(
            Join(path, "log_std"),
            fmt::format("expected a log standard deviation in [-20, 20], got {}", ls));
      s.params[kCartpoleFeatures] = ls;
    }
  }
  if (j.contains("max_steps"))
    s.max_steps = static_cast<int>(Integer(j["max_steps"], Join(path, "max_steps"), 1, 100000));
  if (j.contains("integrator")) {
    const std::string at = Join(path, "integrator");
    const std::string name = String(j["integrator"], at);
    if (name == IntegratorName(CartpoleIntegrator::kExplicitEuler))
      s.integrator = CartpoleIntegrator::kExplicitEuler;
    else if (name != IntegratorName(CartpoleIntegrator::kSemiImplicitEuler))
      throw ConfigError(at, "unknown integrator \"" + name +
                                "\" (known: euler, Gymnasium's default; "
                                "semi_implicit_euler, pgvar's default, which Box2D also does)");
  }
  if (j.contains("velocity_iterations"))
    s.velocity_iterations = static_cast<int>(
        Integer(j["velocity_iterations"], Join(path, "velocity_iterations"), 1, 1000));
  if (j.contains("position_iterations"))
    s.position_iterations = static_cast<int>(
        Integer(j["position_iterations"], Join(path, "position_iterations"), 0, 1000));
  return std::make_unique<CartpoleModel<Physics>>(std::move(s));
}

}  // namespace

std::unique_ptr<EnvModel> ParseCartpole(const nlohmann::json& j, const std::string& path) {
  return ParseCartpoleWith<Box2DCartpole>(j, path);
}

std::unique_ptr<EnvModel> ParseCartpoleAnalytic(const nlohmann::json& j, const std::string& path) {
  return ParseCartpoleWith<AnalyticCartpole>(j, path);
}

}  // namespace pgvar
