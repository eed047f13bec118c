#include "envs/tabular/tabular_estimator_truth.h"

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "core/softmax.h"

namespace pgvar {
namespace {

Eigen::MatrixXd PolicyProbs(const TabularDef& def) {
  const TabularSoftmax policy(TabularLogits(def));
  Eigen::MatrixXd pi(def.states, def.actions);
  for (int s = 0; s < def.states; ++s)
    for (int a = 0; a < def.actions; ++a) pi(s, a) = policy.Prob(s, a);
  return pi;
}

// Q_t(s, a) of discount gamma at offset c, column s * A + a; V in `v` (horizon + 1 rows).
Eigen::MatrixXd QTable(const TabularDef& def, const Eigen::MatrixXd& pi, double gamma,
                       double offset, Eigen::MatrixXd& v) {
  const int n = def.states, h = def.horizon, na = def.actions;
  v = Eigen::MatrixXd::Zero(h + 1, n);
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(h, n * na);
  for (int t = h - 1; t >= 0; --t)
    for (int s = 0; s < n; ++s)
      for (int a = 0; a < na; ++a) {
        double x = 0.0;
        for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
          const TabularBranch& b = def.branches[k];
          x += b.prob * (b.reward + offset + (b.terminated ? 0.0 : gamma * v(t + 1, b.next)));
        }
        q(t, s * na + a) = x;
        v(t, s) += pi(s, a) * x;
      }
  return q;
}

// sum_a grad pi(a|s) x(a) for a tabular softmax, added to row s of g with weight w.
void AddPolicyGradient(const Eigen::MatrixXd& pi, int s, const Eigen::VectorXd& x, double w,
                       Eigen::VectorXd& g) {
  const int na = static_cast<int>(pi.cols());
  const double mean = pi.row(s).dot(x);
  for (int b = 0; b < na; ++b) g[s * na + b] += w * pi(s, b) * (x[b] - mean);
}

}  // namespace

Eigen::MatrixXd TabularStateDistribution(const TabularDef& def) {
  const Eigen::MatrixXd pi = PolicyProbs(def);
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(def.horizon + 1, def.states);
  d.row(0) = def.initial.transpose();
  for (int t = 0; t < def.horizon; ++t)
    for (int s = 0; s < def.states; ++s)
      for (int a = 0; a < def.actions; ++a)
        for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
          const TabularBranch& b = def.branches[k];
          if (!b.terminated) d(t + 1, b.next) += d(t, s) * pi(s, a) * b.prob;
        }
  return d;
}

Eigen::MatrixXd TabularValueTable(const TabularDef& def, double gamma, double offset) {
  Eigen::MatrixXd v;
  QTable(def, PolicyProbs(def), gamma, offset, v);
  return v;
}

Eigen::VectorXd TabularEstimatorMean(const TabularDef& def, const TabularEstimatorSpec& spec) {
  const int n = def.states, h = def.horizon, na = def.actions;
  const Eigen::MatrixXd pi = PolicyProbs(def);
  const Eigen::MatrixXd d = TabularStateDistribution(def);
  auto b = [&](int t, int s) {
    return spec.baseline.size() == 0 || t >= h ? 0.0 : spec.baseline(t, s);
  };
  const double gp = spec.gamma, kappa = spec.gamma * spec.lambda, c = spec.offset;
  Eigen::VectorXd u_next = Eigen::VectorXd::Zero(n), u(n), adv(na);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n * na);
  for (int t = h - 1; t >= 0; --t) {
    const double ft = spec.textbook ? std::pow(gp, t) : 1.0;
    for (int s = 0; s < n; ++s) {
      u[s] = 0.0;
      for (int a = 0; a < na; ++a) {
        adv[a] = 0.0;
        for (int k = def.BranchBegin(s, a); k < def.BranchEnd(s, a); ++k) {
          const TabularBranch& br = def.branches[k];
          const double after =
              br.terminated ? 0.0 : gp * b(t + 1, br.next) + kappa * u_next[br.next];
          adv[a] += br.prob * (br.reward + c - b(t, s) + after);
        }
        u[s] += pi(s, a) * adv[a];
      }
      if (d(t, s) != 0.0) AddPolicyGradient(pi, s, adv, ft * d(t, s), g);
    }
    std::swap(u, u_next);
  }
  return g;
}

