"""Checks a pgvar report against src/report_schema.json, the description the C++ writer and
readers use too (src/report_schema.cpp implements the same subset of JSON Schema: type,
required, properties, items, enum). Standard library only.

    from report_schema import load_report
    report = load_report(path)   # prints one message and exits 2 on any problem
"""
import json
import math
import os
import sys

SCHEMA_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "src", "report_schema.json")


class SchemaError(Exception):
    pass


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


def _has_type(v, t):
    if t == "object":
        return isinstance(v, dict)
    if t == "array":
        return isinstance(v, list)
    if t == "string":
        return isinstance(v, str)
    if t == "boolean":
        return isinstance(v, bool)
    if t == "null":
        return v is None
    if t == "integer":
        return isinstance(v, int) and not isinstance(v, bool)
    if t == "number":  # JSON has no NaN or infinity; Python's parser lets them through
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
    return False


def _expected(t):
    def one(x):
        return "an " + x if x in ("integer", "array", "object") else x if x == "null" else "a " + x
    if isinstance(t, str):
        return one(t)
    names = [one(x) for x in t]
    return ", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0]


def _join(path, key):
    return key if not path else path + "." + key


def _check(v, s, path):
    shown = path or "(the report)"
    if "type" in s:
        types = [s["type"]] if isinstance(s["type"], str) else s["type"]
        if not any(_has_type(v, t) for t in types):
            raise SchemaError("%s: expected %s, got %s" % (shown, _expected(s["type"]), _describe(v)))
    if "enum" in s and v not in s["enum"]:
        raise SchemaError("%s: expected one of %s, got %s" % (shown, json.dumps(s["enum"]), json.dumps(v)))
    if isinstance(v, dict):
        for key in s.get("required", []):
            if key not in v:
                raise SchemaError("%s: missing" % _join(path, key))
        for key, sub in s.get("properties", {}).items():
            if key in v:
                _check(v[key], sub, _join(path, key))
    if isinstance(v, list) and "items" in s:
        for i, x in enumerate(v):
            _check(x, s["items"], "%s[%d]" % (path, i))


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
    _check(report, schema, "")


def load_report(path, prog=None):
    """The report at `path`, checked; on any problem one message on stderr and exit status 2."""
    prog = prog or os.path.basename(sys.argv[0])
    try:
        with open(path) as f:
            report = json.load(f)
        validate(report)
    except (OSError, ValueError, SchemaError) as e:
        print("%s: error: %s: %s" % (prog, path, e), file=sys.stderr)
        sys.exit(2)
    return report
