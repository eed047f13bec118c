"""Performance-regression gate: pgvar_bench of BASE_REF against pgvar_bench of the working tree,
built and run on this machine in this job.

  scripts/bench-regress [BASE_REF] [--threshold PCT] [--short] [--callgrind] [options]

BASE_REF defaults to HEAD^ (the first parent). Both are built Release: BASE_REF by
scripts/pgvar_tools/worktree.py in the worktree build-base/wt, its binary kept in
build-base/<sha12>-<flavour>/ (the 4 most recent), so that a second run with the same base does
not rebuild it. Both builds go through ccache with the same layout relative to their build
directory, so the base's build recompiles only what the commits between them changed. The
working tree builds in build-bench/ (build-bench-cg/ for --callgrind; PGVAR_BENCH_HEAD_BUILD
overrides it, and .ci/run points it at build/, which scripts/test has just built).

Timing mode (default). The two binaries run interleaved, one process at a time, in rounds
(A B, B A, A B, ...: the order alternates so that a drift of the machine's load during the job
cannot favour one side), each process with --benchmark_enable_random_interleaving, until each
side has ROUNDS x REPS repetitions (>= 9) of every benchmark both binaries have. compare.py
(Google Benchmark's, Debian libbenchmark-tools) runs the two-sided Mann-Whitney U test on them.
compare.py exits 0 whatever it finds, so this gate decides: a benchmark REGRESSES when
p < ALPHA (0.01) and its median time grew by more than THRESHOLD (10%). A flagged benchmark is
measured again in a second, independent pass (2 x ROUNDS fresh rounds, the flagged ones only:
short processes, so a burst of load covers more of them, hence the extra rounds), and the
gate fails (exit 1) on those flagged by both passes: a real slowdown fails twice, a burst of
load on the machine that happened to hit one side rarely does. When the first pass flags more
than CONFIRM_MAX (8) benchmarks (a gross regression: an -O0 build flags all of them), the
second pass measures only the CONFIRM_MAX of them that took the least time in the first pass,
and the gate fails on those flagged again. The false-alarm bound is the same: with no change a
benchmark is flagged by one pass with probability <= ALPHA/2 and the passes are independent, so
the gate fails with probability <= m (ALPHA/2)^2 over m benchmarks (26 of --short: <= 0.07%),
whether it confirms all the flagged or a subset of them. Time: the second pass runs 2 x ROUNDS
rounds of at most CONFIRM_MAX of the F flagged, the quickest, so it takes at most
2 CONFIRM_MAX / F of the first pass's benchmark time: the gate takes at most
(1 + 2 CONFIRM_MAX / F) <= 3 times its first pass, and 1 + 16/F on a gross regression (F = 26 of
--short: 1.62; 100: 1.16). Wall time is compared for benchmarks that time wall time (names
ending in /real_time: the OpenMP ones), CPU time for the others.

Callgrind mode (--callgrind). Both trees are built again without -march=native (valgrind 3.19
cannot run AVX-512), and a fixed workload (pgvar_bench --pgvar_fixed: fixed iteration counts,
one thread) runs under valgrind --tool=callgrind, counting instructions inside each benchmark
function only (scripts/pgvar_tools/callgrind.py). Counts do not depend on machine noise: a
benchmark regresses when its count grew by more than THRESHOLD (default 2%). The workload: each
env's members of the set (envs/<env>/bench.json, callgrind.full, or .short with --short).

Options:
  --threshold PCT   slowdown that fails the gate [10; callgrind 2]
  --alpha P         significance level of the U test [0.01]
  --short           the CI subset (scripts/bench_selection.py: 26 benchmarks, ~3 min here)
  --filter REGEX    benchmarks to compare (a --benchmark_filter regex) [all, or the CI subset]
  --rounds N        rounds of A B [10]
  --reps N          repetitions per process [1]
  --min-time S      --benchmark_min_time per repetition [0.1]
  --out DIR         where the JSON and reports go [build-bench/bench-regress]
  --no-build        use the binaries already built (head and cached base)
  --no-confirm      fail on the first pass alone (no confirmation pass)
  --confirm-max N   confirm at most N flagged benchmarks (the quickest N when more) [8]
Exit: 0 no regression (or nothing to compare: no base ref, a base without pgvar_bench or that
does not build), 1 a regression, 2 usage error or the working tree does not build.
"""
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import time

