// The lqr env as the sweep sees it: config parsing (every error with its JSON path) and the
// EnvModel, whose truth, optimal baseline, value baseline and exact covariances come from the
// exact oracle (lqr_oracle.h). Config and conventions: envs/lqr/LQR_NOTES.md.
#include <fmt/format.h>

#include <Eigen/Cholesky>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <tuple>

#include "config/json_check.h"
#include "core/episode.h"
#include "core/replicates.h"
#include "envs/lqr/lqr.h"
#include "envs/lqr/lqr_env.h"
#include "envs/lqr/lqr_groups.h"
#include "envs/lqr/lqr_oracle.h"
#include "model/env_model_for.h"

namespace pgvar {
namespace {

nlohmann::json Rows(const Eigen::MatrixXd& m) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index c = 0; c < m.cols(); ++c) row.push_back(m(r, c));
    rows.push_back(row);
  }
  return rows;
}

// theta = [K row-major, log_std].
Eigen::VectorXd ThetaOf(const LqrDef& d) {
  const int n = d.StateDim(), m = d.ActionDim();
  Eigen::VectorXd theta(m * n + 1);
  for (int i = 0; i < m; ++i)
    for (int j = 0; j < n; ++j) theta[i * n + j] = d.K(i, j);
  theta[m * n] = d.log_std;
  return theta;
}

class LqrModel final : public EnvModelFor<LqrModel> {
 public:
  // REQUIRES: ValidateLqrDef(def) passes (ParseLqr checks it first).
  explicit LqrModel(LqrDef def) : def_(std::move(def)), oracle_(def_), theta_(ThetaOf(def_)) {}

