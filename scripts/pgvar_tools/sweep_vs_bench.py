"""Does `pgvar sweep` run as fast as the benchmark of its work? One cell per env, through both,
in the same session:

  scripts/sweep-vs-bench [--build DIR] [--reps N] [--tolerance PCT] [--envs a,b] [--threads 1,2]
                         [--min-time S] [--min-cpu-share F] [--budget S] [--json FILE]
                         [--no-retry] [--strict]

The cells, each ~1-1.5 s on 1 thread, and the benchmark doing the same work per step (the
~20 ms a pgvar process spends outside the group, start-up, truths and report file, is then ~3%
of the wall on 2 threads; with cells of a quarter the size, ~10%, the tolerance), are each env's
sweep cases (envs/<env>/bench.json, sweep_cases: the config and the benchmark; --help lists
them), on T = 1 and 2 threads. Each pair runs `build/pgvar sweep CONFIG --threads T` (report to a
temporary file) and `build/pgvar_bench --benchmark_filter=...` as separate processes, one at a
time, interleaved: each round visits every (env, T) once, in an order rotated from round to
round, and runs the sweep and the benchmark in alternating order, so that a drift of the
machine's speed over minutes (up to 2x here) hits both sides alike. Per pair it takes the
median over the rounds (--reps, >= 5) of
  report  cells[0].throughput.steps_per_second: env steps over the cell group's own wall time,
          as the sweep reports it;
  wall    the report's env steps (steps_per_second x seconds) over the wall time of the whole
          `pgvar sweep` process: start-up, config, truths, the group, verdicts, the report file;
  bench   the benchmark's items_per_second (env steps, or samples for a one-step env: one step an
          episode), wall time;
and the ratios report / bench and wall / bench. A pair DISAGREES when either ratio is outside
1 +- TOLERANCE (10%). Disagreeing pairs are measured again with fresh rounds and judged on
those alone (a burst of load rarely hits the same pair twice; a real gap does), unless
--no-retry. A pair whose medians disagree in both passes fails unless the fastest run of each
side, over both passes (>= 10 a side), agree within TOLERANCE: this machine's noise only ever
slows a run down, and it comes in per-process modes (a one-thread process lands at ~38 or at
~25 M steps/s, run after run, the sweep and the benchmark alike), so medians of 5-7 can sit in
different modes by chance or because one binary falls into the slow one more often; the
fastest runs are each side's speed when the machine lets it run, and a real difference in the
code that runs (the 2x target) moves them as much as the medians.

A machine shared with other jobs can starve a multi-threaded run of CPUs, and starvation is not
proportional: a benchmark made of many short OpenMP regions (milliseconds) loses far more to a
descheduled thread at every barrier than a sweep made of one long one. So each process's CPU
use (CPU time / wall time, from getrusage) is recorded, and a sample at T > 1 threads where
either process got fewer than MIN_CPU_SHARE x T CPUs (0.75) is not counted: the pair gets
further rounds, while the time budget lasts, until it has --reps counted samples. A pair that
never gets them is reported as inconclusive and not judged (exit 0 with a warning; exit 1 with
--strict). One-thread pairs are always judged: time-slicing slows both sides alike.

The vCPUs of a VM are not equally fast at every moment (the host runs other guests beside
them), and a one-thread process lands on one or the other. So both runs of a one-thread
sample are pinned to the same CPU, CPU k of the allowed set in round k (mod their count): the
pair compares code, not placements. Multi-threaded runs use every CPU, and the benchmarks do as
many replicate blocks as the sweep's cells (bench/bench_common.h, ReplicatesFor), so that a
slow vCPU costs both sides alike.

A reference truth (an env without an exact oracle) is cached in a temporary PGVAR_REFERENCE_DIR (results/reference
is neither read nor written) and computed by an untimed warm-up sweep. Takes ~1 minute on an
idle machine (5 rounds of ~12 s, and the retry if any), at most ~3 under load (--budget).

Options:
  --build DIR          where pgvar and pgvar_bench are [build/]
  --reps N             counted samples per side per pair (>= 5) [5]
  --tolerance PCT      largest |ratio - 1| that agrees, in % [10]
  --envs LIST          comma-separated subset of the cases [all]
  --threads LIST       comma-separated thread counts [1,2]
  --min-time S         --benchmark_min_time of each benchmark process [0.3]
  --min-cpu-share F    a T-thread sample counts if both processes got >= F x T CPUs [0.75]
  --budget S           no extra rounds (for starved samples) after S seconds [150]
  --json FILE          also write every sample and the medians as JSON
  --no-retry           judge on the first measurement alone
  --strict             an inconclusive pair fails too
Exit: 0 every judged pair agrees, 1 some pair disagrees (after the retry, medians and peaks;
or, with --strict, is inconclusive), 2 usage error, a binary missing, or a run failed.
"""
import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