ActionValueTable TabularActionValues(const TabularDef& def) {
  const Eigen::MatrixXd pi = PolicyProbs(def);
  Eigen::MatrixXd v;
  const Eigen::MatrixXd q0 = QTable(def, pi, def.discount, 0.0, v);
  const Eigen::MatrixXd q1 = QTable(def, pi, def.discount, 1.0, v) - q0;
  ActionValueTable out{.states = def.states, .actions = def.actions, .q = {}, .q1 = {}};
  // Without a terminal branch every episode runs H steps and c adds the same to every action.
  const bool ends_early = std::any_of(def.branches.begin(), def.branches.end(),
                                      [](const TabularBranch& b) { return b.terminated; });
  double gt = 1.0;
  for (int t = 0; t < def.horizon; ++t, gt *= def.discount)
    for (int k = 0; k < def.states * def.actions; ++k) {
      out.q.push_back(gt * q0(t, k));
      if (ends_early) out.q1.push_back(gt * q1(t, k));
    }
  return out;
}

Eigen::VectorXd TabularAllActionMean(const TabularDef& def, double offset) {
  const Eigen::MatrixXd pi = PolicyProbs(def), d = TabularStateDistribution(def);
  Eigen::MatrixXd v;
  const Eigen::MatrixXd q = QTable(def, pi, def.discount, offset, v);
  const int na = def.actions;
  Eigen::VectorXd g = Eigen::VectorXd::Zero(def.states * na);
  double gt = 1.0;
  for (int t = 0; t < def.horizon; ++t, gt *= def.discount)
    for (int s = 0; s < def.states; ++s)
      if (d(t, s) != 0.0)
        AddPolicyGradient(pi, s, q.row(t).segment(s * na, na).transpose(), gt * d(t, s), g);
  return g;
}

Result<Eigen::VectorXd> TabularVariantMean(const TabularDef& def, const Variant& v, int n) {
  if (v.estimator == EstimatorKind::kAllAction) return TabularAllActionMean(def, v.offset);
  const BaselineKind k = v.baseline.kind;
  if (k == BaselineKind::kBatchMean || k == BaselineKind::kOptimalBatch ||
      k == BaselineKind::kFittedValueSameBatch)
    return Missing(std::string(BaselineName(k)) +
                   " is built from the scored batch itself, the episode's own return included: its "
                   "mean has no recursion over one episode");
  if (v.normalize_advantages)
    return Missing(
        "normalize_advantages divides every weight by the batch's own spread: its mean "
        "has no recursion over one episode");
  TabularEstimatorSpec spec{.offset = v.offset,
                            .gamma = v.estimator_discount.value_or(def.discount),
                            .textbook = v.discount_weighting == DiscountWeighting::kTextbook,
                            .lambda = v.gae_lambda.value_or(1.0),
                            .baseline = {}};
  // Without GAE a baseline of the state and time, or one independent of the episode, adds
  // nothing to E[g] (lambda = 1 telescopes the table away, b being 0 past the end).
  if (v.gae_lambda && *v.gae_lambda != 1.0) {
    const int h = def.horizon;
    spec.baseline = Eigen::MatrixXd::Zero(h, def.states);
    if (k == BaselineKind::kValue || k == BaselineKind::kFittedValue) {
      const Eigen::MatrixXd value = TabularValueTable(def, def.discount, v.offset);
      const Eigen::MatrixXd d = TabularStateDistribution(def);
      for (int t = 0; t < h; ++t)
        for (int s = 0; s < def.states; ++s)
          spec.baseline(t, s) = k == BaselineKind::kValue
                                    ? value(t, s)
                                    : (1.0 - std::pow(1.0 - d(t, s), n)) * value(t, s);
    } else if (k == BaselineKind::kTime) {
      const Eigen::MatrixXd value = TabularValueTable(def, spec.gamma, v.offset);
      const Eigen::MatrixXd d = TabularStateDistribution(def);
      for (int t = 0; t < h; ++t) spec.baseline.row(t).setConstant(d.row(t).dot(value.row(t)));
    }
  }
  return TabularEstimatorMean(def, spec);
}

}  // namespace pgvar
