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
from network_findings import network_findings
from tabular_findings import tabular_findings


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


def grad_norm(c):
    return math.sqrt(sum(x * x for x in c["truth"]["gradient"]))


def exactly_biased(c):
    """The exact mean of the estimator (truth_of_estimator) is off ∇J beyond rounding."""
    t = c.get("truth_of_estimator")
    return bool(t) and t["bias_norm"] > 1e-9 * (1 + grad_norm(c))


def verdict(c):
    """How the report's family-wise bias test judged the cell. "Not flagged" carries what it can
    mean: the exact bias where the estimator's exact mean is known, and the detectable bias (the
    bias along ∇J the test finds with power 0.8 at this R)."""
    b = c["bias"]
    p = b["test"]["p_value"]
    text = "%s, p %s" % ("flagged" if b["significant"] else "not flagged", "—" if p is None else fmt(p))
    if b["significant"]:
        return text
    t = c.get("truth_of_estimator")
    if t:
        text += (", exact bias %s of ‖∇J‖" % pct(t["bias_norm"] / grad_norm(c)) if exactly_biased(c)
                 else ", exactly unbiased")
    d = b["detectable"]
    return text + (", detectable bias %s of ‖∇J‖" % pct(d) if d is not None else ", no bias detectable at this R")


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

        def share(d, k):
            """A term as a share of the sum; a nested estimate with its standard error, and said to be
            within 1 SE of zero where it is."""
            if d["method"] == "exact":
                return share_pct(d[k] / d["sum"])
            se = d["stderr"][k]
            return "%s ± %s%s" % (share_pct(d[k] / d["sum"]), share_pct(se / d["sum"]),
                                   " (within 1 SE of zero)" if abs(d[k]) <= se else "")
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
                text += (" (all of it, an artefact of two actions at the uniform θ₀: with two actions the "
                         "scores ψ_a are collinear, and E[g_t | s, a] is the same for both once b = π₂Q₁ + π₁Q₂, "
                         "which is V_t(s) only when the two are equally likely; with more actions, or V at "
                         "another θ, a state baseline leaves part of Σ_action)")
        if d["method"] != "exact":
            # Env steps, not seconds: a checked document holds no figure that changes from run to run
            # (the seconds are in the cells' throughput).
            groups = {c["batch_size"]: c["variance"]["decomposition"]["cost"]["cell_group_env_steps"]
                      for c in r.cells if c["label"] == label and isinstance(c["variance"].get("decomposition"), dict)}
            text += (". Cost: %s env steps, once per env: %s× the plain cell group's %s at N = %d, %s× all %d "
                     "of its groups together"
                     % (fmt(d["cost"]["env_steps"]), fmt(d["cost"]["relative_to_cell_group"]),
                        fmt(d["cost"]["cell_group_env_steps"]), n, fmt(d["cost"]["env_steps"] / sum(groups.values())),
                        len(groups)))
        say(text + ".")


def distinct(cells):
    """One cell per distinct estimate, and the labels whose cells repeat another's: a study block
    replays the plain block's random streams (stream keys hash the env's parameters and N, not its
    label), and common weighting at γ′ = 1 is the textbook estimator, so such cells repeat an
    estimate bit for bit."""
    first, out, repeats = {}, [], {}
    for c in cells:
        key = (c["env"], c["batch_size"], c["reward_offset"], c["replicates"], repr(c["variance"]["total"]),
               repr(c["mean_gradient"]))
        if key in first:
            repeats.setdefault(c["label"], set()).add(first[key]["label"])
        else:
            first[key] = c
            out.append(c)
    return out, repeats


def repeats_text(repeats):
    def one(k, v):
        others = sorted(x for x in v if x != k)
        text = "`%s` repeats %s" % (k, " and ".join("`%s`" % x for x in others)) if others else ""
        if k in v:  # within one label: two variants that are the same estimator on these episodes
            text += ("%s`%s` repeats itself (at offset 0, where the only reward is the last step's, reward-to-go is the full "
                     "return)" % ("; " if text else "", k))
        return text
    return "; ".join(one(k, v) for k, v in repeats.items())


def span(lo, hi):
    return lo if lo == hi else "%s to %s" % (lo, hi)


def share_pct(x):
    s = "%.1f%%" % (100 * x)
    return "0.0%" if s == "-0.0%" else s


