"""Turn pgvar_bench JSON (--benchmark_format=json, with or without repetitions) into the
Markdown table of the README's "Performance" section: each target of the env issues next to the
reference point measured in the same run.

    scripts/bench-table results/bench/pgvar_bench.json [--layers] [--numpy FILE] [--readme results/bench/README.md]

Every figure is the median over the repetitions in the file (of the per-repetition values; the
file's own aggregates are not used). --layers adds a second table: the cost of each layer per
env step, to see where time goes, next to the floor of its random numbers. --numpy FILE takes the
end-to-end ratios of `pgvar sweep` over the numpy scripts from scripts/numpy_reference.py --json
FILE (measured in the same session), instead of the figures the issues quoted. --readme FILE writes the output between the lines
<!-- bench-table:begin --> and <!-- bench-table:end --> of FILE instead of printing it.
The rows are the envs' (envs/<env>/bench.json: table, layers, and the sweep cases' targets).
"""
import argparse
import contextlib
import io
import json
import statistics
import sys

from . import manifests as manifests_mod
from .manifests import PLACEHOLDER, parse_pass, parse_placeholder, parse_quantity

SWEEP_SCALING_MIN = 1.85  # `pgvar sweep`, 2 threads over 1, wall clock


def load(path):
    with open(path) as f:
        j = json.load(f)
    runs = {}
    for b in j["benchmarks"]:
        if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
            continue
        runs.setdefault(b["name"], []).append(b)
    return j["context"], runs


class Figures:
    def __init__(self, runs):
        self.runs = runs
        self.missing = []

    def median(self, name, field):
        rs = self.runs.get(name)
        if not rs or field not in rs[0]:
            self.missing.append(name)
            return None
        return statistics.median(r[field] for r in rs)

    def reps(self, name):
        return len(self.runs.get(name, []))

    def seconds_per_step(self, name):
        # seconds_per_step where the benchmark reports it; else 1 / items_per_second.
        v = self.median(name, "seconds_per_step") if name in self.runs and "seconds_per_step" in self.runs[name][0] else None
        if v is None:
            ips = self.median(name, "items_per_second")
            v = 1.0 / ips if ips else None
        return v

    def quantity(self, q):
        """A manifest's quantity: a number, or (figure, benchmark name)."""
        if isinstance(q, float):
            return q
        figure, name = q
        return self.seconds_per_step(name) if figure == "seconds_per_step" else self.median(name, figure)


def rate(v):
    if v is None:
        return "n/a"
    for scale, unit in ((1e9, "G"), (1e6, "M"), (1e3, "k")):
        if v >= scale:
            return f"{v / scale:.3g} {unit}/s"
    return f"{v:.3g} /s"


def ns(v):
    return "n/a" if v is None else f"{v * 1e9:.0f} ns"


def ratio(a, b):
    return None if a is None or b is None or b == 0 else a / b


def x(v):
    return "n/a" if v is None else f"{v:.2f}x"


def verdict(ok):
    return "n/a" if ok is None else ("met" if ok else "**missed**")


FORMATTERS = {"ns": ns, "rate": rate, "x": x}


def manifest_row(f, spec):
    """One row of an env's table: (what, measured, reference, ratio, target, verdict)."""
    known = {"value": f.quantity(parse_quantity(spec["value"])), "against": f.quantity(parse_quantity(spec["against"]))}
    known["ratio"] = ratio(known["value"], known["against"])

    def fill(template):
        def one(m):
            fmt, what = parse_placeholder(m.group(1))
            v = known[what] if isinstance(what, str) else what if isinstance(what, float) else f.quantity(what)
            return FORMATTERS[fmt](v)
        return PLACEHOLDER.sub(one, template)
    what, op, bound = parse_pass(spec["pass"])
    v = known[what]
    ok = None if v is None else (v <= bound if op == "<=" else v >= bound)
    return (spec["label"], fill(spec["measured"]), fill(spec["reference"]), fill(spec["ratio"]), spec["target"],
            verdict(ok))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json")
    ap.add_argument("--layers", action="store_true", help="also the per-layer table")
    ap.add_argument("--readme", help="replace the bench-table block of this Markdown file")
    ap.add_argument("--numpy", help="scripts/numpy_reference.py --json output of the same session")
    ap.add_argument("--sweep", help="scripts/sweep-vs-bench --json output of the same session")
    args = ap.parse_args()
    try:
        manifests = manifests_mod.load()
    except manifests_mod.ManifestError as e:
        sys.exit(f"bench-table: error: {e}")
    if args.readme:
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            render(args, manifests)
        begin, end = "<!-- bench-table:begin -->", "<!-- bench-table:end -->"
        text = open(args.readme).read()
        if begin not in text or end not in text:
            sys.exit(f"bench-table: {args.readme} has no {begin} ... {end} block")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        open(args.readme, "w").write(head + begin + "\n" + buf.getvalue() + end + tail)
        return
    render(args, manifests)


