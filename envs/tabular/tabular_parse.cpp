// The tabular env's config (TABULAR_NOTES.md): exactly one of "P" (Gymnasium's format, as
// json.dump writes env.unwrapped.P), "transitions" (dense, with "rewards" and "terminal"), "map"
// (a FrozenLake or CliffWalking grid) or "preset"; then "initial", "horizon", "discount" and
// "logits".
#include "envs/tabular/tabular_parse.h"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <optional>
#include <vector>

#include "config/json_check.h"
#include "envs/tabular/tabular_grids.h"
#include "envs/tabular/tabular_oracle.h"
#include "policy/one_hot_mlp.h"

namespace pgvar {
namespace {

constexpr double kSumTolerance = 1e-9;
constexpr int kMaxStates = 100000;
constexpr int kMaxActions = 1000;

// P[s] or P[s][a] as Gymnasium writes it: an object with keys "0" .. "n-1" (json.dump turns the
// int keys into strings), or an array. Returns the n entries in order.
std::vector<const nlohmann::json*> Keyed(const nlohmann::json& j, const std::string& path,
                                         const char* what) {
  std::vector<const nlohmann::json*> out;
  if (j.is_array()) {
    for (const auto& e : j) out.push_back(&e);
  } else if (j.is_object()) {
    out.resize(j.size(), nullptr);
    for (auto it = j.begin(); it != j.end(); ++it) {
      // Only the spelling json.dump gives an int: "1", not "01", "+1" or " 1", which would name
      // an entry twice and leave another out.
      const std::string& key = it.key();
      char* end = nullptr;
      const long k = std::strtol(key.c_str(), &end, 10);
      if (key.empty() || *end != '\0' || k < 0 || k >= static_cast<long>(j.size()) ||
          std::to_string(k) != key)
        throw ConfigError(
            Join(path, key),
            fmt::format("expected {} keys \"0\" .. \"{}\", got \"{}\"", what, j.size() - 1, key));
      out[k] = &it.value();
    }
  } else {
    throw ConfigError(path,
                      fmt::format("expected an object or array of {}s, got {}", what, Describe(j)));
  }
  if (out.empty()) throw ConfigError(path, fmt::format("expected at least one {}", what));
  return out;
}

std::string Key(const nlohmann::json& j, const std::string& path, size_t k) {
  return j.is_object() ? Join(path, std::to_string(k)) : Index(path, k);
}

void CheckSum(double sum, const std::string& path, const char* what) {
  if (std::abs(sum - 1.0) > kSumTolerance)
    throw ConfigError(
        path, fmt::format("{} sum to {:.17g}, not 1 (tolerance {:g})", what, sum, kSumTolerance));
}

TabularDef FromGymnasiumP(const nlohmann::json& j, const std::string& path) {
  const auto states = Keyed(j, path, "state");
  if (states.size() > kMaxStates)
    throw ConfigError(path,
                      fmt::format("{} states, past the limit of {}", states.size(), kMaxStates));
  TabularDef def;
  def.states = static_cast<int>(states.size());
  std::vector<std::vector<TabularBranch>> lists;
  for (int s = 0; s < def.states; ++s) {
    const std::string sp = Key(j, path, s);
    const auto actions = Keyed(*states[s], sp, "action");
    if (s == 0) def.actions = static_cast<int>(actions.size());
    if (static_cast<int>(actions.size()) != def.actions)
      throw ConfigError(sp, fmt::format("has {} actions, state 0 has {}: every state needs the "
                                        "same actions",
                                        actions.size(), def.actions));
    if (def.actions < 2 || def.actions > kMaxActions)
      throw ConfigError(sp,
                        fmt::format("expected 2 .. {} actions, got {}", kMaxActions, def.actions));
    for (int a = 0; a < def.actions; ++a) {
      const std::string ap = Key(*states[s], sp, a);
      const nlohmann::json& list = *actions[a];
      if (!list.is_array() || list.empty())
        throw ConfigError(ap,
                          "expected a non-empty list of [probability, next_state, reward, "
                          "terminated], got " +
                              Describe(list));
      std::vector<TabularBranch> branches;
      double sum = 0;
      for (size_t k = 0; k < list.size(); ++k) {
        const std::string bp = Index(ap, k);
        const nlohmann::json& e = list[k];
        if (!e.is_array() || e.size() != 4)
          throw ConfigError(
              bp, "expected [probability, next_state, reward, terminated], got " + Describe(e));
        TabularBranch b;
        b.prob = Number(e[0], Index(bp, 0));
        if (b.prob < 0 || b.prob > 1 + kSumTolerance)
          throw ConfigError(Index(bp, 0), fmt::format("probability {} outside [0, 1]", b.prob));
        b.prob = std::min(b.prob, 1.0);  // within the tolerance: 1
        b.next = static_cast<int>(Integer(e[1], Index(bp, 1), 0, def.states - 1));
        b.reward = Number(e[2], Index(bp, 2));
        b.terminated = Boolean(e[3], Index(bp, 3));
        sum += b.prob;
        branches.push_back(b);
      }
      CheckSum(sum, ap, "the probabilities");
      lists.push_back(std::move(branches));
    }
  }
  SetBranches(def, lists);
  return def;
}

TabularDef FromDense(const nlohmann::json& j, const std::string& path) {
  const std::string tp = Join(path, "transitions"), rp = Join(path, "rewards");
  if (!j.contains("rewards")) throw ConfigError(rp, "required with \"transitions\"");
  const nlohmann::json& tr = j["transitions"];
  if (!tr.is_array() || tr.empty() || !tr[0].is_array() || tr[0].empty())
    throw ConfigError(tp, "expected a [states][actions][states] array of probabilities");
  TabularDef def;
  def.states = static_cast<int>(tr.size());
  def.actions = static_cast<int>(tr[0].size());
  if (def.states > kMaxStates)
    throw ConfigError(tp, fmt::format("{} states, past the limit of {}", def.states, kMaxStates));
  if (def.actions < 2 || def.actions > kMaxActions)
    throw ConfigError(Index(tp, 0),
                      fmt::format("expected 2 .. {} actions, got {}", kMaxActions, def.actions));
  std::vector<bool> terminal(def.states, false);
  if (j.contains("terminal")) {
    const std::string kp = Join(path, "terminal");
    const nlohmann::json& t = j["terminal"];
    if (!t.is_array() || static_cast<int>(t.size()) != def.states)
      throw ConfigError(kp, fmt::format("expected {} booleans, one per state (entering a true "
                                        "one ends the episode)",
                                        def.states));
    for (int s = 0; s < def.states; ++s) terminal[s] = Boolean(t[s], Index(kp, s));
  }
  const nlohmann::json& rw = j["rewards"];
  if (!rw.is_array() || static_cast<int>(rw.size()) != def.states)
    throw ConfigError(rp, fmt::format("expected {} rows (states), like transitions", def.states));
  std::vector<std::vector<TabularBranch>> lists;
  for (int s = 0; s < def.states; ++s) {
    const Eigen::MatrixXd p = NumberMatrix(tr[s], Index(tp, s), def.actions, def.states);
    const Eigen::MatrixXd r = NumberMatrix(rw[s], Index(rp, s), def.actions, def.states);
    for (int a = 0; a < def.actions; ++a) {
      std::vector<TabularBranch> branches;
      for (int n = 0; n < def.states; ++n) {
        if (p(a, n) < 0 || p(a, n) > 1 + kSumTolerance)
          throw ConfigError(Index(Index(Index(tp, s), a), n),
                            fmt::format("probability {} outside [0, 1]", p(a, n)));
        if (p(a, n) > 0) branches.push_back({std::min(p(a, n), 1.0), n, r(a, n), terminal[n]});
      }
      const std::string ap = Index(Index(tp, s), a);
      if (branches.empty()) throw ConfigError(ap, "no next state has a positive probability");
      CheckSum(p.row(a).sum(), ap, "the probabilities");
      lists.push_back(std::move(branches));
    }
  }
  SetBranches(def, lists);
  return def;
}

// A grid's table; the generator's std::invalid_argument becomes a ConfigError at `path`.
template <class F>
TabularDef Generated(const std::string& path, F&& make) {
  try {
    return make();
  } catch (const std::invalid_argument& e) {
    throw ConfigError(path, e.what());
  }
}

FrozenLakeSpec ParseFrozenLake(const nlohmann::json& j, const std::string& path) {
  FrozenLakeSpec spec;
  const std::string mp = Join(path, "map");
  if (j["map"].is_string()) {
    const std::string name = j["map"].get<std::string>();
    if (name != "4x4" && name != "8x8")
      throw ConfigError(
          mp, "expected \"4x4\", \"8x8\" or a list of rows of S, F, H, G; got \"" + name + "\"");
    spec.map = FrozenLakeMap(name);
  } else {
    if (!j["map"].is_array() || j["map"].empty())
      throw ConfigError(mp, "expected a list of rows of S, F, H, G, got " + Describe(j["map"]));
    for (size_t r = 0; r < j["map"].size(); ++r) {
      spec.map.push_back(String(j["map"][r], Index(mp, r)));
      // Before the table is built: cells past the oracle's limit at any horizon are refused here.
      if (static_cast<double>(spec.map.size()) * spec.map[0].size() * 4 >
          TabularOracle::kMaxTableCells)
        throw ConfigError(
            mp, fmt::format("a map of {} rows of {} cells is past the tabular "
                            "oracle's limit of {:g} states * actions * steps",
                            j["map"].size(), spec.map[0].size(), TabularOracle::kMaxTableCells));
    }
  }
  if (j.contains("slippery")) spec.slippery = Boolean(j["slippery"], Join(path, "slippery"));
  if (j.contains("success_rate")) {
    spec.success_rate = Number(j["success_rate"], Join(path, "success_rate"));
    if (spec.success_rate < 0 || spec.success_rate > 1)
      throw ConfigError(Join(path, "success_rate"),
                        fmt::format("expected a probability in [0, 1], got {}", spec.success_rate));
  }
  if (j.contains("reward_schedule")) {
    const std::vector<double> r =
        NumberArray(j["reward_schedule"], Join(path, "reward_schedule"), 3, "goal, hole, frozen");
    spec.goal_reward = r[0], spec.hole_reward = r[1], spec.frozen_reward = r[2];
  }
  return spec;
}

CliffWalkingSpec ParseCliffWalking(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path, {"rows", "cols", "slippery"});
  CliffWalkingSpec spec;
  if (j.contains("rows"))
    spec.rows = static_cast<int>(Integer(j["rows"], Join(path, "rows"), 2, 100));
  if (j.contains("cols"))
    spec.cols = static_cast<int>(Integer(j["cols"], Join(path, "cols"), 2, 100));
  if (j.contains("slippery")) spec.slippery = Boolean(j["slippery"], Join(path, "slippery"));
  return spec;
}

}  // namespace

