"""The env manifests, envs/<env>/bench.json: what each env adds to the bench tooling (the rows of
bench-table, the case sweep-vs-bench runs and the benchmark it is compared with, its members of
the gate's callgrind sets, the history's layers and exclusions). The tooling finds envs by this
glob alone, so that an env's benchmarks are named in its folder and nowhere else.

    manifests = load()                  # every env's, in rank order; ManifestError on any problem
    sweep_cases(manifests)              # {name: case}
    callgrind_filter(manifests, short)  # a --benchmark_filter regex

A problem is one ManifestError naming the file and the key (`envs/<env>/bench.json: table[1].pass:
...`). The shape is bench_manifest.schema.json beside this file, checked with jsonschema.
"""
import glob
import json
import os
import re

import jsonschema

from . import ROOT

SCHEMA_PATH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "bench_manifest.schema.json")
FORMATS = ("ns", "rate", "x")
FIGURES = ("seconds_per_step", "items_per_second", "samples_per_second")
PLACEHOLDER = re.compile(r"\{([^{}]*)\}")


class ManifestError(Exception):
    pass


class Manifest(dict):
    """One env's manifest (the JSON object), with `path` (relative to the root) and `env` (its
    folder's name)."""

    def __init__(self, data, path, env):
        super().__init__(data)
        self.path, self.env = path, env


def _key(parts):
    out = ""
    for p in parts:
        out += "[%d]" % p if isinstance(p, int) else ("." if out else "") + str(p)
    return out or "(the manifest)"


def parse_placeholder(text):
    """{FMT WHAT} -> (fmt, what): what is 'value', 'against', 'ratio', a float, or (figure, name).
    Raises ValueError with the reason."""
    parts = text.split()
    if len(parts) not in (2, 3) or parts[0] not in FORMATS:
        raise ValueError("{%s}: expected {FMT WHAT}, FMT one of %s" % (text, ", ".join(FORMATS)))
    fmt, rest = parts[0], parts[1:]
    if len(rest) == 2:
        if rest[0] not in FIGURES:
            raise ValueError("{%s}: unknown figure %r (one of %s)" % (text, rest[0], ", ".join(FIGURES)))
        return fmt, (rest[0], rest[1])
    if rest[0] in ("value", "against", "ratio"):
        return fmt, rest[0]
    try:
        return fmt, float(rest[0])
    except ValueError:
        raise ValueError("{%s}: expected value, against, ratio, a number or 'FIGURE NAME'" % text) from None


def parse_quantity(q):
    """'FIGURE NAME' -> (figure, name); a number stays a number."""
    if isinstance(q, (int, float)):
        return float(q)
    figure, name = q.split(None, 1)
    return figure, name


def parse_pass(text):
    """'ratio <= 2' -> ('ratio', '<=', 2.0)."""
    what, op, bound = text.split()
    return what, op, float(bound)


def _check_semantics(m):
    """What a schema cannot say; yields (key parts, message)."""
    for i, row in enumerate(m["table"]):
        for field in ("measured", "reference", "ratio"):
            for ph in PLACEHOLDER.findall(row[field]):
                try:
                    parse_placeholder(ph)
                except ValueError as e:
                    yield ["table", i, field], str(e)
    for i, case in enumerate(m["sweep_cases"]):
        if len(case["config"]["envs"]) != 1:
            yield ["sweep_cases", i, "config", "envs"], "expected one env (one cell)"
    for kind in ("full", "short"):
        for i, pattern in enumerate(m["callgrind"][kind]):
            try:
                re.compile(pattern)
            except re.error as e:
                yield ["callgrind", kind, i], "not a regex: %s" % e
    for i, ex in enumerate(m["history"]["exclude"]):
        try:
            re.compile(ex["pattern"])
        except re.error as e:
            yield ["history", "exclude", i, "pattern"], "not a regex: %s" % e


def read(path, root=ROOT):
    """One manifest, checked; ManifestError naming the file and the key."""
    rel = os.path.relpath(path, root)
    try:
        with open(path, encoding="utf-8") as f:
            data = json.load(f)
    except OSError as e:
        raise ManifestError("%s: cannot read: %s" % (rel, e.strerror)) from None
    except json.JSONDecodeError as e:
        raise ManifestError("%s: not JSON: %s" % (rel, e)) from None
    with open(SCHEMA_PATH, encoding="utf-8") as f:
        schema = json.load(f)
    error = jsonschema.exceptions.best_match(jsonschema.Draft7Validator(schema).iter_errors(data))
    if error is not None:
        parts = list(error.absolute_path)
        if error.validator == "required":
            missing = [k for k in error.validator_value if k not in error.instance]
            raise ManifestError("%s: %s: missing" % (rel, _key(parts + missing[:1])))
        if error.validator == "additionalProperties":
            extra = sorted(set(error.instance) - set(error.schema.get("properties", {})))
            raise ManifestError("%s: %s: unknown key" % (rel, _key(parts + extra[:1])))
        raise ManifestError("%s: %s: %s" % (rel, _key(parts), error.message))
    m = Manifest(data, rel, os.path.basename(os.path.dirname(path)))
    for parts, msg in _check_semantics(m):
        raise ManifestError("%s: %s: %s" % (rel, _key(parts), msg))
    return m


def load(root=ROOT):
    """Every envs/*/bench.json under root, in increasing rank (ties by folder name). Sweep case
    names must be unique across envs."""
    ms = [read(p, root) for p in sorted(glob.glob(os.path.join(root, "envs", "*", "bench.json")))]
    ms.sort(key=lambda m: (m["rank"], m.env))
    seen = {}
    for m in ms:
        for i, case in enumerate(m["sweep_cases"]):
            if case["name"] in seen:
                raise ManifestError("%s: sweep_cases[%d].name: %r is already a case of %s"
                                    % (m.path, i, case["name"], seen[case["name"]]))
            seen[case["name"]] = m.path
    return ms


def sweep_cases(manifests):
    """{case name: case}, in rank order."""
    return {c["name"]: c for m in manifests for c in m["sweep_cases"]}


def table_rows(manifests):
    """The bench-table rows of every env: by position, then env rank, then the manifest's order."""
    rows = [(r["position"], k, i, r) for k, m in enumerate(manifests) for i, r in enumerate(m["table"])]
    return [r for *_, r in sorted(rows, key=lambda t: t[:3])]


def layer_rows(manifests):
    return [row for m in manifests for row in m["layers"]]


def callgrind_filter(manifests, short):
    """The gate's callgrind workload as a --benchmark_filter: the envs' members of the set, each a
    regex matched at the start of a name. One thread only (OpenMP's spinning makes counts vary)."""
    patterns = [p for m in manifests for p in m["callgrind"]["short" if short else "full"]]
    return "^(" + "|".join(patterns) + ")" if patterns else "^$"


def history_layers(manifests):
    """{layer: [name prefixes]} that the envs place in a layer of the history's plots."""
    out = {}
    for m in manifests:
        for prefix, layer in m["history"]["layers"].items():
            out.setdefault(layer, []).append(prefix)
    return out


def exclusions(manifests):
    """[(pattern, why)]: what the envs leave out of the history and the gate's subset."""
    return [(e["pattern"], e["why"]) for m in manifests for e in m["history"]["exclude"]]
