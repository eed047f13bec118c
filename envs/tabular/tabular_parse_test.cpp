// The tabular env's config (tabular_parse.cpp): every bad table is one ConfigError whose message
// starts with the JSON path of what is wrong and says what is wrong (the key words are checked,
// not the whole text); through the CLI the same errors are exit status 2, one line on stderr and
// no report. Then the accepted forms: Gymnasium's P as objects with string keys or as lists, and
// dense arrays, give the same exact J and grad J for the same MDP.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "config/json_check.h"
#include "model/env_model.h"
#include "testing/binary_test_fixture.h"

namespace pgvar {
namespace {

using nlohmann::json;

// A small valid table in Gymnasium's format: 2 states, 2 actions, early termination.
json SmallP() {
  return json::parse(R"({
    "0": {"0": [[0.5, 0, 1.0, false], [0.5, 1, 0, true]], "1": [[1.0, 1, 2.0, false]]},
    "1": {"0": [[1.0, 0, -1.0, false]], "1": [[0.25, 1, 0.5, false], [0.75, 0, 3, true]]}})");
}

json WithP(const json& p) { return {{"name", "tabular"}, {"P", p}, {"horizon", 5}}; }

// The message of the ConfigError MakeEnv throws for `spec` at "envs[0]", or "" (and a failure)
// when it throws nothing or something else.
std::string Rejection(const json& spec) {
  try {
    MakeEnv(spec, "envs[0]");
    ADD_FAILURE() << "accepted: " << spec.dump();
  } catch (const ConfigError& e) {
    return e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << "not a ConfigError: " << e.what() << "\nfor " << spec.dump();
  }
  return "";
}

// The message starts with "path: " and contains every one of `words`.
void ExpectRejected(const json& spec, const std::string& path,
                    const std::vector<std::string>& words) {
  const std::string m = Rejection(spec);
  EXPECT_EQ(m.rfind(path + ": ", 0), 0u) << "expected path " << path << " in: " << m;
  for (const std::string& w : words)
    EXPECT_NE(m.find(w), std::string::npos) << "expected \"" << w << "\" in: " << m;
}

// ---- Gymnasium's P ----

TEST(TabularParseP, SmallTableIsAccepted) {
  const auto env = MakeEnv(WithP(SmallP()), "envs[0]");
  EXPECT_EQ(env->NumParams(), 4);
  EXPECT_EQ(env->Horizon(), 5);
  EXPECT_EQ(env->TabularStates(), 2);
}

TEST(TabularParseP, NegativeProbability) {
  json p = SmallP();
  p["0"]["1"] = json::parse("[[-0.5, 0, 0, false], [1.5, 1, 0, false]]");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][0]", {"probability -0.5 outside [0, 1]"});
  // In the list form the path has indices.
  json list = json::array(
      {json::array({p["0"]["0"], p["0"]["1"]}), json::array({p["1"]["0"], p["1"]["1"]})});
  ExpectRejected(WithP(list), "envs[0].P[0][1][0][0]", {"outside [0, 1]"});
}

// A probability above 1 is a config error at its path (it used to pass the parser and fail the
// oracle's own check as an internal error); one a rounding above 1 is 1.
TEST(TabularParseP, ProbabilityAboveOne) {
  json p = SmallP();
  p["0"]["1"] = json::parse("[[1.5, 0, 0, false], [-0.5, 1, 0, false]]");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][0]", {"probability 1.5 outside [0, 1]"});
  p["0"]["1"] = json::parse("[[1.0000000000000002, 0, 0, false]]");
  EXPECT_NO_THROW(MakeEnv(WithP(p), "envs[0]"));
}

// A map past the oracle's table limit is refused before its table is built.
TEST(TabularParseMap, PastTheTableLimitBeforeTheTableIsBuilt) {
  const std::string row(2000, 'F');
  std::string first = row;
  first[0] = 'S';
  json map = json::array();
  for (int r = 0; r < 2000; ++r) map.push_back(r == 0 ? first : row);
  ExpectRejected({{"name", "tabular"}, {"map", map}}, "envs[0].map",
                 {"rows of 2000 cells", "past the tabular oracle's limit"});
}

