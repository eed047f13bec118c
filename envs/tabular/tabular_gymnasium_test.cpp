// The FrozenLake presets against Gymnasium's own tables (testdata/*.P.json, written by
// json.dump(env.unwrapped.P)): the generated table equals the file's branch by branch, bit for bit;
// the presets' exact J and grad J equal those of the file read through the "P" config; and an
// independent finite-horizon dynamic program over the raw JSON (written here, using nothing of
// pgvar's oracle) gives the same J, and finite differences of it the same grad J.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "envs/tabular/tabular_def.h"
#include "envs/tabular/tabular_grids.h"
#include "envs/tabular/tabular_parse.h"
#include "model/env_model.h"

namespace pgvar {
namespace {

using nlohmann::json;

json ReadTestdata(const std::string& name) {
  const std::string path = PGVAR_SOURCE_DIR "/envs/tabular/testdata/" + name;
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  return json::parse(in);
}

struct Case {
  const char* preset;
  const char* file;
  int horizon;  // the preset's
};
const Case kCases[] = {{"FrozenLake-v1", "FrozenLake-v1.P.json", 100},
                       {"FrozenLake8x8-v1", "FrozenLake8x8-v1.P.json", 200}};

// ---- (a) the generated tables are Gymnasium's ----

TEST(TabularGymnasium, PresetTablesEqualGymnasiumsBranchByBranch) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.preset);
    const json file = ReadTestdata(c.file);
    const TabularDef from_file = ParseTabularDef({{"P", file}}, "envs[0]").def;
    const std::optional<TabularDef> preset = TabularPreset(c.preset);
    ASSERT_TRUE(preset.has_value());
    ASSERT_EQ(preset->states, from_file.states);
    ASSERT_EQ(preset->actions, from_file.actions);
    ASSERT_EQ(preset->states, static_cast<int>(file.size()));
    EXPECT_EQ(preset->actions, 4);
    EXPECT_EQ(preset->horizon, c.horizon);
    ASSERT_EQ(preset->first, from_file.first);
    ASSERT_EQ(preset->branches.size(), from_file.branches.size());
    int slippery = 0;
    for (int s = 0; s < preset->states; ++s)
      for (int a = 0; a < preset->actions; ++a) {
        const json& list = file[std::to_string(s)][std::to_string(a)];
        ASSERT_EQ(preset->BranchEnd(s, a) - preset->BranchBegin(s, a),
                  static_cast<int>(list.size()));
        for (int k = preset->BranchBegin(s, a); k < preset->BranchEnd(s, a); ++k) {
          const TabularBranch& g = preset->branches[k];
          const TabularBranch& f = from_file.branches[k];
          const json& raw = list[k - preset->BranchBegin(s, a)];
          SCOPED_TRACE("s=" + std::to_string(s) + " a=" + std::to_string(a) +
                       " branch=" + std::to_string(k - preset->BranchBegin(s, a)));
          // Bit for bit: Gymnasium's (1 - 1/3) / 2 is 0.33333333333333337, not 1/3.
          EXPECT_EQ(g.prob, f.prob);
          EXPECT_EQ(g.prob, raw[0].get<double>());
          EXPECT_EQ(g.next, f.next);
          EXPECT_EQ(g.next, raw[1].get<int>());
          EXPECT_EQ(g.reward, f.reward);
          EXPECT_EQ(g.reward, raw[2].get<double>());
          EXPECT_EQ(g.terminated, f.terminated);
          EXPECT_EQ(g.terminated, raw[3].get<bool>());
          slippery += g.prob != 1.0;
        }
      }
    EXPECT_GT(slippery, 0) << "the slippery branches are compared too";
    // Gymnasium starts on the S cell, which is state 0: the P config's default.
    ASSERT_EQ(preset->initial.size(), from_file.initial.size());
    for (int s = 0; s < preset->states; ++s) EXPECT_EQ(preset->initial[s], from_file.initial[s]);
  }
}

// ---- (b) the preset's truth is the file's ----

json RandomLogits(int states, uint32_t seed, double scale = 1.0) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-scale, scale);
  json rows = json::array();
  for (int s = 0; s < states; ++s) rows.push_back({u(rng), u(rng), u(rng), u(rng)});
  return rows;
}

