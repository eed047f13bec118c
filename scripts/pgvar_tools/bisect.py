"""`bench-history find GOOD BAD BENCHMARK`: the first first-parent commit after GOOD that made
BENCHMARK slower, found by `git bisect run`. Each step (`bench-history bisect-step`, run by git
in the history's worktree, the commit under test in BISECT_HEAD: --no-checkout, the builder checks
out what it builds) builds the commit with the history's builder and compares it with GOOD by the
gate's own functions (gate.compare_timing: Mann-Whitney U, p < 0.01, slower by more than
--threshold, confirmed by a second pass), and exits as git bisect run reads it: 0 not slower
(good), 1 slower (bad), 125 no pgvar_bench or no such benchmark at this commit (skip), 128 the
measurement itself failed (git stops the bisection).

    result = run_bisect(worktree, good, bad, step_command)   # generic: any step command
"""
import math
import os
import re
import subprocess
import sys

from . import PYTHON, ROOT
from . import gate
from . import history
from .selection import exact_filter

GOOD, BAD, SKIP, ABORT = 0, 1, 125, 128


def run_bisect(worktree, good, bad, step, env=None, echo=None):
    """git bisect run `step` (a command line) over the first-parent commits of good..bad, in
    worktree (its HEAD untouched: --no-checkout; the step reads BISECT_HEAD). Returns
    dict(culprit=sha or None, candidates=[shas git could not tell apart, skipped ones], output).
    echo(line) sees each line of git's output as it comes."""
    def git(*args, **kw):
        return subprocess.run(["git", "-C", worktree, *args], capture_output=True, text=True, env=env, **kw)
    git("bisect", "reset")  # a bisection left over by a killed find
    p = git("bisect", "start", "--first-parent", "--no-checkout", bad, good)
    if p.returncode != 0:
        raise RuntimeError(f"git bisect start failed: {p.stderr.strip()}")
    lines = []
    try:
        with subprocess.Popen(["git", "-C", worktree, "bisect", "run", *step], stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True, env=env) as proc:
            for line in proc.stdout:
                lines.append(line)
                if echo:
                    echo(line.rstrip("\n"))
            rc = proc.wait()
    finally:
        git("bisect", "reset")
    out = "".join(lines)
    m = re.search(r"^([0-9a-f]{40}) is the first bad commit", out, re.M)
    if m:
        return dict(culprit=m.group(1), candidates=[], output=out, returncode=rc)
    m = re.search(r"The first bad commit could be any of:\n((?:[0-9a-f]{40}\n)+)", out)
    return dict(culprit=None, candidates=m.group(1).split() if m else [], output=out, returncode=rc)


def slower(build, good_binary, sha, benchmark, threshold, log_dir):
    """The gate's verdict on sha against GOOD's binary for BENCHMARK: True (slower), False, or
    None (no build, or no such benchmark); and a line saying so."""
    filt = exact_filter([benchmark]) if not benchmark.startswith("^") else benchmark
    status, binary, _ = build.build(sha)
    if status != "ok" or not any(re.search(filt, n) for n in history.list_benchmarks(binary)):
        return None, f"{'no ' + benchmark if status == 'ok' else status}: skipped"
    out = os.path.join(log_dir, sha[:12])
    opts = gate.Options.for_find(threshold)
    opts.filter = filt
    with open(out + ".log", "w") as lf:
        result = gate.compare_timing(good_binary, binary, filt, opts, out, gate.Log(lf))
    rows = [r for r in result["rows"] if re.search(filt, r["name"])]
    detail = "  ".join(f"{r['name']} {r['change_pct']:+.1f}% p {r['p_value']:.2g}" if r["p_value"] is not None
                       else f"{r['name']} {r['change_pct']:+.1f}% (no U test)" for r in rows[:1])
    return result["code"] == 1, f"{'SLOWER' if result['code'] == 1 else 'not slower'} than GOOD  {detail}"


