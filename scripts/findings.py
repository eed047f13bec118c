#!/usr/bin/python3
"""The study's findings (results/FINDINGS.md), computed from a report, so that every number there
comes from it.

    scripts/findings.py results/sweep-default.json

Prints Markdown bullets. scripts/check-docs checks that results/FINDINGS.md holds exactly this text.
Only the standard library is used; the report is checked against its schema first
(scripts/report_schema.py).
"""
import math
import sys

from report_columns import axis_tags, column
from report_schema import load_report


class Report:
    def __init__(self, path):
        self.report = load_report(path, "findings.py")
        self.cells = self.report["cells"]

    def find(self, label, n, offset, variant):
        for c in self.cells:
            if (c["label"], c["batch_size"], c["reward_offset"], column(c)) == (label, n, offset, variant):
                return c
        return None

    def labels(self, env, plain=True):
        """The env's labels; plain: only those whose every cell has the estimator axes at their
        defaults (the study's axis blocks have findings of their own)."""
        seen, studies = [], set(c["label"] for c in self.cells if axis_tags(c))
        for c in self.cells:
            if c["env"] == env and c["label"] not in seen and (not plain or c["label"] not in studies):
                seen.append(c["label"])
        return seen

    def where(self, label, n, offset, **fields):
        return [c for c in self.cells if c["label"] == label and c["batch_size"] == n
                and c["reward_offset"] == offset and all(c.get(k) == v for k, v in fields.items())]


def total(c):
    return c["variance"]["total"]


def cut(c):
    """How many times a baseline cuts the variance of its no-baseline twin, with the paired 95%
    interval from the same trajectories (variance.vs_reference), as text."""
    p = (c.get("variance") or {}).get("vs_reference")
    if not p or not p.get("ratio") or not all(p["ratio_ci95"]):
        return ""
    lo, hi = p["ratio_ci95"]
    return " (paired 95%% interval of the cut, on the same trajectories: %s× to %s×)" % (fmt(1 / hi), fmt(1 / lo))


def bias_ratio(c):
    """Projection of the mean estimate on the truth, as a fraction of |grad J|."""
    g = c["truth"]["gradient"]
    g2 = sum(x * x for x in g)
    return sum(m * x for m, x in zip(c["mean_gradient"], g)) / g2


def verdict(c):
    """How the report's family-wise bias test judged the cell."""
    b = c["bias"]
    p = b["test"]["p_value"]
    return "%s, p %s" % ("flagged" if b["significant"] else "not flagged", "—" if p is None else fmt(p))


