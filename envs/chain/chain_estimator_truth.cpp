#include "envs/chain/chain_estimator_truth.h"

#include <cmath>
#include <vector>

#include "core/softmax.h"

namespace pgvar {
namespace {

double ApplyProb(double slip, int a, int applied) { return applied == a ? 1.0 - slip : slip; }

Eigen::MatrixXd PolicyProbs(const ChainDef& def) {
  const TabularSoftmax policy(ChainLogits(def));
  Eigen::MatrixXd pi(def.states, kChainActions);
  for (int s = 0; s < def.states; ++s)
    for (int a = 0; a < kChainActions; ++a) pi(s, a) = policy.Prob(s, a);
  return pi;
}

// Q_t(s, a) of discount gamma at offset c, column s * 2 + a; V in `v` (horizon + 1 rows).
Eigen::MatrixXd QTable(const ChainDef& def, const Eigen::MatrixXd& pi, double gamma, double offset,
                       Eigen::MatrixXd& v) {
  const int n = def.states, h = def.horizon;
  v = Eigen::MatrixXd::Zero(h + 1, n);
  Eigen::MatrixXd q = Eigen::MatrixXd::Zero(h, n * kChainActions);
  for (int t = h - 1; t >= 0; --t)
    for (int s = 0; s < n; ++s) {
      for (int a = 0; a < kChainActions; ++a) {
        double x = 0.0;
        for (int applied = 0; applied < kChainActions; ++applied) {
          const ChainMove m = ChainApply(def, s, applied);
          x += ApplyProb(def.slip, a, applied) * (m.reward + offset + gamma * v(t + 1, m.next));
        }
        q(t, s * kChainActions + a) = x;
        v(t, s) += pi(s, a) * x;
      }
    }
  return q;
}

// sum_a grad pi(a|s) x(a) for a tabular softmax, added to rows 2s, 2s + 1 of g with weight w.
void AddPolicyGradient(const Eigen::MatrixXd& pi, int s, const double* x, double w,
                       Eigen::VectorXd& g) {
  double mean = 0.0;
  for (int a = 0; a < kChainActions; ++a) mean += pi(s, a) * x[a];
  for (int b = 0; b < kChainActions; ++b) g[s * kChainActions + b] += w * pi(s, b) * (x[b] - mean);
}

}  // namespace

Eigen::MatrixXd ChainStateDistribution(const ChainDef& def) {
  ValidateChainDef(def);
  const Eigen::MatrixXd pi = PolicyProbs(def);
  Eigen::MatrixXd d = Eigen::MatrixXd::Zero(def.horizon + 1, def.states);
  d(0, 0) = 1.0;
  for (int t = 0; t < def.horizon; ++t)
    for (int s = 0; s < def.states; ++s)
      for (int a = 0; a < kChainActions; ++a)
        for (int applied = 0; applied < kChainActions; ++applied)
          d(t + 1, ChainApply(def, s, applied).next) +=
              d(t, s) * pi(s, a) * ApplyProb(def.slip, a, applied);
  return d;
}

Eigen::MatrixXd ChainValueTable(const ChainDef& def, double gamma, double offset) {
  ValidateChainDef(def);
  Eigen::MatrixXd v;
  QTable(def, PolicyProbs(def), gamma, offset, v);
  return v;
}

Eigen::VectorXd ChainEstimatorMean(const ChainDef& def, const ChainEstimatorSpec& spec) {
  ValidateChainDef(def);
  const int n = def.states, h = def.horizon;
  const Eigen::MatrixXd pi = PolicyProbs(def);
  const Eigen::MatrixXd d = ChainStateDistribution(def);
  auto b = [&](int t, int s) {
    return spec.baseline.size() == 0 || t >= h ? 0.0 : spec.baseline(t, s);
  };
  const double gp = spec.gamma, kappa = spec.gamma * spec.lambda, c = spec.offset;
  Eigen::VectorXd u_next = Eigen::VectorXd::Zero(n), u(n);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(n * kChainActions);
  std::vector<double> f(h);
  for (int t = 0; t < h; ++t) f[t] = spec.textbook ? std::pow(gp, t) : 1.0;
  for (int t = h - 1; t >= 0; --t) {
    for (int s = 0; s < n; ++s) {
      double adv[kChainActions];
      u[s] = 0.0;
      for (int a = 0; a < kChainActions; ++a) {
        adv[a] = 0.0;
        for (int applied = 0; applied < kChainActions; ++applied) {
          const ChainMove m = ChainApply(def, s, applied);
          adv[a] += ApplyProb(def.slip, a, applied) *
                    (m.reward + c + gp * b(t + 1, m.next) - b(t, s) + kappa * u_next[m.next]);
        }
        u[s] += pi(s, a) * adv[a];
      }
      if (d(t, s) != 0.0) AddPolicyGradient(pi, s, adv, f[t] * d(t, s), g);
    }
    std::swap(u, u_next);
  }
  return g;
}

ActionValueTable ChainActionValues(const ChainDef& def) {
  ValidateChainDef(def);
  Eigen::MatrixXd v;
  const Eigen::MatrixXd q = QTable(def, PolicyProbs(def), def.discount, 0.0, v);
  ActionValueTable out{.states = def.states, .actions = kChainActions, .q = {}};
  double gt = 1.0;
  for (int t = 0; t < def.horizon; ++t, gt *= def.discount)
    for (int k = 0; k < def.states * kChainActions; ++k) out.q.push_back(gt * q(t, k));
  return out;
}

Eigen::VectorXd ChainAllActionMean(const ChainDef& def) {
  ValidateChainDef(def);
  const Eigen::MatrixXd pi = PolicyProbs(def), d = ChainStateDistribution(def);
  Eigen::MatrixXd v;
  const Eigen::MatrixXd q = QTable(def, pi, def.discount, 0.0, v);
  Eigen::VectorXd g = Eigen::VectorXd::Zero(def.states * kChainActions);
  double gt = 1.0;
  for (int t = 0; t < def.horizon; ++t, gt *= def.discount)
    for (int s = 0; s < def.states; ++s)
      if (d(t, s) != 0.0) {
        const double x[kChainActions] = {q(t, s * kChainActions), q(t, s * kChainActions + 1)};
        AddPolicyGradient(pi, s, x, gt * d(t, s), g);
      }
  return g;
}

Result<Eigen::VectorXd> ChainVariantMean(const ChainDef& def, const Variant& v, int n) {
  if (v.estimator == EstimatorKind::kAllAction) return ChainAllActionMean(def);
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
  ChainEstimatorSpec spec{.offset = v.offset,
                          .gamma = v.estimator_discount.value_or(def.discount),
                          .textbook = v.discount_weighting == DiscountWeighting::kTextbook,
                          .lambda = v.gae_lambda.value_or(1.0),
                          .baseline = {}};
  // Without GAE a baseline of the state and time, or one independent of the episode, adds
  // nothing to E[g] (lambda = 1 telescopes the table away); the full return's E[g] is the
  // textbook reward-to-go's: E[s_t r_k] = 0 for k < t.
  if (v.gae_lambda && *v.gae_lambda != 1.0) {
    const int h = def.horizon;
    spec.baseline = Eigen::MatrixXd::Zero(h, def.states);
    if (k == BaselineKind::kValue || k == BaselineKind::kFittedValue) {
      const Eigen::MatrixXd value = ChainValueTable(def, def.discount, v.offset);
      const Eigen::MatrixXd d = ChainStateDistribution(def);
      for (int t = 0; t < h; ++t)
        for (int s = 0; s < def.states; ++s)
          spec.baseline(t, s) = k == BaselineKind::kValue
                                    ? value(t, s)
                                    : (1.0 - std::pow(1.0 - d(t, s), n)) * value(t, s);
    } else if (k == BaselineKind::kTime) {
      const Eigen::MatrixXd value = ChainValueTable(def, spec.gamma, v.offset);
      const Eigen::MatrixXd d = ChainStateDistribution(def);
      for (int t = 0; t < h; ++t) spec.baseline.row(t).setConstant(d.row(t).dot(value.row(t)));
    }
  }
  return ChainEstimatorMean(def, spec);
}

}  // namespace pgvar