TEST(TabularGymnasium, PresetTruthEqualsTheFilesThroughP) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.preset);
    const json file = ReadTestdata(c.file);
    const int states = static_cast<int>(file.size());
    for (const json& logits : {json(), RandomLogits(states, 5), RandomLogits(states, 6, 2.0)}) {
      json preset = {{"name", "tabular"}, {"preset", c.preset}};
      json p = {{"name", "tabular"}, {"P", file}, {"initial", 0}, {"horizon", c.horizon}};
      if (!logits.is_null()) preset["logits"] = p["logits"] = logits;
      const auto a = MakeEnv(preset, "envs[0]"), b = MakeEnv(p, "envs[0]");
      ASSERT_EQ(a->NumParams(), states * 4);
      ASSERT_EQ(b->NumParams(), states * 4);
      for (double offset : {0.0, 1.0}) {
        const Truth ta = a->TruthAt(offset), tb = b->TruthAt(offset);
        EXPECT_NEAR(ta.objective, tb.objective, 1e-12) << "offset " << offset;
        for (int k = 0; k < a->NumParams(); ++k)
          EXPECT_NEAR(ta.gradient[k], tb.gradient[k], 1e-12) << "offset " << offset << " k " << k;
      }
      EXPECT_GT(a->TruthAt(0).objective, 1e-4);
      EXPECT_GT(a->TruthAt(0).gradient.norm(), 1e-4);
    }
  }
}

// ---- (c) an independent dynamic program over the raw JSON ----

struct RawBranch {
  double p;
  int next;
  double r;
  bool terminated;
};

// P[s][a] read from the JSON as it is: string keys, [p, next, reward, terminated].
std::vector<std::vector<std::vector<RawBranch>>> RawTable(const json& file) {
  std::vector<std::vector<std::vector<RawBranch>>> t(file.size());
  for (size_t s = 0; s < file.size(); ++s) {
    const json& acts = file.at(std::to_string(s));
    t[s].resize(acts.size());
    for (size_t a = 0; a < acts.size(); ++a)
      for (const json& e : acts.at(std::to_string(a)))
        t[s][a].push_back(
            {e[0].get<double>(), e[1].get<int>(), e[2].get<double>(), e[3].get<bool>()});
  }
  return t;
}

// J of the softmax policy over logits (states x actions, row-major in `theta`): value iteration
// backwards over the horizon, V_H = 0 and
//   V_t(s) = sum_a pi(a|s) sum_branches p (r + [not terminated] gamma V_{t+1}(next)),
// from state 0.
double DynamicProgramJ(const std::vector<std::vector<std::vector<RawBranch>>>& t,
                       const std::vector<double>& theta, int horizon, double gamma) {
  const int n = static_cast<int>(t.size()), na = static_cast<int>(t[0].size());
  std::vector<double> pi(n * na);
  for (int s = 0; s < n; ++s) {
    double m = -INFINITY, z = 0;
    for (int a = 0; a < na; ++a) m = std::max(m, theta[s * na + a]);
    for (int a = 0; a < na; ++a) z += pi[s * na + a] = std::exp(theta[s * na + a] - m);
    for (int a = 0; a < na; ++a) pi[s * na + a] /= z;
  }
  std::vector<double> v(n, 0.0), next(n);
  for (int step = horizon - 1; step >= 0; --step) {
    for (int s = 0; s < n; ++s) {
      double vs = 0;
      for (int a = 0; a < na; ++a) {
        double q = 0;
        for (const RawBranch& b : t[s][a])
          q += b.p * (b.r + (b.terminated ? 0.0 : gamma * v[b.next]));
        vs += pi[s * na + a] * q;
      }
      next[s] = vs;
    }
    v.swap(next);
  }
  return v[0];
}

std::vector<double> Flatten(const json& logits, int states) {
  std::vector<double> theta(states * 4, 0.0);
  if (logits.is_null()) return theta;
  for (int s = 0; s < states; ++s)
    for (int a = 0; a < 4; ++a) theta[s * 4 + a] = logits[s][a].get<double>();
  return theta;
}

