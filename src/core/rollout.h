// The rollout-and-score core: one batch of N episodes, reduced to the sums from which every
// estimator variant of a cell is computed (src/core/estimator.h). All variants share the same
// trajectories (common random numbers), so comparing them is a paired comparison.
//
// Notation (src/model/oracle.h): s_t the score, R the return, Rb_t = sum_{k<t} gamma^k r_k the
// return gathered before step t, D = sum_{k<T} gamma^k and Db_t = sum_{k<t} gamma^k the same for a
// reward of 1 per step (which is how an offset c enters: r_k -> r_k + c). Per episode i,
//   S_i = sum_t s_t,  X_i = sum_t s_t Rb_t,  Y_i = sum_t s_t Db_t,
// and the reward-to-go estimator is sum_t s_t w_t = S_i (R_i + c D_i) - X_i - c Y_i,
// so one forward pass, with no look-ahead, serves every offset and both return weightings.
//
// Split along its seams: the sums in batch_sums.h, the value fits in value_fit.h and
// rollout_fits.h, the stored steps in rollout_scratch.h, the direct path's weights in
// direct_estimates.h, the episode loop in episode.h; the per-step channels and the rollout here.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>
#include <type_traits>
#include <vector>

#include "core/batch_sums.h"
#include "core/concepts.h"
#include "core/direct_estimates.h"
#include "core/episode.h"
#include "core/rng.h"
#include "core/rollout_fits.h"
#include "core/rollout_scratch.h"
#include "core/value_fit.h"

namespace pgvar {

// Runs one batch of `n` episodes and fills `out`. Each episode i draws from its own stream
// (key, purpose, replicate, i), the purpose kBatch unless given. `value` is needed when
// needs.value. Fitted baselines need an integer (tabular) observation, fitted one-hot over
// (state, t), or one with DenseValueFeatures, fitted by dense least squares.
template <Environment E, class P>
requires Policy<P, typename E::Observation, typename E::Action>
class BatchRollout {
 public:
  using Obs = typename E::Observation;
  using Action = typename E::Action;
  static constexpr bool kTabular = TabularScore<P, Obs, Action>;
  static constexpr RolloutSupport kSupport = kRolloutSupportOf<Obs>;

  // Throws std::logic_error for a need this observation type (or a missing table) cannot meet:
  // the config rejects those first (ParseConfig), so reaching it is a bug.
  // `direct` lists the variants computed from the stored steps (needs.direct), `action_values`
  // the table their all-action estimators need.
  BatchRollout(const P& policy, BatchNeeds needs, const ValueTable* value, int fit_states,
               Purpose purpose = Purpose::kBatch,
               const std::vector<DirectEstimator>* direct = nullptr,
               const ActionValueTable* action_values = nullptr)
      : policy_(policy),
        needs_(needs),
        value_(value),
        fit_states_(fit_states),
        purpose_(purpose),
        direct_(direct != nullptr && !direct->empty() ? direct : nullptr),
        q_(action_values) {
    if (direct_ != nullptr) {
      needs_.direct = true;
      for (const DirectEstimator& d : *direct_) {
        record_value_ |= d.baseline == BaselineKind::kValue;
        record_fitted_ |= d.baseline == BaselineKind::kFittedValue;
        record_fitted_same_batch_ |= d.baseline == BaselineKind::kFittedValueSameBatch;
        if (d.all_action && !(kAllAction && q_ != nullptr))
          throw std::logic_error("BatchRollout: all_action needs a tabular softmax and Q_t(s, a)");
      }
      if ((record_value_ && !needs.value) || (record_fitted_ && !needs.fitted) ||
          (record_fitted_same_batch_ && !needs.fitted_same_batch))
        throw std::logic_error("BatchRollout: a direct estimator's baseline is not in the needs");
    }
    if (needs.value && !(value != nullptr && ((kSupport.state_tables && value->states > 0) ||
                                              (kSupport.vector_value && value->states == 0 &&
                                               !value->quadratic.empty()))))
      throw std::logic_error(
          "BatchRollout: the value baseline needs integer observations and a value table, or "
          "vector "
          "observations and a quadratic one");
    if ((needs.fitted || needs.fitted_same_batch) &&
        !(kSupport.dense_fit || (kSupport.state_tables && fit_states > 0)))
      throw std::logic_error(
          "BatchRollout: the fitted value baselines need integer observations with a state count "
          "or DenseValueFeatures");
  }