def pct(x):
    return "{:,.0f}%".format(100 * x) if abs(x) >= 1 else "%.2g%%" % (100 * x)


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
            "termination cH is a constant (the oracle's ∂J/∂θ has no c). Measured with no baseline at N = 16: "
            "max_z %s, %s, %s against the exact ∇J (%s): the claim rests on the exact ∇J, not on these cells; "
            "the total variance grows %s → %s → %s (%s× at offset 100)."
            % (label, h, fmt(moved), fmt(cells[0]["truth"]["objective"]), fmt(cells[2]["truth"]["objective"]),
               *(fmt(c["bias"]["max_z"]) for c in cells), "; ".join(verdict(c) for c in cells),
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
        p = r.find(by_horizon[hs[0]], 1, 0, "none")["env_params"]
        rho = spectral_radius(closed_loop(p))
        j = {h: r.find(by_horizon[h], 1, 0, "none")["truth"]["objective"] for h in hs}
        say("**Variance against the horizon, lqr (N = 1, offset 0, no baseline, H = %s):** total variance %s. "
            "Over these short horizons the growth slows; that is the transient from x₀ = (%s) dying out "
            "(closed-loop spectral radius of A − BK ρ = %.3f, ρ^%d = %.2g), not a levelling-off. W and σ give every step a nonzero mean cost (J per step between "
            "H = %d and %d: %s), and the log_std part of the score, ‖ε‖² − m, does not shrink with the state, "
            "so the return grows like H and the full-return variance like H³ asymptotically. The study stops at H = %d: it shows the slowdown, not the long-horizon growth."
            % (", ".join(str(h) for h in hs), "; ".join(parts),
               ", ".join("%g" % x for x in p["x0_mean"]), rho, hs[-1], rho ** hs[-1],
               hs[-2], hs[-1], "%.3g" % ((j[hs[-1]] - j[hs[-2]]) / (hs[-1] - hs[-2])), hs[-1]))


def closed_loop(p):
    """F = A − BK of an lqr cell's env_params."""
    a, b, k = p["A"], p["B"], p["K"]
    return [[a[i][j] - sum(b[i][m] * k[m][j] for m in range(len(k))) for j in range(len(a))]
            for i in range(len(a))]


def spectral_radius(f, squarings=12):
    """Gelfand's formula, ‖F^(2^s)‖^(1/2^s) by repeated squaring (rescaled, logs kept): the
    standard library has no eigenvalues."""
    log_scale, m = 0.0, f
    for _ in range(squarings):
        m = [[sum(m[i][k] * m[k][j] for k in range(len(m))) for j in range(len(m))] for i in range(len(m))]
        log_scale *= 2
        s = math.sqrt(sum(x * x for row in m for x in row))
        m = [[x / s for x in row] for row in m]
        log_scale += math.log(s)
    return math.exp(log_scale / 2 ** squarings)


def along_across(c):
    """The mean estimate split along ∇J (a fraction of ∇J: 1 is unbiased along it) and across it (a
    fraction of ‖∇J‖), with the angle: exact where the estimator's exact mean is in the report
    (truth_of_estimator), else the Monte Carlo mean with the angle beside the angle that Monte Carlo
    noise alone gives an unbiased estimator (bias.angle_noise_deg)."""
    g = c["truth"]["gradient"]
    g2 = sum(x * x for x in g)
    t = c.get("truth_of_estimator")
    m = t["mean"] if t else c["mean_gradient"]
    along = sum(a * b for a, b in zip(m, g)) / g2
    across = math.sqrt(sum((a - along * b) ** 2 for a, b in zip(m, g)) / g2)
    if t:
        return "exact E[ĝ] %s of ∇J along it and %s of ‖∇J‖ across it (exact angle %s°)" % (
            fmt(along), pct(across), fmt(t["angle_deg"]))
    b = c["bias"]
    return "Monte Carlo mean %s of ∇J along it, angle %s° ± %s° (noise alone %s°%s)" % (
        fmt(along), fmt(b["angle_deg"]), fmt(b["angle_stderr_deg"]), fmt(b["angle_noise_deg"]),
        ": no bend beyond the noise" if b["angle_deg"] - b["angle_noise_deg"] <= 2 * b["angle_stderr_deg"] else "")


def per_unit(c):
    """tr Cov/‖E ĝ‖², the variance per unit of mean gradient: comparable across estimators that
    rescale the gradient (normalisation), where tr Cov/‖∇J‖² is not. E ĝ exact where known, else
    ‖ḡ‖² − tr Cov/R (unbiased for ‖E ĝ‖²)."""
    t = c.get("truth_of_estimator")
    m2 = (sum(x * x for x in t["mean"]) if t else
          sum(x * x for x in c["mean_gradient"]) - total(c) / c["replicates"])
    return total(c) / m2 if m2 > 0 else math.inf


def replicates_tag(r, label):
    """', R = 400' where a study block runs fewer replicates than the plain block of its env (its
    figures are then not those of the plain block's same estimator)."""
    cells = [c for c in r.cells if c["label"] == label]
    plain = [c for c in r.cells if c["env"] == cells[0]["env"] and c["label"] in r.labels(cells[0]["env"])]
    rs = {c["replicates"] for c in cells}
    if plain and len(rs) == 1 and rs != {c["replicates"] for c in plain}:
        return ", R = %d (`%s`: %d)" % (rs.pop(), plain[0]["label"], plain[0]["replicates"])
    return ""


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
            g = grad_norm(cells[0])
            first = next((c for c in cells if c["bias"]["significant"]), None)
            rel_mse = lambda c: c["mse"] / g ** 2  # noqa: E731
            best = min(cells, key=rel_mse)
            span = ("variance %s at λ = %g → %s at λ = %g; relative MSE (MSE/‖∇J‖²) %s at λ = 1, least %s at "
                    "λ = %g" % (fmt(total(cells[0])), cells[0]["gae_lambda"], fmt(total(cells[-1])),
                                cells[-1]["gae_lambda"], fmt(rel_mse(cells[0])), fmt(rel_mse(best)),
                                best["gae_lambda"]))
            by_n = []
            for m in sorted({c["batch_size"] for c in r.cells if c["label"] == label}):
                at = [c for c in r.where(label, m, 0, baseline=b) if c.get("gae_lambda") is not None]
                if at:
                    by_n.append("%d: %g" % (m, min(at, key=lambda c: c["mse"])["gae_lambda"]))
            span += "; the MSE-optimal λ by N %s" % ", ".join(by_n)
            if first is None:
                exact = [c["truth_of_estimator"]["bias_norm"] / g for c in cells if c.get("truth_of_estimator")]
                parts.append("%s: no λ down to %g flagged%s; %s" % (
                    b, cells[-1]["gae_lambda"],
                    " (exact bias at most %s of ‖∇J‖)" % pct(max(exact)) if exact else
                    " (detectable bias %s to %s of ‖∇J‖)" % (pct(min(c["bias"]["detectable"] for c in cells)),
                                                            pct(max(c["bias"]["detectable"] for c in cells))),
                    span))
            else:
                unflagged_below = [c for c in cells if not c["bias"]["significant"] and c["gae_lambda"] < first["gae_lambda"]]
                parts.append("%s: flagged from λ = %g down%s (there: %s); %s" % (
                    b, first["gae_lambda"],
                    " but for λ = %s" % ", ".join("%g" % c["gae_lambda"] for c in unflagged_below) if unflagged_below else "",
                    along_across(first), span))
        if parts:
            say("**GAE(λ), `%s`, N = %d, offset 0%s, λ from 1 down:** %s." % (label, n, replicates_tag(r, label),
                                                                            "; ".join(parts)))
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
                    parts.append("γ′ = %g %s: %s; %s" % (disc, w, along_across(c), verdict(c)))
        if parts:
            say("**Discounting an undiscounted task, `%s`, N = %d, offset 0%s (no baseline, reward-to-go):** %s."
                % (label, n, replicates_tag(r, label), "; ".join(parts)))
        plain = next((c for c in cells if c["estimator_discount"] == own and c["discount_weighting"] == "textbook"
                      and not c["normalize_advantages"]), None)
        normed = next((c for c in cells if c["estimator_discount"] == own and c["discount_weighting"] == "textbook"
                       and c["normalize_advantages"]), None)
        if plain and normed:
            g = grad_norm(plain)
            m = math.sqrt(sum(x * x for x in normed["mean_gradient"]))
            nb = normed["bias"]
            bent = nb["angle_deg"] - nb["angle_noise_deg"] > 4 * nb["angle_stderr_deg"]
            value = r.find(label, n, 0, "value+rtg")
            value_norm = r.find(label, n, 0, "value+rtg+norm")
            text = ("**Normalised advantages, `%s`, N = %d%s (reward-to-go):** normalising rescales the "
                    "estimate (offset 0: its mean is %s× ‖∇J‖; %s), so its total variance (%s → %s) compares "
                    "nothing; per unit of mean gradient, tr Cov/‖E ĝ‖², no baseline goes %s → %s normalised"
                    % (label, n, replicates_tag(r, label), fmt(m / g), verdict(normed), fmt(total(plain)),
                       fmt(total(normed)), fmt(per_unit(plain)), fmt(per_unit(normed))))
            if value and value_norm:
                text += ", against %s for the exact value baseline (%s normalised)" % (
                    fmt(per_unit(value)), fmt(per_unit(value_norm)))
            text += (". Its direction: angle %s° ± %s° (Monte Carlo noise alone %s°): %s"
                     % (fmt(nb["angle_deg"]), fmt(nb["angle_stderr_deg"]), fmt(nb["angle_noise_deg"]),
                        "it bends (above its noise by more than 4 standard errors)" if bent
                        else "no bend beyond the noise (within 4 standard errors of its noise level)"))
            high = max(c["reward_offset"] for c in r.cells if c["label"] == label)
            hi = r.find(label, n, high, "none+rtg+norm")
            if hi and high > 0:
                text += (". At offset %g %s: the mean cosine of an estimate with ∇J is %s, and %s of the "
                         "estimates point the wrong way (no baseline unnormalised: %s, %s)"
                         % (high, "the pooled normalisation fails (one mean over all the batch's steps "
                                  "leaves the offset's c·(H − t) in the reward-to-go, which follows the time "
                                  "left, not the action)" if hi["cosine"]["wrong_direction_fraction"] > 0.4
                            else "it holds", fmt(hi["cosine"]["mean"]),
                            pct(hi["cosine"]["wrong_direction_fraction"]),
                            fmt(r.find(label, n, high, "none+rtg")["cosine"]["mean"]),
                            pct(r.find(label, n, high, "none+rtg")["cosine"]["wrong_direction_fraction"])))
                vh = r.find(label, n, high, "value+rtg+norm")
                if vh:
                    text += "; with the value baseline, normalised: %s, %s" % (
                        fmt(vh["cosine"]["mean"]), pct(vh["cosine"]["wrong_direction_fraction"]))
            say(text + ".")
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
        once, repeats = distinct(with_truth)
        z = [c["truth_of_estimator"]["max_z"] for c in once]
        biased = [c for c in with_truth if exactly_biased(c)]
        envs = list(dict.fromkeys(c["env"] for c in with_truth))
        sizes = sorted({len(c["mean_gradient"]) for c in with_truth})
        say("**truth_of_estimator (%s, exact E[ĝ] by dynamic programming):** %d cells have it, %d of them "
            "exactly biased; of its %d distinct estimates (%s; common weighting at γ′ = 1 is the textbook "
            "estimator), the Monte Carlo mean is within 4 standard errors of it in every component in %d "
            "(largest |z| over components %s, the largest of %s components a cell)."
            % (" and ".join(envs), len(with_truth), len(biased), len(z), repeats_text(repeats),
               sum(x <= 4 for x in z), fmt(max(z)),
               str(sizes[0]) if sizes[0] == sizes[-1] else "%d to %d" % (sizes[0], sizes[-1])))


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
        parts = []
        for n in (2, 4):
            c = r.find(label, n, 0, "batch_mean")
            if c:
                parts.append("at N = %d its mean estimate is %s of ∇J along ∇J (theory (N−1)/N = %s; %s)"
                             % (n, fmt(bias_ratio(c)), fmt((n - 1) / n), verdict(c)))
        twins = [(c["batch_size"], c, r.find(label, c["batch_size"], c["reward_offset"], "loo"))
                 for c in r.cells if c["label"] == label and column(c) == "batch_mean" and c["batch_size"] > 1]
        twins = [(n, a, b) for n, a, b in twins if b]
        if parts and twins:
            var_dev = max(abs(total(a) / (((n - 1) / n) ** 2 * total(b)) - 1) for n, a, b in twins)
            mean_dev = max(abs(x - (n - 1) / n * y) for n, a, b in twins
                           for x, y in zip(a["mean_gradient"], b["mean_gradient"])) / grad_norm(twins[0][1])
            say("**batch_mean is biased, bandit `%s`:** %s. Not evidence beside loo: with the full return "
                "batch_mean is ((N − 1)/N)·loo replicate by replicate (Kool et al. 2019), and in the report "
                "its total variance is ((N − 1)/N)² loo's (largest relative difference %s over the %d cells "
                "with N ≥ 2) and its mean ((N − 1)/N) loo's (to %s of ‖∇J‖): the departures from (N − 1)/N "
                "above are loo's Monte Carlo error."
                % (label, "; ".join(parts), fmt(var_dev), len(twins), fmt(mean_dev)))
        c, d = r.find(label, 2, 0, "optimal_batch"), r.find(label, 2, 0, "batch_mean")
        if c and d:
            same = [(a, r.find(label, a["batch_size"], a["reward_offset"], "batch_mean")) for a in r.cells
                    if a["label"] == label and column(a) == "optimal_batch"]
            diff = max(abs(x - y) for a, b in same if b for x, y in zip(a["mean_gradient"], b["mean_gradient"]))
            logits = c["env_params"].get("logits") or []
            uniform = len(set(logits)) == 1
            say("**optimal_batch, bandit `%s`:** at N = 2 its mean estimate is %s of ∇J (%s), against %s for "
                "the oracle's b* (%s). %s its cells equal batch_mean's (largest difference of the mean "
                "estimates %s; the same p): the same evidence, not a third confirmation."
                % (label, fmt(bias_ratio(c)), verdict(c), fmt(bias_ratio(r.find(label, 2, 0, "optimal"))),
                   verdict(r.find(label, 2, 0, "optimal")),
                   "At this uniform θ₀ every arm has the same ‖s_a‖², so the batch's b̂* = Σ‖s‖²R/Σ‖s‖² is the "
                   "batch mean of the returns, and" if uniform else "Here", fmt(diff)))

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
        if a and c and a["variance"]["exact_total"] and c["variance"]["exact_total"]:
            exact = lambda c: c["batch_size"] * c["variance"]["exact_total"] / grad_norm(c) ** 2  # noqa: E731
            say("**Gradient noise scale, chain `%s`:** B = tr Cov₁/‖∇J‖² is, exactly (the oracle's covariance), "
                "%s episodes with no baseline and %s with reward-to-go and the exact value baseline (Monte Carlo, "
                "N·tr Cov/‖∇J‖² at N = %d: %s and %s). The training study's B at θ₀ is the exact one."
                % (label, fmt(exact(a)), fmt(exact(c)), a["batch_size"], fmt(a["noise_scale"]),
                   fmt(c["noise_scale"])))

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
                pairs = [(b, r.find(label, b["batch_size"], offsets[0], column(b))) for b in r.cells
                         if b["label"] == label and b["reward_offset"] == offsets[-1]]
                scale = [total(b) / total(a) for b, a in pairs if a and total(a) > 0]  # not the degenerate
                k = 1 + offsets[-1] - offsets[0]
                say("**An offset changes the cart-pole's objective:** J is %s at offset %g and %s at "
                    "offset %g (J_c = (1 + c)·E[T]): early termination makes the offset part of the "
                    "objective, not just noise. With a reward of 1 + c every step, every estimate at offset "
                    "%g is %g× its offset-%g twin on the same episodes, whatever the baseline (tr Cov ratio "
                    "(1 + c)² = %s in all %d cells, to a relative %s): ∇J_c = %g·∇E[T], so at one learning "
                    "rate the offset is a %g× larger step, not more noise."
                    % (fmt(c0["truth"]["objective"]), offsets[0], fmt(c1["truth"]["objective"]), offsets[-1],
                       offsets[-1], k, offsets[0], fmt(k * k), len(scale),
                       fmt(max(abs(x / (k * k) - 1) for x in scale)), k, k))

    tabular_findings(r, say, fmt, pct, share_pct)
    network_findings(r, say, fmt, share_pct)
    lqr_findings(r, say)
    decomposition_findings(r, say)
    estimator_findings(r, say)

    exact, repeats = distinct([c for c in r.cells if c["variance"].get("exact_total") is not None
                               and c["variance"].get("stderr")])
    if exact:
        z = [(total(c) - c["variance"]["exact_total"]) / c["variance"]["stderr"] for c in exact]
        mean = sum(z) / len(z)
        sd = math.sqrt(sum((x - mean) ** 2 for x in z) / (len(z) - 1))
        groups = {}
        for c, x in zip(exact, z):
            groups.setdefault(c["label"], []).append(x)
        means = sorted((sum(v) / len(v), k) for k, v in groups.items())
        n_cells = sum(1 for c in r.cells if c["variance"].get("exact_total") is not None and c["variance"].get("stderr"))
        say("**Agreement with closed forms:** %d cells have an exact total variance, %d distinct estimates among "
            "them (%s: a study block replays its env's streams). z = (Monte Carlo − exact)/SE: within 2 in %d (%.0f%%), within 4 in %d, largest |z| %s; "
            "mean %.2f, sd(z) %.2f%s. The estimates are not independent either: every variant of one (env, N) "
            "comes from the same trajectories, so z moves together within an env (its mean by label from %.2f "
            "for `%s` to %.2f for `%s`)."
            % (n_cells, len(exact), repeats_text(repeats), sum(abs(x) <= 2 for x in z), 100.0 * sum(abs(x) <= 2 for x in z) / len(z),
               sum(abs(x) <= 4 for x in z), fmt(max(abs(x) for x in z)), mean, sd,
               ": the spread the standard errors predict" if sd <= 1.1 else
               ": more spread than the standard errors allow, not explained here",
               means[0][0], means[0][1], means[-1][0], means[-1][1]))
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
    unflagged_biased = [c for c in r.cells if biased_by_construction(c) and not c["bias"]["significant"]]
    say("**Bias verdicts:** Holm's test over the %d tested cells at family-wise α = %g flags %d: "
        "%d of them variants biased by construction (%s; GAE λ < 1 with a fitted or state-blind V, γ′ < 1, "
        "normalised advantages), %d of the unbiased ones. %d cells biased by construction are not flagged: "
        "their bias is below what this R detects (next bullets). %d cells have no p-value (inconclusive)."
        % (bt["tests"], bt["alpha"], len(flagged), len(flagged) - len(false), ", ".join(known_biased),
           len(false), len(unflagged_biased), len(inconclusive)))
    for env in dict.fromkeys(c["env"] for c in r.cells):  # in the report's order
        d = sorted(c["bias"]["detectable"] for c in r.cells
                   if c["env"] == env and c["bias"]["detectable"] is not None and not c["bias"]["significant"])
        if not d:
            continue
        text = ("**What \"not flagged\" means, %s:** at this report's R, a bias along ∇J is detected "
                "with power 0.8 once it reaches %s of ‖∇J‖ in the median unflagged cell (%s to %s); %d of its "
                "cells biased by construction are not flagged."
                % (env, pct(d[len(d) // 2]), pct(d[0]), pct(d[-1]),
                   sum(1 for c in unflagged_biased if c["env"] == env)))
        known = [c for c in r.cells if c["env"] == env and exactly_biased(c)]
        missed = [c for c in known if not c["bias"]["significant"]]
        if missed:
            rel = lambda c: c["truth_of_estimator"]["bias_norm"] / grad_norm(c)  # noqa: E731
            worst = max(missed, key=rel)
            text += (" Where the exact mean is known it says more: %d cells are exactly biased and %d of them "
                     "are not flagged, with exact biases from %s to %s of ‖∇J‖; the largest, %s of `%s` at "
                     "N = %d, offset %g: %s (detectable %s)."
                     % (len(known), len(missed), pct(min(map(rel, missed))), pct(max(map(rel, missed))),
                        column(worst), worst["label"], worst["batch_size"], worst["reward_offset"], pct(rel(worst)),
                        pct(worst["bias"]["detectable"])))
            rows = {}
            for c in missed:
                rows.setdefault((c["label"], column(c), c["reward_offset"]), []).append(c)
            # The largest bias missed at four batch sizes or more of one estimator and offset.
            key = max(rows, key=lambda k: (len(rows[k]) >= 4, min(rel(c) for c in rows[k])))
            row = sorted(rows[key], key=lambda c: c["batch_size"])
            text = text[:-1] + ("; %s of `%s` at offset %g, exact bias %s, is not flagged at N = %s "
                                "(detectable %s to %s)."
                                % (key[1], key[0], key[2], span(pct(min(map(rel, row))), pct(max(map(rel, row)))),
                                   ", ".join(str(c["batch_size"]) for c in row),
                                   pct(min(c["bias"]["detectable"] for c in row)),
                                   pct(max(c["bias"]["detectable"] for c in row))))
        say(text)
    # Its wall clock and machine are in meta, not here: they change from run to run.
    say("**The sweep itself:** %d cells (and %d skipped); its time and machine are in the report's `meta`."
        % (len(r.cells), len(r.report["skipped"])))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