def decomposition_findings(r, say, n=16):
    """Per env label with a decomposition: the shares with no baseline, what the best state
    baseline removes of Σ_action, and what an ideal action-dependent baseline could still remove."""
    labels = []
    for c in r.cells:
        if isinstance(c["variance"].get("decomposition"), dict) and c["label"] not in labels:
            labels.append(c["label"])
    for label in labels:
        cells = [c for c in r.cells if c["label"] == label and c["batch_size"] == n
                 and isinstance(c["variance"].get("decomposition"), dict)]
        if not cells:
            continue
        rtg = any(c["reward_to_go"] for c in cells)
        offsets = sorted({c["reward_offset"] for c in cells})
        c0 = offsets[0]
        same = [c for c in cells if c["reward_to_go"] == rtg and c["reward_offset"] == c0]
        none = [c for c in same if c["baseline"] == "none"]
        if not none:
            continue
        d = none[0]["variance"]["decomposition"]
        share = lambda d, k: share_pct(d[k] / d["sum"])  # noqa: E731
        method = d["method"] + ("" if d["method"] == "exact" else ", %d outer episodes × %d actions × %d "
                                "continuations" % (d["cost"]["outer_episodes"], d["cost"]["actions"],
                                                   d["cost"]["continuations"]))
        text = ("**Where the variance comes from, %s `%s` (%s):** at N = %d, offset %g, %s, no baseline: "
                "state %s, action %s, trajectory %s, cross-time %s of tr Cov %s"
                % (none[0]["env"], label, method, n, c0, "reward-to-go" if rtg else "full return",
                   share(d, "state"), share(d, "action"), share(d, "trajectory"), share(d, "cross_time"),
                   fmt(d["sum"])))
        if d["method"] != "exact":
            se = math.hypot(d["stderr"]["sum"], none[0]["variance"]["stderr"] or 0)
            text += " (measured total %s: z = %.2f)" % (fmt(total(none[0])), (d["sum"] - total(none[0])) / se)
        hi = [c for c in cells if c["reward_to_go"] == rtg and c["reward_offset"] == offsets[-1]
              and c["baseline"] == "none"]
        if len(offsets) > 1 and hi:
            text += "; at offset %g the action term is %s" % (offsets[-1], share(hi[0]["variance"]["decomposition"], "action"))
        state_baselines = [c for c in same if c["baseline"] != "none"]
        if state_baselines:
            best = min(state_baselines, key=lambda c: c["variance"]["decomposition"]["sum"])
            b = best["variance"]["decomposition"]
            text += (". The best state baseline here, %s, removes %s of Σ_action (%s → %s); what an ideal "
                     "action-dependent baseline could still remove is its own Σ_action, %s of its tr Cov %s"
                     % (best["baseline"], share_pct(1 - b["action"] / d["action"]), fmt(d["action"]),
                        fmt(b["action"]) if abs(b["action"]) > 1e-9 * abs(d["action"]) else "0",
                        share(b, "action"), fmt(b["sum"])))
            if abs(b["action"]) <= 1e-9 * abs(d["action"]):
                text += " (all of it: with two equally likely actions, E[g_t | s, a] is the same for both once b = V_t(s))"
        if d["method"] != "exact":
            # Env steps, not seconds: a checked document holds no figure that changes from run to run
            # (the seconds are in the cells' throughput).
            text += (". Cost: %s env steps, %s× the plain cell group's %s at N = %d"
                     % (fmt(d["cost"]["env_steps"]), fmt(d["cost"]["relative_to_cell_group"]),
                        fmt(d["cost"]["cell_group_env_steps"]), n))
        say(text + ".")


def share_pct(x):
    s = "%.1f%%" % (100 * x)
    return "0.0%" if s == "-0.0%" else s


def pct(x):
    return "%.2g%%" % (100 * x)


def fmt(x):
    if x == 0 or not math.isfinite(x):
        return "%g" % x
    if abs(x) < 1e-3:
        return "%.1e" % x
    if abs(x) >= 1000:
        return "{:,.0f}".format(x)
    return "%.3g" % x


def weighted_loglog_slope(x, y, se):
    """Slope of log y on log x weighted by (y / se)^2, and its standard error, inflated by
    sqrt(chi^2 / (n - 2)) when the points scatter more than their errors say: src/stats/stats.cpp's
    WeightedLogLogSlope, so that the README and `pgvar table` fit alike."""
    lx, ly = [math.log(v) for v in x], [math.log(v) for v in y]
    w = [(v / e) ** 2 for v, e in zip(y, se)]
    sw = sum(w)
    mx = sum(a * b for a, b in zip(w, lx)) / sw
    my = sum(a * b for a, b in zip(w, ly)) / sw
    sxx = sum(a * (b - mx) ** 2 for a, b in zip(w, lx))
    slope = sum(a * (b - mx) * (c - my) for a, b, c in zip(w, lx, ly)) / sxx
    chi2 = sum(a * (c - my - slope * (b - mx)) ** 2 for a, b, c in zip(w, lx, ly))
    return slope, math.sqrt(max(1.0, chi2 / (len(x) - 2)) / sxx)