  // Never inlined: inlined into RunGroup's OpenMP region, GCC's choices there depend on the
  // translation unit that instantiates it, and the sweep would not run the code the benchmark
  // times (PGVAR_GROUP_INSTANCES, core/group.h).
  [[gnu::noinline]] void Run(E& env, StreamKey key, uint64_t replicate, int n,
                             RolloutScratch<Obs, Action>& sc, BatchSums& out) const {
    const int p = policy_.NumParams();
    out.Resize(p);
    Prepare(sc, p);
    sc.steps.clear();
    sc.episodes.clear();
    const int horizon = env.MaxSteps();
    EpisodeStreams streams(key, purpose_, replicate);
    for (int first = 0; first < n; first += EpisodeStreams::kWidth) {
      const int count = std::min(EpisodeStreams::kWidth, n - first);
      streams.Fill(static_cast<uint64_t>(first), count);
      for (int j = 0; j < count; ++j) {
        Stream rng(streams, j);  // episode first + j's stream
        ScoreEpisode(env, rng, horizon, sc, out);
      }
    }
    out.episodes = n;
    if constexpr (kTabular) {
      policy_.ScatterToGradient(sc.w1, out.a1);
      policy_.ScatterToGradient(sc.wr, out.a_r);
      policy_.ScatterToGradient(sc.wd, out.a_d);
      policy_.ScatterToGradient(sc.wx, out.x);
      policy_.ScatterToGradient(sc.wy, out.y);
    }
    if (needs_.Steps()) PerStepChannels(env, key, replicate, n, sc, out);
  }

 private:
  void Prepare(RolloutScratch<Obs, Action>& sc, int p) const {
    if constexpr (kTabular) {
      const int cells = policy_.TableSize();
      for (Eigen::VectorXd* v : {&sc.w1, &sc.wr, &sc.wd, &sc.wx, &sc.wy}) v->setZero(cells);
    }
    sc.s.setZero(p);
    sc.xi.setZero(p);
    sc.yi.setZero(p);
  }

  void ScoreEpisode(E& env, Stream& rng, int horizon, RolloutScratch<Obs, Action>& sc,
                    BatchSums& out) const {
    const int begin = static_cast<int>(sc.steps.size());
    const bool dense_episode = !kTabular || needs_.norms;
    const auto end =
        RunEpisode(env, policy_, rng, horizon,
                   [&](int t, const Obs& obs, const Action& a, double rb, double db) {
                     if constexpr (kTabular) {
                       const int idx = policy_.Index(obs, a);
                       sc.visits.push_back(idx);
                       if (t > 0) {  // Rb_0 = Db_0 = 0
                         sc.wx[idx] += rb;
                         sc.wy[idx] += db;
                       }
                     }
                     if (dense_episode) {
                       if constexpr (MultiScore<P, Obs, Action>) {
                         const double w[3] = {1.0, rb, db};
                         Eigen::VectorXd* outs[3] = {&sc.s, &sc.xi, &sc.yi};
                         policy_.AddScores(obs, a, w, outs, t > 0 ? 3 : 1);  // Rb_0 = Db_0 = 0
                       } else {
                         policy_.AddScore(obs, a, 1.0, sc.s);
                         if (t > 0) {  // Rb_0 = Db_0 = 0
                           policy_.AddScore(obs, a, rb, sc.xi);
                           policy_.AddScore(obs, a, db, sc.yi);
                         }
                       }
                     }
                     if (needs_.Steps())
                       sc.steps.push_back({.obs = obs, .action = a, .t = t, .rb = rb, .db = db});
                   });
    const int t = end.steps;
    const double rb = end.r, db = end.d;
    out.steps += t;
    out.sum_r += rb;
    out.sum_d += db;
    if constexpr (kTabular) {
      for (int idx : sc.visits) {
        sc.w1[idx] += 1.0;
        sc.wr[idx] += rb;
        sc.wd[idx] += db;
      }
      sc.visits.clear();
    } else {
      out.a1 += sc.s;
      out.a_r += rb * sc.s;
      out.a_d += db * sc.s;
      out.x += sc.xi;
      out.y += sc.yi;
    }
    if (dense_episode) {
      if (needs_.norms) {
        const double nn = sc.s.squaredNorm();
        out.nn += nn;
        out.nn_r += nn * rb;
        out.nn_d += nn * db;
        out.sx += sc.s.dot(sc.xi);
        out.sy += sc.s.dot(sc.yi);
      }
      sc.s.setZero();
      sc.xi.setZero();
      sc.yi.setZero();
    }
    if (needs_.Steps())
      sc.episodes.push_back(
          {.begin = begin, .end = static_cast<int>(sc.steps.size()), .r = rb, .d = db});
  }