from . import ROOT
from . import manifests as manifests_mod


def load_cases():
    """{name: {config, bench}}: every env's sweep cases (envs/<env>/bench.json), in rank order."""
    return {name: {"config": c["config"], "bench": c["benchmark"].replace("{threads}", "{t}"),
                   "description": c["description"]}
            for name, c in manifests_mod.sweep_cases(manifests_mod.load()).items()}


CASES = {}


class RunError(Exception):
    pass


def say(msg):
    print(f"sweep-vs-bench: {msg}", flush=True)


def timed(cmd, env, stdout, cpu):
    """Runs cmd to completion, on CPU `cpu` alone unless it is None: (completed process, wall
    seconds, CPUs used = CPU time / wall)."""
    pin = None if cpu is None else (lambda: os.sched_setaffinity(0, {cpu}))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    p = subprocess.run(cmd, stdout=stdout, stderr=subprocess.PIPE, text=True, env=env, preexec_fn=pin)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if p.returncode != 0:
        raise RunError(f"{' '.join(cmd)} exited {p.returncode}:\n{p.stderr}")
    return p, wall, cpu / wall


def run_sweep(pgvar, config_path, threads, out, env, cpu=None):
    """One `pgvar sweep`: {report, wall (steps/s), sweep_cpus}."""
    _, wall, cpus = timed([pgvar, "sweep", config_path, "--threads", str(threads), "--out", out], env,
                          subprocess.DEVNULL, cpu)
    with open(out) as f:
        cells = json.load(f)["cells"]
    if len(cells) != 1:
        raise RunError(f"{config_path}: expected one cell, got {len(cells)}")
    t = cells[0]["throughput"]
    return {"report": t["steps_per_second"], "wall": t["steps_per_second"] * t["seconds"] / wall,
            "sweep_cpus": cpus}


def run_bench(bench, name, min_time, env, cpu=None):
    """One pgvar_bench process running exactly `name`: {bench (items/s), bench_cpus}."""
    pattern = "^" + name + "(/iterations:[0-9]+)?(/real_time)?$"
    cmd = [bench, f"--benchmark_filter={pattern}", "--benchmark_format=json",
           f"--benchmark_min_time={min_time}"]
    p, _, cpus = timed(cmd, env, subprocess.PIPE, cpu)
    runs = [b for b in json.loads(p.stdout)["benchmarks"] if b.get("run_type", "iteration") == "iteration"]
    if len(runs) != 1 or "items_per_second" not in runs[0]:
        raise RunError(f"{' '.join(cmd)}: expected one benchmark with items_per_second, got {len(runs)}")
    return {"bench": runs[0]["items_per_second"], "bench_cpus": cpus}


def starved(sample, threads, share):
    """Whether the machine gave either process of this sample fewer than share x threads CPUs."""
    return threads > 1 and min(sample["sweep_cpus"], sample["bench_cpus"]) < share * threads


class Session:
    def __init__(self, args, pgvar, bench, configs, tmp, env, deadline):
        self.args, self.pgvar, self.bench, self.configs = args, pgvar, bench, configs
        self.out, self.env, self.deadline = os.path.join(tmp, "report.json"), env, deadline
        self.cpus = sorted(os.sched_getaffinity(0))

    def sample(self, name, t, sweep_first, cpu):
        s = {"cpu": cpu}
        sweep = lambda: s.update(run_sweep(self.pgvar, self.configs[name], t, self.out, self.env, cpu))
        bm = lambda: s.update(run_bench(self.bench, CASES[name]["bench"].format(t=t), self.args.min_time,
                                        self.env, cpu))
        for step in ((sweep, bm) if sweep_first else (bm, sweep)):
            step()
        s["starved"] = starved(s, t, self.args.min_cpu_share)
        return s

    def measure(self, pairs):
        """Interleaved rounds over pairs until each has --reps samples the machine did not starve:
        --reps rounds always, further rounds (over the pairs still short) while time is left."""
        reps, data = self.args.reps, {p: [] for p in pairs}
        good = lambda p: sum(not s["starved"] for s in data[p])
        r = 0
        while True:
            todo = [p for p in pairs if r < reps or good(p) < reps]
            if not todo or (r >= reps and (time.monotonic() > self.deadline or r >= 3 * reps)):
                break
            k = r % len(todo)
            for i, (name, t) in enumerate(todo[k:] + todo[:k]):
                cpu = self.cpus[r % len(self.cpus)] if t == 1 else None
                data[(name, t)].append(self.sample(name, t, (r + i) % 2 == 0, cpu))
            r += 1
            nstarved = sum(s["starved"] for p in todo for s in data[p][-1:])
            say(f"round {r}: {len(todo)} pair(s), load average {os.getloadavg()[0]:.1f}"
                + (f", {nstarved} starved of CPUs (not counted)" if nstarved else ""))
        return data


