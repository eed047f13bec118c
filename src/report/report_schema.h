// A report checked against its schema (src/report/report_schema.json), the one description shared
// by the writer (`pgvar sweep` checks what it is about to write), the readers (`pgvar table`,
// `pgvar diff`) and the scripts (scripts/report_schema.py implements the same subset).
#pragma once

#include <nlohmann/json.hpp>
#include <string>

namespace pgvar {

// The parsed schema.
const nlohmann::json& ReportSchema();

// Throws ConfigError naming the JSON path of the first violation and what was expected there,
// e.g. "cells[3].variance.total: expected a number, got a string". The subset of JSON Schema
// understood: "type" (a name or a list of names: object, array, string, number, integer,
// boolean, null), "required", "properties", "items" and "enum". Keys the schema does not name are
// allowed. `where` prefixes the path (a file name), or nothing if empty.
void ValidateAgainst(const nlohmann::json& value, const nlohmann::json& schema,
                     const std::string& where);
void ValidateReport(const nlohmann::json& report, const std::string& where = "");

}  // namespace pgvar
