// Parsing "policy": {"type": "mlp", ...}. The keys:
//   hidden      widths of the hidden layers, input side first ([64, 64] by default; [] is a
//               linear softmax or Gaussian on the network's inputs);
//   activation  "tanh" (default) or "relu";
//   head        "softmax" (discrete actions, the default where the env has them) or "gaussian"
//               (continuous: mean = the network's output, state-independent log_std);
//   init        {"scheme": "orthogonal" (default) | "glorot", "seed": 1, "output_gain": 0.01,
//               "hidden_gain": sqrt(2) for orthogonal, 1 for glorot}, biases zero: the
//               initialisation of most policy-gradient codebases (orthogonal with gain sqrt 2,
//               the policy's last layer 0.01), drawn from counter-based streams keyed by the seed;
//   layers      explicit weights instead of init: [{"W": [[...]], "b": [...]}, ...], each W out x
//               in as PyTorch's nn.Linear.weight, or the name of a JSON file holding
//               {"layers": [...], "log_std": ...} (a policy trained elsewhere);
//   log_std     the Gaussian head's, a number or one per action dimension (0 by default).
#include "policy/mlp_config.h"

#include <fmt/format.h>

#include <cmath>
#include <cstring>
#include <fstream>
#include <sstream>

#include "config/json_check.h"
#include "core/rng.h"

