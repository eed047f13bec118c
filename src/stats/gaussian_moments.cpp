// The symbolic expansion of Gaussian moments of quadratic forms (gaussian_moments.h).
#include "stats/gaussian_moments.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <utility>

namespace pgvar {
namespace {

// A factor as one integer, to sort and merge monomials.
int Key(SegmentFactor f) { return (static_cast<int>(f.table) << 16) | (f.u << 8) | f.v; }

struct Monomial {
  double coef = 1.0;
  std::vector<SegmentFactor> factors;
};
using Poly = std::vector<Monomial>;

// Slot kinds: 'L' a low-rank form (score), 'D' a dense form (the first D is a, the second b).
class ProgramBuilder {
 public:
  explicit ProgramBuilder(std::string kinds) : kinds_(std::move(kinds)) {
    int dense = 0;
    dense_id_.assign(kinds_.size(), -1);
    for (size_t s = 0; s < kinds_.size(); ++s)
      if (kinds_[s] == 'D') dense_id_[s] = dense++;
  }

  MomentProgram Build() const {
    std::vector<int> all(kinds_.size());
    for (size_t s = 0; s < all.size(); ++s) all[s] = static_cast<int>(s);
    Poly moment;
    ForEachPartition(all, [&](const std::vector<std::vector<int>>& blocks) {
      Poly prod{Monomial{}};
      for (const auto& block : blocks) prod = Multiply(prod, Cumulant(block));
      moment.insert(moment.end(), prod.begin(), prod.end());
    });
    // Merge equal monomials (factors put in a canonical order).
    std::map<std::vector<int>, double> merged;
    for (Monomial& mono : moment) {
      std::vector<int> key;
      for (SegmentFactor f : mono.factors) key.push_back(Key(Canonical(f)));
      std::sort(key.begin(), key.end());
      merged[key] += mono.coef;
    }
    MomentProgram p;
    for (const auto& [key, coef] : merged) {
      if (coef == 0.0) continue;
      p.coef.push_back(coef);
      p.begin.push_back(static_cast<int>(p.factors.size()));
      for (int k : key)
        p.factors.push_back(SegmentFactor{static_cast<Segment>(k >> 16),
                                          static_cast<uint8_t>((k >> 8) & 255),
                                          static_cast<uint8_t>(k & 255)});
    }
    p.begin.push_back(static_cast<int>(p.factors.size()));
    return p;
  }

 private:
  static SegmentFactor Canonical(SegmentFactor f) {
    if (f.table == Segment::kDirect || f.table == Segment::kThroughA ||
        f.table == Segment::kThroughB)
      if (f.u > f.v) std::swap(f.u, f.v);
    return f;
  }

  template <class Fn>
  static void ForEachPartition(const std::vector<int>& items, Fn&& fn) {
    std::vector<std::vector<int>> blocks;
    std::function<void(size_t)> rec = [&](size_t i) {
      if (i == items.size()) return fn(blocks);
      for (size_t b = 0; b < blocks.size(); ++b) {
        blocks[b].push_back(items[i]);
        rec(i + 1);
        blocks[b].pop_back();
      }
      blocks.push_back({items[i]});
      rec(i + 1);
      blocks.pop_back();
    };
    rec(0);
  }

  static Poly Multiply(const Poly& x, const Poly& y) {
    Poly out;
    for (const Monomial& a : x)
      for (const Monomial& b : y) {
        Monomial c{a.coef * b.coef, a.factors};
        c.factors.insert(c.factors.end(), b.factors.begin(), b.factors.end());
        out.push_back(std::move(c));
      }
    return out;
  }

  Poly Cumulant(const std::vector<int>& block) const {
    Poly out;
    const int r = static_cast<int>(block.size());
    if (r == 1) {
      Expand(block, true, 1.0, out);
      Expand(block, false, 1.0, out);
      return out;
    }
    const double scale = std::ldexp(1.0, r - 1);
    std::vector<int> rest(block.begin() + 1, block.end());
    std::sort(rest.begin(), rest.end());
    do {
      std::vector<int> seq{block[0]};
      seq.insert(seq.end(), rest.begin(), rest.end());
      Expand(seq, true, scale, out);
    } while (std::next_permutation(rest.begin(), rest.end()));
    std::vector<int> perm = block;
    std::sort(perm.begin(), perm.end());
    do Expand(perm, false, scale, out);
    while (std::next_permutation(perm.begin(), perm.end()));
    return out;
  }

  SegmentFactor SegmentBetween(int u, const std::vector<int>& dense, int v) const {
    if (dense.empty()) return {Segment::kDirect, static_cast<uint8_t>(u), static_cast<uint8_t>(v)};
    if (dense.size() == 1)
      return {dense_id_[dense[0]] == 0 ? Segment::kThroughA : Segment::kThroughB,
              static_cast<uint8_t>(u), static_cast<uint8_t>(v)};
    if (dense_id_[dense[0]] == 0)
      return {Segment::kThroughAB, static_cast<uint8_t>(u), static_cast<uint8_t>(v)};
    return {Segment::kThroughAB, static_cast<uint8_t>(v),
            static_cast<uint8_t>(u)};  // u' b J a v = v' a J b u
  }

