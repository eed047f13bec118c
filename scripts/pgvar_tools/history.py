"""pgvar_bench across commits: a recorded history, change points, trend plots and bisection.

  scripts/bench-history run REV-RANGE [--force] [--callgrind] [--history FILE] [--rounds N]
  scripts/bench-history detect [--history FILE] [--threshold 0.05] [--ir-threshold 0.02]
  scripts/bench-history plot [--history FILE] [--out DIR]
  scripts/bench-history find GOOD BAD BENCHMARK [--threshold PCT]

run     Builds each commit of REV-RANGE (`A..B`: the first-parent commits after A up to B;
        `..B`: all of B's, from the first commit; a single rev: that commit) in a worktree of its own (build-history/bin/wt, one fixed path, so
        that ccache hits across commits; scripts/pgvar_tools/worktree.py, the gate's builder),
        Release, only the pgvar_bench target, no tests, through ccache; the binary is kept in
        build-history/bin/<sha12>-native/. It then runs
        the benchmarks scripts/bench_selection.py selects from the commit's own list in ROUNDS rounds, each round one pgvar_bench process (one
        repetition of each benchmark, random interleaving) and one process of the reference
        workload (scripts/bench_history_ref.cpp, compiled once into build-history/ref-<hash>/,
        never from the commit), in alternating order. Each benchmark is stored with its median,
        min and MAD over the rounds and its ratio to the reference: the median over rounds of
        (its time / the reference's time in the same round), and ratio_min, its fastest round
        over the reference's fastest (as LNT aggregates: other jobs' load only ever adds time,
        so the minimum is the steadiest statistic on a shared machine; detect and plot use it
        by default, --metric ratio for the median). Times are CPU times (every
        benchmark of the subset runs on one thread; on a machine shared with other jobs the
        wall time of a niced process mostly measures their load), the wall time's median too. With --callgrind, the single-thread
        benchmarks are also run once under callgrind (a build without -march=native, the fixed
        workload --pgvar_fixed), and their instruction counts stored. One JSON object a line is
        appended to the history, by one write(2) of the whole line on an O_APPEND descriptor: a
        crash leaves no half line. A commit already recorded for this machine is skipped unless
        --force; one that does not build, or has no pgvar_bench, is recorded as such.
        Everything runs under nice -n 19.
detect  Per machine and benchmark, a piecewise-constant fit of log(ratio_min) (and of log(count)
        for instruction counts) over the commits in history order: an L1 cost (the sum of
        absolute deviations from each segment's median), the number of segments chosen by the
        BIC-like rule of asv's step detection (minimise ln(cost) + beta * steps with
        beta = 4 ln(n) / n), the best fit of each size found exactly by dynamic programming.
        Each step is listed with the first commit after it, its size and a confidence: z, the
        change of level in units of its standard error (pooled robust noise of the fit), and
        the Mann-Whitney p-value of the two segments' points. Exit 1 when, for some benchmark,
        the newest commit's segment is slower than the best earlier segment by more than the
        threshold (5% on ratios, 2% on instruction counts) with z >= 3; marked provisional
        when it rests on one run of the newest commit alone (run measures such a commit again).
plot    One PNG per layer (env step, policy, rollout and score, cell group, sweep path,
        reference points) in OUT (results/bench/history): each benchmark's ratio, relative to
        its own median over the history, against the commit, the detected steps marked.
find    Bisects GOOD..BAD (first parent) for the commit that made BENCHMARK slower: `git bisect
        run` (scripts/pgvar_tools/bisect.py), each step building the commit and comparing it
        with GOOD by the gate's own functions (scripts/pgvar_tools/gate.py: Mann-Whitney U,
        p < 0.01, slower by more than --threshold, confirmed by a second pass); a commit without
        a pgvar_bench or the benchmark is skipped (exit 125). About log2(n) + 2 builds and gate
        runs.

Exit: 0 ok, 1 a regression (detect) or a culprit found (find: 0 as well; 1 when BAD is not
slower than GOOD), 2 usage or environment errors.
"""

import argparse
import datetime
import fcntl
import hashlib
import json
import math
import os
import platform
import re
import statistics
import subprocess
import sys

from . import ROOT
from . import callgrind as callgrind_mod
from . import manifests as manifests_mod
from . import selection as bench_selection
from .worktree import Builder, compiler_version, has_fixed_workload, nice
DEFAULT_HISTORY = os.path.join(ROOT, "results", "bench", "history.jsonl")
CACHE = os.environ.get("PGVAR_HISTORY_CACHE", os.path.join(ROOT, "build-history"))
REF_SOURCE = os.path.join(ROOT, "scripts", "bench_history_ref.cpp")
SCHEMA = 1