namespace pgvar {
namespace {

using RowMajor = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

std::string Widths(const std::vector<int>& v) {
  std::string s = "[";
  for (size_t k = 0; k < v.size(); ++k) s += (k ? ", " : "") + std::to_string(v[k]);
  return s + "]";
}

// The parameter count of `shape` in 64 bits: a config can ask for widths whose product passes
// what an int holds (a chain of 10^6 states into 4096 units).
int64_t CountParams(const MlpShape& shape) {
  int64_t n = 0;
  for (int l = 0; l < shape.Layers(); ++l)
    n += (static_cast<int64_t>(shape.In(l)) + 1) * static_cast<int64_t>(shape.Out(l));
  return n;
}

struct InitSpec {
  std::string scheme = "orthogonal";
  uint64_t seed = 1;
  double output_gain = 0.01;
  double hidden_gain = std::sqrt(2.0);
};

// W (rows x cols) with orthonormal rows or columns (whichever there are fewer of) times gain: the
// Q of the QR of a Gaussian matrix whose R has a positive diagonal, so that Q is uniform (Haar),
// as torch.nn.init.orthogonal_ makes it. The Gaussian matrix is max x min, filled row by row. Q by
// modified Gram-Schmidt, each column orthogonalised twice, in plain loops of a fixed order: the
// same bits for any SIMD width and compiler (Eigen's QR kernels are not; the weights enter a
// tabular env's logits, its parameters and its stream keys).
RowMajor Orthogonal(int rows, int cols, double gain, Stream& rng) {
  const int tall = std::max(rows, cols), thin = std::min(rows, cols);
  std::vector<std::vector<double>> q(thin, std::vector<double>(tall));  // the columns
  for (int i = 0; i < tall; ++i)
    for (int j = 0; j < thin; ++j) q[j][i] = rng.Normal();
  for (int j = 0; j < thin; ++j) {
    std::vector<double>& v = q[j];
    for (int pass = 0; pass < 2; ++pass)
      for (int k = 0; k < j; ++k) {
        double r = 0;
        for (int i = 0; i < tall; ++i) r += q[k][i] * v[i];
        for (int i = 0; i < tall; ++i) v[i] -= r * q[k][i];
      }
    double norm2 = 0;
    for (int i = 0; i < tall; ++i) norm2 += v[i] * v[i];
    const double inv = 1.0 / std::sqrt(norm2);
    for (int i = 0; i < tall; ++i) v[i] *= inv;
  }
  RowMajor w(rows, cols);
  for (int i = 0; i < tall; ++i)
    for (int j = 0; j < thin; ++j) {
      const double x = gain * q[j][i];
      if (rows >= cols)
        w(i, j) = x;
      else
        w(j, i) = x;
    }
  return w;
}

// U(-g sqrt(6 / (in + out)), +...), row by row: torch.nn.init.xavier_uniform_.
RowMajor Glorot(int rows, int cols, double gain, Stream& rng) {
  const double bound = gain * std::sqrt(6.0 / (rows + cols));
  RowMajor w(rows, cols);
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) w(i, j) = bound * (2.0 * rng.Uniform() - 1.0);
  return w;
}

Eigen::VectorXd Initialise(const MlpShape& shape, const InitSpec& init) {
  Eigen::VectorXd theta = Eigen::VectorXd::Zero(shape.NumParams());
  for (int l = 0; l < shape.Layers(); ++l) {
    // Layer l's weights on stream (seed, "mlp_init"), replicate l: adding a layer leaves the
    // others' weights as they were.
    Stream rng(StreamKey{init.seed, Hash64("mlp_init")}, Purpose::kPolicyInit,
               static_cast<uint64_t>(l), 0);
    const double gain = l + 1 == shape.Layers() ? init.output_gain : init.hidden_gain;
    const RowMajor w = init.scheme == "orthogonal"
                           ? Orthogonal(shape.Out(l), shape.In(l), gain, rng)
                           : Glorot(shape.Out(l), shape.In(l), gain, rng);
    theta.segment(shape.WeightOffset(l), w.size()) =
        Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
  }
  return theta;
}

InitSpec ParseInit(const nlohmann::json& j, const std::string& path) {
  CheckObject(j, path, {"scheme", "seed", "output_gain", "hidden_gain"});
  InitSpec init;
  if (j.contains("scheme")) {
    init.scheme = String(j["scheme"], Join(path, "scheme"));
    if (init.scheme != "orthogonal" && init.scheme != "glorot")
      throw ConfigError(Join(path, "scheme"),
                        "unknown init scheme \"" + init.scheme + "\" (known: orthogonal, glorot)");
  }
  if (init.scheme == "glorot") init.hidden_gain = 1.0;
  if (j.contains("seed"))
    init.seed = static_cast<uint64_t>(Integer(j["seed"], Join(path, "seed"), 0, int64_t{1} << 53));
  for (const char* key : {"output_gain", "hidden_gain"})
    if (j.contains(key)) {
      const double g = Number(j[key], Join(path, key));
      if (!(g >= 0 && g <= 100))
        throw ConfigError(Join(path, key), fmt::format("expected a gain in [0, 100], got {}", g));
      (std::string(key) == "output_gain" ? init.output_gain : init.hidden_gain) = g;
    }
  return init;
}

// The "layers" value: inline, or a file holding {"layers": [...], "log_std": ...}.
struct LayersSource {
  nlohmann::json layers;
  nlohmann::json log_std;  // null unless the file gives one
  std::string path;        // the JSON path of the layers, for messages
  std::string file;        // empty for inline layers
};

LayersSource ReadLayers(const nlohmann::json& j, const std::string& path) {
  if (!j.is_string()) return {j, nullptr, path, ""};
  const std::string file = j.get<std::string>();
  std::ifstream in(file);
  if (!in) throw ConfigError(path, "cannot read the weights file \"" + file + "\"");
  std::stringstream text;
  text << in.rdbuf();
  nlohmann::json doc = nlohmann::json::parse(text.str(), nullptr, false);
  if (doc.is_discarded())
    throw ConfigError(path, "the weights file \"" + file + "\" is not valid JSON");
  const std::string where = path + " (file " + file + ")";
  if (!doc.is_object() || !doc.contains("layers"))
    throw ConfigError(where,
                      "expected an object with \"layers\" (and \"log_std\" for a gaussian "
                      "head), got " +
                          Describe(doc));
  CheckObject(doc, where, {"layers", "log_std", "note"});
  return {doc["layers"], doc.value("log_std", nlohmann::json()), Join(where, "layers"), file};
}

// Reads explicit layers into theta, checking that they chain from `inputs` to `outputs`.
Eigen::VectorXd ParseLayers(const LayersSource& src, const MlpEnvShape& env, int outputs,
                            MlpShape& shape, bool hidden_given) {
  const int inputs = env.inputs;
  const std::string first_in =
      env.inputs_are.empty() ? "the env's inputs" : "the env's inputs, " + env.inputs_are;
  const nlohmann::json& layers = src.layers;
  if (!layers.is_array() || layers.empty())
    throw ConfigError(
        src.path,
        "expected a non-empty array of {\"W\": [[...]], \"b\": [...]}, got " + Describe(layers));
  const int n = static_cast<int>(layers.size());
  if (hidden_given && n != shape.Layers())
    throw ConfigError(src.path,
                      fmt::format("{} layers given, but hidden {} makes {} (one per hidden "
                                  "layer and the output layer)",
                                  n, Widths(shape.hidden), shape.Layers()));
  std::vector<int> widths;
  std::vector<Eigen::MatrixXd> ws;
  std::vector<std::vector<double>> bs;
  int in = inputs;
  for (int l = 0; l < n; ++l) {
    const std::string at = Index(src.path, l);
    CheckObject(layers[l], at, {"W", "b"});
    if (!layers[l].contains("W") || !layers[l].contains("b"))
      throw ConfigError(at, "a layer needs \"W\" (out x in) and \"b\" (out)");
    const nlohmann::json& wj = layers[l]["W"];
    if (!wj.is_array() || wj.empty() || !wj[0].is_array())
      throw ConfigError(Join(at, "W"), "expected a nested array, out x in, got " + Describe(wj));
    const int out = static_cast<int>(wj.size());
    const int cols = static_cast<int>(wj[0].size());
    const int want_out = l + 1 == n ? outputs : (hidden_given ? shape.hidden[l] : out);
    if (out != want_out || cols != in)
      throw ConfigError(
          Join(at, "W"),
          fmt::format(
              "expected {} x {} (out x in: {}, {}), got {} x {}", want_out, in,
              l == 0 ? first_in : fmt::format("layer {} takes layer {}'s {} outputs", l, l - 1, in),
              l + 1 == n ? "the last layer gives the env's outputs" : "its width", out, cols));
    if (static_cast<int64_t>(out) * in > kMaxMlpParams)
      throw ConfigError(Join(at, "W"), fmt::format("{} x {} weights, more than the {} parameters "
                                                   "pgvar takes",
                                                   out, in, kMaxMlpParams));
    ws.push_back(NumberMatrix(wj, Join(at, "W"), out, in));
    bs.push_back(NumberArray(layers[l]["b"], Join(at, "b"), out));
    if (l + 1 < n) widths.push_back(out);
    in = out;
  }
  shape.hidden = widths;
  if (CountParams(shape) > kMaxMlpParams)
    throw ConfigError(src.path, fmt::format("{} parameters, more than the {} pgvar takes",
                                            CountParams(shape), kMaxMlpParams));
  Eigen::VectorXd theta(shape.NumParams());
  for (int l = 0; l < n; ++l) {
    const RowMajor w = ws[l];
    const int off = shape.WeightOffset(l);
    theta.segment(off, w.size()) = Eigen::Map<const Eigen::VectorXd>(w.data(), w.size());
    for (size_t k = 0; k < bs[l].size(); ++k) theta[off + w.size() + k] = bs[l][k];
  }
  return theta;
}

Eigen::VectorXd ParseLogStd(const nlohmann::json& j, const std::string& path, int dims) {
  Eigen::VectorXd v(dims);
  if (j.is_number()) {
    v.setConstant(Number(j, path));
  } else {
    const std::vector<double> a = NumberArray(j, path, dims, "one per action dimension");
    for (int k = 0; k < dims; ++k) v[k] = a[k];
  }
  for (int k = 0; k < dims; ++k)
    if (std::abs(v[k]) > 20)
      throw ConfigError(
          path, fmt::format("expected a log standard deviation in [-20, 20], got {}", v[k]));
  return v;
}

nlohmann::json LogStdJson(const Eigen::VectorXd& v) {
  if (v.size() == 1) return v[0];
  return std::vector<double>(v.data(), v.data() + v.size());
}

}  // namespace