TEST(TabularParseP, ProbabilitiesNotSummingToOne) {
  json p = SmallP();
  p["1"]["1"][1][0] = 0.65;  // 0.25 + 0.65 = 0.9
  ExpectRejected(WithP(p), "envs[0].P.1.1", {"sum to 0.9", "not 1", "tolerance 1e-09"});
  p["1"]["1"][1][0] = 0.75 + 1e-8;  // past the tolerance
  ExpectRejected(WithP(p), "envs[0].P.1.1", {"sum to 1.00000000999", "tolerance 1e-09"});
  p["1"]["1"][1][0] = 0.75 + 1e-12;  // within it
  EXPECT_NO_THROW(MakeEnv(WithP(p), "envs[0]"));
}

TEST(TabularParseP, NextStateOutOfRange) {
  json p = SmallP();
  p["0"]["1"][0][1] = 2;
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][1]", {"expected an integer in [0, 1]", "got 2"});
  p["0"]["1"][0][1] = -1;
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][1]", {"[0, 1]", "got -1"});
  p["0"]["1"][0][1] = 0.5;
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][1]", {"expected an integer", "0.5"});
}

TEST(TabularParseP, StateWithNoAction) {
  json p = SmallP();
  p["1"] = json::object();
  ExpectRejected(WithP(p), "envs[0].P.1", {"at least one action"});
  p["1"] = json::array();
  ExpectRejected(WithP(p), "envs[0].P.1", {"at least one action"});
  ExpectRejected(WithP(json::object()), "envs[0].P", {"at least one state"});
  ExpectRejected(WithP(json::array()), "envs[0].P", {"at least one state"});
  ExpectRejected(WithP(json(3)), "envs[0].P", {"expected an object or array", "a number"});
}

TEST(TabularParseP, MissingAction) {
  json p = SmallP();
  p["1"].erase("1");  // state 1 has one action, state 0 two
  ExpectRejected(WithP(p), "envs[0].P.1", {"has 1 action", "state 0 has 2", "same actions"});
  // More actions than state 0.
  p = SmallP();
  p["1"]["2"] = json::parse("[[1.0, 0, 0, false]]");
  ExpectRejected(WithP(p), "envs[0].P.1", {"has 3 action", "state 0 has 2"});
  // One action everywhere: nothing to learn.
  p = json::parse(R"({"0": {"0": [[1.0, 0, 0, true]]}})");
  ExpectRejected(WithP(p), "envs[0].P.0", {"expected 2 .. 1000 actions", "got 1"});
  // An empty branch list.
  p = SmallP();
  p["0"]["1"] = json::array();
  ExpectRejected(WithP(p), "envs[0].P.0.1", {"non-empty list", "[probability, next_state"});
}

TEST(TabularParseP, MalformedEntry) {
  json p = SmallP();
  p["0"]["1"][0] = json::parse("[1.0, 1, 2.0]");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0]",
                 {"expected [probability, next_state, reward, terminated]", "an array"});
  p["0"]["1"][0] = "1.0, 1, 2.0, false";
  ExpectRejected(WithP(p), "envs[0].P.0.1[0]",
                 {"expected [probability, next_state, reward, terminated]", "a string"});
  p["0"]["1"][0] = json::parse(R"(["1.0", 1, 2.0, false])");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][0]", {"expected a number", "a string"});
  p["0"]["1"][0] = json::parse("[1.0, 1, null, false]");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][2]", {"expected a number", "null"});
  p["0"]["1"][0] = json::parse("[1.0, 1, 2.0, 0]");
  ExpectRejected(WithP(p), "envs[0].P.0.1[0][3]", {"expected true or false", "a number"});
  p["0"]["1"] = json::parse("[[1.0, 1, 2.0, false]]");
  p["0"]["1"] = "x";
  ExpectRejected(WithP(p), "envs[0].P.0.1", {"non-empty list", "a string"});
}

TEST(TabularParseP, NonIntegerOrUnknownKeys) {
  json p = SmallP();
  p["a"] = p["1"];
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.a", {"expected state keys \"0\" .. \"1\"", "got \"a\""});
  p = SmallP();
  p["2"] = p["1"];  // "0" and "2": "2" is past the two states
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.2", {"state keys", "got \"2\""});
  p = SmallP();
  p["1.0"] = p["1"];
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.1.0", {"state keys", "got \"1.0\""});
  p = SmallP();
  p["-1"] = p["1"];
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.-1", {"state keys", "got \"-1\""});
  p = SmallP();
  p[""] = p["1"];
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.", {"state keys", "got \"\""});
  p = SmallP();
  p["1"]["left"] = p["1"]["1"];
  p["1"].erase("1");
  ExpectRejected(WithP(p), "envs[0].P.1.left",
                 {"expected action keys \"0\" .. \"1\"", "got \"left\""});
}

