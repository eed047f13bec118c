// The variance decomposition (src/stats/decomposition.h) by nested Monte Carlo, for any env whose
// state can be saved and restored (the Restorable concept below). The estimators, their
// unbiasedness and their cost: src/stats/DECOMPOSITION_NOTES.md.
//
// Outer episode i runs on stream (key, kDecompose, i, 0). At each visited step t (state s_t, the
// past fixed) it draws M actions a_m ~ pi(.|s_t), action m on stream (i, BranchIndex(t, m, 0)),
// and from each (s_t, a_m) runs L continuations, each from the restored state on a stream of its
// own (i, BranchIndex(t, m, 1 + l)). With y_ml the weight u_t - b_t of continuation l and psi_m
// the score of a_m (g_t = psi_m y_ml), per (i, t):
//   mu_m = psi_m mean_l y_ml                         estimates E[g_t | s_t, a_m];
//   T    = mean_m |psi_m|^2 var_l(y_ml)              unbiased for E_a tr Var(g_t | s_t, a);
//   V    = sum_m |mu_m - mu|^2 / (M - 1)             unbiased for tr Var(mu_m | s_t);
//   A    = V - T / L                                 unbiased for tr Var_a E[g_t | s_t, a];
//   mu   = mean_m mu_m                               unbiased for E[g_t | s_t], with
//                                                    tr Var(mu | s_t) estimated by V / M;
// and over the n outer episodes state = sample tr Cov_i(mu) - mean_i(V / M) (summed over t),
// action = mean_i A, trajectory = mean_i T; cross_time = sample tr Cov(g) - sum_t sample
// tr Cov(g_t) of the outer episodes' own estimates. Steps after an episode ended count as g_t = 0.
// Everything is reduced in the order of i, so that the result is the same for any thread count.
#pragma once

#include <omp.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <concepts>
#include <functional>
#include <stdexcept>
#include <tuple>
#include <type_traits>
#include <vector>

#include "core/batch_sums.h"
#include "core/concepts.h"
#include "core/episode.h"
#include "core/rng.h"
#include "stats/decomposition.h"
#include "stats/stats.h"

