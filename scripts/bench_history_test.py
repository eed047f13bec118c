#!/usr/bin/python3
"""The change-point detector of scripts/bench-history (pgvar_tools/history.py) on synthetic histories with known steps.

Each case draws SEEDS histories of N = 50 commits, log-normal noise of SIGMA = 1% a commit (a
quiet machine; on this shared 2-CPU VM under other builds a commit's ratio scatters by 1-5%, see
results/bench/README.md, and one case runs pure noise at 3%),
injects the steps, and runs the detector exactly as `bench-history detect` does (the history
records go through detect()). A rate is asserted against its bound with binomial slack: a
detector whose true rate equals the bound passes with probability 0.999, so the test fails
only when the rate is really worse than the bound.

Where the bounds come from (the detector's arithmetic, not this test's results):
- The fit takes k segments over 1 only if ln(C_1) - ln(C_k) >= beta (k - 1), beta = 4 ln(n)/n
  = 0.31 at n = 50: a step must cut the L1 cost by 1 - exp(-beta) = 27%. With noise sigma the
  one-segment cost is ~0.8 sigma n = 40 sigma, so a step of size d with m commits after it is
  fitted once m (d - 0.8 sigma) >~ 0.37 x 40 sigma (the cost it adds to one segment against
  the 27% to be saved): d = 10 sigma needs m >= 2, d = 5 sigma m >= 4. The detection cases
  put >= 5 commits after a 10% step (2.5x what it needs): the bound is 95% detection.
- An alarm needs a fitted level change > 5% = 5 sigma and z >= 3. Pure noise rarely passes
  the 27% cost cut at all, and then with a small level change: the bound on false alarms is
  1% of histories, and 5% for any listed step.
- A 3% step (< threshold) is listed but must not fail: its fitted size exceeds 5% only if the
  segment medians err by 2% = 4.5 standard errors of the level change with >= 10 commits
  after (se = 1.25 sigma sqrt(1/40 + 1/10) = 0.44 sigma): bound 1%.
- The newest commit alone, one run: provisional by rule (exit 1 marked so; `run` measures it
  again); a +25% single point is fitted (m_min = 0.7 < 1): bound 95%.
  Merged runs keep the minimum, so a hiccup measured again at the usual level vanishes (bound
  1%), and a real +25% step measured twice is fitted with m = 1 (m_min = 0.7): bound 95%.
- Instruction counts: noise 0.01%, step 3% > 2% threshold: any step of 300 sigma is fitted
  with m = 1 (the newest commit alone): bound 99% detection; no false alarm on noise (1%).
Run: /usr/bin/python3 scripts/bench_history_test.py  (ctest: bench_history_detector).
"""

import io
import math
import os
import sys
import time

import numpy as np
from scipy.stats import binom

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
from pgvar_tools import history as bh  # noqa: E402

N = 50
SIGMA = 0.01
PROVISIONAL = []  # per history of the last case: the provisional slowdowns detect() listed
CONFIRMED = []  # and the confirmed ones
SEEDS = int(os.environ.get("BENCH_HISTORY_TEST_SEEDS", "150"))


def history(levels, sigma, rng, metric="ratio", name="BM_Synthetic"):
    """History records with the benchmark's value exp(level + noise) at each commit."""
    recs = []
    for i, lv in enumerate(levels):
        v = math.exp(lv + sigma * rng.standard_normal())
        if metric == "ir":
            v = round(v * 1e9)
        recs.append(dict(commit=f"{i:040x}", position=i, commit_date=f"2026-01-01T00:00:{i:02d}",
                         run_date="x", runs=1, machine=dict(id="synthetic"), reference=dict(hash="r"),
                         benchmarks={name: {"ratio_min" if metric == "ratio" else metric: v}}))
    return recs