std::string ParamsFingerprint(const Eigen::VectorXd& v) {
  uint64_t h = Hash64("mlp_params");
  for (Eigen::Index k = 0; k < v.size(); ++k) {
    uint64_t bits;
    std::memcpy(&bits, &v[k], sizeof bits);
    for (int b = 0; b < 8; ++b) h = (h ^ ((bits >> (8 * b)) & 0xff)) * 0x100000001b3ULL;
  }
  return fmt::format("{:016x}", h);
}

std::shared_ptr<const Mlp> MlpPolicyConfig::Net() const {
  return std::make_shared<const Mlp>(shape, params.head(shape.NumParams()));
}

std::vector<ParamBlock> MlpPolicyConfig::Blocks() const {
  std::vector<ParamBlock> blocks = MlpBlocks(shape);
  if (LogStdSize() > 0) blocks.push_back({"log_std", shape.NumParams(), LogStdSize()});
  return blocks;
}

std::vector<std::string> MlpPolicyConfig::ParamNames() const {
  std::vector<std::string> names;
  for (int l = 0; l < shape.Layers(); ++l) {
    for (int i = 0; i < shape.Out(l); ++i)
      for (int j = 0; j < shape.In(l); ++j)
        names.push_back(fmt::format("layer{}.W[{},{}]", l, i, j));
    for (int i = 0; i < shape.Out(l); ++i) names.push_back(fmt::format("layer{}.b[{}]", l, i));
  }
  for (int k = 0; k < LogStdSize(); ++k)
    names.push_back(LogStdSize() == 1 ? std::string("log_std") : fmt::format("log_std[{}]", k));
  return names;
}