// Keys that strtol reads as a number but that are not the number's own spelling ("01", "+1",
// " 1"): two of them can name the same state, leaving another with no entry at all.
// DISABLED: reading {"0", "1", "01"} dereferences a null entry (tabular_parse.cpp, Keyed(): the
// third slot stays nullptr) and crashes; reported, not fixed here. Enable once Keyed() rejects
// keys that are not "0" .. "n-1" exactly (or repeats).
TEST(TabularParseP, RepeatedStateByAnotherSpelling) {
  json p = SmallP();
  p["01"] = p["1"];  // states "0", "1" and "01": "01" is 1 again and state 2 has no entry
  ExpectRejected(WithP(p), "envs[0].P.01", {"state keys", "got \"01\""});
  p = SmallP();
  p["+1"] = p["1"];
  p.erase("1");
  ExpectRejected(WithP(p), "envs[0].P.+1", {"state keys", "got \"+1\""});
}

// ---- initial, sources, logits ----

TEST(TabularParse, InitialDistributionNotSummingToOne) {
  json spec = WithP(SmallP());
  spec["initial"] = {0.5, 0.3};
  ExpectRejected(spec, "envs[0].initial",
                 {"initial probabilities", "sum to 0.8", "tolerance 1e-09"});
  spec["initial"] = {1.5, -0.5};
  ExpectRejected(spec, "envs[0].initial[1]", {"negative probability"});
  spec["initial"] = {0.5, 0.25, 0.25};
  ExpectRejected(spec, "envs[0].initial", {"expected 2 numbers", "one probability per state"});
  spec["initial"] = {0.25, 0.75};
  EXPECT_NO_THROW(MakeEnv(spec, "envs[0]"));
}

TEST(TabularParse, InitialStateOutOfRange) {
  json spec = WithP(SmallP());
  spec["initial"] = 2;
  ExpectRejected(spec, "envs[0].initial", {"expected an integer in [0, 1]", "got 2"});
  spec["initial"] = -1;
  ExpectRejected(spec, "envs[0].initial", {"[0, 1]", "got -1"});
  spec = {{"name", "tabular"}, {"preset", "FrozenLake-v1"}, {"initial", 16}};
  ExpectRejected(spec, "envs[0].initial", {"[0, 15]", "got 16"});
  spec["initial"] = 15;
  EXPECT_NO_THROW(MakeEnv(spec, "envs[0]"));
}

TEST(TabularParse, ZeroOrTwoSources) {
  ExpectRejected({{"name", "tabular"}}, "envs[0]",
                 {"exactly one of", "\"P\"", "\"transitions\"", "\"map\"", "\"cliff_walking\"",
                  "\"preset\"", "got 0"});
  ExpectRejected({{"name", "tabular"}, {"horizon", 10}}, "envs[0]", {"exactly one of", "got 0"});
  ExpectRejected({{"name", "tabular"}, {"P", SmallP()}, {"preset", "FrozenLake-v1"}}, "envs[0]",
                 {"exactly one of", "got 2"});
  ExpectRejected({{"name", "tabular"}, {"map", "4x4"}, {"cliff_walking", json::object()}},
                 "envs[0]", {"exactly one of", "got 2"});
  // Keys that belong to another source.
  ExpectRejected({{"name", "tabular"}, {"preset", "FrozenLake-v1"}, {"slippery", false}},
                 "envs[0].slippery", {"only with \"map\""});
  ExpectRejected({{"name", "tabular"}, {"P", SmallP()}, {"rewards", json::array()}},
                 "envs[0].rewards", {"only with \"transitions\""});
  ExpectRejected({{"name", "tabular"}, {"P", SmallP()}, {"transition", json::array()}},
                 "envs[0].transition", {"unknown key"});
}