  // sum_{i,t} s_t beta_t for one per-step channel, beta given by beta(step) -> {b0, b1}.
  template <class Beta>
  void Channel(RolloutScratch<Obs, Action>& sc, Eigen::VectorXd& out0, Eigen::VectorXd& out1,
               Beta beta) const {
    if constexpr (kTabular) {
      sc.channel0.setZero(policy_.TableSize());
      sc.channel1.setZero(policy_.TableSize());
      for (const auto& st : sc.steps) {
        const auto [b0, b1] = beta(st);
        const int idx = policy_.Index(st.obs, st.action);
        sc.channel0[idx] += b0;
        sc.channel1[idx] += b1;
      }
      policy_.ScatterToGradient(sc.channel0, out0);
      policy_.ScatterToGradient(sc.channel1, out1);
    } else {
      for (const auto& st : sc.steps) {
        const auto [b0, b1] = beta(st);
        if constexpr (MultiScore<P, Obs, Action>) {
          const double w[2] = {b0, b1};
          Eigen::VectorXd* outs[2] = {&out0, &out1};
          policy_.AddScores(st.obs, st.action, w, outs, 2);
        } else {
          policy_.AddScore(st.obs, st.action, b0, out0);
          policy_.AddScore(st.obs, st.action, b1, out1);
        }
      }
    }
  }