def summarise(data, reps, tolerance):
    """Per pair: medians (and peaks) of the counted samples, their ratios, and the verdict."""
    within = lambda *ratios: all(abs(x - 1) <= tolerance for x in ratios)
    rows = {}
    for (name, t), samples in data.items():
        ok = [s for s in samples if not s["starved"]]
        row = dict(env=name, threads=t, samples=samples, used=len(ok), starved=len(samples) - len(ok))
        if len(ok) < reps:
            row["verdict"] = "inconclusive"
        else:
            m = {k: statistics.median(s[k] for s in ok) for k in ("report", "wall", "bench")}
            top = {k: max(s[k] for s in ok) for k in ("report", "wall", "bench")}
            row.update(sweep=m["report"], wall=m["wall"], bench=m["bench"], ratio=m["report"] / m["bench"],
                       wall_ratio=m["wall"] / m["bench"], peak_ratio=top["report"] / top["bench"],
                       peak_wall_ratio=top["wall"] / top["bench"])
            row["verdict"] = "ok" if within(row["ratio"], row["wall_ratio"]) else "DISAGREE"
            row["peaks_agree"] = within(row["peak_ratio"], row["peak_wall_ratio"])
        rows[(name, t)] = row
    return rows


def print_table(rows, threads):
    print(f"{'env':<9} {'threads':>7}  {'sweep M steps/s':>15}  {'(wall)':>7}  {'bench M steps/s':>15}  "
          f"{'ratio':>6}  {'(wall)':>6}  {'peak':>6}  {'runs':>5}  verdict")
    for r in rows.values():
        runs = f"{r['used']}" + (f"+{r['starved']}" if r["starved"] else "")
        if r["verdict"] == "inconclusive":
            print(f"{r['env']:<9} {r['threads']:>7}  {'-':>15}  {'-':>7}  {'-':>15}  {'-':>6}  {'-':>6}  {'-':>6}  {runs:>5}  "
                  f"inconclusive: starved of CPUs")
            continue
        print(f"{r['env']:<9} {r['threads']:>7}  {r['sweep'] / 1e6:>15.2f}  {r['wall'] / 1e6:>7.2f}  "
              f"{r['bench'] / 1e6:>15.2f}  {r['ratio']:>6.3f}  {r['wall_ratio']:>6.3f}  {r['peak_ratio']:>6.3f}  "
              f"{runs:>5}  {r['verdict']}")
    if len(threads) > 1:
        lo, hi = min(threads), max(threads)
        lines = []
        for name in dict.fromkeys(r["env"] for r in rows.values()):
            a, b = rows.get((name, lo)), rows.get((name, hi))
            if a and b and "sweep" in a and "sweep" in b:
                lines.append(f"  {name:<9} sweep {b['sweep'] / a['sweep']:.2f}x   bench {b['bench'] / a['bench']:.2f}x")
        if lines:
            print(f"thread scaling, {hi} threads over {lo}:")
            print("\n".join(lines))
    print("(medians; ratio: sweep / bench, report and wall; peak: fastest sweep report / fastest bench;"
          " runs: samples used [+ starved, not counted])")


