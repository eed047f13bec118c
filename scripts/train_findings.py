#!/usr/bin/python3
"""The README's training findings, computed from the committed train reports.

    scripts/train_findings.py [--brief] results/train-default.json results/train-budget.json

Prints Markdown bullets; scripts/check-docs checks that src/train/TRAIN_NOTES.md holds exactly this
text, and README.md the --brief one (the offset trap on the bandit, reward-to-go on the chain, the
critical batch size). Only the
standard library. Paired comparisons are by seed: runs of one env, N and seed share their first
batch (src/train/TRAIN_NOTES.md); a seed that never reaches the target counts as later than any that does.
"""
import json
import math
import sys



def splitmix64(state):
    """One step of SplitMix64 (Steele, Lea & Flood 2014): the bootstrap's own generator, so that the
    findings are the same bits on any Python."""
    state = (state + 0x9E3779B97F4A7C15) & 0xFFFFFFFFFFFFFFFF
    z = state
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & 0xFFFFFFFFFFFFFFFF
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & 0xFFFFFFFFFFFFFFFF
    return state, z ^ (z >> 31)


def median(x):
    """src/train/train_report.cpp's Median: +inf counts (a seed that never reached the target)."""
    x = sorted(x)
    n = len(x)
    return x[n // 2] if n % 2 else 0.5 * (x[n // 2 - 1] + x[n // 2])


def line_fit(points):
    """Least squares E = slope·N + intercept over (N, E); B_crit = intercept/slope whatever the
    signs (the report keeps only slope > 0 and intercept > 0). None with fewer than 3 points."""
    if len(points) < 3:
        return None
    mn = sum(n for n, _ in points) / len(points)
    me = sum(e for _, e in points) / len(points)
    sxx = sum((n - mn) ** 2 for n, _ in points)
    slope = sum((n - mn) * (e - me) for n, e in points) / sxx
    intercept = me - slope * mn
    return slope, intercept, intercept / slope if slope else math.inf


class CriticalBatch:
    """A budget block's critical-batch fit, redone from the runs' per-seed iterations to target:
    the best learning rate at each N by the median episodes to target (as the report picks it),
    the fit with one N left out, and a bootstrap over seeds (the seeds of one N resampled together
    for all its learning rates: they share their first batch)."""

    def __init__(self, budget_report, block, resamples=2000, seed=2018):
        runs = [r for r in budget_report["runs"] if r["label"] == block["label"]
                and r["reward_offset"] == block["reward_offset"] and column(r) == block["variant"]]
        self.by_n = {}
        for r in runs:  # report order: the first of equal medians wins, as in the report
            per_seed = [math.inf if k is None else k * r["batch_size"] for k in r["iterations_to_target"]["per_seed"]]
            self.by_n.setdefault(r["batch_size"], []).append((r["learning_rate"], per_seed))
        self.rates = sorted({r["learning_rate"] for r in runs})
        self.points = self.best(lambda n, x: x)
        self.full = line_fit([(n, e) for n, (e, _) in self.points.items() if math.isfinite(e)])
        finite = [(n, e) for n, (e, _) in self.points.items() if math.isfinite(e)]
        self.leave_one_out = [(n, line_fit([p for p in finite if p[0] != n])) for n, _ in finite]
        state, fits = seed, []
        for _ in range(resamples):
            draws = {}
            for n, lrs in sorted(self.by_n.items()):
                k = len(lrs[0][1])
                idx = []
                for _ in range(k):
                    state, z = splitmix64(state)
                    idx.append(z % k)
                draws[n] = idx
            pts = self.best(lambda n, x: [x[i] for i in draws[n]])
            fit = line_fit([(n, e) for n, (e, _) in pts.items() if math.isfinite(e)])
            fits.append(fit[2] if fit and fit[0] > 0 and fit[1] > 0 else None)
        self.resamples = resamples
        self.boot = sorted(b for b in fits if b is not None)

    def best(self, pick):
        """N -> (median episodes to target, learning rate) of the best rate at N."""
        out = {}
        for n, lrs in sorted(self.by_n.items()):
            best = None
            for lr, per_seed in lrs:
                e = median(pick(n, per_seed))
                if best is None or e < best[0]:
                    best = (e, lr)
            out[n] = best
        return out

    def positive(self):
        return self.full is not None and self.full[0] > 0 and self.full[1] > 0

    def supported(self):
        """The linear model holds up: a positive fit, with every N left out and in 95% of the
        resamplings of the seeds."""
        return (self.positive() and all(f and f[0] > 0 and f[1] > 0 for _, f in self.leave_one_out)
                and len(self.boot) >= 0.95 * self.resamples)

    def loo_text(self):
        vals = [(n, f[2]) for n, f in self.leave_one_out if f]
        if not vals:
            return "too few N reached the target to leave one out"
        lo, hi = min(vals, key=lambda v: v[1]), max(vals, key=lambda v: v[1])
        return "leaving one N out moves it from %s (without N = %d) to %s (without N = %d)" % (
            fmt(lo[1]), lo[0], fmt(hi[1]), hi[0])

    def boot_text(self):
        frac = len(self.boot) / self.resamples
        text = "resampling the seeds (%s times) gives a fit with both terms positive in %s" % (
            "{:,}".format(self.resamples), "%.0f%%" % (100 * frac))
        if len(self.boot) >= 40:
            lo = self.boot[int(0.025 * len(self.boot))]
            hi = self.boot[min(len(self.boot) - 1, int(0.975 * len(self.boot)))]
            text += ", B_crit between %s and %s in 95%% of those" % (fmt(lo), fmt(hi))
        return text

    def edge_text(self):
        top = [n for n, (e, lr) in self.points.items() if math.isfinite(e) and lr == self.rates[-1]]
        rates = ", ".join("%g" % x for x in self.rates)
        if not top:
            return "learning rates %s" % rates
        return "learning rates %s, the best at N = %s the largest: the rate is not tuned there" % (
            rates, ", ".join(str(n) for n in top))


def monotone(cb):
    e = [e for _, (e, _) in sorted(cb.points.items()) if math.isfinite(e)]
    return all(a <= b for a, b in zip(e, e[1:]))


def load(path):
    with open(path) as f:
        r = json.load(f)
    if r.get("schema") != "pgvar-train/1":
        print("train_findings.py: %s: not a pgvar-train/1 report" % path, file=sys.stderr)
        sys.exit(2)
    return r


def fmt(x):
    if x is None:
        return "—"
    if x != 0 and (abs(x) >= 1e5 or abs(x) < 1e-3):
        return "%.2g" % x
    return ("%.3g" % x) if abs(x) < 1000 else "{:,.0f}".format(x)


def column(r):
    return r["baseline"] + ("+rtg" if r["reward_to_go"] else "")


def find(report, label, offset, variant, n=None):
    for r in report["runs"]:
        if r["label"] == label and r["reward_offset"] == offset and column(r) == variant and (n is None or r["batch_size"] == n):
            return r
    return None


def censored(r):
    return [math.inf if k is None else k for k in r["iterations_to_target"]["per_seed"]]


def sign_test(a, b):
    """Seeds where a reached the target sooner, later, and the exact two-sided sign-test p."""
    sooner = sum(x < y for x, y in zip(a, b))
    later = sum(x > y for x, y in zip(a, b))
    n, k = sooner + later, min(sooner, later)
    p = 1.0 if n == 0 else min(1.0, 2 * sum(math.comb(n, i) for i in range(k + 1)) / 2 ** n)
    return sooner, later, p


def reach(r):
    t = r["iterations_to_target"]
    frac = "%d/%d seeds" % (round(t["reached_fraction"] * r["seeds"]), r["seeds"])
    if t["mean"] is None:
        return "never (%s)" % frac
    return "%s ± %s iterations (%s)" % (fmt(t["mean"]), fmt(t["ci95"]), frac)


def compare(say, what, a, b, name_a, name_b):
    s, l, p = sign_test(censored(a), censored(b))
    say("%s: %s reaches the target in %s, %s in %s; paired by seed, %s is sooner in %d and later in %d "
        "(sign test p %s)." % (what, name_a, reach(a), name_b, reach(b), name_a, s, l, fmt(p)))


def main():
    args = sys.argv[1:]
    brief = args[:1] == ["--brief"]
    if brief:
        args = args[1:]
    default, budget = load(args[0]), load(args[1])
    lines = []
    say = lambda s: lines.append("- " + s)  # noqa: E731
    if brief:
        brief_findings(default, budget, say)
        print("\n".join(lines))
        return
    envs = {e["label"]: e for e in default["envs"]}

    for label, base in (("bandit10", "loo"), ("chain5", "loo"), ("chain5", "value+rtg")):
        if label not in envs:
            continue
        e = envs[label]
        none = find(default, label, 100, "none+rtg" if base.endswith("+rtg") else "none")
        other = find(default, label, 100, base)
        if none and other:
            compare(say, "**The offset trap in learning, %s (N = %d, offset 100, lr %g, target J = %s: %s of "
                    "the way from J(θ₀) = %s to J* = %s)**" % (label, none["batch_size"], none["learning_rate"],
                                                             fmt(e["target_value"]),
                                                             fmt(default["meta"]["config"]["train"]["target"]),
                                                             fmt(e["objective_start"]), fmt(e["objective_best"])),
                    other, none, base, none["baseline"] + ("+rtg" if none["reward_to_go"] else ""))
            n0, o0 = find(default, label, 0, column(none)), find(default, label, 0, base)
            if n0 and o0:
                say("At offset 0 on %s the same pair: %s %s, %s %s; final J %s ± %s against %s ± %s."
                    % (label, base, reach(o0), column(n0), reach(n0), fmt(o0["final_objective"]["mean"]),
                       fmt(o0["final_objective"]["ci95"]), fmt(n0["final_objective"]["mean"]),
                       fmt(n0["final_objective"]["ci95"])))
    full, rtg = find(default, "chain5", 0, "none"), find(default, "chain5", 0, "none+rtg")
    if full and rtg:
        compare(say, "**Reward-to-go against the full return, chain5 (N = %d, offset 0, no baseline)**"
                % full["batch_size"], rtg, full, "reward-to-go", "the full return")
        say("Final J on chain5 after %d iterations: reward-to-go %s ± %s, full return %s ± %s (B at θ₀ %s against %s)."
            % (full["iterations"], fmt(rtg["final_objective"]["mean"]), fmt(rtg["final_objective"]["ci95"]),
               fmt(full["final_objective"]["mean"]), fmt(full["final_objective"]["ci95"]),
               fmt(rtg["noise_scale_start"]["value"]), fmt(full["noise_scale_start"]["value"])))
    if "cartpole" in envs:
        e = envs["cartpole"]
        for offset in (0, 100):
            a, b = find(default, "cartpole", offset, "loo+rtg"), find(default, "cartpole", offset, "none+rtg")
            if a and b:
                say("**Cart-pole (Monte Carlo J, %d episodes per evaluation), offset %g:** from E[T] = %s, "
                    "final J %s ± %s with loo+rtg and %s ± %s with none+rtg (J* = %s); target %s reached by %s "
                    "and %s." % (e["eval_episodes"], offset, fmt(e["objective_start"]), fmt(a["final_objective"]["mean"]),
                                 fmt(a["final_objective"]["ci95"]), fmt(b["final_objective"]["mean"]),
                                 fmt(b["final_objective"]["ci95"]), fmt(e["objective_best"]), fmt(e["target_value"]),
                                 reach(a), reach(b)))
                if offset:
                    worse = [x for x in (a, b) if x["final_objective"]["mean"] < e["objective_start"]]
                    say("At offset %g the cart-pole's reward is 1 + c = %g every step, so J_c = %g·E[T] and every "
                        "estimate is %g× its offset-0 twin on the same episodes (results/FINDINGS.md): learning "
                        "rate %g here is %g at offset 0, a step-size effect, not variance%s."
                        % (offset, 1 + offset, 1 + offset, 1 + offset, b["learning_rate"],
                           b["learning_rate"] * (1 + offset),
                           "; it is why %s ends below its start" % " and ".join(column(x) for x in worse) if worse else ""))
    b = find(default, "bandit10", 0, "loo")
    if b and b["curve"]["entropy_mean"][0] is not None:
        say("**Entropy, bandit10 (loo, offset 0):** the softmax sharpens from %s (log 10) to %s nats over %d iterations."
            % (fmt(b["curve"]["entropy_mean"][0]), fmt(b["curve"]["entropy_mean"][-1]), b["iterations"]))

    bud = budget["budget"]
    for c in bud["critical_batch"]:
        cb = CriticalBatch(budget, c)
        b0 = c["noise_scale_start"]["value"]
        pts = ", ".join("%d: %s" % (p["batch_size"], fmt(p["episodes_to_target_median"])) for p in c["per_batch_size"])
        along = [p["noise_scale_before_target_median"] for p in c["per_batch_size"]
                 if p["noise_scale_before_target_median"] is not None]
        full = cb.full
        say("**Critical batch size, %s %s (budget %s episodes, the best of its learning rates at each N):** "
            "median episodes to target by N %s; fewest at N = %s. E(N) = S_min (N + B_crit) has episodes grow "
            "with N; here they %s. The least-squares line has slope %s and B_crit = intercept/slope = %s%s; "
            "%s; %s. %s (McCandlish et al. tune the rate at every N). B = %s at θ₀ (%s), but its median along "
            "the curve before the target is %s by N. %s"
            % (c["label"], c["variant"], fmt(bud["episodes"]), pts, c["fewest_episodes_batch_size"],
               "do" if monotone(cb) else "do not (not monotone in N)",
               fmt(full[0]) if full else "—", fmt(full[2]) if full else "—",
               " (the report's fit)" if c["critical_batch_fit"] else " (the report keeps no fit: it needs both positive)",
               cb.loo_text(), cb.boot_text(), cb.edge_text()[0].upper() + cb.edge_text()[1:], fmt(b0),
               c["noise_scale_start"]["source"],
               "%s to %s" % (fmt(min(along)), fmt(max(along))) if along else "—",
               "The data support the linear model." if cb.supported() else
               "The data do not support the linear model, and its B_crit is not compared with B."))
    for r, name in ((default, "train-default"), (budget, "train-budget")):
        # Its wall clock and machine are in meta, not here: they change from run to run.
        say("**The %s run:** %d runs × %d seeds; its time and machine are in the report's `meta`."
            % (name, len(r["runs"]), r["runs"][0]["seeds"]))
    print("\n".join(lines))


def brief_findings(default, budget, say):
    none, loo = find(default, "bandit10", 100, "none"), find(default, "bandit10", 100, "loo")
    if none and loo:
        s, l, p = sign_test(censored(loo), censored(none))
        say("**The offset trap in learning** (bandit10, N = %d, offset 100): loo reaches 90%% of the way to "
            "the best arm in %s, no baseline in %s; loo is sooner in %d paired seeds, later in %d (sign test p %s)."
            % (none["batch_size"], reach(loo), reach(none), s, l, fmt(p)))
    full, rtg = find(default, "chain5", 0, "none"), find(default, "chain5", 0, "none+rtg")
    if full and rtg:
        s, l, p = sign_test(censored(rtg), censored(full))
        say("**Reward-to-go** (chain5, N = %d, offset 0, no baseline): %s against %s for the full return "
            "(sooner in %d seeds, later in %d, p %s); final J %s ± %s against %s ± %s."
            % (full["batch_size"], reach(rtg), reach(full), s, l, fmt(p), fmt(rtg["final_objective"]["mean"]),
               fmt(rtg["final_objective"]["ci95"]), fmt(full["final_objective"]["mean"]),
               fmt(full["final_objective"]["ci95"])))
    parts, supported, edge = [], [], []
    for c in budget["budget"]["critical_batch"]:
        cb = CriticalBatch(budget, c)
        supported.append(cb.supported())
        edge.append(cb.points[max(cb.points)][1] == cb.rates[-1])
        lo = min((f[2], n) for n, f in cb.leave_one_out if f)
        hi = max((f[2], n) for n, f in cb.leave_one_out if f)
        parts.append("%s %s: fewest episodes at N = %s%s, B_crit %s with one N left out, a positive fit in %.0f%% "
                     "of seed resamplings, B = %s at θ₀ but %s to %s along the curve"
                     % (c["label"], c["variant"], c["fewest_episodes_batch_size"],
                        "" if monotone(cb) else " (not monotone in N)", "%s to %s" % (fmt(lo[0]), fmt(hi[0])),
                        100 * len(cb.boot) / cb.resamples, fmt(c["noise_scale_start"]["value"]),
                        fmt(min(p["noise_scale_before_target_median"] for p in c["per_batch_size"])),
                        fmt(max(p["noise_scale_before_target_median"] for p in c["per_batch_size"]))))
    say("**Critical batch size** at %s episodes: the data %s the linear model E(N) = S_min (N + B_crit) "
        "(McCandlish et al. 2018): %s; learning rates %s%s. %s"
        % (fmt(budget["budget"]["episodes"]), "support" if all(supported) else "do not support", "; ".join(parts),
           " and ".join("{%s}" % ", ".join("%g" % x for x in sorted({r["learning_rate"] for r in budget["runs"]
                                                                    if r["label"] == label}))
                        for label in dict.fromkeys(c["label"] for c in budget["budget"]["critical_batch"])),
           ", the best at the largest N the top of the grid" if all(edge) else "",
           "" if all(supported) else "No B_crit is compared with B (src/train/TRAIN_NOTES.md)."))

if __name__ == "__main__":
    main()