TEST(TabularParse, UnknownPresetListsTheKnownOnes) {
  ExpectRejected({{"name", "tabular"}, {"preset", "FrozenLake-v2"}}, "envs[0].preset",
                 {"unknown preset \"FrozenLake-v2\"", "FrozenLake-v1", "FrozenLake8x8-v1",
                  "CliffWalking-v1", "CliffWalkingSlippery-v1"});
  ExpectRejected({{"name", "tabular"}, {"preset", 1}}, "envs[0].preset", {"expected a string"});
}

TEST(TabularParse, LogitsOfTheWrongShape) {
  json spec = WithP(SmallP());
  spec["logits"] = {{0, 1}, {0, 1}, {0, 1}};
  ExpectRejected(spec, "envs[0].logits", {"expected 2 rows", "got 3"});
  spec["logits"] = {{0, 1}, {0, 1, 2}};
  ExpectRejected(spec, "envs[0].logits[1]", {"expected 2 numbers", "got 3"});
  spec["logits"] = {0, 1};
  ExpectRejected(spec, "envs[0].logits[0]", {"expected an array of numbers", "a number"});
  spec = {{"name", "tabular"}, {"preset", "FrozenLake-v1"}, {"logits", json::array()}};
  ExpectRejected(spec, "envs[0].logits", {"expected 16 rows", "got 0"});
  spec["logits"] = json::array();
  for (int s = 0; s < 16; ++s) spec["logits"].push_back({0, 0, 0});
  ExpectRejected(spec, "envs[0].logits[0]", {"expected 4 numbers", "got 3"});
}

TEST(TabularParse, HorizonAndDiscount) {
  json spec = WithP(SmallP());
  spec["horizon"] = 0;
  ExpectRejected(spec, "envs[0].horizon", {"expected an integer in [1,"});
  spec["horizon"] = 5;
  spec["discount"] = 0;
  ExpectRejected(spec, "envs[0].discount", {"(0, 1]", "got 0"});
  spec["discount"] = 1.5;
  ExpectRejected(spec, "envs[0].discount", {"(0, 1]", "got 1.5"});
}

// ---- grids ----

json Map(const json& rows) { return {{"name", "tabular"}, {"map", rows}}; }

TEST(TabularParseMap, UnknownLetter) {
  // The grid generator's message, at the env's path (not at envs[0].map itself).
  const std::string m = Rejection(Map({"SFFF", "FHXH", "FFFH", "HFFG"}));
  EXPECT_EQ(m.rfind("envs[0]", 0), 0u) << m;
  for (const char* w : {"unknown letter 'X'", "row 1", "column 2", "S, F, H or G"})
    EXPECT_NE(m.find(w), std::string::npos) << w << " in: " << m;
}

TEST(TabularParseMap, RaggedRows) {
  const std::string m = Rejection(Map({"SFFF", "FHF", "FFFH", "HFFG"}));
  EXPECT_EQ(m.rfind("envs[0]", 0), 0u) << m;
  for (const char* w : {"row 1", "length 3", "row 0 has length 4"})
    EXPECT_NE(m.find(w), std::string::npos) << w << " in: " << m;
}

TEST(TabularParseMap, NoStart) {
  const std::string m = Rejection(Map({"FFFF", "FHFH", "FFFH", "HFFG"}));
  EXPECT_EQ(m.rfind("envs[0]", 0), 0u) << m;
  EXPECT_NE(m.find("no 'S'"), std::string::npos) << m;
}

TEST(TabularParseMap, OtherMapErrors) {
  ExpectRejected(Map("5x5"), "envs[0].map", {"\"4x4\", \"8x8\"", "got \"5x5\""});
  ExpectRejected(Map(json::array()), "envs[0].map", {"list of rows"});
  ExpectRejected(Map({"SFFF", 3}), "envs[0].map[1]", {"expected a string"});
  json spec = Map("4x4");
  spec["reward_schedule"] = {1, 0};
  ExpectRejected(spec, "envs[0].reward_schedule", {"expected 3 numbers", "goal, hole, frozen"});
}

