#include "cli/exit_status.h"

#include <fmt/format.h>

#include <cstdio>
#include <exception>

#include "config/json_check.h"

namespace pgvar {

int RunReportingErrors(const std::function<int()>& body) {
  try {
    return body();
  } catch (const ConfigError& e) {
    fmt::print(stderr, "pgvar: error: {}\n", e.what());
    return kExitBadInput;
  } catch (const std::exception& e) {
    fmt::print(stderr, "pgvar: internal error: {}\n", e.what());
    return kExitInternalError;
  } catch (...) {
    fmt::print(stderr, "pgvar: internal error: an exception that is not a std::exception\n");
    return kExitInternalError;
  }
}

}  // namespace pgvar
