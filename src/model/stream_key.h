#pragma once
// Stream keys of an env, from a canonical encoding of its parameters.
//
// Every random number of a sweep descends from a hash of what the env is. Hashing the parameters as
// a JSON library prints them would tie every number of every study to that library's way of
// formatting a double; this encoding is ours, written down here, and pinned by stream_key_test.
//
//   null, true, false   n  t  f
//   number              d + the 16 lowercase hex digits of its IEEE-754 binary64 bits, -0 as +0;
//                       an integer is encoded as the double it equals when it is exactly
//                       representable (|i| <= 2^53), so 20 and 20.0 are one key;
//                       other integers: i + their decimal digits
//   string              s + byte length + ':' + the bytes
//   array               a + element count + '[' + elements + ']'
//   object              o + member count + '{' + (key as a string, value)... + '}', keys in
//                       increasing byte order
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>

namespace pgvar {

// The canonical encoding above. Throws std::invalid_argument on a value JSON cannot hold (binary,
// discarded).
std::string CanonicalEncoding(const nlohmann::json& value);

// The key of the streams an env's `purpose` draws: Hash64 of "purpose|name|encoding(params)".
uint64_t EnvStreamHash(std::string_view purpose, std::string_view env_name,
                       const nlohmann::json& params);

}  // namespace pgvar