  // Calls f(policy, make_env) with the policy at `params` and the env factory of the shape's
  // instantiation (lqr_groups.h): 2 x 1 at fixed size, anything else at run-time size.
  template <class F>
  auto WithPolicy(const Eigen::VectorXd& params, F&& f) const {
    const int n = def_.StateDim(), m = def_.ActionDim();
    const LqrDef& def = def_;
    if (n == 2 && m == 1) {
      const Lqr21Policy policy(n, m, params);
      return f(policy, std::function<Lqr21Env()>([&def] { return Lqr21Env(def); }));
    }
    const LqrAnyPolicy policy(n, m, params);
    return f(policy, std::function<LqrAnyEnv()>([&def] { return LqrAnyEnv(def); }));
  }
  std::string_view Name() const override { return "lqr"; }
  nlohmann::json Params() const override {
    return {{"A", Rows(def_.A)},
            {"B", Rows(def_.B)},
            {"Q", Rows(def_.Q)},
            {"R", Rows(def_.R)},
            {"Q_final", Rows(def_.Q_final)},
            {"W", Rows(def_.W)},
            {"x0_mean",
             std::vector<double>(def_.x0_mean.data(), def_.x0_mean.data() + def_.x0_mean.size())},
            {"x0_cov", Rows(def_.x0_cov)},
            {"horizon", def_.horizon},
            {"discount", def_.discount},
            {"K", Rows(def_.K)},
            {"log_std", def_.log_std}};
  }
  int NumParams() const override { return def_.NumParams(); }
  int Horizon() const override { return def_.horizon; }
  double Discount() const override { return def_.discount; }
  const ExactOracle* Oracle() const override { return &oracle_; }
  // The oracle's V_t(x) = -x' P_t x + v_t(c), quadratic in the state.
  bool SupportsValue() const override { return Support().vector_value; }
  ValueTable ValueBaseline() const override {
    ValueTable v;
    double disc = 1.0;
    for (int t = 0; t < def_.horizon; ++t, disc *= def_.discount) {
      v.quadratic.push_back(-disc * oracle_.ValueMatrix(t));
      const double k0 = oracle_.ValueConstant(t, 0.0);
      v.v0.push_back(disc * k0);
      v.v1.push_back(disc * (oracle_.ValueConstant(t, 1.0) - k0));
    }
    return v;
  }
  Truth TruthAt(double offset) const override {
    Truth t;
    t.source = "exact";
    t.objective = oracle_.Objective(offset);
    t.gradient = oracle_.Gradient(offset);
    return t;
  }
  std::unique_ptr<EnvModel> WithPolicyParams(const Eigen::VectorXd& params) const override {
    LqrDef def = def_;
    const int n = def.StateDim(), m = def.ActionDim();
    for (int i = 0; i < m; ++i)
      for (int j = 0; j < n; ++j) def.K(i, j) = params[i * n + j];
    def.log_std = params[m * n];
    auto out = std::make_unique<LqrModel>(std::move(def));
    out->SetLabel(Label());
    return out;
  }
  // J* of the best controller of any kind, the noise-free time-varying linear one of the Riccati
  // recursion, with the terminal cost in the last reward (envs/lqr/LQR_NOTES.md): N_{H-1} =
  // Q_final, N_t = gamma P_{t+1}, P_t = Q + A'N_t A - A'N_t B (R + B'N_t B)^-1 B'N_t A, and the
  // noise W costs tr(N_t W) at each step. No stationary K reaches it exactly.
  Result<double> BestObjective() const override {
    const LqrDef d = WithLqrDefaults(def_);
    const Eigen::MatrixXd &A = d.A, &B = d.B;
    Eigen::MatrixXd P = d.Q_final;
    double v = 0;
    for (int t = d.horizon - 1; t >= 0; --t) {
      const bool last = t == d.horizon - 1;
      const Eigen::MatrixXd N = last ? d.Q_final : Eigen::MatrixXd(d.discount * P);
      const Eigen::MatrixXd gain =
          (d.R + B.transpose() * N * B).ldlt().solve(B.transpose() * N * A);
      const Eigen::MatrixXd p = d.Q + A.transpose() * N * A - A.transpose() * N * B * gain;
      P = 0.5 * (p + p.transpose());
      v = -(N * d.W).trace() + (last ? 0.0 : d.discount * v);
    }
    return -(P * d.x0_cov).trace() - d.x0_mean.dot(P * d.x0_mean) + v;
  }
  // The entropy of the action noise: m independent normals with one log_std.
  std::optional<double> PolicyEntropy() const override {
    return def_.ActionDim() * (0.5 * std::log(2 * M_PI * M_E) + def_.log_std);
  }
  bool SupportsFiniteDiff() const override { return true; }
  Eigen::VectorXd PolicyParams() const override { return theta_; }
  std::vector<std::string> ParamNames() const override {
    std::vector<std::string> names;
    for (int i = 0; i < def_.ActionDim(); ++i)
      for (int j = 0; j < def_.StateDim(); ++j) names.push_back(fmt::format("K[{}][{}]", i, j));
    names.push_back("log_std");
    return names;
  }

 private:
  LqrDef def_;
  LqrOracle oracle_;
  Eigen::VectorXd theta_;
};

// A rows x cols matrix given as an array of rows (rows, cols < 0: any, rectangular).
Eigen::MatrixXd MatrixAt(const nlohmann::json& j, const std::string& path, int rows, int cols) {
  if (!j.is_array() || j.empty() || !j[0].is_array())
    throw ConfigError(
        path,
        fmt::format("expected a matrix as an array of rows{}, got {}",
                    rows >= 0 && cols >= 0 ? fmt::format(" ({} x {})", rows, cols) : "",
                    j.is_array() ? (j.empty() ? "an empty array" : "a flat array") : Describe(j)));
  return NumberMatrix(j, path, rows, cols);
}

}  // namespace