# What is measured: every benchmark of the commit's pgvar_bench but those selection.py excludes,
# with its reasons (one per env and layer, one thread, N = 64, the whole sweep path, the reference
# loops compiled with each commit): a new env's benchmarks enter on their own.

# Layers, as in results/bench/README.md; the first pattern that matches wins. The envs add the
# benchmarks their names do not place (envs/<env>/bench.json, history.layers).
BASE_LAYERS = [
    ("reference", "reference points", []),
    ("sweep", "sweep path", [r"^BM_Sweep/"]),
    ("group", "cell group", [r"Group/"]),
    ("rollout", "rollout and score (the core)", [r"Rollout(Score)?/"]),
    ("policy", "policy sample + score", [r"PolicySampleScore"]),
    ("env_step", "env step", [r"(EnvStep|AnalyticStep)"]),
]


def layers(manifests=None):
    """[(key, title, regex)]: the layers with the envs' own members first in each."""
    extra = manifests_mod.history_layers(manifests_mod.load() if manifests is None else manifests)
    out = []
    for key, title, patterns in BASE_LAYERS:
        pats = ["^" + re.escape(p) for p in extra.get(key, [])] + patterns
        out.append((key, title, "|".join(f"(?:{p})" for p in pats) if pats else r"(?!)"))
    return out

RATIO_THRESHOLD = 0.05
IR_THRESHOLD = 0.02
Z_CRIT = 3.0


def say(msg):
    print(f"bench-history: {msg}", flush=True)


def die(msg, code=2):
    print(f"bench-history: error: {msg}", file=sys.stderr, flush=True)
    sys.exit(code)


def layer_of(name, layer_list=None):
    for key, _, pat in (layer_list or layers()):
        if re.search(pat, name):
            return key
    return "other"


# ---------------------------------------------------------------------------------------------
# The history file
# ---------------------------------------------------------------------------------------------

def read_history(path):
    """The records of the history, in file order. A line that does not parse (there should be
    none: lines are written whole) is reported and skipped."""
    records = []
    if not os.path.exists(path):
        return records
    with open(path, encoding="utf-8") as f:
        for lineno, line in enumerate(f, 1):
            if not line.strip():
                continue
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                print(f"bench-history: warning: {path}:{lineno} is not JSON, skipped", file=sys.stderr)
                continue
            if not line.endswith("\n"):
                print(f"bench-history: warning: {path}:{lineno} has no newline", file=sys.stderr)
            records.append(rec)
    return records


def append_record(path, rec):
    """Appends one record as one line with a single write(2) on an O_APPEND descriptor, under an
    exclusive lock: the line is in the file whole or not at all."""
    line = (json.dumps(rec, sort_keys=True, separators=(",", ":")) + "\n").encode("utf-8")
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        # A file whose last byte is not a newline (edited by hand) would glue our line to it.
        size = os.fstat(fd).st_size
        if size:
            with open(path, "rb") as f:
                f.seek(size - 1)
                if f.read(1) != b"\n":
                    line = b"\n" + line
        n = os.write(fd, line)
        if n != len(line):
            raise OSError(f"short write to {path}: {n} of {len(line)} bytes")
        os.fsync(fd)
    finally:
        os.close(fd)


# ---------------------------------------------------------------------------------------------
# The detector
# ---------------------------------------------------------------------------------------------

