#!/usr/bin/env python3
"""The numpy baseline: the work of one sweep cell, written as a careful user would
write it in vectorised numpy, and `pgvar sweep` on the same cell, end to end, in one session.

    scripts/numpy_reference.py [--build DIR] [--rounds N] [--threads T] [--json FILE]

The cells (the same as scripts/sweep-vs-bench's):
  bandit  K = 10, means 0 .. 0.9, stddev 1, uniform softmax, N = 64, loo, R = 1 000 000
  chain   n = 5, H = 20, slip 0.2, rewards 0 / 10 / 2, uniform softmax, N = 64, none, R = 65 536

Both sides compute every replicate's batch estimate and from them the mean gradient and the
trace of the estimates' covariance (what a cell reports). numpy draws from its default PCG64
generator in chunks of replicates, so that the arrays fit the cache levels and the loop over
chunks costs nothing. pgvar's time is the wall clock of the whole `pgvar sweep` process (start-up,
config, truths, the group, verdicts, the report file). Rounds alternate the two sides; each side's
figure is its median over the rounds. Prints one line per env: the two rates and their ratio.
"""
import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

K, BANDIT_N, BANDIT_R = 10, 64, 1_000_000
CHAIN = dict(states=5, slip=0.2, step_reward=0.0, large=10.0, small=2.0, horizon=20)
CHAIN_N, CHAIN_R = 64, 65_536
CHUNK_EPISODES = 1 << 16


def bandit_numpy(rng):
    """The loo estimate of each batch; returns (mean gradient, tr Cov, samples)."""
    means = 0.1 * np.arange(K)
    pi = np.full(K, 1.0 / K)
    cum = np.cumsum(pi)
    cum[-1] = 1.0
    chunk = CHUNK_EPISODES // BANDIT_N
    total = np.zeros(K)
    gram = np.zeros((K, K))
    for start in range(0, BANDIT_R, chunk):
        r = min(chunk, BANDIT_R - start)
        arms = np.searchsorted(cum, rng.random((r, BANDIT_N)), side="right")
        rewards = means[arms] + rng.standard_normal((r, BANDIT_N))
        loo = (rewards.sum(axis=1, keepdims=True) - rewards) / (BANDIT_N - 1)
        w = (rewards - loo) / BANDIT_N
        # g[r, k] = sum_i (1[a_i = k] - pi_k) w_i
        g = np.bincount((arms + K * np.arange(r)[:, None]).ravel(), weights=w.ravel(),
                        minlength=r * K).reshape(r, K)
        g -= pi * w.sum(axis=1, keepdims=True)
        total += g.sum(axis=0)
        gram += g.T @ g
    mean = total / BANDIT_R
    cov = gram / BANDIT_R - np.outer(mean, mean)
    return mean, np.trace(cov) * BANDIT_R / (BANDIT_R - 1), BANDIT_R * BANDIT_N


def chain_numpy(rng):
    """The full-return estimate without a baseline; returns (mean, tr Cov, env steps)."""
    n, h = CHAIN["states"], CHAIN["horizon"]
    p = 2 * n
    pi = np.full((n, 2), 0.5)
    chunk = CHUNK_EPISODES // CHAIN_N
    total = np.zeros(p)
    gram = np.zeros((p, p))
    for start in range(0, CHAIN_R, chunk):
        r = min(chunk, CHAIN_R - start)
        e = r * CHAIN_N
        state = np.zeros(e, dtype=np.int64)
        ret = np.zeros(e)
        counts = np.zeros((e, p))  # visits of (s, a) per episode
        rows = np.arange(e)
        for _ in range(h):
            action = (rng.random(e) < pi[state, 1]).astype(np.int64)
            counts[rows, 2 * state + action] += 1.0
            applied = np.where(rng.random(e) <= CHAIN["slip"], 1 - action, action)
            at_end = state == n - 1
            ret += np.where(applied == 0, CHAIN["small"],
                            np.where(at_end, CHAIN["large"], CHAIN["step_reward"]))
            state = np.where(applied == 0, 0, np.where(at_end, state, state + 1))
        # score sum per episode: counts(s, a) - pi(a|s) * visits(s)
        visits = counts[:, 0::2] + counts[:, 1::2]
        score = counts - np.repeat(visits, 2, axis=1) * pi.ravel()
        g = (score * ret[:, None]).reshape(r, CHAIN_N, p).mean(axis=1)
        total += g.sum(axis=0)
        gram += g.T @ g
    mean = total / CHAIN_R
    cov = gram / CHAIN_R - np.outer(mean, mean)
    return mean, np.trace(cov) * CHAIN_R / (CHAIN_R - 1), CHAIN_R * CHAIN_N * h


def sweep_config(env):
    if env == "bandit":
        return {"seed": 1, "replicates": BANDIT_R, "batch_sizes": [BANDIT_N],
                "baselines": ["loo"],
                "envs": [{"name": "bandit", "means": [0.1 * a for a in range(K)], "stddev": 1.0}]}
    return {"seed": 1, "replicates": CHAIN_R, "batch_sizes": [CHAIN_N], "baselines": ["none"],
            "envs": [dict(name="chain", **CHAIN)]}


def pgvar_rate(binary, env, threads, tmp):
    """Units of work (samples for the bandit, env steps for the chain) per wall second."""
    cfg = os.path.join(tmp, f"{env}.json")
    out = os.path.join(tmp, f"{env}-report.json")
    with open(cfg, "w") as f:
        json.dump(sweep_config(env), f)
    start = time.perf_counter()
    subprocess.run([binary, "sweep", cfg, "--out", out, "--threads", str(threads), "--quiet"],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    cell = json.load(open(out))["cells"][0]
    work = cell["throughput"]["steps_per_second"] * cell["throughput"]["seconds"]
    return work / wall, cell["variance"]["total"]


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(os.path.dirname(__file__), "..", "build"))
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json")
    args = ap.parse_args()
    binary = os.path.join(args.build, "pgvar")
    if not os.access(binary, os.X_OK):
        sys.exit(f"numpy_reference: no pgvar at {binary} (build first: scripts/test)")
    rng = np.random.default_rng(1)
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for env, run in (("bandit", bandit_numpy), ("chain", chain_numpy)):
            ours, theirs = [], []
            for k in range(args.rounds):
                for side in (("pgvar", "numpy") if k % 2 == 0 else ("numpy", "pgvar")):
                    if side == "pgvar":
                        rate, total_pgvar = pgvar_rate(binary, env, args.threads, tmp)
                        ours.append(rate)
                    else:
                        start = time.perf_counter()
                        _, total_numpy, work = run(rng)
                        theirs.append(work / (time.perf_counter() - start))
            a, b = statistics.median(ours), statistics.median(theirs)
            # The two sides estimate the same single-batch total variance: a check that numpy
            # does the same work (they agree to a few per cent at these replicate counts).
            results[env] = {"pgvar_per_second": a, "numpy_per_second": b, "ratio": a / b,
                            "pgvar_total_variance": total_pgvar, "numpy_total_variance": total_numpy}
            unit = "samples" if env == "bandit" else "env steps"
            print(f"{env:7s} pgvar sweep ({args.threads} threads) {a / 1e6:7.1f} M {unit}/s   "
                  f"numpy {b / 1e6:6.2f} M/s   ratio {a / b:5.1f}x   "
                  f"(total variance {total_pgvar:.4g} vs {total_numpy:.4g})")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=1)


if __name__ == "__main__":
    main()