def lqr_findings(r, say):
    """The offset at a fixed horizon, and the variance against the horizon."""
    by_horizon = {}
    for c in r.cells:
        if c["env"] == "lqr":
            by_horizon.setdefault(c["env_params"]["horizon"], c["label"])
    for label in r.labels("lqr"):
        cells = [r.find(label, 16, c, "none") for c in (0, 10, 100)]
        if not all(cells):
            continue
        g = [c["truth"]["gradient"] for c in cells]
        moved = max(math.sqrt(sum((a - b) ** 2 for a, b in zip(gi, g[0]))) for gi in g) / \
            math.sqrt(sum(a * a for a in g[0]))
        h = cells[0]["env_params"]["horizon"]
        say("**The offset moves no gradient, lqr `%s` (H = %d, exact truth):** ∇J is the same at offsets "
            "0, 10 and 100 (largest relative difference %s) while J moves by c·H (%s → %s): with no early "
            "termination cH is a constant. Measured with no baseline at N = 16: max_z %s, %s, %s against "
            "the exact ∇J (%s; %s; %s), and the total variance grows %s → %s → %s (%s× at offset 100)."
            % (label, h, fmt(moved), fmt(cells[0]["truth"]["objective"]), fmt(cells[2]["truth"]["objective"]),
               *(fmt(c["bias"]["max_z"]) for c in cells), *(verdict(c) for c in cells),
               *(fmt(total(c)) for c in cells), fmt(total(cells[2]) / total(cells[0]))))
        v = r.find(label, 16, 100, "value+rtg")
        if v:
            say("**The exact value baseline undoes the offset, lqr `%s`:** at N = 16 and offset 100, "
                "reward-to-go with V_t(x) has total variance %s (exact %s), against %s with no baseline."
                % (label, fmt(total(v)), fmt(v["variance"]["exact_total"]),
                   fmt(total(r.find(label, 16, 100, "none+rtg")))))
        break
    if len(by_horizon) >= 3:
        hs = sorted(by_horizon)
        parts = []
        for variant, name in (("none", "full return"), ("none+rtg", "reward-to-go")):
            cells = [r.find(by_horizon[h], 1, 0, variant) for h in hs]
            if not all(cells):
                return
            slope, se = weighted_loglog_slope(hs, [total(c) for c in cells],
                                              [c["variance"]["stderr"] for c in cells])
            exact = [c["variance"]["exact_total"] for c in cells]
            local = ""
            if all(exact):  # the exponent between neighbouring horizons, from the exact totals
                local = "; exact, between neighbouring horizons: " + ", ".join(
                    "%.2f" % (math.log(exact[i + 1] / exact[i]) / math.log(hs[i + 1] / hs[i]))
                    for i in range(len(hs) - 1))
            parts.append("%s %s (fitted exponent %.2f ± %.2f%s)"
                         % (name, " → ".join(fmt(total(c)) for c in cells), slope, se, local))
        say("**Variance against the horizon, lqr (N = 1, offset 0, no baseline, H = %s):** total variance %s. "
            "The growth slows with H: the closed loop is stable, so the state shrinks along the episode, "
            "and with it the later rewards and the K components of the score."
            % (", ".join(str(h) for h in hs), "; ".join(parts)))