def segment_costs(y):
    """C[i, j] (0 <= i < j <= n): the L1 cost of y[i:j] about its median, sum |y - median|."""
    import numpy as np
    y = np.asarray(y, dtype=float)
    n = len(y)
    C = np.full((n + 1, n + 1), np.inf)
    for i in range(n):
        z = y[i:]
        m = len(z)
        rows = np.arange(m)
        valid = rows[None, :] <= rows[:, None]  # row r holds z[0..r]
        s = np.sort(np.where(valid, z[None, :], np.inf), axis=1)
        med = s[rows, rows // 2]
        dev = np.where(valid, np.abs(np.where(valid, s, 0.0) - med[:, None]), 0.0)
        C[i, i + 1:] = dev.sum(axis=1)
    return C


def fit_steps(y, max_segments=None, floor=1e-5):
    """The piecewise-constant L1 fit of y with its number of segments k chosen by asv's BIC-like
    rule: minimise ln(cost_k + n * floor) + beta * (k - 1), beta = 4 ln(n) / n, where cost_k is the
    least L1 cost over fits of k segments (exact, dynamic programming). Returns the segments as
    (start, end) index pairs (end exclusive) and their levels (the medians)."""
    import numpy as np
    y = np.asarray(y, dtype=float)
    n = len(y)
    if n == 0:
        return [], []
    if n < 3:
        return [(0, n)], [float(np.median(y))]
    kmax = min(max_segments or max(2, n // 2), n)
    C = segment_costs(y)
    D = np.full((kmax + 1, n + 1), np.inf)
    arg = np.zeros((kmax + 1, n + 1), dtype=int)
    D[1, 1:] = C[0, 1:]
    for k in range(2, kmax + 1):
        tot = D[k - 1][:, None] + C  # tot[i, j]: k-1 segments over y[:i], one over y[i:j]
        arg[k] = np.argmin(tot, axis=0)
        D[k] = tot[arg[k], np.arange(n + 1)]
    beta = 4.0 * math.log(n) / n
    ic = [math.log(D[k, n] + n * floor) + beta * (k - 1) if np.isfinite(D[k, n]) else np.inf
          for k in range(1, kmax + 1)]
    k = int(np.argmin(ic)) + 1
    bounds, j = [], n
    for kk in range(k, 0, -1):
        i = 0 if kk == 1 else int(arg[kk, j])
        bounds.append((i, j))
        j = i
    bounds.reverse()
    levels = [float(np.median(y[a:b])) for a, b in bounds]
    return bounds, levels


def robust_sigma(y, bounds, levels, floor=1e-5):
    """The noise of one point: 1.4826 x the median absolute residual of the fit."""
    res = [abs(y[i] - lv) for (a, b), lv in zip(bounds, levels) for i in range(a, b)]
    return max(1.4826 * statistics.median(res), floor) if res else floor


def level_z(d, m1, m2, sigma):
    """A change of level d between segments of m1 and m2 points in units of its standard error
    (a median's is ~1.2533 sigma / sqrt(m) for normal noise)."""
    return d / (1.2533 * sigma * math.sqrt(1.0 / m1 + 1.0 / m2))


def mw_p(a, b):
    if len(a) < 2 and len(b) < 2:
        return None
    try:
        from scipy.stats import mannwhitneyu
        return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)
    except Exception:  # all ties, or no scipy
        return None


def analyse_series(commits, values, threshold, z_crit=Z_CRIT, with_p=True, runs=None):
    """Steps of one series (values > 0, in history order). Returns a dict: steps (each with the
    first commit after it, size, z, p), and regression: None or the newest segment's slowdown
    against the best earlier one, with the upward steps between them. A slowdown resting on
    the newest commit alone, measured in one run only (runs[-1] == 1), is provisional: one
    measurement cannot tell a slower commit from a slower minute of the machine, so `run`
    measures such a commit again (its runs merge by the minimum: a hiccup vanishes, a real
    step stays and is then confirmed). detect fails on a provisional one too, saying so."""
    y = [math.log(v) for v in values]
    bounds, levels = fit_steps(y)
    sigma = robust_sigma(y, bounds, levels)
    steps = []
    for s in range(1, len(bounds)):
        (a1, b1), (a2, b2) = bounds[s - 1], bounds[s]
        d = levels[s] - levels[s - 1]
        steps.append(dict(index=a2, commit=commits[a2], before=commits[b1 - 1],
                          size=math.exp(d) - 1.0, z=level_z(d, b1 - a1, b2 - a2, sigma),
                          p=mw_p(y[a1:b1], y[a2:b2]) if with_p else None, points_before=b1 - a1, points_after=b2 - a2))
    regression = None
    if len(bounds) > 1:
        best = min(range(len(bounds) - 1), key=lambda s: levels[s])
        d = levels[-1] - levels[best]
        z = level_z(d, bounds[best][1] - bounds[best][0], bounds[-1][1] - bounds[-1][0], sigma)
        if math.exp(d) - 1.0 > threshold and z >= z_crit:
            culprits = [st for st in steps if st["index"] > bounds[best][0] and st["size"] > 0]
            last_len = bounds[-1][1] - bounds[-1][0]
            provisional = last_len == 1 and runs is not None and runs[-1] < 2
            regression = dict(size=math.exp(d) - 1.0, z=z, best_from=commits[bounds[best][0]],
                              culprits=culprits, provisional=provisional)
    return dict(steps=steps, regression=regression, sigma=sigma, n=len(values),
                bounds=bounds, levels=levels)


def _value(rec, b, metric):
    v = b.get(metric)
    if v is None and metric == "ratio_min":  # records made before ratio_min was stored
        ref_min = ((rec.get("reference") or {}).get("times") or {}).get("cpu", {}).get("min")
        if ref_min and b.get("min"):
            v = b["min"] / ref_min
        else:  # a history from elsewhere with the median ratio only
            v = b.get("ratio")
    return float(v) if v is not None and v > 0 else None


def latest_records(records):
    """One entry per (machine, reference, commit), grouped by machine and the reference's hash
    (ratios to different references do not compare), each group in history order. A commit
    measured more than once (run --force, or run's own re-measurement) is merged: ratio_min is
    the benchmark's fastest over the reference's fastest over its runs, ir the minimum (load
    only adds time), ratio the median; `runs` counts them."""
    merged = {}
    for r in records:
        if not r.get("benchmarks"):
            continue
        key = (r.get("machine", {}).get("id"), r.get("reference", {}).get("hash"), r["commit"])
        merged.setdefault(key, []).append(r)
    groups = {}
    for (mid, rh, _), rs in merged.items():
        rs.sort(key=lambda r: r.get("run_date", ""))
        values = {}
        for r in rs:
            for name, b in r["benchmarks"].items():
                for metric in ("ratio_min", "ratio", "ir"):
                    v = _value(r, b, metric)
                    if v is not None:
                        values.setdefault(name, {}).setdefault(metric, []).append(v)
        bench = {name: {m: (statistics.median(vs) if m == "ratio" else min(vs)) for m, vs in ms.items()}
                 for name, ms in values.items()}
        # ratio_min over several runs: the fastest of the benchmark over the fastest of the
        # reference (the minimum of the per-run ratios would keep a run whose reference alone
        # happened to be slow).
        for name in bench:
            mins = [r["benchmarks"][name]["min"] for r in rs if r["benchmarks"].get(name, {}).get("min")]
            refs = [((r.get("reference") or {}).get("times") or {}).get("cpu", {}).get("min") for r in rs]
            refs = [x for x in refs if x]
            if len(rs) > 1 and len(mins) == len(rs) and len(refs) == len(rs):
                bench[name]["ratio_min"] = min(mins) / min(refs)
        for name, ms in values.items():
            bench[name]["runs"] = max(len(vs) for vs in ms.values())
        groups.setdefault((mid, rh), []).append(dict(rs[-1], benchmarks=bench, runs=len(rs)))
    for g in groups.values():
        g.sort(key=lambda r: (r.get("position", 0), r.get("commit_date", "")))
    return groups


# Commits that changed what a benchmark does per iteration, not how fast it does it: from such a
# commit on, the benchmark is another series (named "NAME @SHA"), so that detect never reads the
# new workload as a regression of the old. (pattern, first commit of the new workload, why)
WORKLOAD_CHANGES = [
    (r"Group/", "8236472", "each iteration runs >= 2^14 episodes (32 replicate blocks at N = 64, as the "
                           "sweep's cells): 2-8x the work of an iteration before it"),
]
_positions = {}


def _position_of(sha):
    """The first-parent position of a commit on main (None if this clone does not have it)."""
    if sha not in _positions:
        try:
            _positions[sha] = int(git("rev-list", "--count", "--first-parent", sha))
        except (subprocess.CalledProcessError, ValueError):
            _positions[sha] = None
    return _positions[sha]


def series_name(name, record):
    """The series a benchmark of this record belongs to (WORKLOAD_CHANGES)."""
    for pattern, sha, _ in WORKLOAD_CHANGES:
        pos = _position_of(sha)
        if re.search(pattern, name) and pos is not None and record.get("position", 0) >= pos:
            name = f"{name} @{sha}"
    return name


def series_of(group, metric):
    """{benchmark: (commits, values, runs)} over the merged records of one group; metric
    'ratio_min' (the default), 'ratio' or 'ir'. A benchmark whose workload changed is two series
    (series_name)."""
    out = {}
    for r in group:
        for raw_name, b in (r.get("benchmarks") or {}).items():
            name = series_name(raw_name, r)
            v = b.get(metric)
            if v is None or not v > 0:
                continue
            c, vs, runs = out.setdefault(name, ([], [], []))
            c.append(r["commit"][:12])
            vs.append(float(v))
            runs.append(b.get("runs", 1))
    return out


def detect(records, threshold=RATIO_THRESHOLD, ir_threshold=IR_THRESHOLD, out=sys.stdout,
           quiet=False, time_metric="ratio_min"):
    """Runs the detector over every group and series; prints the steps (unless quiet); returns
    the list of regressions (benchmark, metric, the analysis) and every analysis, keyed by
    (group, metric, benchmark)."""
    regressions, analyses, provisional = [], {}, []
    groups = latest_records(records)
    for (mid, rh), group in sorted(groups.items(), key=lambda kv: str(kv[0])):
        if not quiet:
            print(f"machine {mid} (reference {rh}): {len(group)} commits, "
                  f"{group[0]['commit'][:12]} .. {group[-1]['commit'][:12]}", file=out)
        for metric, thr in ((time_metric, threshold), ("ir", ir_threshold)):
            for name, (commits, values, runs) in sorted(series_of(group, metric).items()):
                # Instruction counts do not depend on the machine's load: one run is enough.
                a = analyse_series(commits, values, thr, with_p=not quiet,
                                   runs=None if metric == "ir" else runs)
                analyses[((mid, rh), metric, name)] = a
                a["newest"] = commits[-1] == group[-1]["commit"][:12]
                if a["regression"] and a["newest"]:
                    (provisional if a["regression"]["provisional"] else regressions).append((name, metric, a))
                if quiet:
                    continue
                label = "Ir" if metric == "ir" else metric
                if not a["steps"]:
                    continue
                print(f"  {name} [{label}, {a['n']} commits, noise {a['sigma'] * 100:.2f}%]", file=out)
                for st in a["steps"]:
                    p = f"{st['p']:.2g}" if st["p"] is not None else "-"
                    print(f"    step at {st['commit']} (after {st['before']}): {st['size'] * 100:+.1f}%  "
                          f"z {st['z']:.1f}  p {p}  ({st['points_before']} | {st['points_after']} commits)",
                          file=out)
                if a["regression"] and a["newest"]:
                    rg = a["regression"]
                    cul = ", ".join(c["commit"] for c in rg["culprits"]) or "?"
                    what = "PROVISIONAL (one run of one commit; measure it again)" if rg["provisional"] \
                        else "REGRESSION"
                    print(f"    {what}: the newest commit is {rg['size'] * 100:+.1f}% (z {rg['z']:.1f}) "
                          f"against the level from {rg['best_from']}; step(s) at {cul}", file=out)
    detect.provisional = provisional
    return regressions, analyses


# ---------------------------------------------------------------------------------------------
# Building and running
# ---------------------------------------------------------------------------------------------

def git(*args, check=True):
    return subprocess.run(["git", "-C", ROOT, *args], check=check, capture_output=True,
                          text=True).stdout.strip()


def builder(jobs):
    """The history's builder: CACHE/bin/<sha12>-<flavour>/, niced, failures remembered."""
    return Builder(os.path.join(CACHE, "bin"), jobs, niced=True, remember_failures=True)


def machine_info():
    cpu = "?"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    host = os.environ.get("PGVAR_HISTORY_MACHINE") or platform.node()
    ident = f"{host}|{cpu}|{os.cpu_count()}"
    return dict(id=hashlib.sha1(ident.encode()).hexdigest()[:12], host=host, cpu=cpu,
                cpus=os.cpu_count(), kernel=platform.release())


def build_reference():
    """The reference binary, compiled once per (source, compiler) into the cache."""
    src = open(REF_SOURCE, "rb").read()
    comp = compiler_version()
    h = hashlib.sha1(src + comp.encode()).hexdigest()[:12]
    d = os.path.join(CACHE, f"ref-{h}")
    binary = os.path.join(d, "history_ref")
    if not os.access(binary, os.X_OK):
        os.makedirs(d, exist_ok=True)
        say(f"compiling the reference workload into {d}")
        tmp = binary + ".tmp"
        subprocess.run(nice(["c++", "-std=c++20", "-O2", "-o", tmp, REF_SOURCE, "-lbenchmark",
                             "-lpthread"]), check=True)
        os.replace(tmp, binary)
    return binary, h


def to_ns(value, unit):
    return value * {"ns": 1.0, "us": 1e3, "ms": 1e6, "s": 1e9}[unit]


def run_json(cmd):
    p = subprocess.run(nice(cmd), capture_output=True, text=True)
    if p.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd[:2])} ... exited {p.returncode}: {p.stderr[-500:]}")
    try:  # a benchmark that prints garbage fails its commit (run_failed), not the whole run
        return json.loads(p.stdout)
    except json.JSONDecodeError as e:
        raise RuntimeError(f"{' '.join(cmd[:2])} ... printed no JSON ({e}): {p.stdout[-200:]}") from None


