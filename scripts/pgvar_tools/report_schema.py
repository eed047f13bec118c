"""Checks a pgvar report against src/report/report_schema.json, the description the C++ writer and
readers use too, with Debian's python3-jsonschema (scripts/setup.sh installs it). The C++ reader
implements the subset the schema uses (type, required, properties, items, enum) and then checks
what a schema cannot (src/report/report_checks.h); the scripts read reports pgvar wrote.

    from pgvar_tools.report_schema import load_report   # or: from report_schema import load_report
    report = load_report(path)   # prints one message and exits 2 on any problem
"""
import json
import os
import sys

import jsonschema

from . import ROOT

SCHEMA_PATH = os.path.join(ROOT, "src", "report", "report_schema.json")


class SchemaError(Exception):
    pass


def _path(parts):
    """The JSON path as the C++ reader writes it: cells[3].variance.total."""
    out = ""
    for p in parts:
        out += "[%d]" % p if isinstance(p, int) else ("." if out else "") + p
    return out or "(the report)"


def _describe(v):
    if v is None:
        return "null"
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "an object"
    return "a number"


def _expected(t):
    def one(x):
        return "an " + x if x in ("integer", "array", "object") else x if x == "null" else "a " + x
    names = [one(x) for x in ([t] if isinstance(t, str) else t)]
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0]


def _message(error):
    """jsonschema's finding in the words the C++ reader uses for the same one."""
    if error.validator == "type":
        return "expected %s, got %s" % (_expected(error.validator_value), _describe(error.instance))
    if error.validator == "enum":
        return "expected one of %s, got %s" % (json.dumps(error.validator_value), json.dumps(error.instance))
    return error.message


def _no_constant(name):
    # JSON has no NaN or infinity; Python's parser would let them through.
    raise ValueError("%s is not JSON (expected a finite number)" % name)


def validate(report):
    """Raises SchemaError naming the JSON path of the first violation."""
    with open(SCHEMA_PATH) as f:
        schema = json.load(f)
    if isinstance(report, dict) and report.get("schema") == "pgvar-report/1":
        raise SchemaError("schema: pgvar-report/1 predates the calibrated bias verdicts; re-run "
                          "`pgvar sweep` to get a pgvar-report/2 report")
    if isinstance(report, dict) and isinstance(report.get("schema"), str) and report["schema"] != schema["title"]:
        raise SchemaError('schema: "%s" is not a schema this script reads (it reads "%s")'
                          % (report["schema"], schema["title"]))
    error = jsonschema.exceptions.best_match(jsonschema.Draft7Validator(schema).iter_errors(report))
    if error is None:
        return
    if error.validator == "required":  # the C++ reader names the missing key's own path
        missing = [k for k in error.validator_value if k not in error.instance]
        raise SchemaError("%s: missing" % _path(list(error.absolute_path) + missing[:1]))
    raise SchemaError("%s: %s" % (_path(error.absolute_path), _message(error)))


def load_report(path, prog=None):
    """The report at `path`, checked; on any problem one message on stderr and exit status 2."""
    prog = prog or os.path.basename(sys.argv[0])
    try:
        with open(path) as f:
            report = json.load(f, parse_constant=_no_constant)
        validate(report)
    except (OSError, ValueError, SchemaError) as e:
        print("%s: error: %s: %s" % (prog, path, e), file=sys.stderr)
        sys.exit(2)
    return report