TEST(TabularParseMap, SuccessRateOutsideZeroOne) {
  json spec = Map("4x4");
  spec["success_rate"] = 1.5;
  ExpectRejected(spec, "envs[0].success_rate", {"probability in [0, 1]", "got 1.5"});
  spec["success_rate"] = -0.1;
  ExpectRejected(spec, "envs[0].success_rate", {"[0, 1]", "got -0.1"});
  spec["success_rate"] = 1;
  EXPECT_NO_THROW(MakeEnv(spec, "envs[0]"));
  spec["success_rate"] = 0;
  EXPECT_NO_THROW(MakeEnv(spec, "envs[0]"));
}

TEST(TabularParseMap, CliffWalkingErrors) {
  ExpectRejected({{"name", "tabular"}, {"cliff_walking", {{"rows", 1}}}},
                 "envs[0].cliff_walking.rows", {"expected an integer in [2, 100]", "got 1"});
  ExpectRejected({{"name", "tabular"}, {"cliff_walking", {{"width", 5}}}},
                 "envs[0].cliff_walking.width", {"unknown key"});
}

// ---- the oracle's table limit ----

TEST(TabularParse, SizePastTheOracleTableLimit) {
  // 100 x 100 cells, 4 actions, horizon 1000: 4e7 table cells, past 1e7; 250 steps would fit.
  json spec = {
      {"name", "tabular"}, {"cliff_walking", {{"rows", 100}, {"cols", 100}}}, {"horizon", 1000}};
  ExpectRejected(spec, "envs[0].horizon",
                 {"states * actions * horizon = 10000 * 4 * 1000", "4e+07",
                  "past the tabular oracle's limit of 1e+07", "a horizon up to 250 fits"});
  spec["horizon"] = 250;
  EXPECT_NO_THROW(MakeEnv(spec, "envs[0]"));
  // With the default horizon (100) the table itself is too large: the message names its source.
  json big = json::array();
  for (int k = 0; k < 50001; ++k) big.push_back({{{1.0, 0, 0.0, false}}, {{1.0, 0, 0.0, false}}});
  spec = {{"name", "tabular"}, {"P", big}};
  const std::string m = Rejection(spec);
  EXPECT_EQ(m.rfind("envs[0].P: ", 0), 0u) << m.substr(0, 200);
  for (const char* w : {"50001 * 2 * 100", "1e+07", "limit of 1e+07", "a horizon up to 99 fits"})
    EXPECT_NE(m.find(w), std::string::npos) << w << " in: " << m.substr(0, 300);
}

// ---- dense arrays ----

// A 3-state, 2-action MDP; entering state 2 ends the episode.
json Dense() {
  return json::parse(R"({"name": "tabular", "horizon": 6,
    "transitions": [[[0.5, 0.5, 0], [0, 0.25, 0.75]],
                    [[1, 0, 0], [0.2, 0.3, 0.5]],
                    [[0, 0, 1], [0, 0, 1]]],
    "rewards": [[[1, -1, 0], [0, 2, 5]],
                [[0.5, 0, 0], [1, 1, -3]],
                [[0, 0, 0], [0, 0, 0]]],
    "terminal": [false, false, true],
    "initial": [0.6, 0.4, 0],
    "logits": [[0.3, -0.2], [1.1, 0.4], [0, 0]]})");
}

TEST(TabularParseDense, Errors) {
  json spec = Dense();
  spec["transitions"][1][1][0] = -0.2;
  ExpectRejected(spec, "envs[0].transitions[1][1][0]", {"probability -0.2 outside [0, 1]"});
  spec = Dense();
  spec["transitions"][1][1][2] = 0.4;
  ExpectRejected(spec, "envs[0].transitions[1][1]", {"sum to 0.9", "tolerance 1e-09"});
  spec = Dense();
  spec["transitions"][0][1] = {0, 0, 0};
  ExpectRejected(spec, "envs[0].transitions[0][1]", {"no next state has a positive probability"});
  spec = Dense();
  spec.erase("rewards");
  ExpectRejected(spec, "envs[0].rewards", {"required with \"transitions\""});
  spec = Dense();
  spec["terminal"] = {false, true};
  ExpectRejected(spec, "envs[0].terminal", {"expected 3 booleans"});
  spec = Dense();
  spec["transitions"][2] = {{0, 1}, {0, 0, 1}};
  ExpectRejected(spec, "envs[0].transitions[2][0]", {"expected 3 numbers", "got 2"});
  spec = Dense();
  spec["rewards"][1] = {{0.5, 0, 0}};
  ExpectRejected(spec, "envs[0].rewards[1]", {"expected 2 rows", "got 1"});
}