ParsedTabular ParseTabularDef(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path,
              {"name", "label", "P", "transitions", "rewards", "terminal", "map", "slippery",
               "success_rate", "reward_schedule", "cliff_walking", "preset", "initial", "horizon",
               "discount", "logits", "policy"});
  int sources = 0;
  for (const char* k : {"P", "transitions", "map", "cliff_walking", "preset"})
    sources += j.contains(k) ? 1 : 0;
  if (sources != 1)
    throw ConfigError(path, fmt::format("expected exactly one of \"P\", \"transitions\", \"map\", "
                                        "\"cliff_walking\" or \"preset\", got {}",
                                        sources));
  for (const char* k : {"slippery", "success_rate", "reward_schedule"})
    if (j.contains(k) && !j.contains("map")) throw ConfigError(Join(path, k), "only with \"map\"");
  for (const char* k : {"rewards", "terminal"})
    if (j.contains(k) && !j.contains("transitions"))
      throw ConfigError(Join(path, k), "only with \"transitions\"");

  ParsedTabular out;
  TabularDef& def = out.def;
  if (j.contains("P")) {
    def = FromGymnasiumP(j["P"], Join(path, "P"));
    out.source = {{"P", j["P"]}};
  } else if (j.contains("transitions")) {
    def = FromDense(j, path);
    out.source = {{"transitions", j["transitions"]}, {"rewards", j["rewards"]}};
    if (j.contains("terminal")) out.source["terminal"] = j["terminal"];
  } else if (j.contains("map")) {
    const FrozenLakeSpec spec = ParseFrozenLake(j, path);
    def = Generated(Join(path, "map"), [&] { return FrozenLakeTable(spec); });
    out.source = {{"map", spec.map},
                  {"slippery", spec.slippery},
                  {"success_rate", spec.success_rate},
                  {"reward_schedule", {spec.goal_reward, spec.hole_reward, spec.frozen_reward}}};
  } else if (j.contains("cliff_walking")) {
    const CliffWalkingSpec spec =
        ParseCliffWalking(j["cliff_walking"], Join(path, "cliff_walking"));
    def = Generated(Join(path, "cliff_walking"), [&] { return CliffWalkingTable(spec); });
    out.source = {
        {"cliff_walking", {{"rows", spec.rows}, {"cols", spec.cols}, {"slippery", spec.slippery}}}};
  } else {
    const std::string name = String(j["preset"], Join(path, "preset"));
    std::optional<TabularDef> preset = TabularPreset(name);
    if (!preset) {
      std::string known;
      for (const std::string& n : TabularPresetNames()) known += (known.empty() ? "" : ", ") + n;
      throw ConfigError(Join(path, "preset"),
                        fmt::format("unknown preset \"{}\" (known: {})", name, known));
    }
    def = std::move(*preset);
    out.source = {{"preset", name}};
  }

  if (j.contains("horizon"))
    def.horizon = static_cast<int>(Integer(j["horizon"], Join(path, "horizon"), 1, 1000000));
  if (j.contains("discount")) {
    def.discount = Number(j["discount"], Join(path, "discount"));
    if (!(def.discount > 0 && def.discount <= 1))
      throw ConfigError(Join(path, "discount"),
                        fmt::format("expected a number in (0, 1], got {}", def.discount));
  }
  if (j.contains("initial")) {
    const std::string ip = Join(path, "initial");
    const nlohmann::json& init = j["initial"];
    def.initial = Eigen::VectorXd::Zero(def.states);
    if (init.is_number_integer()) {
      def.initial[Integer(init, ip, 0, def.states - 1)] = 1.0;
    } else {
      const std::vector<double> p = NumberArray(init, ip, def.states, "one probability per state");
      double sum = 0;
      for (int s = 0; s < def.states; ++s) {
        if (p[s] < 0) throw ConfigError(Index(ip, s), fmt::format("negative probability {}", p[s]));
        def.initial[s] = p[s];
        sum += p[s];
      }
      CheckSum(sum, ip, "the initial probabilities");
    }
  } else if (def.initial.size() == 0) {
    def.initial = Eigen::VectorXd::Zero(def.states);
    def.initial[0] = 1.0;  // as Gymnasium's tables do not say, the first state
  }
  if (j.contains("logits") && j.contains("policy"))
    throw ConfigError(Join(path, "logits"),
                      "give either \"logits\" (the tabular softmax) or a network \"policy\", not "
                      "both");
  if (j.contains("logits"))
    def.logits = NumberMatrix(j["logits"], Join(path, "logits"), def.states, def.actions);

  // Named at the horizon if the config gives one, else at the table's source.
  std::string source_key = "preset";
  for (const char* k : {"P", "transitions", "map", "cliff_walking"})
    if (j.contains(k)) source_key = k;
  // Before the oracle allocates its tables.
  const double cells = static_cast<double>(def.states) * def.actions * def.horizon;
  if (cells > TabularOracle::kMaxTableCells)
    throw ConfigError(
        Join(path, j.contains("horizon") ? "horizon" : source_key),
        fmt::format("states * actions * horizon = {} * {} * {} = {:.3g} is past the tabular "
                    "oracle's limit of {:g} (its tables take 32 bytes per state, action and "
                    "step): at this size a horizon up to {} fits",
                    def.states, def.actions, def.horizon, cells, TabularOracle::kMaxTableCells,
                    static_cast<int>(TabularOracle::kMaxTableCells /
                                     (static_cast<double>(def.states) * def.actions))));
  out.source["horizon"] = def.horizon;
  out.source["discount"] = def.discount;
  out.source["initial"] = std::vector<double>(def.initial.data(), def.initial.data() + def.states);
  if (j.contains("policy")) out.mlp = ParseOneHotMlp(j["policy"], Join(path, "policy"), def);
  ValidateTabularDef(def);  // what the checks above leave: none expected
  return out;
}

MlpPolicyConfig ParseOneHotMlp(const nlohmann::json& policy, const std::string& path,
                               TabularDef& def) {
  MlpPolicyConfig mlp =
      ParseMlpPolicy(policy, path,
                     {.inputs = def.states,
                      .actions = def.actions,
                      .action_dims = 0,
                      .inputs_are = fmt::format("the one-hot state ({})", def.states)});
  const double jacobian = static_cast<double>(mlp.shape.NumParams()) * def.states * def.actions;
  if (jacobian > kMaxOneHotJacobian)
    throw ConfigError(path, fmt::format("{} parameters x {} states x {} actions = {:.3g}: the "
                                        "policy's table of scores would pass pgvar's limit of "
                                        "{:g} doubles",
                                        mlp.shape.NumParams(), def.states, def.actions, jacobian,
                                        kMaxOneHotJacobian));
  def.logits = OneHotTables(*mlp.Net()).logits;
  return mlp;
}

}  // namespace pgvar
