// The exit statuses of the pgvar binary (README.md, "Exit status"): 2 is for bad input only, so
// that a script can tell a config to fix from a bug to report.
#pragma once

#include <functional>

namespace pgvar {

inline constexpr int kExitInternalError = 1;  // a bug or an environment failure, not the input
inline constexpr int kExitBadInput = 2;       // a bad config, flag or input file

// Runs `body` and returns its status. An exception ends it with one line on stderr: a
// ConfigError (bad input) returns kExitBadInput; any other exception is an internal error and
// returns kExitInternalError, with a message that says so.
int RunReportingErrors(const std::function<int()>& body);

}  // namespace pgvar