// ---- accepted forms give the same MDP ----

// Gymnasium's P of the dense spec: branch (p, n, reward[s][a][n], terminal[n]) for every p > 0.
json PFromDense(const json& d, bool as_lists) {
  json p = as_lists ? json::array() : json::object();
  const int states = static_cast<int>(d["transitions"].size());
  for (int s = 0; s < states; ++s) {
    json actions = as_lists ? json::array() : json::object();
    for (size_t a = 0; a < d["transitions"][s].size(); ++a) {
      json list = json::array();
      for (int n = 0; n < states; ++n) {
        const double prob = d["transitions"][s][a][n];
        if (prob > 0) list.push_back({prob, n, d["rewards"][s][a][n], d["terminal"][n]});
      }
      if (as_lists)
        actions.push_back(list);
      else
        actions[std::to_string(a)] = list;
    }
    if (as_lists)
      p.push_back(actions);
    else
      p[std::to_string(s)] = actions;
  }
  return p;
}

json WithPOf(const json& dense, const json& p) {
  json spec = {{"name", "tabular"}, {"P", p}};
  for (const char* k : {"horizon", "initial", "logits", "discount"})
    if (dense.contains(k)) spec[k] = dense[k];
  return spec;
}

void ExpectSameTruth(const EnvModel& a, const EnvModel& b, double tol) {
  ASSERT_EQ(a.NumParams(), b.NumParams());
  for (double c : {0.0, 1.0}) {
    const Truth ta = a.TruthAt(c), tb = b.TruthAt(c);
    EXPECT_NEAR(ta.objective, tb.objective, tol) << "offset " << c;
    ASSERT_EQ(ta.gradient.size(), tb.gradient.size());
    for (int k = 0; k < ta.gradient.size(); ++k)
      EXPECT_NEAR(ta.gradient[k], tb.gradient[k], tol) << "offset " << c << " component " << k;
  }
}

TEST(TabularParseForms, DenseEqualsTheEquivalentP) {
  for (double discount : {1.0, 0.9}) {
    json dense = Dense();
    dense["discount"] = discount;
    const auto d = MakeEnv(dense, "envs[0]");
    const auto p = MakeEnv(WithPOf(dense, PFromDense(dense, false)), "envs[0]");
    ExpectSameTruth(*d, *p, 1e-12);
    // Not a degenerate comparison: J and grad J are not zero.
    EXPECT_GT(std::abs(d->TruthAt(0).objective), 0.1);
    EXPECT_GT(d->TruthAt(0).gradient.norm(), 0.01);
    EXPECT_EQ(d->Horizon(), 6);
    EXPECT_EQ(d->Discount(), discount);
  }
}

TEST(TabularParseForms, ObjectAndListFormsAgree) {
  const json dense = Dense();
  const auto obj = MakeEnv(WithPOf(dense, PFromDense(dense, false)), "envs[0]");
  const auto list = MakeEnv(WithPOf(dense, PFromDense(dense, true)), "envs[0]");
  ExpectSameTruth(*obj, *list, 0.0);  // the same table: the same bits
  // Keys in any order: the object's keys name the states, not their positions.
  json shuffled = json::parse(R"({"1": {"1": [[1.0, 0, 0, false]], "0": [[1.0, 1, 1, true]]},
                                  "0": {"0": [[1.0, 1, 2, false]], "1": [[1.0, 0, 1, false]]}})");
  json lists = json::parse(R"([[[[1.0, 1, 2, false]], [[1.0, 0, 1, false]]],
                               [[[1.0, 1, 1, true]], [[1.0, 0, 0, false]]]])");
  ExpectSameTruth(*MakeEnv(WithP(shuffled), "envs[0]"), *MakeEnv(WithP(lists), "envs[0]"), 0.0);
}