// A policy that mostly heads down and right (towards G), so that J is far from the uniform's.
json TowardsGoal(int states) {
  json rows = json::array();
  for (int s = 0; s < states; ++s) rows.push_back({-0.5, 1.5, 1.2, -1.0});
  return rows;
}

TEST(TabularGymnasium, OracleEqualsAnIndependentDynamicProgram) {
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.preset);
    const json file = ReadTestdata(c.file);
    const auto raw = RawTable(file);
    const int states = static_cast<int>(file.size());
    for (const json& logits :
         {json(), RandomLogits(states, 21), RandomLogits(states, 22, 3.0), TowardsGoal(states)}) {
      json spec = {{"name", "tabular"}, {"preset", c.preset}};
      if (!logits.is_null()) spec["logits"] = logits;
      const auto env = MakeEnv(spec, "envs[0]");
      std::vector<double> theta = Flatten(logits, states);
      const double dp = DynamicProgramJ(raw, theta, c.horizon, 1.0);
      const Truth truth = env->TruthAt(0);
      EXPECT_NEAR(truth.objective, dp, 1e-12);
      EXPECT_GT(dp, 1e-4);
      // A shorter horizon and a discount, through the P config.
      json p = {{"name", "tabular"}, {"P", file}, {"horizon", 17}, {"discount", 0.9}};
      if (!logits.is_null()) p["logits"] = logits;
      const double short_dp = DynamicProgramJ(raw, theta, 17, 0.9);
      const double short_j = MakeEnv(p, "envs[0]")->TruthAt(0).objective;
      EXPECT_NEAR(short_j, short_dp, 1e-12);
      std::printf(
          "%s: J = %.10g, |oracle - DP| = %.3g; H = 17, gamma = 0.9: J = %.10g, "
          "|oracle - DP| = %.3g\n",
          c.preset, dp, std::abs(truth.objective - dp), short_dp, std::abs(short_j - short_dp));
    }
  }
}

TEST(TabularGymnasium, GradientEqualsFiniteDifferencesOfTheDynamicProgram) {
  constexpr double kEps = 1e-5, kTol = 1e-7;
  for (const Case& c : kCases) {
    SCOPED_TRACE(c.preset);
    const json file = ReadTestdata(c.file);
    const auto raw = RawTable(file);
    const int states = static_cast<int>(file.size());
    for (const json& logits : {json(), RandomLogits(states, 31, 1.5), TowardsGoal(states)}) {
      json spec = {{"name", "tabular"}, {"preset", c.preset}};
      if (!logits.is_null()) spec["logits"] = logits;
      const Eigen::VectorXd grad = MakeEnv(spec, "envs[0]")->TruthAt(0).gradient;
      ASSERT_EQ(grad.size(), states * 4);
      std::vector<double> theta = Flatten(logits, states);
      double worst = 0;
      int nonzero = 0;
      for (int k = 0; k < states * 4; ++k) {
        const double t0 = theta[k];
        theta[k] = t0 + kEps;
        const double up = DynamicProgramJ(raw, theta, c.horizon, 1.0);
        theta[k] = t0 - kEps;
        const double down = DynamicProgramJ(raw, theta, c.horizon, 1.0);
        theta[k] = t0;
        const double fd = (up - down) / (2 * kEps);
        EXPECT_NEAR(grad[k], fd, kTol)
            << "component " << k << " (state " << k / 4 << ", action " << k % 4 << ")";
        // J of the 8x8 map is small (about 1e-3 at the uniform policy): relative to the
        // component too, where it is not tiny.
        if (std::abs(fd) > 1e-6) {
          EXPECT_LE(std::abs(grad[k] - fd), 1e-5 * std::abs(fd)) << k;
        }
        worst = std::max(worst, std::abs(grad[k] - fd));
        nonzero += std::abs(fd) > 1e-9;
      }
      // Every state but the holes and the goal (which no episode acts in) has a gradient.
      EXPECT_GT(nonzero, states * 4 / 2);
      std::printf("%s %s: J = %.6g, max |grad - FD| = %.3g over %d components (%d not zero)\n",
                  c.preset, logits.is_null() ? "uniform" : "logits",
                  DynamicProgramJ(raw, theta, c.horizon, 1.0), worst, states * 4, nonzero);
    }
  }
}

}  // namespace
}  // namespace pgvar
