// libFuzzer target: the report reader, and the two commands that read reports. Any bytes give a
// report that `table` and `diff` render, or a ConfigError (their clean exit-2 path); anything
// else escaping, a crash, a hang or a leak is a finding.
#include <cstddef>
#include <cstdint>
#include <string>

#include "config/json_check.h"
#include "report/diff.h"
#include "report/report_io.h"
#include "report/table.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    const nlohmann::json report = pgvar::ParseReportText(text, "fuzz.json");
    for (const char* metric :
         {"total_variance", "relative_variance", "max_z", "detectable_bias", "noise_scale"}) {
      pgvar::TableOptions options;
      options.metric = metric;
      (void)pgvar::RenderTable(report, options);
    }
    (void)pgvar::DiffReports(report, report);
  } catch (const pgvar::ConfigError&) {
  }
  return 0;
}
