#include "model/stream_key.h"

#include <fmt/format.h>

#include <bit>
#include <stdexcept>

#include "core/rng.h"

namespace pgvar {
namespace {

void AppendNumber(double x, std::string& out) {
  if (x == 0.0) x = 0.0;  // -0 and +0 are one parameter value
  fmt::format_to(std::back_inserter(out), "d{:016x}", std::bit_cast<uint64_t>(x));
}

constexpr uint64_t kExactIntegerLimit = uint64_t{1} << 53;  // every integer up to it is a double

void AppendInteger(int64_t i, std::string& out) {
  const uint64_t magnitude =
      i < 0 ? uint64_t{0} - static_cast<uint64_t>(i) : static_cast<uint64_t>(i);
  if (magnitude <= kExactIntegerLimit) {
    AppendNumber(static_cast<double>(i), out);
  } else {
    fmt::format_to(std::back_inserter(out), "i{}", i);
  }
}

void AppendInteger(uint64_t i, std::string& out) {
  if (i <= kExactIntegerLimit) {
    AppendNumber(static_cast<double>(i), out);
  } else {
    fmt::format_to(std::back_inserter(out), "i{}", i);
  }
}

void AppendString(std::string_view s, std::string& out) {
  fmt::format_to(std::back_inserter(out), "s{}:", s.size());
  out += s;
}

void Append(const nlohmann::json& value, std::string& out) {
  using Type = nlohmann::json::value_t;
  switch (value.type()) {
    case Type::null:
      out += 'n';
      return;
    case Type::boolean:
      out += value.get<bool>() ? 't' : 'f';
      return;
    case Type::number_float:
      AppendNumber(value.get<double>(), out);
      return;
    case Type::number_integer:
      AppendInteger(value.get<int64_t>(), out);
      return;
    case Type::number_unsigned:
      AppendInteger(value.get<uint64_t>(), out);
      return;
    case Type::string:
      AppendString(value.get_ref<const std::string&>(), out);
      return;
    case Type::array:
      fmt::format_to(std::back_inserter(out), "a{}[", value.size());
      for (const auto& element : value) Append(element, out);
      out += ']';
      return;
    case Type::object:
      // nlohmann::json keeps members in a std::map, so iteration is in increasing byte order.
      fmt::format_to(std::back_inserter(out), "o{}{{", value.size());
      for (const auto& [key, member] : value.items()) {
        AppendString(key, out);
        Append(member, out);
      }
      out += '}';
      return;
    case Type::binary:
    case Type::discarded:
      break;
  }
  throw std::invalid_argument(
      "CanonicalEncoding: a binary or discarded JSON value has no encoding");
}

}  // namespace

std::string CanonicalEncoding(const nlohmann::json& value) {
  std::string out;
  Append(value, out);
  return out;
}

uint64_t EnvStreamHash(std::string_view purpose, std::string_view env_name,
                       const nlohmann::json& params) {
  return Hash64(fmt::format("{}|{}|{}", purpose, env_name, CanonicalEncoding(params)));
}

}  // namespace pgvar