def estimator_findings(r, say):
    """The estimator axes' study blocks: GAE, an estimator discount, normalisation, all_action."""
    n = 16
    for label in [l for l in r.labels("chain", plain=False) if l.endswith("-gae")] + \
            [l for l in r.labels("cartpole", plain=False) if l.endswith("-gae")]:
        parts = []
        for b in ("value", "fitted_value", "time"):
            cells = sorted([c for c in r.where(label, n, 0, baseline=b) if c.get("gae_lambda") is not None],
                           key=lambda c: -c["gae_lambda"])
            if not cells:
                continue
            g = math.sqrt(sum(x * x for x in cells[0]["truth"]["gradient"]))
            first = next((c for c in cells if c["bias"]["significant"]), None)
            span = "variance %s at λ = %g → %s at λ = %g" % (
                fmt(total(cells[0])), cells[0]["gae_lambda"], fmt(total(cells[-1])), cells[-1]["gae_lambda"])
            if first is None:
                exact = [c["truth_of_estimator"]["bias_norm"] / g for c in cells if c.get("truth_of_estimator")]
                parts.append("%s: no λ down to %g flagged%s; %s" % (
                    b, cells[-1]["gae_lambda"],
                    " (exact bias at most %s of ‖∇J‖)" % pct(max(exact)) if exact else "", span))
            else:
                t = first.get("truth_of_estimator")
                parts.append("%s: flagged from λ = %g down (bias %s of ‖∇J‖%s, angle %s° ± %s°); %s" % (
                    b, first["gae_lambda"], pct(first["bias"]["norm"] / g),
                    ", exact %s" % pct(t["bias_norm"] / g) if t else "",
                    fmt(first["bias"]["angle_deg"]), fmt(first["bias"]["angle_stderr_deg"]), span))
        if parts:
            say("**GAE(λ), `%s`, N = %d, offset 0, λ from 1 down:** %s." % (label, n, "; ".join(parts)))
    for label in [l for l in r.labels("chain", plain=False) + r.labels("cartpole", plain=False)
                  if l.endswith("-disc")]:
        cells = r.where(label, n, 0, baseline="none")
        own = cells[0]["env_params"].get("discount", 1.0) if cells else 1.0
        parts = []
        for disc in sorted({c["estimator_discount"] for c in cells if c["estimator_discount"] != own}, reverse=True):
            for w in ("textbook", "common"):
                c = next((c for c in cells if c["estimator_discount"] == disc and c["discount_weighting"] == w
                          and not c["normalize_advantages"]), None)
                if c:
                    parts.append("γ′ = %g %s: angle %s° ± %s° (noise alone %s°), %s" % (
                        disc, w, fmt(c["bias"]["angle_deg"]), fmt(c["bias"]["angle_stderr_deg"]),
                        fmt(c["bias"]["angle_noise_deg"]), verdict(c)))
        if parts:
            say("**Discounting an undiscounted task, `%s`, N = %d, offset 0 (no baseline, reward-to-go):** %s."
                % (label, n, "; ".join(parts)))
        plain = next((c for c in cells if c["estimator_discount"] == own and c["discount_weighting"] == "textbook"
                      and not c["normalize_advantages"]), None)
        normed = next((c for c in cells if c["estimator_discount"] == own and c["discount_weighting"] == "textbook"
                       and c["normalize_advantages"]), None)
        if plain and normed:
            d = normed["bias"]["angle_deg"] - plain["bias"]["angle_deg"]
            se = math.hypot(normed["bias"]["angle_stderr_deg"], plain["bias"]["angle_stderr_deg"])
            g = math.sqrt(sum(x * x for x in plain["truth"]["gradient"]))
            m = math.sqrt(sum(x * x for x in normed["mean_gradient"]))
            nb = normed["bias"]
            bent = nb["angle_deg"] - nb["angle_noise_deg"] > 4 * nb["angle_stderr_deg"]
            say("**Normalised advantages, `%s`, N = %d, offset 0:** the mean estimate's norm is %s× ‖∇J‖ "
                "(%s); its angle to ∇J is %s° ± %s° (Monte Carlo noise alone: %s°) against %s° ± %s° "
                "(noise %s°) unnormalised, difference %s° ± %s°: %s; total variance %s → %s."
                % (label, n, fmt(m / g), verdict(normed), fmt(nb["angle_deg"]), fmt(nb["angle_stderr_deg"]),
                   fmt(nb["angle_noise_deg"]), fmt(plain["bias"]["angle_deg"]),
                   fmt(plain["bias"]["angle_stderr_deg"]), fmt(plain["bias"]["angle_noise_deg"]), fmt(d), fmt(se),
                   "the direction bends (angle above its noise by more than 4 standard errors)" if bent
                   else "no bend beyond the noise (angle within 4 standard errors of its noise level)",
                   fmt(total(plain)), fmt(total(normed))))
    for label in [l for l in r.labels("chain", plain=False) if l.endswith("-aa")]:
        for offset in (0, 100):
            cells = r.where(label, n, offset)
            aa = next((c for c in cells if c.get("estimator") == "all_action"), None)
            sf = [c for c in cells if c.get("estimator") != "all_action" and not c["bias"]["significant"]]
            if aa and sf:
                best = min(sf, key=total)
                say("**All-action floor, `%s`, N = %d, offset %g:** the best score-function variant, %s, has "
                    "total variance %s, %s× the all-action estimator's %s (no baseline: %s×)."
                    % (label, n, offset, column(best), fmt(total(best)), fmt(total(best) / total(aa)),
                       fmt(total(aa)),
                       fmt(next(total(c) for c in cells if column(c) == "none+rtg") / total(aa))))
    with_truth = [c for c in r.cells if c.get("truth_of_estimator") and c["truth_of_estimator"]["max_z"] is not None]
    if with_truth:
        z = [c["truth_of_estimator"]["max_z"] for c in with_truth]
        biased = [c for c in with_truth if c["truth_of_estimator"]["bias_norm"] >
                  1e-9 * (1 + math.sqrt(sum(x * x for x in c["truth"]["gradient"])))]
        say("**truth_of_estimator (chain, exact E[ĝ] by dynamic programming):** %d cells have it, %d of them "
            "exactly biased; the Monte Carlo mean is within 4 standard errors of it in every component in "
            "%d (largest |z| over components %s, the largest of about 10 components a cell)."
            % (len(with_truth), len(biased), sum(x <= 4 for x in z), fmt(max(z))))