from . import PYTHON, ROOT
from . import callgrind as callgrind_mod
from . import manifests as manifests_mod
from . import selection
from .worktree import Builder, ccache_env, ccache_flags, git, has_bench, has_fixed_workload

COMPARE_PY = "/usr/share/benchmark/compare.py"
SCALE = {"ns": 1e-9, "us": 1e-6, "ms": 1e-3, "s": 1.0}


class GateError(Exception):
    """A failure that is the gate's usage or environment: exit 2."""


class Skip(Exception):
    """Nothing to compare: the gate passes (exit 0), saying why."""


class Log:
    """Where the gate writes what it says (stdout, or a log file when find runs it)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stdout

    def print(self, text=""):
        print(text, file=self.stream, flush=True)

    def say(self, msg):
        self.print(f"bench-regress: {msg}")


# ---------------------------------------------------------------------------------------------
# The decision statistics
# ---------------------------------------------------------------------------------------------

def verdict(p, change, alpha, threshold):
    """A benchmark's verdict from compare.py's U-test p-value and the change of the median (%)."""
    if p is None:
        return "no U test"
    if p < alpha and change > threshold:
        return "REGRESSION"
    if p < alpha and change < -threshold:
        return "faster"
    if p < alpha:
        return "differs, within threshold"
    return "ok"


def mad_pct(xs, m):
    """The median absolute deviation over the median, in %."""
    return statistics.median(abs(x - m) for x in xs) / m * 100 if m > 0 else float("nan")


def decide(diff, runs, alpha, threshold):
    """compare.py's JSON (diff) and every repetition of each side ({name: {base, head: [runs]}})
    -> (rows, regressions). Wall time for /real_time benchmarks, CPU time for the others."""
    rows, bad = [], []
    for d in diff:
        name = d["name"]
        if name == "OVERALL_GEOMEAN" or name not in runs or len(runs[name]) < 2:
            continue
        wall = "/real_time" in name
        field = "real_time" if wall else "cpu_time"
        a = [b[field] for b in runs[name]["base"]]
        h = [b[field] for b in runs[name]["head"]]
        ma, mh = statistics.median(a), statistics.median(h)
        change = (mh / ma - 1) * 100 if ma > 0 else float("nan")
        u = d.get("utest") or {}
        p = u.get("time_pvalue" if wall else "cpu_pvalue")
        v = verdict(p, change, alpha, threshold)
        if v == "REGRESSION":
            bad.append(name)
        rows.append(dict(name=name, time="wall" if wall else "cpu", unit=d["time_unit"], base_median=ma,
                         head_median=mh, change_pct=change, p_value=p, mad_pct_base=mad_pct(a, ma),
                         mad_pct_head=mad_pct(h, mh), n_base=len(a), n_head=len(h), verdict=v))
    return rows, bad


def confirm_sample(flagged, runs, k):
    """The k flagged benchmarks that took the least time (iterations x time, both sides) in the
    first pass: what the confirmation pass measures when more than k are flagged."""
    cost = dict.fromkeys(flagged, 0.0)
    for side in ("base", "head"):
        for name in flagged:
            for b in runs.get(name, {}).get(side, []):
                cost[name] += b.get("iterations", 1) * b["real_time"] * SCALE[b.get("time_unit", "ns")]
    return sorted(flagged, key=lambda n: cost[n])[:k]


def callgrind_decide(counts, threshold):
    """[(name, base Ir, head Ir, change % or None, verdict)] and the number of regressions."""
    rows, bad = [], 0
    for name, (a, b) in counts.items():
        if a <= 0 or b <= 0:
            rows.append((name, a, b, None, "no count (toggle missed the function?)"))
            continue
        ch = (b / a - 1) * 100
        v = "REGRESSION" if ch > threshold else ("fewer" if ch < -threshold else "ok")
        bad += v == "REGRESSION"
        rows.append((name, a, b, ch, v))
    return rows, bad


# ---------------------------------------------------------------------------------------------
# Timing mode
# ---------------------------------------------------------------------------------------------

def machine_note():
    load = " ".join(open("/proc/loadavg").read().split()[:3])
    return f"load average {load}, {os.cpu_count()} CPUs"


def merge_rounds(d, rounds):
    """Each side's rounds merged into one JSON of all its repetitions, as compare.py reads them:
    d/base.json (A) and d/head.json (B)."""
    for side in "AB":
        merged, context, rep = [], None, {}
        for r in range(1, rounds + 1):
            with open(f"{d}/{side}.{r}.json") as f:
                j = json.load(f)
            context = context or j["context"]
            for b in j["benchmarks"]:
                if b.get("run_type", "iteration") != "iteration" or b.get("error_occurred"):
                    continue
                b["repetition_index"] = rep.get(b["name"], 0)
                rep[b["name"]] = b["repetition_index"] + 1
                merged.append(b)
        for b in merged:
            b["repetitions"] = rep[b["name"]]
        with open(f"{d}/{'base' if side == 'A' else 'head'}.json", "w") as f:
            json.dump({"context": context, "benchmarks": merged}, f, indent=1)


def read_runs(d):
    runs = {}
    for side in ("base", "head"):
        for b in json.load(open(f"{d}/{side}.json"))["benchmarks"]:
            runs.setdefault(b["name"], {}).setdefault(side, []).append(b)
    return runs


def print_rows(rows, d, log):
    w = max([len(r["name"]) for r in rows] + [9])
    log.print(f"{'benchmark':<{w}}  time  {'base median':>12}  {'head median':>12}  {'change':>8}  {'p-value':>8}  "
              f"{'MAD% b/h':>11}  verdict")
    for r in rows:
        p = f"{r['p_value']:.4f}" if r["p_value"] is not None else "-"
        bm = f"{r['base_median']:.4g} {r['unit']}"
        hm = f"{r['head_median']:.4g} {r['unit']}"
        log.print(f"{r['name']:<{w}}  {r['time']:<4}  {bm:>12}  {hm:>12}  {r['change_pct']:>+7.1f}%  {p:>8}  "
                  f"{r['mad_pct_base']:>5.1f}/{r['mad_pct_head']:<5.1f}  {r['verdict']}")
    log.print(f"(compare.py's own report: {d}/compare.txt)")


def timing_pass(A, B, filt, d, opts, rounds, log):
    """One pass: ROUNDS rounds of A and B over the benchmarks matching filt, into directory d;
    then compare.py and the verdict table. Returns (rows, regressions, runs)."""
    os.makedirs(d, exist_ok=True)
    log.say(f"machine at the start: {machine_note()}")

    def run_side(side, r):
        binary = A if side == "A" else B
        with open(f"{d}/{side}.{r}.json", "w") as so, open(f"{d}/{side}.{r}.stderr", "w") as se:
            rc = subprocess.run([binary, f"--benchmark_filter={filt}", f"--benchmark_repetitions={opts.reps}",
                                 "--benchmark_enable_random_interleaving=true",
                                 f"--benchmark_min_time={opts.min_time}",
                                 "--benchmark_report_aggregates_only=false", "--benchmark_format=json"],
                                stdout=so, stderr=se).returncode
        if rc != 0:
            raise GateError(f"{side} run {r} failed (see {d}/{side}.{r}.stderr)")

    start = time.time()
    tty = log.stream.isatty()
    for r in range(1, rounds + 1):
        for side in (("A", "B") if r % 2 else ("B", "A")):
            run_side(side, r)
        if tty:
            log.stream.write(f"\rbench-regress: round {r}/{rounds} done ({int(time.time() - start)}s)")
            log.stream.flush()
    if tty:
        log.print()
    log.say(f"{rounds} rounds done in {int(time.time() - start)} s; machine at the end: {machine_note()}")
    merge_rounds(d, rounds)
    with open(f"{d}/compare.txt", "w") as so, open(f"{d}/compare.stderr", "w") as se:
        rc = subprocess.run([PYTHON, COMPARE_PY, "--no-color", "--alpha", str(opts.alpha), "-d", f"{d}/compare.json",
                             "benchmarks", f"{d}/base.json", f"{d}/head.json"], stdout=so, stderr=se).returncode
    if rc != 0:
        sys.stderr.write(open(f"{d}/compare.stderr").read())
        raise GateError("compare.py failed")
    runs = read_runs(d)
    rows, bad = decide(json.load(open(f"{d}/compare.json")), runs, opts.alpha, opts.threshold)
    print_rows(rows, d, log)
    json.dump(rows, open(f"{d}/summary.json", "w"), indent=1)
    open(f"{d}/regressions.list", "w").write("".join(n + "\n" for n in bad))
    return rows, bad, runs


def write_list(path, names):
    with open(path, "w") as f:
        f.write("".join(n + "\n" for n in names))


def compare_timing(A, B, filt, opts, out, log):
    """The timing gate on binaries A (base) and B (head) over the benchmarks matching filt, its
    results in out. Returns dict(code 0 | 1, rows of the first pass, flagged, confirmed)."""
    thr, alpha = opts.threshold_text, opts.alpha_text
    log.say(f"timing: {opts.rounds} rounds x {opts.reps} repetition(s) a side = {opts.rounds * opts.reps} each, "
            f"min_time {opts.min_time_text}s, random interleaving; alpha {alpha}, threshold {thr}%")
    rows, flagged, runs = timing_pass(A, B, filt, out, opts, opts.rounds, log)
    result = dict(code=0, rows=rows, flagged=flagged, confirmed=[])
    if not flagged:
        log.print()
        log.say(f"ok: no benchmark slower by more than {thr}% with p < {alpha} (Mann-Whitney U).")
        return result
    # A flagged benchmark is measured again, in a second pass of fresh rounds over the flagged
    # ones only; the gate fails on those flagged by both. A real slowdown fails both passes; a
    # fluke of the machine (a 2-thread benchmark caught by a burst of load on one side) rarely
    # does twice.
    log.print()
    if not opts.confirm:
        confirmed = list(flagged)
    else:
        if len(flagged) > opts.confirm_max:
            sample = confirm_sample(flagged, runs, opts.confirm_max)
            log.say(f"{len(flagged)} benchmark(s) flagged, more than {opts.confirm_max}: confirming the "
                    f"{opts.confirm_max} that ran quickest with a second, independent pass ({2 * opts.rounds} rounds):")
        else:
            sample = list(flagged)
            log.say(f"{len(flagged)} benchmark(s) flagged; confirming with a second, independent pass over them "
                    f"({2 * opts.rounds} rounds):")
        write_list(f"{out}/confirm-sample.list", sample)
        start = time.time()
        _, again, _ = timing_pass(A, B, selection.exact_filter(sample), f"{out}/confirm", opts, 2 * opts.rounds, log)
        confirmed = sorted(set(sample) & set(again))
        log.say(f"confirmation pass: {int(time.time() - start)} s")
        log.print()
    write_list(f"{out}/confirmed.list", confirmed)
    result["confirmed"] = confirmed
    if confirmed:
        both = ", in both passes" if opts.confirm else ""
        log.say(f"FAIL: {len(confirmed)} benchmark(s) slower by more than {thr}% with p < {alpha} "
                f"(Mann-Whitney U){both}:")
        for n in confirmed:
            log.print(f"  {n}")
        if opts.confirm and len(flagged) > opts.confirm_max:
            log.say(f"(of a sample: {len(confirmed)} of the {opts.confirm_max} confirmed; all {len(flagged)} flagged "
                    f"by the first pass are in {out}/regressions.list)")
        result["code"] = 1
        return result
    log.say("ok: the flagged benchmark(s) were not slower in the confirmation pass (a fluke of the machine).")
    return result


# ---------------------------------------------------------------------------------------------
# Callgrind mode
# ---------------------------------------------------------------------------------------------

def compare_callgrind(A, B, common, opts, out, log):
    log.say(f"callgrind: a fixed workload, instructions inside each benchmark function; threshold {opts.threshold_text}%")
    syms = {"A": callgrind_mod.benchmark_symbols(A), "B": callgrind_mod.benchmark_symbols(B)}
    counts = {}
    with open(f"{out}/counts.tsv", "w") as tsv:
        for n, name in enumerate(common, 1):
            pair = []
            for side, binary in (("A", A), ("B", B)):
                try:
                    ir = callgrind_mod.count(binary, name, syms[side], f"{out}/{side}.{n}")
                except callgrind_mod.CallgrindError as e:
                    raise GateError(f"{side}: {e}") from None
                tsv.write(f"{side}\t{name}\t{ir}\n")
                pair.append(ir)
            counts[name] = tuple(pair)
    rows, bad = callgrind_decide(counts, opts.threshold)
    w = max(len(n) for n in counts)
    log.print(f"{'benchmark':<{w}}  {'base Ir':>14}  {'head Ir':>14}  {'change':>8}  verdict")
    for name, a, b, ch, v in rows:
        if ch is None:
            log.print(f"{name:<{w}}  {a:>14}  {b:>14}  {'':>8}  {v}")
        else:
            log.print(f"{name:<{w}}  {a:>14,}  {b:>14,}  {ch:>+7.2f}%  {v}")
    log.print()
    if bad:
        log.print(f"bench-regress: FAIL: {bad} benchmark(s) execute more than {opts.threshold:g}% more instructions "
                  "than the base.")
        return 1
    log.print(f"bench-regress: ok: no benchmark executes more than {opts.threshold:g}% more instructions than the base.")
    return 0


# ---------------------------------------------------------------------------------------------
# The command
# ---------------------------------------------------------------------------------------------

class Options:
    """bench-regress's options, parsed as the shell version did (the same messages)."""

    def __init__(self, argv):
        self.base_ref, self.short, self.callgrind, self.filter = "", False, False, ""
        self.build, self.confirm, self.out = True, True, ""
        threshold, alpha, rounds, reps, min_time, confirm_max = "", "0.01", "", "1", "", "8"
        args = list(argv)

        def value(opt):
            if not args:
                raise GateError(f"{opt}: parameter null or not set")
            return args.pop(0)
        while args:
            a = args.pop(0)
            if a in ("-h", "--help"):
                print(__doc__.strip("\n"))
                sys.exit(0)
            elif a == "--threshold":
                threshold = value(a)
            elif a.startswith("--threshold="):
                threshold = a.split("=", 1)[1]
            elif a == "--alpha":
                alpha = value(a)
            elif a == "--short":
                self.short = True
            elif a == "--callgrind":
                self.callgrind = True
            elif a == "--filter":
                self.filter = value(a)
            elif a == "--rounds":
                rounds = value(a)
            elif a == "--reps":
                reps = value(a)
            elif a == "--min-time":
                min_time = value(a)
            elif a == "--out":
                self.out = value(a)
            elif a == "--no-build":
                self.build = False
            elif a == "--no-confirm":
                self.confirm = False
            elif a == "--confirm-max":
                confirm_max = value(a)
            elif a.startswith("-"):
                raise GateError(f"unknown option {a} (see --help)")
            elif self.base_ref:
                raise GateError("one BASE_REF only")
            else:
                self.base_ref = a
        threshold = threshold or ("2" if self.callgrind else "10")
        if not re.fullmatch(r"[0-9]+([.][0-9]+)?", threshold):
            raise GateError(f"--threshold: expected a percentage, got '{threshold}'")
        rounds = rounds or "10"
        min_time = min_time or "0.1"
        if not (re.fullmatch(r"[0-9]+", rounds) and re.fullmatch(r"[0-9]+", reps)):
            raise GateError("--rounds and --reps take integers")
        if not re.fullmatch(r"[1-9][0-9]*", confirm_max):
            raise GateError("--confirm-max takes a positive integer")
        try:
            self.alpha = float(alpha)
            float(min_time)
        except ValueError:
            raise GateError("--alpha and --min-time take numbers") from None
        self.threshold, self.threshold_text = float(threshold), threshold
        self.alpha_text, self.min_time, self.min_time_text = alpha, min_time, min_time
        self.rounds, self.reps, self.confirm_max = int(rounds), int(reps), int(confirm_max)
        if self.rounds * self.reps < 9:
            raise GateError(f"need at least 9 repetitions a side (rounds x reps), got {self.rounds * self.reps}")

    @classmethod
    def for_find(cls, threshold):
        """The gate's defaults with a threshold: what `bench-history find` runs at each step."""
        return cls(["--threshold", str(threshold)])


