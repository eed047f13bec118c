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



def no_fit_reason(c):
    """Why a budget block has no B_crit: the fit needs 3 batch sizes that reached the target, and
    episodes that grow with N (a positive slope and intercept)."""
    reached = sum(p["episodes_to_target_median"] is not None for p in c["per_batch_size"])
    if reached < 3:
        return "— (only %d batch sizes reached the target; the fit needs 3)" % reached
    return "— (the %d batch sizes that reached the target do not fit S_min (N + B_crit) with both positive)" % reached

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
    b = find(default, "bandit10", 0, "loo")
    if b and b["curve"]["entropy_mean"][0] is not None:
        say("**Entropy, bandit10 (loo, offset 0):** the softmax sharpens from %s (log 10) to %s nats over %d iterations."
            % (fmt(b["curve"]["entropy_mean"][0]), fmt(b["curve"]["entropy_mean"][-1]), b["iterations"]))

    bud = budget["budget"]
    for c in bud["critical_batch"]:
        fit = c["critical_batch_fit"]
        b0 = c["noise_scale_start"]["value"]
        pts = ", ".join("%d: %s" % (p["batch_size"], fmt(p["episodes_to_target_median"])) for p in c["per_batch_size"])
        ratio = "" if not fit or not b0 else " (%s× B)" % fmt(fit["critical_batch"] / b0)
        say("**Critical batch size, %s %s (budget %s episodes, the best of its learning rates at each N):** "
            "median episodes to target by N %s; fewest at N = %s; fitted E(N) = S_min (N + B_crit) gives B_crit = %s%s, "
            "against the noise scale B = %s at θ₀."
            % (c["label"], c["variant"], fmt(bud["episodes"]), pts, c["fewest_episodes_batch_size"],
               fmt(fit["critical_batch"]) if fit else no_fit_reason(c), ratio, fmt(b0)))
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
    parts, ratios = [], []
    for c in budget["budget"]["critical_batch"]:
        fit = c["critical_batch_fit"]
        parts.append("%s %s B_crit %s against B = %s" % (c["label"], c["variant"],
                                                         fmt(fit["critical_batch"]) if fit else "—",
                                                         fmt(c["noise_scale_start"]["value"])))
        if fit and c["noise_scale_start"]["value"]:
            ratios.append(fit["critical_batch"] / c["noise_scale_start"]["value"])
    spread = ("none fitted" if not ratios else "%s" % fmt(ratios[0]) if len(ratios) == 1
              else "from %s to %s" % (fmt(min(ratios)), fmt(max(ratios))))
    say("**Critical batch size** at %s episodes (fitted E(N) = S_min (N + B_crit)): %s; B_crit/B %s."
        % (fmt(budget["budget"]["episodes"]), "; ".join(parts), spread))


if __name__ == "__main__":
    main()