def main():
    r = Report(sys.argv[1])
    lines = []

    def say(text):
        lines.append("- " + text)

    for label in r.labels("bandit"):
        a, b = r.find(label, 16, 100, "none"), r.find(label, 16, 100, "loo")
        if a and b:
            say("**Offset trap, bandit `%s`:** at N = 16 and offset 100, no baseline has total variance "
                "%s, loo %s: loo cuts it by %s×%s. At offset 0 the two are %s and %s."
                % (label, fmt(total(a)), fmt(total(b)), fmt(total(a) / total(b)), cut(b),
                   fmt(total(r.find(label, 16, 0, "none"))), fmt(total(r.find(label, 16, 0, "loo")))))
        for n in (2, 4):
            c = r.find(label, n, 0, "batch_mean")
            if c:
                say("**batch_mean is biased, bandit `%s`:** at N = %d its mean estimate is %s of ∇J "
                    "along ∇J (theory (N−1)/N = %s; %s)."
                    % (label, n, fmt(bias_ratio(c)), fmt((n - 1) / n), verdict(c)))
        c = r.find(label, 2, 0, "optimal_batch")
        if c:
            say("**optimal_batch, bandit `%s`:** at N = 2 its mean estimate is %s of ∇J (%s), "
                "against %s for the oracle's b* (%s)."
                % (label, fmt(bias_ratio(c)), verdict(c),
                   fmt(bias_ratio(r.find(label, 2, 0, "optimal"))),
                   verdict(r.find(label, 2, 0, "optimal"))))

    for label in r.labels("chain"):
        full, rtg = r.find(label, 16, 0, "none"), r.find(label, 16, 0, "none+rtg")
        if full and rtg:
            say("**Reward-to-go, chain `%s`:** at N = 16, offset 0, reward-to-go has %s× the total "
                "variance of the full return (%s vs %s; exact %s)."
                % (label, fmt(total(rtg) / total(full)), fmt(total(rtg)), fmt(total(full)),
                   fmt(rtg["variance"]["exact_total"] / full["variance"]["exact_total"])))
        for b in ("loo+rtg", "time+rtg", "value+rtg"):
            a, c = r.find(label, 16, 100, "none+rtg"), r.find(label, 16, 100, b)
            if a and c:
                say("**Offset 100, chain `%s`, N = 16:** %s cuts the total variance of reward-to-go "
                    "by %s× (%s → %s)%s." % (label, b.split("+")[0], fmt(total(a) / total(c)),
                                            fmt(total(a)), fmt(total(c)), cut(c)))
        c = r.find(label, 2, 0, "fitted_value_same_batch+rtg")
        d = r.find(label, 2, 0, "fitted_value+rtg")
        if c and d:
            say("**Fitting the baseline on the scored batch, chain `%s`:** at N = 2 the same-batch fit "
                "gives %s of ∇J along ∇J (%s); the fit on an independent batch gives %s (%s)."
                % (label, fmt(bias_ratio(c)), verdict(c), fmt(bias_ratio(d)), verdict(d)))
        a, c = r.find(label, 64, 0, "none"), r.find(label, 64, 0, "value+rtg")
        if a and c:
            say("**Gradient noise scale, chain `%s`:** B = tr Cov₁/‖∇J‖² is %s episodes with no "
                "baseline and %s with reward-to-go and the exact value baseline."
                % (label, fmt(a["noise_scale"]), fmt(c["noise_scale"])))

    for label in r.labels("cartpole"):
        a = r.find(label, 16, 0, "none+rtg")
        b = r.find(label, 16, 0, "time+rtg")
        if a and b:
            say("**Cart-pole `%s` (reference truth):** at N = 16, the time baseline cuts the total "
                "variance of reward-to-go by %s× (%s → %s)%s; relative variance %s → %s."
                % (label, fmt(total(a) / total(b)), fmt(total(a)), fmt(total(b)), cut(b),
                   fmt(a["relative_variance"]), fmt(b["relative_variance"])))
        offsets = sorted({c["reward_offset"] for c in r.cells if c["label"] == label})
        if len(offsets) > 1:
            c0, c1 = r.find(label, 16, offsets[0], "none+rtg"), r.find(label, 16, offsets[-1], "none+rtg")
            if c0 and c1:
                say("**An offset changes the cart-pole's objective:** J is %s at offset %g and %s at "
                    "offset %g (J_c = (1 + c)·E[T]): early termination makes the offset part of the "
                    "objective, not just noise."
                    % (fmt(c0["truth"]["objective"]), offsets[0], fmt(c1["truth"]["objective"]), offsets[-1]))

    lqr_findings(r, say)
    decomposition_findings(r, say)
    estimator_findings(r, say)

    exact = [c for c in r.cells if c["variance"].get("exact_total") is not None and c["variance"].get("stderr")]
    if exact:
        z = [abs(total(c) - c["variance"]["exact_total"]) / c["variance"]["stderr"] for c in exact]
        say("**Agreement with closed forms:** %d cells have an exact total variance; the Monte Carlo "
            "value is within 2 standard errors of it in %d (%.0f%%), within 4 in %d; the largest "
            "|z| is %s." % (len(z), sum(x <= 2 for x in z), 100.0 * sum(x <= 2 for x in z) / len(z),
                            sum(x <= 4 for x in z), fmt(max(z))))
    meta = r.report["meta"]
    bt = meta["bias_test"]
    known_biased = ("batch_mean", "optimal_batch", "fitted_value_same_batch")
    flagged = [c for c in r.cells if c["bias"]["significant"]]

    def biased_by_construction(c):
        if c["baseline"] in known_biased or c.get("normalize_advantages"):
            return True
        if c.get("estimator") == "all_action":
            return False
        disc = c.get("estimator_discount")
        if disc is not None and disc != c["env_params"].get("discount", 1.0):
            return True
        if c.get("discount_weighting") == "common" and c["env_params"].get("discount", 1.0) != 1.0:
            return True
        lam = c.get("gae_lambda")
        return lam is not None and lam < 1 and c["baseline"] != "value"
    false = [c for c in flagged if not biased_by_construction(c)]
    inconclusive = [c for c in r.cells if c["bias"]["test"]["p_value"] is None]
    say("**Bias verdicts:** Holm's test over the %d tested cells at family-wise α = %g flags %d: "
        "%d of them variants biased by construction (%s; GAE λ < 1 with a fitted or state-blind V, γ′ < 1, normalised advantages), %d of the unbiased ones. %d cells have no "
        "p-value (inconclusive)."
        % (bt["tests"], bt["alpha"], len(flagged), len(flagged) - len(false), ", ".join(known_biased),
           len(false), len(inconclusive)))
    for env in ("bandit", "chain", "cartpole", "lqr"):
        d = sorted(c["bias"]["detectable"] for c in r.cells
                   if c["env"] == env and c["bias"]["detectable"] is not None and not c["bias"]["significant"])
        if d:
            say("**What \"not flagged\" means, %s:** at this report's R, a bias along ∇J is detected "
                "with power 0.8 once it reaches %s of ‖∇J‖ in the median unflagged cell (%s to %s)."
                % (env, pct(d[len(d) // 2]), pct(d[0]), pct(d[-1])))
    # Its wall clock and machine are in meta, not here: they change from run to run.
    say("**The sweep itself:** %d cells (and %d skipped); its time and machine are in the report's `meta`."
        % (len(r.cells), len(r.report["skipped"])))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