std::unique_ptr<EnvModel> ParseLqr(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path,
              {"name", "label", "A", "B", "Q", "R", "Q_final", "W", "x0_mean", "x0_cov", "horizon",
               "discount", "K", "log_std"});
  for (const char* key : {"A", "B", "Q", "R"})
    if (!j.contains(key))
      throw ConfigError(Join(path, key), "required (A, B, Q and R have no defaults)");
  LqrDef def;
  const std::string a_path = Join(path, "A");
  def.A = MatrixAt(j["A"], a_path, -1, -1);
  const int n = static_cast<int>(def.A.rows());
  if (def.A.cols() != n)
    throw ConfigError(a_path,
                      fmt::format("expected a square matrix, got {} x {}", n, def.A.cols()));
  if (n > kLqrMaxDim)
    throw ConfigError(a_path, fmt::format("at most {} states, got {}", kLqrMaxDim, n));
  const std::string b_path = Join(path, "B");
  def.B = MatrixAt(j["B"], b_path, n, -1);
  const int m = static_cast<int>(def.B.cols());
  if (m < 1) throw ConfigError(b_path, "expected at least one column (one per action dimension)");
  if (m > kLqrMaxDim)
    throw ConfigError(b_path, fmt::format("at most {} action dimensions, got {}", kLqrMaxDim, m));
  def.Q = MatrixAt(j["Q"], Join(path, "Q"), n, n);
  def.R = MatrixAt(j["R"], Join(path, "R"), m, m);
  if (j.contains("Q_final")) def.Q_final = MatrixAt(j["Q_final"], Join(path, "Q_final"), n, n);
  if (j.contains("W")) def.W = MatrixAt(j["W"], Join(path, "W"), n, n);
  if (j.contains("x0_cov")) def.x0_cov = MatrixAt(j["x0_cov"], Join(path, "x0_cov"), n, n);
  if (j.contains("K")) def.K = MatrixAt(j["K"], Join(path, "K"), m, n);
  if (j.contains("x0_mean")) {
    const std::vector<double> mean =
        NumberArray(j["x0_mean"], Join(path, "x0_mean"), n, "one per state");
    def.x0_mean = Eigen::Map<const Eigen::VectorXd>(mean.data(), n);
  }
  if (j.contains("horizon"))
    def.horizon = static_cast<int>(Integer(j["horizon"], Join(path, "horizon"), 1, 100000));
  if (j.contains("discount")) {
    def.discount = Number(j["discount"], Join(path, "discount"));
    if (!(def.discount > 0 && def.discount <= 1))
      throw ConfigError(Join(path, "discount"),
                        fmt::format("expected a number in (0, 1], got {}", def.discount));
  }
  if (j.contains("log_std")) {
    def.log_std = Number(j["log_std"], Join(path, "log_std"));
    if (std::abs(def.log_std) > 20)
      throw ConfigError(
          Join(path, "log_std"),
          fmt::format("expected a log standard deviation in [-20, 20], got {}", def.log_std));
  }
  def = WithLqrDefaults(std::move(def));
  // ValidateLqrDef names the first bad field ("lqr: R must be symmetric positive definite"):
  // the field becomes the JSON path.
  try {
    ValidateLqrDef(def);
  } catch (const std::invalid_argument& e) {
    std::string what = e.what();
    if (what.rfind("lqr: ", 0) == 0) what = what.substr(5);
    const size_t space = what.find(' ');
    const std::string field = what.substr(0, space);
    if (space != std::string::npos && j.contains(field))
      throw ConfigError(Join(path, field), what.substr(space + 1));
    throw ConfigError(path, what);
  }
  // The oracle's recursions keep three n x n matrices per step (P_t, N_t, E[x_t x_t']) and the
  // value baseline a copy: checked before anything is allocated.
  const double tables = 4.0 * (def.horizon + 1) * n * n;
  if (tables > LqrOracle::kMaxMemory)
    throw ConfigError(
        Join(path, "horizon"),
        fmt::format("horizon {} with {} states needs {:.3g} doubles of per-step tables, "
                    "past the limit of {:.3g}",
                    def.horizon, n, tables, LqrOracle::kMaxMemory));
  auto model = std::make_unique<LqrModel>(Symmetrized(std::move(def)));
  // A closed loop A - B K that grows over the horizon overflows J: a config error, not a report
  // of nulls.
  const Truth truth = model->TruthAt(0.0);
  if (!std::isfinite(truth.objective) || !truth.gradient.allFinite())
    throw ConfigError(path, fmt::format("J or its gradient is not finite (J = {}): the closed loop "
                                        "A - B K diverges over the horizon",
                                        truth.objective));
  return model;
}

}  // namespace pgvar
