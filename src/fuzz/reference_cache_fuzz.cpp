// libFuzzer target: the reference-cache reader. A cache file is only ever trusted or ignored:
// any bytes give a reference or nullopt, never an exception, a crash, a hang or a leak. The key
// is taken from the input itself so that inputs get past the key check to the reference.
#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <string>

#include "model/reference.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  const nlohmann::json key = j.is_object() && j.contains("key") ? j["key"] : nlohmann::json();
  (void)pgvar::ParseCachedReference(text, key);
  return 0;
}