def install_missing(callgrind):
    extra = "python3-scipy" + (" valgrind" if callgrind else "")
    subprocess.run(["bash", "-c", f'source "{ROOT}/scripts/setup.sh" && pgvar_install_missing {extra}'],
                   check=True)


def build_head(src, build, flavour, log):
    cache = os.path.join(build, "CMakeCache.txt")
    if os.path.isfile(cache):
        if "CMAKE_BUILD_TYPE:STRING=Release\n" not in open(cache).read():
            raise GateError(f"{build} is not a Release build")
    else:
        cmd = ["cmake", "-S", src, "-B", build, "-DCMAKE_BUILD_TYPE=Release", "-DPGVAR_BUILD_TESTS=OFF"]
        cmd += (["-DPGVAR_NATIVE=OFF"] if flavour == "generic" else []) + ccache_flags()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env=ccache_env(ROOT))
    blog = os.path.join(build, "bench-regress-build.log")
    with open(blog, "w") as lf:
        rc = subprocess.run(["cmake", "--build", build, "-j", str(os.cpu_count()), "--target", "pgvar_bench"],
                            stdout=lf, stderr=subprocess.STDOUT, env=ccache_env(ROOT)).returncode
    if rc != 0:
        sys.stderr.write("".join(open(blog).readlines()[-30:]))
        raise GateError("building the working tree failed")