def _good_binary(build, good, benchmark):
    status, gbin, _ = build.build(good)
    if status != "ok":
        history.die(f"GOOD {good[:12]} does not give a pgvar_bench ({status})")
    filt = exact_filter([benchmark]) if not benchmark.startswith("^") else benchmark
    if not any(re.search(filt, n) for n in history.list_benchmarks(gbin)):
        history.die(f"GOOD {good[:12]}'s pgvar_bench has no benchmark matching {benchmark}")
    return gbin


def cmd_step(args):
    """One step of git bisect run: the commit in BISECT_HEAD of the current directory."""
    try:
        sha = subprocess.run(["git", "rev-parse", "BISECT_HEAD"], check=True, capture_output=True,
                             text=True).stdout.strip()
        build = history.builder(args.jobs)
        good = history.git("rev-parse", "--verify", f"{args.good}^{{commit}}")
        gbin = _good_binary(build, good, args.benchmark)
        log_dir = os.path.join(history.CACHE, "find")
        os.makedirs(log_dir, exist_ok=True)
        verdict, line = slower(build, gbin, sha, args.benchmark, args.threshold, log_dir)
    except (gate.GateError, subprocess.CalledProcessError, OSError) as e:
        history.say(f"  step failed: {e}")
        return ABORT
    history.say(f"  {sha[:12]}: {line}")
    return SKIP if verdict is None else (BAD if verdict else GOOD)


def cmd_find(args):
    try:
        good = history.git("rev-parse", "--verify", f"{args.good}^{{commit}}")
        bad = history.git("rev-parse", "--verify", f"{args.bad}^{{commit}}")
    except subprocess.CalledProcessError:
        history.die("GOOD and BAD must be commits")
    between = history.git("rev-list", "--first-parent", "--reverse", f"{good}..{bad}").split()
    if not between or between[-1] != bad:
        history.die(f"BAD {args.bad} is not a first-parent descendant of GOOD {args.good}")
    _lock = history.take_lock()  # held until exit; the steps run under it
    build = history.builder(args.jobs)
    bench = args.benchmark
    gbin = _good_binary(build, good, bench)
    log_dir = os.path.join(history.CACHE, "find")
    os.makedirs(log_dir, exist_ok=True)
    history.say(f"find: {bench} between GOOD {good[:12]} and BAD {bad[:12]}: {len(between)} commits, "
                f"~{math.ceil(math.log2(max(2, len(between))))} steps; the gate's test (threshold {args.threshold}%)")
    try:
        verdict, line = slower(build, gbin, bad, bench, args.threshold, log_dir)
    except gate.GateError as e:
        history.die(f"the gate failed on BAD {bad[:12]}: {e}")
    history.say(f"  {bad[:12]}: {line}")
    if not verdict:
        history.say(f"BAD {bad[:12]} is not slower than GOOD by the gate's test: nothing to bisect.")
        return 1
    if len(between) == 1:
        culprit, candidates = bad, []
    else:
        build.checkout(good) if not os.path.exists(os.path.join(build.wt, ".git")) else None
        step = [PYTHON, os.path.join(ROOT, "scripts", "bench-history"), "bisect-step", good, bench,
                "--threshold", str(args.threshold), "--jobs", str(args.jobs)]
        result = run_bisect(build.wt, good, bad, step, env=dict(os.environ, PGVAR_HISTORY_CACHE=history.CACHE),
                            echo=lambda l: print(l, flush=True) if l.startswith("bench-history:") else None)
        culprit, candidates = result["culprit"], result["candidates"]
        if culprit is None and not candidates:
            sys.stdout.write(result["output"])
            history.die("git bisect run did not finish (a step failed; its log is above)")
    if culprit:
        history.say(f"first slower commit: {culprit[:12]} {history.git('log', '-1', '--format=%s', culprit)[:100]}")
    else:
        history.say(f"first slower commit: one of {', '.join(c[:12] for c in candidates)} (the others could not "
                    "be tested: no pgvar_bench or no such benchmark)")
    history.say(f"gate logs in {log_dir}")
    return 0
