// The sweep's second stage (sweep.h, EnvTruths): each env's truths, asked once per sweep, and the
// decompositions of a group's cells.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>

#include "core/eigen_threads.h"
#include "core/rng.h"
#include "model/baseline_spec.h"
#include "model/estimator_axes.h"
#include "model/stream_key.h"
#include "sweep/sweep.h"

namespace pgvar {

const Truth& EnvTruths::At(double offset) {
  auto it = truths_.find(offset);
  if (it == truths_.end())
    it = truths_.emplace(offset, OnOneEigenThread([&] { return env_.TruthAt(offset); })).first;
  return it->second;
}

double EnvTruths::OptimalBaseline(bool reward_to_go, double offset) {
  const auto key = std::make_pair(reward_to_go, offset);
  auto it = optimal_b_.find(key);
  if (it == optimal_b_.end())
    it = optimal_b_
             .emplace(key, OnOneEigenThread([&] {
                        return env_.Oracle()->OptimalBaseline(reward_to_go, offset);
                      }))
             .first;
  return it->second;
}

const Result<Eigen::MatrixXd>& EnvTruths::EpisodeCovariance(const EpisodeEstimator& e) {
  auto it = std::find_if(covariances_.begin(), covariances_.end(),
                         [&](const Cov& c) { return c.e == e; });
  if (it == covariances_.end()) {
    covariances_.push_back(
        {.e = e, .cov = OnOneEigenThread([&] { return env_.Oracle()->EpisodeCovariance(e); })});
    it = covariances_.end() - 1;
  }
  return it->cov;
}

std::vector<Result<VarianceDecomposition>> EnvTruths::Decompositions(
    const std::vector<EpisodeEstimator>& es, const DecomposeSpec& spec, uint64_t seed,
    int threads) {
  auto find = [&](const EpisodeEstimator& e) {
    return std::find_if(decompositions_.begin(), decompositions_.end(),
                        [&](const Decomp& d) { return d.e == e; });
  };
  std::vector<EpisodeEstimator> nested;
  for (const EpisodeEstimator& e : es) {
    if (find(e) != decompositions_.end() ||
        std::find(nested.begin(), nested.end(), e) != nested.end())
      continue;
    Decomp d{.e = e, .d = Missing("")};
    if (!spec.force_nested && env_.Oracle() != nullptr) {
      const auto start = std::chrono::steady_clock::now();
      d.d = OnOneEigenThread([&] { return env_.Oracle()->EpisodeDecomposition(e); });
      if (d.d)
        d.d->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    }
    if (!d.d && env_.SupportsNestedDecomposition()) {
      nested.push_back(e);
      continue;
    }
    decompositions_.push_back(std::move(d));
  }
  if (!nested.empty()) {
    std::vector<NestedVariant> variants;
    for (const EpisodeEstimator& e : nested)
      variants.push_back({.reward_to_go = e.reward_to_go,
                          .offset = e.offset,
                          .constant = e.baseline == ExactBaseline::kConstant ? e.constant
                                      : e.baseline == ExactBaseline::kOptimal
                                          ? OptimalBaseline(e.reward_to_go, e.offset)
                                          : 0.0,
                          .value = e.baseline == ExactBaseline::kValue});
    // Keyed by the env alone: every batch size's groups, wherever they run, get the same numbers.
    const StreamKey key{seed, EnvStreamHash("decompose", env_.Name(), env_.Params())};
    const std::vector<VarianceDecomposition> ds =
        OnOneEigenThread([&] { return env_.NestedDecomposition(variants, spec, key, threads); });
    for (size_t k = 0; k < nested.size(); ++k)
      decompositions_.push_back({.e = nested[k], .d = ds[k]});
  }
  std::vector<Result<VarianceDecomposition>> out;
  for (const EpisodeEstimator& e : es) out.push_back(find(e)->d);
  return out;
}

void AddDecompositions(const EnvModel& /*env*/, EnvTruths& truths, const DecomposeSpec& spec,
                       uint64_t seed, int threads, std::vector<CellMeasurement>& cells) {
  std::vector<EpisodeEstimator> es;
  std::vector<size_t> which;
  for (size_t i = 0; i < cells.size(); ++i) {
    CellMeasurement& m = cells[i];
    m.decompose = true;
    if (!m.variant
             .OnSumsPath()) {  // GAE, gamma', normalised, all-action: not the oracle's estimator
      m.decomposition_note =
          "the decomposition covers the score-function estimators with every estimator axis at its "
          "default (no " +
          AxesOffDefault() + ")";
      continue;
    }
    const std::optional<ExactBaseline> ek = SpecOf(m.variant.baseline.kind).exact;
    if (!ek) {
      m.decomposition_note = fmt::format(
          "the {} baseline is not a fixed function of the state: it is made from the batch or a "
          "fit, "
          "so the batch is not N independent episodes of one estimator",
          BaselineName(m.variant.baseline.kind));
      continue;
    }
    es.push_back({.reward_to_go = m.variant.reward_to_go,
                  .baseline = *ek,
                  .constant = m.variant.baseline.value,
                  .offset = m.variant.offset});
    which.push_back(i);
  }
  if (es.empty()) return;
  const std::vector<Result<VarianceDecomposition>> ds =
      truths.Decompositions(es, spec, seed, threads);
  for (size_t k = 0; k < which.size(); ++k) {
    if (ds[k])
      cells[which[k]].decomposition = *ds[k];
    else
      cells[which[k]].decomposition_note = ds[k].error();
  }
}

}  // namespace pgvar