def render(args, manifests):
    context, runs = load(args.json)
    f = Figures(runs)
    rows = []
    cases = manifests_mod.sweep_cases(manifests)

    def row(what, measured, reference, r, target, ok):
        rows.append((what, measured, reference, r, target, verdict(ok)))

    # The targets, end to end: `pgvar sweep`'s wall clock on one large cell
    # (scripts/sweep-vs-bench), its agreement with the benchmark of the same work, and its
    # thread scaling.
    sweep = {(r["env"], r["threads"]): r for r in json.load(open(args.sweep))["rows"]} if args.sweep else {}
    for env in dict.fromkeys(e for e, _ in sweep):
        one, two = sweep.get((env, 1)), sweep.get((env, 2))
        target = cases.get(env, {}).get("target")
        if two and "wall" in two and target:
            goal = target["per_second"]
            row(f"`pgvar sweep` {env}, one large cell, 2 threads, wall clock (scripts/sweep-vs-bench)",
                f"{rate(two['wall'])} {target['unit']}", f"its benchmark: {rate(two['bench'])}",
                x(two["wall_ratio"]) + " the benchmark", f">= {goal / 1e6:.0f} M/s", two["wall"] >= goal)
        if one and two and "wall" in one and "wall" in two:
            r = two["wall"] / one["wall"]
            row(f"`pgvar sweep` {env}, 2 threads over 1, wall clock", f"{rate(two['wall'])} on 2 threads",
                f"{rate(one['wall'])} on 1 thread; sweep/bench {one['wall_ratio']:.2f} and {two['wall_ratio']:.2f}",
                x(r), f">= {SWEEP_SCALING_MIN:g}x", r >= SWEEP_SCALING_MIN)

    numpy = json.load(open(args.numpy)) if args.numpy else None
    if numpy:
        for env, n in numpy.items():
            goal = cases.get(env, {}).get("numpy_min_ratio")
            row(f"`pgvar sweep` end to end over the vectorised numpy script, {env}, 2 threads "
                "(scripts/numpy_reference.py)", rate(n["pgvar_per_second"]),
                f"numpy: {rate(n['numpy_per_second'])}", x(n["ratio"]),
                f">= {goal:g}x" if goal else "n/a", None if goal is None else n["ratio"] >= goal)

    # Each env's rows (envs/<env>/bench.json): its core against the floor of the random numbers
    # it draws or its physics, its benchmarks' targets and thread scaling. With --sweep the
    # end-to-end rows above replace the benchmarks' own target and scaling rows (bench_only).
    for spec in manifests_mod.table_rows(manifests):
        if spec.get("bench_only") and sweep:
            continue
        rows.append(manifest_row(f, spec))

    reps = max((f.reps(n) for n in runs), default=0)
    load_avg = context.get("load_avg")
    load_s = ", ".join(f"{v:.2f}" for v in load_avg) if load_avg else "n/a"
    print(f"Medians of {reps} repetitions; {context.get('num_cpus', '?')} CPUs at {context.get('mhz_per_cpu', '?')} MHz; "
          f"load average at the start {load_s}; {context.get('date', '')}.")
    print()
    print("| figure | measured | reference point (same run unless said) | ratio | target | |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print("| " + " | ".join(r) + " |")

    if args.layers:
        print()
        print("Cost per env step of each layer (1 thread; group: N = 64, loo, full return):")
        print()
        print("| env | floor: random numbers (physics) | env step | policy sample + score | rollout (BatchRollout::Run, N = 64) | cell group (RunGroup) |")
        print("|---|---|---|---|---|---|")
        for spec in manifests_mod.layer_rows(manifests):
            cells = []
            for k, key in enumerate(("floor", "env_step", "policy", "rollout", "group")):
                n = spec[key]
                v = ns(f.seconds_per_step(n)) if n in runs else "n/a"
                cells.append(f"{v} {spec['floor_note']}" if k == 0 and n and spec.get("floor_note") else v)
            print(f"| {spec['label']} | " + " | ".join(cells) + " |")

    missing = sorted(set(f.missing))
    if missing:
        print(f"\n(not in {args.json}: {', '.join(missing)})", file=sys.stderr)