def run_case(levels_fn, sigma=SIGMA, metric="ratio", second_run=None):
    """Over SEEDS histories: (alarms, list of (injected steps, detected steps)). second_run:
    the newest commit is measured again, at level second_run(levels)[-1]."""
    alarms, found = 0, []
    PROVISIONAL.clear()
    CONFIRMED.clear()
    for seed in range(SEEDS):
        rng = np.random.default_rng(seed)
        levels, injected = levels_fn(rng)
        recs = history(levels, sigma, rng, metric)
        if second_run is not None:
            again = history(second_run(levels), sigma, rng, metric)[-1]
            again["run_date"] = "y"
            recs.append(again)
        regs, analyses = bh.detect(recs, out=io.StringIO(), quiet=True)
        alarms += bool(regs) or bool(bh.detect.provisional)  # what exits 1
        PROVISIONAL.append(list(bh.detect.provisional))
        CONFIRMED.append(list(regs))
        a, = analyses.values()
        found.append((injected, [(st["index"], st["size"]) for st in a["steps"]], regs))
    return alarms, found


def at_most(count, bound, what):
    limit = binom.ppf(0.999, SEEDS, bound)
    ok = count <= limit
    print(f"  {what}: {count}/{SEEDS} = {count / SEEDS:.1%}  (bound <= {bound:.0%}: at most {limit:.0f})"
          f"  {'ok' if ok else 'FAIL'}")
    return ok


def at_least(count, bound, what):
    limit = binom.ppf(0.001, SEEDS, bound)
    ok = count >= limit
    print(f"  {what}: {count}/{SEEDS} = {count / SEEDS:.1%}  (bound >= {bound:.0%}: at least {limit:.0f})"
          f"  {'ok' if ok else 'FAIL'}")
    return ok


def located(injected_at, steps, lo, hi, tol=1):
    return any(abs(i - injected_at) <= tol and lo <= s <= hi for i, s in steps)