  void PerStepChannels(E& env, StreamKey key, uint64_t replicate, int n,
                       RolloutScratch<Obs, Action>& sc, BatchSums& out) const {
    // Each step's reward-to-go w_t = R - Rb_t, and its offset part D - Db_t.
    std::vector<detail::StepRecord<Obs, Action>>& steps = sc.steps;
    auto for_each_step = [&](auto&& f) {
      for (const auto& ep : sc.episodes)
        for (int k = ep.begin; k < ep.end; ++k) f(ep, steps[k]);
    };
    if (needs_.time) {
      const int horizon = env.MaxSteps();
      sc.time_total0.assign(horizon, 0.0);
      sc.time_total1.assign(horizon, 0.0);
      for_each_step([&](const detail::EpisodeRecord& ep, const auto& st) {
        sc.time_total0[st.t] += ep.r - st.rb;
        sc.time_total1[st.t] += ep.d - st.db;
      });
      Channel(sc, out.time0, out.time1, [&](const auto& st) {
        return std::pair{sc.time_total0[st.t], sc.time_total1[st.t]};
      });
    }
    if (direct_ != nullptr) {
      const size_t n_steps = steps.size();
      if (record_value_) sc.value_b0.resize(n_steps), sc.value_b1.resize(n_steps);
      if (record_fitted_) sc.fitted_b0.resize(n_steps), sc.fitted_b1.resize(n_steps);
      if (record_fitted_same_batch_)
        sc.fitted_same_batch_b0.resize(n_steps), sc.fitted_same_batch_b1.resize(n_steps);
    }
    // Keeps a channel's {b0, b1} of each step for the direct path, when it asks for them.
    auto keep = [&](bool on, std::vector<double>& k0, std::vector<double>& k1, const auto& st,
                    std::pair<double, double> b) {
      if (on) {
        const size_t k = static_cast<size_t>(&st - steps.data());
        k0[k] = b.first;
        k1[k] = b.second;
      }
      return b;
    };
    if constexpr (kSupport.state_tables) {
      if (needs_.value) {
        const ValueTable& v = *value_;
        Channel(sc, out.value0, out.value1, [&](const auto& st) {
          const int cell = st.t * v.states + st.obs;
          return keep(record_value_, sc.value_b0, sc.value_b1, st,
                      std::pair{v.v0[cell], v.v1[cell]});
        });
      }
      if (needs_.fitted_same_batch) {
        FitOn(sc, fit_states_, env.MaxSteps());
        Channel(sc, out.fitted_same_batch0, out.fitted_same_batch1, [&](const auto& st) {
          const int cell = st.t * fit_states_ + st.obs;
          return keep(record_fitted_same_batch_, sc.fitted_same_batch_b0, sc.fitted_same_batch_b1,
                      st, std::pair{sc.fit.Fit0(cell), sc.fit.Fit1(cell)});
        });
      }
      if (needs_.fitted) {
        FitOnIndependentBatch(env, policy_, fit_states_, key, replicate, n, sc);
        Channel(sc, out.fitted0, out.fitted1, [&](const auto& st) {
          const int cell = st.t * fit_states_ + st.obs;
          return keep(record_fitted_, sc.fitted_b0, sc.fitted_b1, st,
                      std::pair{sc.fit.Fit0(cell), sc.fit.Fit1(cell)});
        });
      }
    } else {
      if constexpr (kSupport.vector_value) {
        if (needs_.value) {
          const ValueTable& v = *value_;
          Channel(sc, out.value0, out.value1, [&](const auto& st) {
            const Eigen::MatrixXd& q = v.quadratic[st.t];
            double x_qx = 0.0;
            for (Eigen::Index i = 0; i < q.rows(); ++i) {
              double row = 0.0;
              for (Eigen::Index j = 0; j < q.cols(); ++j) row += q(i, j) * st.obs[j];
              x_qx += st.obs[i] * row;
            }
            return keep(record_value_, sc.value_b0, sc.value_b1, st,
                        std::pair{x_qx + v.v0[st.t], v.v1[st.t]});
          });
        }
      }
      if constexpr (kSupport.dense_fit) PerStepDenseFits(env, key, replicate, n, sc, out);
    }
    if (direct_ != nullptr) DirectEstimates(sc, out, n, env.MaxSteps());
  }

  // The estimators off the sums path, from the stored steps (DirectEstimator, batch_sums.h).
  // Never inlined: inlined, it grew Run() enough to change GCC's inlining (and so its FMA
  // contractions) in the lqr's episode loop, and moved the existing cells' last bits.
  [[gnu::noinline]] void DirectEstimates(RolloutScratch<Obs, Action>& sc, BatchSums& out, int n,
                                         int horizon) const {
    out.direct.resize(direct_->size());
    for (Eigen::VectorXd& d : out.direct) d.setZero(out.a1.size());
    StepRewards(sc);
    for (size_t j = 0; j < direct_->size(); ++j) {
      const DirectEstimator& d = (*direct_)[j];
      Eigen::VectorXd& acc = out.direct[j];
      if (d.all_action) {
        AllAction(sc, d.offset, acc);
        continue;
      }
      DirectAdvantages(d, n, horizon, sc);
      AddWeighted(sc, sc.advantage, acc);
    }
  }

  // acc += sum_k s_k w[k] over the stored steps.
  void AddWeighted(RolloutScratch<Obs, Action>& sc, const std::vector<double>& w,
                   Eigen::VectorXd& acc) const {
    if constexpr (kTabular) {
      sc.channel0.setZero(policy_.TableSize());
      for (size_t k = 0; k < sc.steps.size(); ++k)
        sc.channel0[policy_.Index(sc.steps[k].obs, sc.steps[k].action)] += w[k];
      policy_.ScatterToGradient(sc.channel0, acc);
    } else {
      for (size_t k = 0; k < sc.steps.size(); ++k)
        policy_.AddScore(sc.steps[k].obs, sc.steps[k].action, w[k], acc);
    }
  }