  // Appends the monomials of tr(F_1 J .. F_r J) (cycle) or mu' F_1 J .. J F_r mu (chain) over
  // the slots `seq`, each low-rank form split as (a b' + b a') / 2 (its alpha is applied later).
  void Expand(std::vector<int> seq, bool cycle, double coef, Poly& out) const {
    if (cycle) {
      auto low = std::find_if(seq.begin(), seq.end(), [&](int s) { return kinds_[s] == 'L'; });
      if (low == seq.end()) {  // only dense forms
        SegmentFactor f{};
        if (seq.size() == 1)
          f.table = dense_id_[seq[0]] == 0 ? Segment::kTraceA : Segment::kTraceB;
        else
          f.table = Segment::kTraceAB;
        out.push_back(Monomial{coef, {f}});
        return;
      }
      std::rotate(seq.begin(), low, seq.end());
    }
    // Walk the slots; at each low-rank slot choose which vector meets the segment from the left.
    struct State {
      int left;
      std::vector<int> dense;
      Monomial mono;
    };
    std::vector<State> states;
    size_t start = 0;
    if (cycle) {
      const int s = seq[0];
      for (int o = 0; o < 2; ++o) states.push_back({2 * s + 1 - o, {}, Monomial{coef * 0.5, {}}});
      start = 1;
    } else {
      states.push_back({kMuEnd, {}, Monomial{coef, {}}});
    }
    std::vector<int> first_in(states.size());
    for (size_t i = 0; i < states.size(); ++i)
      first_in[i] = cycle ? 2 * seq[0] + static_cast<int>(i) : kMuEnd;
    std::vector<int> origin(states.size());
    for (size_t i = 0; i < states.size(); ++i) origin[i] = static_cast<int>(i);
    for (size_t k = start; k < seq.size(); ++k) {
      const int s = seq[k];
      if (kinds_[s] == 'D') {
        for (State& st : states) st.dense.push_back(s);
        continue;
      }
      std::vector<State> next;
      std::vector<int> next_origin;
      for (size_t i = 0; i < states.size(); ++i)
        for (int o = 0; o < 2; ++o) {
          State st = states[i];
          st.mono.factors.push_back(SegmentBetween(st.left, st.dense, 2 * s + o));
          st.mono.coef *= 0.5;
          st.left = 2 * s + 1 - o;
          st.dense.clear();
          next.push_back(std::move(st));
          next_origin.push_back(origin[i]);
        }
      states = std::move(next);
      origin = std::move(next_origin);
    }
    for (size_t i = 0; i < states.size(); ++i) {
      State& st = states[i];
      st.mono.factors.push_back(SegmentBetween(st.left, st.dense, first_in[origin[i]]));
      out.push_back(std::move(st.mono));
    }
  }

  std::string kinds_;
  std::vector<int> dense_id_;
};

}  // namespace

MomentProgram MomentProgram::Build(std::string_view kinds) {
  const auto dense = std::count(kinds.begin(), kinds.end(), 'D');
  if (kinds.empty() || kinds.size() > kMaxMomentSlots || dense > 2 ||
      kinds.find_first_not_of("LD") != std::string_view::npos)
    throw std::invalid_argument(
        "MomentProgram::Build: expected 1 to " + std::to_string(kMaxMomentSlots) +
        " slots of 'L' and 'D', at most two 'D', got \"" + std::string(kinds) + "\"");
  return ProgramBuilder(std::string(kinds)).Build();
}

double EvaluateMoment(const MomentProgram& program, const SegmentTables& tables,
                      const int* end_index) {
  double total = 0.0;
  const int count = static_cast<int>(program.coef.size());
  for (int i = 0; i < count; ++i) {
    double v = program.coef[i];
    for (int f = program.begin[i]; f < program.begin[i + 1]; ++f) {
      const SegmentFactor& x = program.factors[f];
      switch (x.table) {
        case Segment::kDirect:
          v *= tables.direct(end_index[x.u], end_index[x.v]);
          break;
        case Segment::kThroughA:
          v *= tables.through_a(end_index[x.u], end_index[x.v]);
          break;
        case Segment::kThroughB:
          v *= tables.through_b(end_index[x.u], end_index[x.v]);
          break;
        case Segment::kThroughAB:
          v *= tables.through_ab(end_index[x.u], end_index[x.v]);
          break;
        case Segment::kTraceA:
          v *= tables.trace_a;
          break;
        case Segment::kTraceB:
          v *= tables.trace_b;
          break;
        case Segment::kTraceAB:
          v *= tables.trace_ab;
          break;
      }
    }
    total += v;
  }
  return total;
}

SegmentTables SegmentTablesOf(const Eigen::MatrixXd& ends, const Eigen::MatrixXd& A,
                              const Eigen::MatrixXd& B) {
  const Eigen::Index d = ends.rows(), k = ends.cols();
  Eigen::MatrixXd J = Eigen::MatrixXd::Identity(d, d);
  J(d - 1, d - 1) = 0.0;
  // u~ = J u for the vector ends, mu itself for mu (the last end).
  Eigen::MatrixXd tilde = J * ends;
  tilde.col(k - 1) = ends.col(k - 1);
  SegmentTables t;
  t.direct = ends.transpose() * J * ends;
  t.direct.col(k - 1) = ends.transpose() * ends.col(k - 1);
  t.direct.row(k - 1) = t.direct.col(k - 1).transpose();
  if (A.size() > 0) {
    t.through_a = tilde.transpose() * A * tilde;
    t.trace_a = (A * J).trace();
  }
  if (B.size() > 0) {
    t.through_b = tilde.transpose() * B * tilde;
    t.trace_b = (B * J).trace();
  }
  if (A.size() > 0 && B.size() > 0) {
    t.through_ab = tilde.transpose() * A * J * B * tilde;
    t.trace_ab = (A * J * B * J).trace();
  }
  return t;
}

}  // namespace pgvar
