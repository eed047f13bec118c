// libFuzzer target: the sweep config parser. Any bytes give a config or a ConfigError (the clean
// exit-2 path of `pgvar sweep`); anything else escaping, a crash, a hang or a leak is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "config/config.h"
#include "config/json_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    pgvar::SweepConfig config = pgvar::ParseConfig(pgvar::ParseJsonText(text, "fuzz.json"));
    pgvar::CheckSomeCellRuns(config);
  } catch (const pgvar::ConfigError&) {
  }
  return 0;
}