def main():
    try:
        CASES.update(load_cases())
    except manifests_mod.ManifestError as e:
        print(f"sweep-vs-bench: error: {e}", file=sys.stderr)
        sys.exit(2)
    epilog = "the cases (cells and their benchmarks, on T threads):\n" + "\n".join(
        f"  {name:<9} {c['description']}" for name, c in CASES.items())
    ap = argparse.ArgumentParser(description="pgvar sweep vs its benchmark, one cell per env", epilog=epilog,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"))
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--tolerance", type=float, default=10.0)
    ap.add_argument("--envs", default=",".join(CASES))
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--min-time", type=float, default=0.3)
    ap.add_argument("--min-cpu-share", type=float, default=0.75)
    ap.add_argument("--budget", type=float, default=150.0)
    ap.add_argument("--json")
    ap.add_argument("--no-retry", action="store_true")
    ap.add_argument("--strict", action="store_true")
    try:
        args = ap.parse_args()
    except SystemExit as e:
        sys.exit(0 if e.code == 0 else 2)

    def usage(msg):
        print(f"sweep-vs-bench: error: {msg}", file=sys.stderr)
        sys.exit(2)
    envs = [e for e in args.envs.split(",") if e]
    if not envs or any(e not in CASES for e in envs):
        usage(f"--envs: expected names from {', '.join(CASES)}, got '{args.envs}'")
    try:
        threads = [int(t) for t in args.threads.split(",") if t]
    except ValueError:
        threads = []
    if not threads or min(threads) < 1:
        usage("--threads takes positive integers")
    if args.reps < 5:
        usage("--reps must be >= 5 (medians of fewer are not robust here)")
    pgvar, bench = os.path.join(args.build, "pgvar"), os.path.join(args.build, "pgvar_bench")
    for b in (pgvar, bench):
        if not os.access(b, os.X_OK):
            usage(f"no {b} (build first: scripts/test)")
    tolerance = args.tolerance / 100

    tmp = tempfile.mkdtemp(prefix="pgvar-sweep-vs-bench.")
    retried = {}
    try:
        env = dict(os.environ, PGVAR_REFERENCE_DIR=os.path.join(tmp, "reference"))
        configs = {}
        for name in envs:
            configs[name] = os.path.join(tmp, f"{name}.json")
            with open(configs[name], "w") as f:
                json.dump(CASES[name]["config"], f)
        pairs = [(name, t) for name in envs for t in threads]
        say(f"{len(pairs)} pairs, >= {args.reps} interleaved rounds, {os.cpu_count()} CPUs, "
            f"load average {os.getloadavg()[0]:.1f}; tolerance {args.tolerance:g}%")
        session = Session(args, pgvar, bench, configs, tmp, env, time.monotonic() + args.budget)
        for name in envs:  # untimed: reference truths, caches, page faults
            run_sweep(pgvar, configs[name], max(threads), session.out, env)
        rows = summarise(session.measure(pairs), args.reps, tolerance)
        print()
        print_table(rows, threads)
        failed = [k for k, r in rows.items() if r["verdict"] == "DISAGREE"]
        if failed and not args.no_retry:
            print()
            say(f"{len(failed)} pair(s) disagree; measuring them again, fresh rounds, judged on those alone:")
            first = {k: rows[k]["samples"] for k in failed}
            retried = summarise(session.measure(failed), args.reps, tolerance)
            print()
            print_table(retried, [])
            rows.update(retried)
            failed = [k for k, r in retried.items() if r["verdict"] == "DISAGREE"]
            # Still off in the medians: the peaks of both passes decide (see the header).
            both = summarise({k: first[k] + retried[k]["samples"] for k in failed}, args.reps, tolerance)
            for k in failed:
                r = both[k]
                say(f"{k[0]} threads={k[1]}: medians disagree twice; fastest of {r['used']} runs a side: "
                    f"ratio {r['peak_ratio']:.3f}, wall {r['peak_wall_ratio']:.3f}: "
                    + ("agree, a difference in how often the machine slowed each side, passed"
                       if r["peaks_agree"] else "disagree too"))
                rows[k]["peak_ratio_both_passes"] = r["peak_ratio"]
                rows[k]["peak_wall_ratio_both_passes"] = r["peak_wall_ratio"]
            failed = [k for k in failed if not both[k]["peaks_agree"]]
        inconclusive = [k for k, r in rows.items() if r["verdict"] == "inconclusive"]
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"tolerance_pct": args.tolerance, "reps": args.reps, "rows": list(rows.values()),
                           "retried": [(n, t) for n, t in retried]}, f, indent=1)
    except RunError as e:
        print(f"sweep-vs-bench: error: {e}", file=sys.stderr)
        sys.exit(2)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print()
    pairs_text = lambda ks: ", ".join(f"{n} threads={t}" for n, t in ks)
    if inconclusive:
        say(f"WARNING: not judged, the machine gave fewer than {args.min_cpu_share:g} x threads CPUs to "
            f"{args.reps} runs of: {pairs_text(inconclusive)} (load average {os.getloadavg()[0]:.1f})"
            + (" -- fails with --strict" if not args.strict else ""))
    if failed:
        say(f"FAIL: the sweep and its benchmark disagree by more than {args.tolerance:g}% on {pairs_text(failed)}")
        sys.exit(1)
    if inconclusive and args.strict:
        sys.exit(1)
    say(f"ok: the sweep and its benchmark agree within {args.tolerance:g}% on every pair judged.")