  // acc += sum_t sum_a grad pi(a|s_t) gamma^t Q_t(s_t, a): with respect to the logits, entry
  // (s, b) of sum_a grad pi(a|s) Q(a) is pi(b|s) (Q(b) - sum_a pi(a|s) Q(a)), summed in a table
  // and mapped into the parameters at the end (for a tabular softmax they are the logits).
  void AllAction(RolloutScratch<Obs, Action>& sc, double offset, Eigen::VectorXd& acc) const {
    if constexpr (kAllAction) {
      const ActionValueTable& q = *q_;
      const int na = policy_.Actions();
      std::vector<double>& row = sc.action_row;
      row.resize(na);
      Eigen::VectorXd& logit_gradient = sc.channel0;
      logit_gradient.setZero(policy_.TableSize());
      for (const auto& st : sc.steps) {
        const int s = st.obs;
        const size_t first = static_cast<size_t>(st.t * q.states + s) * q.actions;
        for (int a = 0; a < na; ++a)
          row[a] = q.q1.empty() ? q.q[first + a] : q.q[first + a] + offset * q.q1[first + a];
        double v = 0.0;
        for (int a = 0; a < na; ++a) v += policy_.Prob(s, a) * row[a];
        for (int a = 0; a < na; ++a)
          logit_gradient[policy_.Index(s, a)] += policy_.Prob(s, a) * (row[a] - v);
      }
      policy_.AddLogitGradient(logit_gradient, acc);
    }
  }

  // The dense fitted value channels (vector observations with DenseValueFeatures).
  void PerStepDenseFits(E& env, StreamKey key, uint64_t replicate, int n,
                        RolloutScratch<Obs, Action>& sc, BatchSums& out) const {
    using Features = DenseValueFeatures<Obs>;
    const double inv_horizon = 1.0 / env.MaxSteps();
    auto& fit = sc.dense;
    auto fitted = [&](const auto& st) {
      Features::Compute(st.obs, st.t, inv_horizon, fit.phi);
      return std::pair{fit.Fit0(fit.phi), fit.Fit1(fit.phi)};
    };
    auto fitted_kept = [&](bool on, std::vector<double>& k0, std::vector<double>& k1) {
      return [&, on](const auto& st) {
        const auto b = fitted(st);
        if (on) {
          const size_t k = static_cast<size_t>(&st - sc.steps.data());
          k0[k] = b.first;
          k1[k] = b.second;
        }
        return b;
      };
    };
    if (needs_.fitted_same_batch) {
      fit.Clear();
      for (const auto& ep : sc.episodes)
        for (int k = ep.begin; k < ep.end; ++k) {
          const auto& st = sc.steps[k];
          Features::Compute(st.obs, st.t, inv_horizon, fit.phi);
          fit.Add(fit.phi, ep.r - st.rb, ep.d - st.db);
        }
      fit.Solve();
      Channel(
          sc, out.fitted_same_batch0, out.fitted_same_batch1,
          fitted_kept(record_fitted_same_batch_, sc.fitted_same_batch_b0, sc.fitted_same_batch_b1));
    }
    if (needs_.fitted) {
      DenseFitOnIndependentBatch(env, policy_, key, replicate, n, sc);
      Channel(sc, out.fitted0, out.fitted1,
              fitted_kept(record_fitted_, sc.fitted_b0, sc.fitted_b1));
    }
  }

  static constexpr bool kAllAction = kTabular && std::is_same_v<Obs, int> && requires(const P& p) {
    p.Prob(0, 0);
    p.Actions();
  };

  const P& policy_;
  BatchNeeds needs_;
  const ValueTable* value_;
  int fit_states_;
  Purpose purpose_;
  const std::vector<DirectEstimator>* direct_;
  const ActionValueTable* q_;
  bool record_value_ = false, record_fitted_ = false, record_fitted_same_batch_ = false;
};

}  // namespace pgvar