def list_benchmarks(binary, extra=()):
    try:
        return bench_selection.listed(binary, extra)
    except (OSError, subprocess.CalledProcessError):
        return []


def mad(xs):
    m = statistics.median(xs)
    return statistics.median(abs(x - m) for x in xs)


def measure(binary, ref_binary, names, rounds, min_time):
    """ROUNDS rounds, the commit's process and the reference's in alternating order. Returns
    ({name: {...}}, reference summary)."""
    filt = bench_selection.exact_filter(names)
    bench = {n: [] for n in names}
    ref = {"cpu": [], "real": []}
    ratio = {n: [] for n in names}
    for r in range(rounds):
        order = ("ref", "bench") if r % 2 == 0 else ("bench", "ref")
        got = {}
        for what in order:
            if what == "ref":
                j = run_json([ref_binary, "--benchmark_repetitions=3", f"--benchmark_min_time={min_time}",
                              "--benchmark_report_aggregates_only=false", "--benchmark_format=json"])
                its = [b for b in j["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
                got["ref"] = {k: statistics.median(to_ns(b[f"{k}_time"], b["time_unit"]) for b in its)
                              for k in ("cpu", "real")}
            else:
                j = run_json([binary, f"--benchmark_filter={filt}", "--benchmark_repetitions=1",
                              "--benchmark_enable_random_interleaving=true",
                              f"--benchmark_min_time={min_time}", "--benchmark_format=json"])
                got["bench"] = {}
                for b in j["benchmarks"]:
                    if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
                        continue
                    name = re.sub(r"/iterations:\d+", "", b["name"])
                    got["bench"][name] = (to_ns(b["cpu_time"], b["time_unit"]),
                                          to_ns(b["real_time"], b["time_unit"]))
        for k in ("cpu", "real"):
            ref[k].append(got["ref"][k])
        for name, (cpu, real) in got["bench"].items():
            if name in bench:
                bench[name].append((cpu, real))
                ratio[name].append(cpu / got["ref"]["cpu"])
    out = {}
    for name, samples in bench.items():
        if not samples:
            continue
        ts = [c for c, _ in samples]
        out[name] = dict(time="cpu", unit="ns", median=statistics.median(ts), min=min(ts),
                         mad=mad(ts), repetitions=len(ts), ratio=statistics.median(ratio[name]),
                         ratio_mad=mad(ratio[name]), ratio_min=min(ts) / min(ref["cpu"]),
                         real_median=statistics.median(r for _, r in samples))
    refsum = {k: dict(median=statistics.median(v), min=min(v), mad=mad(v)) for k, v in ref.items()}
    return out, refsum


def callgrind_counts(binary, names):
    """Instructions inside each benchmark's function, the fixed workload, one run each."""
    return callgrind_mod.counts(binary, names, wrap=nice)


def take_lock():
    """The cache's worktree and build directory are one: one run or find at a time."""
    os.makedirs(CACHE, exist_ok=True)
    lock = open(os.path.join(CACHE, "lock"), "w")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        die(f"another bench-history run or find holds {CACHE}/lock")
    return lock


def resolve_range(rng):
    if rng.startswith(".."):  # ..B: every first-parent ancestor of B, the root included
        shas = git("rev-list", "--first-parent", "--reverse", rng[2:] or "HEAD").split()
    elif ".." in rng:
        shas = git("rev-list", "--first-parent", "--reverse", rng).split()
    else:
        shas = [git("rev-parse", "--verify", f"{rng}^{{commit}}")]
    return shas


def cmd_run(args):
    subprocess.run(["bash", "-c", f'source "{ROOT}/scripts/setup.sh" && pgvar_install_missing ccache'
                    + (" valgrind" if args.callgrind else "")], check=True)
    try:
        shas = resolve_range(args.range)
    except subprocess.CalledProcessError as e:
        die(f"bad revision range {args.range}: {e.stderr.strip()}")
    if not shas:
        die(f"{args.range}: no commits")
    machine = machine_info()
    _lock = take_lock()  # held until exit
    done = {(r["commit"], r.get("machine", {}).get("id")) for r in read_history(args.history)
            if args.callgrind is False or r.get("callgrind")}
    measured_before = {n for r in read_history(args.history) for n in r.get("benchmarks", {})}
    ref_binary, ref_hash = build_reference()
    build = builder(args.jobs)
    say(f"{len(shas)} commit(s); machine {machine['id']} ({machine['host']}, {machine['cpu']}); "
        f"history {args.history}")
    def measure_commit(i, sha, force):
        short = sha[:12]
        if (sha, machine["id"]) in done and not force:
            say(f"[{i}/{len(shas)}] {short}: already recorded on this machine, skipped (--force to redo)")
            return False
        subject = git("log", "-1", "--format=%s", sha)
        rec = dict(schema=SCHEMA, commit=sha, subject=subject[:120],
                   commit_date=git("log", "-1", "--format=%cI", sha),
                   position=int(git("rev-list", "--count", "--first-parent", sha)),
                   machine=machine, reference=dict(hash=ref_hash), rounds=args.rounds,
                   min_time=args.min_time, callgrind=bool(args.callgrind))
        say(f"[{i}/{len(shas)}] {short} {subject[:70]}: building ...")
        status, binary, facts = build.build(sha)
        rec.update(build=status, **{k: v for k, v in facts.items() if k in ("compiler", "flags", "build_seconds")})
        if status == "ok":
            have = list_benchmarks(binary)
            names = bench_selection.selected(have)
            # What earlier records of this history measured and this commit's binary lacks.
            rec["missing"] = sorted(measured_before - set(names))
            rec["load_start"] = open("/proc/loadavg").read().split()[:3]
            built = "binary cached" if facts.get("cached") else f"built ({facts.get('build_seconds', 0):.0f} s)"
            say(f"[{i}/{len(shas)}] {short}: {built}; "
                f"{len(names)} benchmarks, {len(rec['missing'])} missing; {args.rounds} rounds ...")
            try:
                rec["benchmarks"], rec["reference"]["times"] = measure(binary, ref_binary, names, args.rounds,
                                                                       args.min_time)
            except RuntimeError as e:
                rec["build"] = "run_failed"
                rec["error"] = str(e)[:500]
                rec["benchmarks"] = {}
            rec["load_end"] = open("/proc/loadavg").read().split()[:3]
            if args.callgrind and rec["benchmarks"]:
                if has_fixed_workload(sha):
                    st, gbin, _ = build.build(sha, "generic")
                    if st == "ok":
                        say(f"[{i}/{len(shas)}] {short}: callgrind ...")
                        for name, ir in callgrind_counts(gbin, names).items():
                            rec["benchmarks"].setdefault(name, {})["ir"] = ir
                else:
                    rec["callgrind_note"] = "no --pgvar_fixed at this commit"
        else:
            rec["benchmarks"] = {}
            say(f"[{i}/{len(shas)}] {short}: {status.replace('_', ' ')}, recorded as such")
        rec["run_date"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
        append_record(args.history, rec)
        say(f"[{i}/{len(shas)}] {short}: recorded")
        return True

    measured = [measure_commit(i, sha, args.force) for i, sha in enumerate(shas, 1)]
    # The newest commit flagged on one run alone is measured once more (like the gate's
    # confirmation pass): a slower minute of the machine rarely hits both runs.
    if measured[-1]:
        detect([r for r in read_history(args.history) if r.get("benchmarks")], quiet=True, out=open(os.devnull, "w"))
        if any(a["regression"]["culprits"] and a["regression"]["culprits"][-1]["commit"] == shas[-1][:12]
               for _, _, a in detect.provisional):
            say(f"{shas[-1][:12]}: a step slower on one run ({len(detect.provisional)} benchmark(s)): measuring it again")
            measure_commit(len(shas), shas[-1], True)
    return 0


def cmd_detect(args):
    records = [r for r in read_history(args.history) if r.get("benchmarks")]
    if not records:
        die(f"{args.history}: no measured commits")
    regs, _ = detect(records, args.threshold, args.ir_threshold, time_metric=args.metric)
    print()
    for name, metric, a in detect.provisional:
        say(f"provisional: {name} [{metric}] {a['regression']['size'] * 100:+.1f}% at the newest commit, one run "
            f"only: confirm or clear it with scripts/bench-history run "
            f"{a['regression']['culprits'][-1]['commit'] if a['regression']['culprits'] else 'HEAD'} --force")
    regs = regs + detect.provisional
    if regs:
        say(f"FAIL: {len(regs)} series where the newest commit is a step slower than before, beyond "
            f"{args.threshold * 100:g}% (ratio) / {args.ir_threshold * 100:g}% (Ir), z >= {Z_CRIT:g}:")
        for name, metric, a in regs:
            rg = a["regression"]
            print(f"  {name} [{metric}] {rg['size'] * 100:+.1f}% since "
                  f"{', '.join(c['commit'] for c in rg['culprits']) or '?'}"
                  f"{' (provisional: one run)' if rg['provisional'] else ''}")
        return 1
    say("ok: the newest commit is not a significant step slower on any benchmark.")
    return 0


def cmd_plot(args):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    records = [r for r in read_history(args.history) if r.get("benchmarks")]
    if not records:
        die(f"{args.history}: no measured commits")
    groups = latest_records(records)
    key = max(groups, key=lambda k: len(groups[k]))  # the machine with the longest history
    group = groups[key]
    commits = [r["commit"][:12] for r in group]
    # x: the commit's first-parent depth, so that commits not measured show as gaps.
    xs = {r["commit"][:12]: r.get("position", i) for i, r in enumerate(group)}
    series = series_of(group, args.metric)
    os.makedirs(args.out, exist_ok=True)
    written = []
    layer_list = layers()
    for lkey, ltitle, _ in layer_list:
        names = sorted(n for n in series if layer_of(n, layer_list) == lkey)
        if not names:
            continue
        span = max(xs.values()) - min(xs.values()) + 1
        fig, ax = plt.subplots(figsize=(min(16, max(6, 0.22 * span + 3)), 4.2))
        for k, name in enumerate(names):
            cs, vs, _ = series[name]
            med = statistics.median(vs)
            x = [xs[c] for c in cs]
            line, = ax.plot(x, [v / med for v in vs], marker="o", ms=3, lw=1, label=name.replace("BM_", ""))
            a = analyse_series(cs, vs, RATIO_THRESHOLD)
            for (b0, b1), lv in zip(a["bounds"], a["levels"]):
                ax.hlines(math.exp(lv) / med, x[b0] - 0.4, x[b1 - 1] + 0.4, colors=line.get_color(), lw=2.5,
                          alpha=0.35)
            for st in a["steps"]:
                xi = x[st["index"]] - 0.5
                ax.axvline(xi, color=line.get_color(), ls="--", lw=0.8)
                ax.annotate(f"{st['size'] * 100:+.0f}%", (xi, 1.0), color=line.get_color(), fontsize=7,
                            rotation=90, va="bottom", ha="right")
        if lkey == "reference":
            ref = [r["reference"].get("times", {}).get("cpu", {}).get("min") for r in group]
            pts = [(xs[c], v) for c, v in zip(commits, ref) if v]
            if pts:
                med = statistics.median(v for _, v in pts)
                ax.plot([i for i, _ in pts], [v / med for _, v in pts], color="k", marker="x", ms=3, lw=0.8,
                        label="the history's reference workload (its own fastest time)")
        ax.set_xticks([xs[c] for c in commits])
        ax.set_xticklabels([c[:7] for c in commits], rotation=90, fontsize=6)
        ax.set_xlabel("commit (first-parent position on main; gaps: not measured)", fontsize=7)
        ax.set_ylabel("time / reference, relative to its median")
        last = group[-1]
        ax.set_title(f"pgvar_bench history: {ltitle} ({group[0]['machine'].get('cpu', '?')}), "
                     f"{len(group)} commits to {last['commit'][:7]} ({last.get('commit_date', '')[:10]})",
                     fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, loc="best")
        fig.tight_layout()
        path = os.path.join(args.out, f"{lkey}.png")
        fig.savefig(path + ".tmp.png", dpi=110)
        os.replace(path + ".tmp.png", path)
        plt.close(fig)
        written.append(path)
    for p in written:
        say(f"wrote {os.path.relpath(p, ROOT)}")
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser(prog="bench-history", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True, metavar="{run,detect,plot,find}")
    r = sub.add_parser("run", help="build and measure commits")
    r.add_argument("range")
    r.add_argument("--force", action="store_true")
    r.add_argument("--callgrind", action="store_true")
    r.add_argument("--history", default=DEFAULT_HISTORY)
    r.add_argument("--rounds", type=int, default=5)
    r.add_argument("--min-time", type=float, default=0.1)
    r.add_argument("--jobs", type=int, default=2)
    d = sub.add_parser("detect", help="change points and the newest commit's verdict")
    d.add_argument("--history", default=DEFAULT_HISTORY)
    d.add_argument("--threshold", type=float, default=RATIO_THRESHOLD)
    d.add_argument("--ir-threshold", type=float, default=IR_THRESHOLD)
    d.add_argument("--metric", choices=("ratio_min", "ratio"), default="ratio_min",
                   help="ratio_min: fastest round / the reference's fastest round [default]; "
                        "ratio: median over rounds of the per-round ratio")
    p = sub.add_parser("plot", help="one PNG per layer")
    p.add_argument("--history", default=DEFAULT_HISTORY)
    p.add_argument("--out", default=os.path.join(ROOT, "results", "bench", "history"))
    p.add_argument("--metric", choices=("ratio_min", "ratio"), default="ratio_min")
    f = sub.add_parser("find", help="bisect a regression with the gate's statistics")
    f.add_argument("good")
    f.add_argument("bad")
    f.add_argument("benchmark")
    f.add_argument("--threshold", type=float, default=10.0, help="percent, as bench-regress [10]")
    f.add_argument("--jobs", type=int, default=2)
    st = sub.add_parser("bisect-step")  # what `find`'s git bisect run runs (not listed)
    st.add_argument("good")
    st.add_argument("benchmark")
    st.add_argument("--threshold", type=float, default=10.0)
    st.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args(argv)
    if getattr(args, "history", None):
        args.history = os.path.abspath(args.history)
    if args.cmd == "run" and args.rounds < 3:
        die("--rounds: at least 3")
    from . import bisect
    try:
        return {"run": cmd_run, "detect": cmd_detect, "plot": cmd_plot, "find": bisect.cmd_find,
                "bisect-step": bisect.cmd_step}[args.cmd](args)
    except manifests_mod.ManifestError as e:
        die(str(e))