def run(opts, log):
    if opts.base_ref:
        base_name = opts.base_ref
        base_sha = git("rev-parse", "--verify", "-q", f"{opts.base_ref}^{{commit}}", check=False)
        if not base_sha:
            raise Skip(f"base ref '{opts.base_ref}' does not exist: no base to compare against, gate skipped.")
    else:
        base_name = "HEAD^"
        base_sha = git("rev-parse", "--verify", "-q", "HEAD^1^{commit}", check=False)
        if not base_sha:
            raise Skip("HEAD has no parent (first commit): no base to compare against, gate skipped.")
    short = base_sha[:12]
    head_desc = f"working tree of {git('rev-parse', '--short', 'HEAD', check=False) or '?'}"
    if git("status", "--porcelain", check=False):
        head_desc += " (with local changes)"
    flavour = "generic" if opts.callgrind else "native"
    if opts.callgrind:
        head_build = os.environ.get("PGVAR_BENCH_HEAD_BUILD_CG") or os.path.join(ROOT, "build-bench-cg")
    else:
        head_build = os.environ.get("PGVAR_BENCH_HEAD_BUILD") or os.path.join(ROOT, "build-bench")
    out = opts.out or os.path.join(ROOT, "build-bench", "bench-regress-callgrind" if opts.callgrind else "bench-regress")
    builder = Builder(os.environ.get("PGVAR_BENCH_BASE_CACHE") or os.path.join(ROOT, "build-base"),
                      remember_failures=False, keep=4)

    # Before building anything: does the base have what this mode needs?
    if not has_bench(base_sha):
        raise Skip(f"base {base_name} ({short}) has no pgvar_bench: nothing to compare, gate skipped.")
    if opts.callgrind and not has_fixed_workload(base_sha):
        raise Skip(f"base {base_name} ({short})'s pgvar_bench has no fixed-workload mode (--pgvar_fixed),\n"
                   "bench-regress: which instruction counts need: nothing to compare, gate skipped.")
    if opts.build:
        log.say(f"building the working tree in {head_build} ...")
        build_head(ROOT, head_build, flavour, log)
        if builder.cached(base_sha, flavour) == "ok":
            log.say(f"base {base_name} ({short}): reusing {builder.bin_dir(base_sha, flavour)}/pgvar_bench")
        else:
            log.say(f"building base {base_name} ({short}) in {builder.wt} ...")
            status, _, facts = builder.build(base_sha, flavour)
            if status == "failed":
                sys.stderr.write("".join(open(facts["log"]).readlines()[-30:]))
                raise Skip(f"building the base {short} failed (log: {facts['log']}): nothing to compare\n"
                           "bench-regress: against, gate skipped.")
    if builder.cached(base_sha, flavour) == "no_bench":
        raise Skip(f"base {base_name} ({short}) has no pgvar_bench: nothing to compare, gate skipped.")
    A = os.path.join(builder.bin_dir(base_sha, flavour), "pgvar_bench")
    B = os.path.join(head_build, "pgvar_bench")
    if not os.access(A, os.X_OK):
        raise GateError(f"no base binary {A} (run without --no-build)")
    if not os.access(B, os.X_OK):
        raise GateError(f"no head binary {B} (run without --no-build)")

    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    if opts.callgrind:
        default_filter = manifests_mod.callgrind_filter(manifests_mod.load(), opts.short)
    elif opts.short:
        names = selection.selected(selection.listed(B))
        default_filter = selection.exact_filter(names)
        if sorted(selection.listed(B, [f"--benchmark_filter={default_filter}"])) != sorted(names):
            raise GateError("the --short filter does not match exactly the selected benchmarks")
    else:
        default_filter = "."
    filt = opts.filter or default_filter

    # ---- which benchmarks both have ----
    fixed = ["--pgvar_fixed"] if opts.callgrind else []
    if opts.callgrind and subprocess.run([A, "--pgvar_fixed", "--benchmark_list_tests=true"],
                                         capture_output=True).returncode != 0:
        raise Skip(f"base {short}'s pgvar_bench has no fixed-workload mode (--pgvar_fixed), which\n"
                   "bench-regress: instruction counts need: nothing to compare, gate skipped.")
    try:
        base_list = sorted(set(selection.listed(A, [*fixed, f"--benchmark_filter={filt}"])))
    except subprocess.CalledProcessError:
        base_list = []
    try:
        head_list = sorted(set(selection.listed(B, [*fixed, f"--benchmark_filter={filt}"])))
    except subprocess.CalledProcessError:
        raise GateError("the working tree's pgvar_bench cannot list its benchmarks") from None
    common = [n for n in head_list if n in set(base_list)]
    head_only = [n for n in head_list if n not in set(base_list)]
    base_only = [n for n in base_list if n not in set(head_list)]
    for name, names in (("base", base_list), ("head", head_list), ("common", common), ("head-only", head_only),
                        ("base-only", base_only)):
        write_list(f"{out}/{name}.list", names)
    log.print()
    log.say(f"base: {base_name} = {short} ({A})")
    log.say(f"head: {head_desc} ({B})")
    log.say(f"selection: {len(common)} benchmarks in both, {len(head_only)} new (not in the base, not compared), "
            f"{len(base_only)} only in the base")
    if 0 < len(head_only) <= 12:
        for n in head_only:
            log.print(f"  new, not compared: {n}")
    for n in base_only:
        log.print(f"  in the base only (removed or renamed): {n}")
    if not common:
        raise Skip("no benchmark is in both binaries: nothing to compare, gate skipped.")
    if opts.callgrind:
        return compare_callgrind(A, B, common, opts, out, log)
    return compare_timing(A, B, selection.exact_filter(common), opts, out, log)["code"]


def main(argv=None):
    log = Log()
    try:
        opts = Options(sys.argv[1:] if argv is None else argv)
        install_missing(opts.callgrind)
        return run(opts, log)
    except Skip as s:
        log.say(str(s))
        return 0
    except (GateError, manifests_mod.ManifestError) as e:
        print(f"bench-regress: error: {e}", file=sys.stderr, flush=True)
        return 2
    except subprocess.CalledProcessError as e:
        print(f"bench-regress: error: {' '.join(map(str, e.cmd))} exited {e.returncode}", file=sys.stderr, flush=True)
        return 2