TEST(TabularParseForms, GymnasiumFileAsObjectAndAsLists) {
  std::ifstream in(PGVAR_SOURCE_DIR "/envs/tabular/testdata/FrozenLake-v1.P.json");
  ASSERT_TRUE(in) << "testdata missing";
  const json p = json::parse(in);
  json lists = json::array();
  for (int s = 0; s < static_cast<int>(p.size()); ++s) {
    json actions = json::array();
    for (int a = 0; a < static_cast<int>(p[std::to_string(s)].size()); ++a)
      actions.push_back(p[std::to_string(s)][std::to_string(a)]);
    lists.push_back(actions);
  }
  json logits = json::array();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int s = 0; s < 16; ++s) logits.push_back({u(rng), u(rng), u(rng), u(rng)});
  for (const json& l : {json(), logits}) {
    json a = {{"name", "tabular"}, {"P", p}}, b = {{"name", "tabular"}, {"P", lists}};
    if (!l.is_null()) a["logits"] = b["logits"] = l;
    const auto ea = MakeEnv(a, "envs[0]"), eb = MakeEnv(b, "envs[0]");
    ExpectSameTruth(*ea, *eb, 1e-12);
    EXPECT_GT(ea->TruthAt(0).objective, 0.001);
  }
}

// ---- through the CLI ----

class TabularCli : public BinaryTest {
 protected:
  // `pgvar sweep` of a one-env config: exit status 2, one line on stderr, "pgvar: error: " then
  // the path, with the words; nothing on stdout, and no report written (a new --out stays absent,
  // an existing one keeps its text).
  void ExpectRejectedByCli(const json& env, const std::string& path,
                           const std::vector<std::string>& words) {
    const json config = {{"seed", 1}, {"replicates", 4}, {"batch_sizes", {1}}, {"envs", {env}}};
    const std::string file = Write("bad.json", config.dump());
    const std::string fresh = (dir_ / "new_report.json").string();
    Outcome o = Run("sweep " + file + " --quiet --out " + fresh);
    EXPECT_EQ(o.status, 2) << o.err;
    EXPECT_EQ(o.err.rfind("pgvar: error: " + path + ": ", 0), 0u) << "stderr was: " << o.err;
    for (const std::string& w : words)
      EXPECT_NE(o.err.find(w), std::string::npos) << "expected \"" << w << "\" in: " << o.err;
    EXPECT_EQ(std::count(o.err.begin(), o.err.end(), '\n'), 1) << "one message: " << o.err;
    EXPECT_TRUE(o.out.empty()) << o.out;
    EXPECT_FALSE(std::filesystem::exists(fresh));
    const std::string keep = Write("keep.json", "KEEP");
    o = Run("sweep " + file + " --quiet --out " + keep);
    EXPECT_EQ(o.status, 2) << o.err;
    EXPECT_EQ(Read(keep), "KEEP");
  }
};

TEST_F(TabularCli, BadTablesExitWithStatusTwo) {
  json p = SmallP();
  p["0"]["1"][0][0] = -1;
  ExpectRejectedByCli(WithP(p), "envs[0].P.0.1[0][0]", {"outside [0, 1]"});
  p = SmallP();
  p["1"]["1"][0][0] = 0.5;  // 0.5 + 0.75
  ExpectRejectedByCli(WithP(p), "envs[0].P.1.1", {"sum to 1.25", "tolerance 1e-09"});
  ExpectRejectedByCli({{"name", "tabular"}, {"preset", "Taxi-v3"}}, "envs[0].preset",
                      {"unknown preset", "FrozenLake-v1"});
  ExpectRejectedByCli({{"name", "tabular"}, {"preset", "FrozenLake8x8-v1"}, {"horizon", 100000}},
                      "envs[0].horizon", {"past the tabular oracle's limit", "up to 39062 fits"});
}

TEST_F(TabularCli, AGoodTableRuns) {
  const json config = {{"seed", 1},
                       {"replicates", 8},
                       {"batch_sizes", {1}},
                       {"baselines", {"none"}},
                       {"reward_to_go", {true}},
                       {"envs", {WithP(SmallP())}}};
  const std::string out = (dir_ / "r.json").string();
  const Outcome o = Run("sweep " + Write("good.json", config.dump()) + " --quiet --out " + out);
  ASSERT_EQ(o.status, 0) << o.err;
  const json report = json::parse(Read(out));
  ASSERT_EQ(report["cells"].size(), 1u);
  EXPECT_EQ(report["cells"][0]["env"], "tabular");
  EXPECT_EQ(report["cells"][0]["env_params"]["states"], 2);
}

}  // namespace
}  // namespace pgvar