def main():
    t0 = time.time()
    ok = True

    print(f"pure noise (N = {N}, sigma = {SIGMA:.0%}):")
    alarms, found = run_case(lambda rng: (np.zeros(N), []))
    ok &= at_most(alarms, 0.01, "false alarms (exit 1)")
    ok &= at_most(sum(bool(st) for _, st, _ in found), 0.05, "histories with any step listed")

    print("pure noise, sigma = 3% (a busy machine; the alarm's z >= 3 holds it back):")
    alarms, _ = run_case(lambda rng: (np.zeros(N), []), sigma=0.03)
    ok &= at_most(alarms, 0.01, "false alarms (exit 1)")

    print("a +10% step at a random commit k in [10, 45] (>= 5 commits after it):")
    def step10(rng):
        k = int(rng.integers(10, 46))
        lv = np.zeros(N)
        lv[k:] = math.log(1.10)
        return lv, [k]
    alarms, found = run_case(step10)
    ok &= at_least(sum(located(inj[0], st, 0.05, 0.16) for inj, st, _ in found), 0.95,
                   "step listed within 1 commit, size 5-16%")
    ok &= at_least(sum(located(inj[0], st, 0.05, 0.16, tol=0) for inj, st, _ in found), 0.90,
                   "step listed at exactly the injected commit")
    ok &= at_least(sum(bool(c) for c in CONFIRMED), 0.95, "regression (exit 1), confirmed")
    ok &= at_least(sum(any(c["index"] == inj[0] for n, m, a in regs for c in a["regression"]["culprits"])
                       for inj, _, regs in found), 0.90, "the culprit named is the injected commit")

    print("a +3% step (below the 5% threshold), k in [10, 40]:")
    def step3(rng):
        k = int(rng.integers(10, 41))
        lv = np.zeros(N)
        lv[k:] = math.log(1.03)
        return lv, [k]
    alarms, found = run_case(step3)
    ok &= at_most(alarms, 0.01, "regression (exit 1)")

    print("a +10% step at k in [5, 25], fixed 10-20 commits later:")
    def fixed(rng):
        k = int(rng.integers(5, 26))
        f = k + int(rng.integers(10, 21))
        lv = np.zeros(N)
        lv[k:f] = math.log(1.10)
        return lv, [k, f]
    alarms, found = run_case(fixed)
    ok &= at_most(alarms, 0.01, "regression (exit 1) after the fix")
    ok &= at_least(sum(located(inj[0], st, 0.05, 0.16) and located(inj[1], st, -0.14, -0.05)
                       for inj, st, _ in found), 0.95, "both steps listed")

    print("creep: +2% a commit over 5 commits from k in [10, 40]:")
    def creep(rng):
        k = int(rng.integers(10, 41))
        lv = np.zeros(N)
        for j in range(5):
            lv[k + j:] += math.log(1.02)
        return lv, [k]
    alarms, found = run_case(creep)
    ok &= at_least(alarms, 0.95, "regression (exit 1)")

    # The limit the BIC rule sets (see the docstring): a step of d fitted once
    # m (d - 0.8 sigma) >~ 0.37 x 0.8 sigma N, i.e. m_min = 0.296 sigma N / (d - 0.8 sigma).
    # Well above m_min it is found, well below it is not (the newest commit alone, m = 1, is the
    # pairwise gate's job).
    for d in (0.06, 0.10):
        m_min = 0.296 * SIGMA * N / (math.log(1 + d) - 0.8 * SIGMA)
        for m, expect in ((max(1, math.floor(0.7 * m_min)), "below"), (math.ceil(1.5 * m_min), "above")):
            if expect == "below" and m >= 0.7 * m_min:
                continue
            def tail(rng, m=m, d=d):
                lv = np.zeros(N)
                lv[N - m:] = math.log(1 + d)
                return lv, [N - m]
            print(f"a +{d:.0%} step with m = {m} commits after it (m_min = {m_min:.1f}):")
            _, found = run_case(tail)
            hits = sum(located(inj[0], st, d / 2, 2 * d) for inj, st, _ in found)
            ok &= (at_least(hits, 0.90, "step listed") if expect == "above"
                   else at_most(hits, 0.10, "step listed (below the limit)"))

    # One measurement of the newest commit cannot tell a slower commit from a slower minute of
    # the machine: alone it is provisional (run measures it again), and counts on two runs.
    print("a machine hiccup: the newest commit measured once, +25%:")
    def hiccup(rng):
        lv = np.zeros(N)
        lv[-1] = math.log(1.25)
        return lv, [N - 1]
    alarms, found = run_case(hiccup)
    ok &= at_most(sum(bool(c) for c in CONFIRMED), 0.01, "confirmed regression on one run")
    ok &= at_least(sum(bool(p) for p in PROVISIONAL), 0.95, "provisional (exit 1, `run` measures it again)")
    print("the same, measured again (a second run, at the usual level: the minimum is kept):")
    alarms, _ = run_case(hiccup, second_run=lambda lv: np.zeros(N))
    ok &= at_most(alarms, 0.01, "regression (exit 1)")
    print("a real +25% step at the newest commit, measured in two runs:")
    alarms, _ = run_case(hiccup, second_run=lambda lv: lv)
    ok &= at_least(sum(bool(c) for c in CONFIRMED), 0.95, "regression (exit 1), confirmed")

    print("instruction counts (noise 0.01%): a +3% step at k in [10, 49] (m >= 1):")
    def ir_step(rng):
        k = int(rng.integers(10, 50))
        lv = np.zeros(N)
        lv[k:] = math.log(1.03)
        return lv, [k]
    alarms, found = run_case(ir_step, sigma=1e-4, metric="ir")
    ok &= at_least(alarms, 0.99, "regression (exit 1)")
    ok &= at_least(sum(located(inj[0], st, 0.02, 0.04, tol=0) for inj, st, _ in found), 0.99,
                   "step listed at exactly the injected commit")
    alarms, found = run_case(lambda rng: (np.zeros(N), []), sigma=1e-4, metric="ir")
    ok &= at_most(alarms, 0.01, "false alarms on noise (exit 1)")

    print(f"{'ok' if ok else 'FAILED'} ({time.time() - t0:.1f} s, {SEEDS} seeds a case)")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