namespace pgvar {

// An env whose whole state (what its next steps depend on, besides the stream) can be saved and
// put back: after Restore(s), stepping gives bit for bit what stepping from where Snapshot() was
// taken gave; tested per env.
template <class E>
concept Restorable = Environment<E> && requires(E& env, const E& cenv, const typename E::Saved& s) {
  { cenv.Snapshot() } -> std::same_as<typename E::Saved>;
  env.Restore(s);
};

namespace detail {

// The counter word of branch (t, m, j) of an outer episode: j = 0 draws the action, j = 1..L the
// continuations; 0 is the outer episode itself.
inline uint64_t BranchIndex(int t, int m, int j, int actions, int continuations) {
  return 1 + (static_cast<uint64_t>(t) * actions + m) * (continuations + 1) + j;
}

// b0 + c b1 of the value table at (t, obs): tabulated by integer state, or quadratic in a vector.
template <class Obs>
double TableValue(const ValueTable& v, int t, const Obs& obs, double c) {
  if constexpr (std::is_integral_v<Obs>) {
    const int cell = t * v.states + obs;
    return v.v0[cell] + c * v.v1[cell];
  } else {
    const Eigen::MatrixXd& q = v.quadratic[t];
    double x_qx = 0.0;
    for (Eigen::Index i = 0; i < q.rows(); ++i) {
      double row = 0.0;
      for (Eigen::Index j = 0; j < q.cols(); ++j) row += q(i, j) * obs[j];
      x_qx += obs[i] * row;
    }
    return x_qx + v.v0[t] + c * v.v1[t];
  }
}

// What one outer episode contributes, per variant v and step t < steps.
struct NestedEpisode {
  int steps = 0;
  double env_steps = 0;
  std::vector<Eigen::MatrixXd> mu, outer;               // [v]: P x steps, mu and the outer g_t
  std::vector<Eigen::VectorXd> v_over_m, action, traj;  // [v]: per step, V / M, A and T
};

// Mean and standard error of z, as a pair.
inline std::pair<double, double> MeanAndSe(const std::vector<double>& z) {
  const MeanWithStderr m = MeanAndStderr(z);
  return {m.mean, m.se};
}

}  // namespace detail

// The decomposition of each of `variants` (one episode's terms), `value` the env's value table
// for variants with .value. REQUIRES: spec.outer >= 2, spec.actions >= 2, spec.continuations >= 2.
template <Restorable E, class P>
std::vector<VarianceDecomposition> NestedDecompose(
    const P& policy, const std::function<E()>& make_env, const std::vector<NestedVariant>& variants,
    const ValueTable* value, const DecomposeSpec& spec, StreamKey key, int threads) {
  using Obs = typename E::Observation;
  using Action = typename E::Action;
  using Saved = typename E::Saved;
  if (spec.outer < 2 || spec.actions < 2 || spec.continuations < 2)
    throw std::invalid_argument(
        "NestedDecompose: needs at least 2 outer episodes, actions and continuations");
  for (const NestedVariant& v : variants)
    if (v.value && value == nullptr)
      throw std::invalid_argument("NestedDecompose: a value variant needs a table");
  const auto start = std::chrono::steady_clock::now();
  const int dim = policy.NumParams();
  const int nv = static_cast<int>(variants.size());
  const int M = spec.actions, L = spec.continuations;
  const int64_t n = spec.outer;                             // branched outer episodes
  const int64_t n_all = std::max(n, spec.TotalEpisodes());  // for cross_time and the total
  constexpr int64_t kBlock = 64;
  const int64_t blocks = (n_all + kBlock - 1) / kBlock;
  EnvPool<E> envs(std::max(1, threads), make_env);
  std::vector<detail::NestedEpisode> eps(n);
  // Pass 1: per block of outer episodes, sum_i g_t^i per variant (P x horizon), to centre pass 2.
  std::vector<std::vector<Eigen::MatrixXd>> block_sums(blocks);
  // Pass 2: per outer episode and variant, |g - mean g|^2 and that less sum_t |g_t - mean g_t|^2.
  std::vector<double> z_total(n_all * nv), z_cross(n_all * nv);
  std::vector<int> lengths(n_all);
  double plain_steps = 0;
  int horizon = 0;
  Eigen::MatrixXd mean_g;  // P x (horizon * nv): column v * horizon + t

  struct Record {
    Obs obs;
    Saved saved;
    Action action;
    double rb, db, disc;
  };
  // The outer episode i, on the one episode driver: its steps in `recs` (each with the env's
  // state before the step; Sample does not touch the env), R and D.
  auto outer = [&](E& env, int64_t i, std::vector<Record>& recs, double& R, double& D) {
    Stream rng(key, Purpose::kDecompose, static_cast<uint64_t>(i), 0);
    recs.clear();
    const double gamma = env.Discount();
    double disc = 1.0;  // gamma^t, by the same products as RunEpisode's
    const EpisodeEnd end = RunEpisode(
        env, policy, rng, env.MaxSteps(),
        [&](int, const Obs& obs, const Action& a, double rb, double db) {
          recs.push_back(
              {.obs = obs, .saved = env.Snapshot(), .action = a, .rb = rb, .db = db, .disc = disc});
          disc *= gamma;
        });
    R = end.r;
    D = end.d;
  };
  auto beta_of = [&](const NestedVariant& var, int t, const Obs& obs) {
    return var.constant + (var.value ? detail::TableValue(*value, t, obs, var.offset) : 0.0);
  };
  // The outer episode's own g_t of variant v into column t of `g`.
  auto outer_g = [&](const std::vector<Record>& recs, double R, double D, int v, Eigen::MatrixXd& g,
                     Eigen::VectorXd& psi) {
    const NestedVariant& var = variants[v];
    const double c = var.offset;
    g.setZero(dim, static_cast<Eigen::Index>(recs.size()));
    for (size_t t = 0; t < recs.size(); ++t) {
      const Record& r = recs[t];
      psi.setZero(dim);
      policy.AddScore(r.obs, r.action, 1.0, psi);
      const double u = var.reward_to_go ? (R - r.rb) + c * (D - r.db) : R + c * D;
      g.col(t) = psi * (u - beta_of(var, static_cast<int>(t), r.obs));
    }
  };

#pragma omp parallel num_threads(envs.Threads())
  {
    E& env = envs.Mine();
#pragma omp single
    horizon = env.MaxSteps();
    const double gamma = env.Discount();
    std::vector<Record> recs;
    Eigen::VectorXd psi(dim);
    Eigen::MatrixXd psis(dim, M), g;
    std::vector<double> f0(M * L), fd(M * L), y(M * L);
    Eigen::MatrixXd mus(dim, M);
    double my_plain_steps = 0;
#pragma omp for schedule(dynamic, 1)
    for (int64_t b = 0; b < blocks; ++b) {
      std::vector<Eigen::MatrixXd>& sums = block_sums[b];
      sums.assign(nv, Eigen::MatrixXd::Zero(dim, horizon));
      for (int64_t i = b * kBlock; i < std::min(n_all, (b + 1) * kBlock); ++i) {
        double R = 0, D = 0;
        outer(env, i, recs, R, D);
        const int T = static_cast<int>(recs.size());
        lengths[i] = T;
        for (int v = 0; v < nv; ++v) {
          outer_g(recs, R, D, v, g, psi);
          sums[v].leftCols(T) += g;
          if (i < n) {
            if (v == 0) eps[i].outer.assign(nv, Eigen::MatrixXd());
            eps[i].outer[v] = g;
          }
        }
        if (i >= n) {
          my_plain_steps += T;
          continue;
        }
        detail::NestedEpisode& out = eps[i];
        out.steps = T;
        out.env_steps = T;
        out.mu.assign(nv, Eigen::MatrixXd::Zero(dim, T));
        out.v_over_m.assign(nv, Eigen::VectorXd::Zero(T));
        out.action.assign(nv, Eigen::VectorXd::Zero(T));
        out.traj.assign(nv, Eigen::VectorXd::Zero(T));
        for (int s = 0; s < T; ++s) {
          const Record& r = recs[s];
          // The branches: M actions, L continuations each; F0 = sum_{k>=s} gamma^k r_k, Fd the
          // same for a reward of 1 (how the offset enters).
          for (int m = 0; m < M; ++m) {
            Stream ra(key, Purpose::kDecompose, static_cast<uint64_t>(i),
                      detail::BranchIndex(s, m, 0, M, L));
            const Action a = policy.Sample(r.obs, ra);
            psi.setZero();
            policy.AddScore(r.obs, a, 1.0, psi);
            psis.col(m) = psi;
            for (int l = 0; l < L; ++l) {
              env.Restore(r.saved);
              Stream rc(key, Purpose::kDecompose, static_cast<uint64_t>(i),
                        detail::BranchIndex(s, m, 1 + l, M, L));
              StepResult<Obs> step = env.Step(a, rc);
              double F0 = r.disc * step.reward, Fd = r.disc, d = r.disc * gamma;
              int k = s + 1;
              double steps = 1;
              Obs o = step.obs;
              while (!step.terminal && k < horizon) {
                const Action next = policy.Sample(o, rc);
                step = env.Step(next, rc);
                F0 += d * step.reward;
                Fd += d;
                d *= gamma;
                o = step.obs;
                ++k;
                ++steps;
              }
              out.env_steps += steps;
              f0[m * L + l] = F0;
              fd[m * L + l] = Fd;
            }
          }
          for (int v = 0; v < nv; ++v) {
            const NestedVariant& var = variants[v];
            const double c = var.offset;
            const double f = var.reward_to_go ? 0.0 : 1.0;
            const double base = f * (r.rb + c * r.db) - beta_of(var, s, r.obs);
            double traj = 0.0;
            for (int m = 0; m < M; ++m) {
              double mean = 0.0;
              for (int l = 0; l < L; ++l) {
                y[m * L + l] = base + f0[m * L + l] + c * fd[m * L + l];
                mean += y[m * L + l];
              }
              mean /= L;
              double ss = 0.0;
              for (int l = 0; l < L; ++l) ss += (y[m * L + l] - mean) * (y[m * L + l] - mean);
              traj += psis.col(m).squaredNorm() * ss / (L - 1);
              mus.col(m) = mean * psis.col(m);
            }
            traj /= M;
            const Eigen::VectorXd mu = mus.rowwise().mean();
            const double vm = (mus.colwise() - mu).colwise().squaredNorm().sum() / (M - 1);
            out.mu[v].col(s) = mu;
            out.v_over_m[v][s] = vm / M;
            out.action[v][s] = vm - traj / L;
            out.traj[v][s] = traj;
          }
        }
      }
    }
    // The means of g_t over all outer episodes, summed in block order.
#pragma omp single
    {
      mean_g.setZero(dim, static_cast<Eigen::Index>(horizon) * nv);
      for (const auto& sums : block_sums)
        for (int v = 0; v < nv; ++v)
          mean_g.middleCols(static_cast<Eigen::Index>(v) * horizon, horizon) += sums[v];
      mean_g /= static_cast<double>(n_all);
    }
    // Pass 2: the plain episodes again (the same streams, so the same episodes), centred.
    const double unbias = static_cast<double>(n_all) / static_cast<double>(n_all - 1);
#pragma omp for schedule(dynamic, 64)
    for (int64_t i = 0; i < n_all; ++i) {
      double R = 0, D = 0;
      if (i >= n) {
        outer(env, i, recs, R, D);
        my_plain_steps += static_cast<double>(recs.size());
      }
      for (int v = 0; v < nv; ++v) {
        if (i >= n) outer_g(recs, R, D, v, g, psi);
        const Eigen::MatrixXd& gv = i < n ? eps[i].outer[v] : g;
        const int T = static_cast<int>(gv.cols());
        const auto m = mean_g.middleCols(static_cast<Eigen::Index>(v) * horizon, horizon);
        const double dev_total = (gv.rowwise().sum() - m.rowwise().sum()).squaredNorm();
        const double dev_steps = (gv - m.leftCols(T)).colwise().squaredNorm().sum() +
                                 m.rightCols(horizon - T).colwise().squaredNorm().sum();
        z_total[i * nv + v] = unbias * dev_total;
        z_cross[i * nv + v] = unbias * (dev_total - dev_steps);
      }
    }
#pragma omp critical
    plain_steps += my_plain_steps;
  }

  // The branched terms, reduced in the order of i.
  int tmax = 0;
  double env_steps = plain_steps;
  for (const auto& e : eps) {
    tmax = std::max(tmax, e.steps);
    env_steps += e.env_steps;
  }
  const double nd = static_cast<double>(n);
  const double unbias = nd / (nd - 1);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::vector<VarianceDecomposition> result;
  for (int v = 0; v < nv; ++v) {
    Eigen::MatrixXd mean_mu = Eigen::MatrixXd::Zero(dim, tmax);
    for (const auto& e : eps) mean_mu.leftCols(e.steps) += e.mu[v];
    mean_mu /= nd;
    // Suffix sums of |m_t|^2: what the steps after an episode ended (g_t = 0) contribute.
    Eigen::VectorXd tail_mu = Eigen::VectorXd::Zero(tmax + 1);
    for (int t = tmax - 1; t >= 0; --t) tail_mu[t] = tail_mu[t + 1] + mean_mu.col(t).squaredNorm();
    std::vector<double> zs, za, zt, zc, zo, zsum;
    for (const auto& e : eps) {
      const int T = e.steps;
      const double dev_mu =
          (e.mu[v] - mean_mu.leftCols(T)).colwise().squaredNorm().sum() + tail_mu[T];
      zs.push_back(unbias * dev_mu - e.v_over_m[v].sum());
      za.push_back(e.action[v].sum());
      zt.push_back(e.traj[v].sum());
      zsum.push_back(zs.back() + za.back() + zt.back());
    }
    for (int64_t i = 0; i < n_all; ++i) {
      zc.push_back(z_cross[i * nv + v]);
      zo.push_back(z_total[i * nv + v]);
    }
    VarianceDecomposition d;
    std::tie(d.state, d.state_se) = detail::MeanAndSe(zs);
    std::tie(d.action, d.action_se) = detail::MeanAndSe(za);
    std::tie(d.trajectory, d.trajectory_se) = detail::MeanAndSe(zt);
    std::tie(d.cross_time, d.cross_time_se) = detail::MeanAndSe(zc);
    std::tie(d.outer_total, d.outer_total_se) = detail::MeanAndSe(zo);
    // The branched episodes are among the n_all, so the two parts are positively correlated;
    // treated as independent, the standard error of the sum is conservative by about that.
    d.sum_se = std::hypot(detail::MeanAndSe(zsum).second, d.cross_time_se);
    d.method = "nested_mc";
    // The past is fixed in every branch: for the full return, whose g_t holds the past rewards,
    // that is conditioning on the history (decomposition.h); reward-to-go only sees the future.
    d.conditioning =
        variants[v].reward_to_go || tmax <= 1 ? Conditioning::kState : Conditioning::kHistory;
    d.outer_episodes = n;
    d.total_episodes = n_all;
    d.actions = M;
    d.continuations = L;
    d.env_steps = env_steps;
    d.seconds = seconds;
    result.push_back(std::move(d));
  }
  return result;
}

}  // namespace pgvar