MlpPolicyConfig MlpPolicyConfig::WithParams(const Eigen::VectorXd& p) const {
  MlpPolicyConfig out = *this;
  out.params = p;
  out.canonical.erase("init");
  out.canonical.erase("layers_file");
  out.canonical["layers_fingerprint"] = ParamsFingerprint(p.head(shape.NumParams()));
  if (LogStdSize() > 0) out.canonical["log_std"] = LogStdJson(out.LogStd());
  return out;
}

MlpPolicyConfig ParseMlpPolicy(const nlohmann::json& j, const std::string& path,
                               const MlpEnvShape& env) {
  if (!j.is_object())
    throw ConfigError(path, "expected {\"type\": \"mlp\", ...}, got " + Describe(j));
  CheckObject(j, path, {"type", "hidden", "activation", "head", "init", "layers", "log_std"});
  if (!j.contains("type") || String(j["type"], Join(path, "type")) != "mlp")
    throw ConfigError(Join(path, "type"),
                      "expected \"mlp\" (a network policy; this env's linear or tabular policy is "
                      "the default when \"policy\" is left out)");
  MlpPolicyConfig c;
  c.shape.inputs = env.inputs;
  if (j.contains("activation")) {
    const std::string a = String(j["activation"], Join(path, "activation"));
    if (a == "relu")
      c.shape.activation = MlpActivation::kRelu;
    else if (a != "tanh")
      throw ConfigError(Join(path, "activation"),
                        "unknown activation \"" + a + "\" (known: tanh, relu)");
  }
  std::string head = env.actions > 0 ? "softmax" : "gaussian";
  if (j.contains("head")) {
    head = String(j["head"], Join(path, "head"));
    if (head != "softmax" && head != "gaussian")
      throw ConfigError(Join(path, "head"),
                        "unknown head \"" + head + "\" (known: softmax, gaussian)");
  }
  if (head == "softmax" && env.actions == 0)
    throw ConfigError(Join(path, "head"),
                      "this env's actions are continuous: the head must be \"gaussian\"");
  if (head == "gaussian" && env.action_dims == 0)
    throw ConfigError(Join(path, "head"),
                      "this env's actions are discrete: the head must be \"softmax\"");
  c.head = head == "softmax" ? MlpHead::kSoftmax : MlpHead::kGaussian;
  c.shape.outputs = c.head == MlpHead::kSoftmax ? env.actions : env.action_dims;
  const bool hidden_given = j.contains("hidden");
  c.shape.hidden = {64, 64};
  if (hidden_given) {
    const std::string at = Join(path, "hidden");
    if (!j["hidden"].is_array())
      throw ConfigError(at, "expected an array of layer widths, got " + Describe(j["hidden"]));
    c.shape.hidden.clear();
    for (size_t k = 0; k < j["hidden"].size(); ++k)
      c.shape.hidden.push_back(static_cast<int>(Integer(j["hidden"][k], Index(at, k), 1, 4096)));
    if (c.shape.hidden.size() > 16)
      throw ConfigError(
          at, fmt::format("{} hidden layers; pgvar takes up to 16", c.shape.hidden.size()));
  }
  if (j.contains("layers") && j.contains("init"))
    throw ConfigError(Join(path, "init"), "give either \"init\" or explicit \"layers\", not both");
  nlohmann::json log_std = j.value("log_std", nlohmann::json());
  std::string log_std_path = Join(path, "log_std");
  nlohmann::json canonical = {
      {"type", "mlp"}, {"activation", ActivationName(c.shape.activation)}, {"head", head}};
  Eigen::VectorXd theta;
  if (j.contains("layers")) {
    const LayersSource src = ReadLayers(j["layers"], Join(path, "layers"));
    theta = ParseLayers(src, env, c.shape.outputs, c.shape, hidden_given);
    if (!src.log_std.is_null()) {
      if (!log_std.is_null())
        throw ConfigError(Join(path, "log_std"), "given both here and in the weights file");
      log_std = src.log_std;
      log_std_path = Join(path + " (file " + src.file + ")", "log_std");
    }
    canonical["layers_fingerprint"] = ParamsFingerprint(theta);
    if (!src.file.empty()) canonical["layers_file"] = src.file;
  } else {
    if (CountParams(c.shape) > kMaxMlpParams)
      throw ConfigError(Join(path, "hidden"),
                        fmt::format("{} parameters, more than the {} pgvar takes",
                                    CountParams(c.shape), kMaxMlpParams));
    const InitSpec init =
        j.contains("init") ? ParseInit(j["init"], Join(path, "init")) : InitSpec{};
    theta = Initialise(c.shape, init);
    canonical["init"] = {{"scheme", init.scheme},
                         {"seed", init.seed},
                         {"output_gain", init.output_gain},
                         {"hidden_gain", init.hidden_gain}};
  }
  canonical["hidden"] = c.shape.hidden;
  if (c.shape.hidden.empty()) canonical.erase("activation");  // nothing it applies to
  if (c.head == MlpHead::kSoftmax && !log_std.is_null())
    throw ConfigError(log_std_path, "only the gaussian head has a log_std");
  if (c.shape.hidden.empty() && j.contains("activation"))
    throw ConfigError(Join(path, "activation"),
                      "a network with no hidden layer has no activation (it is linear in its "
                      "inputs)");
  c.params = theta;
  if (c.head == MlpHead::kGaussian) {
    const Eigen::VectorXd ls = log_std.is_null()
                                   ? Eigen::VectorXd::Zero(c.shape.outputs)
                                   : ParseLogStd(log_std, log_std_path, c.shape.outputs);
    c.params.conservativeResize(theta.size() + ls.size());
    c.params.tail(ls.size()) = ls;
    canonical["log_std"] = LogStdJson(ls);
  }
  c.canonical = canonical;
  return c;
}

}  // namespace pgvar
