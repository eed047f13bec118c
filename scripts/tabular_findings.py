"""Findings of the tabular envs (FrozenLake and any table) for results/FINDINGS.md: what the rare
success does to the variance, what an offset does when episodes end early, which baselines help
(exact), and how many episodes a batch needs for a given cosine with ∇J. Every number comes from
the report; scripts/findings.py calls tabular_findings(r, say)."""
import math


def _norm(v):
    return math.sqrt(sum(x * x for x in v))


def _cos(a, b):
    return sum(x * y for x, y in zip(a, b)) / (_norm(a) * _norm(b))


def tabular_findings(r, say, fmt, pct, share_pct, n=16):
    for label in r.labels("tabular"):
        plain = r.find(label, n, 0, "none")
        if not plain or plain["variance"].get("exact_total") is None:
            continue
        p = plain["env_params"]
        name = p.get("preset") or "table"
        exact = lambda c: c["variance"]["exact_total"]  # noqa: E731
        j0, g0 = plain["truth"]["objective"], plain["truth"]["gradient"]
        b = n * exact(plain) / _norm(g0) ** 2  # tr Cov₁/‖∇J‖², episodes
        d = plain["variance"].get("decomposition")
        frozen = str(p.get("preset", "")).startswith("FrozenLake") or "map" in p
        if isinstance(d, dict) and frozen:
            total = d["sum"]
            v = r.find(label, n, 0, "value")
            say("**The rare success drives the variance, `%s` (%s, exact):** at the uniform policy J = %s "
                "(the chance of reaching the goal in %d steps) and ‖∇J‖ = %s. Of one episode's tr Cov, "
                "%s is `trajectory` (whether the rest of the episode slips into the goal, after the "
                "action is chosen), %s `action` (the part a per-step baseline targets) and %s `state`; "
                "the exact value baseline takes the total from %s to %s "
                "(N = %d), %s× less. Gradient noise scale B = tr Cov₁/‖∇J‖² = %s episodes."
                % (label, name, fmt(j0), p["horizon"], fmt(_norm(g0)), share_pct(d["trajectory"] / total),
                   share_pct(d["action"] / total), share_pct(d["state"] / total), fmt(exact(plain)),
                   fmt(exact(v)) if v else "—", n, fmt(exact(plain) / exact(v)) if v else "—", fmt(b)))
        offsets = sorted({c["reward_offset"] for c in r.cells if c["label"] == label})
        if len(offsets) > 1:
            c1 = r.find(label, n, offsets[1], "none")
            j_first = r.find(label, n, offsets[0], "none")["truth"]["objective"]
            steps = (c1["truth"]["objective"] - j_first) / (offsets[1] - offsets[0])  # J is linear in c
            angles = []
            g0 = r.find(label, n, offsets[0], "none")["truth"]["gradient"]
            for off in offsets[1:2]:
                g = r.find(label, n, off, "none")["truth"]["gradient"]
                angles.append("%s° at offset %g" % (fmt(math.degrees(math.acos(max(-1, min(1, _cos(g, g0)))))), off))
            length = "E[T]" if p.get("discount", 1) == 1 else "E[Σₜ γᵗ]"
            say("**An offset is a different objective when episodes end early, `%s`:** J_c = J + c·%s with "
                "%s = %s steps (exact: J = %s at offset %g), and it depends on the policy, so ∇J_c is not "
                "∇J: the exact gradients are %s away from the offset-%g one. A positive offset is an "
                "alive bonus, rewarding episodes that last, whatever ends them, not a "
                "shift the baselines can undo; a study of the reward offset on this env compares "
                "different problems (the cart-pole's J_c = (1 + c)·E[T] is the extreme case)."
                % (label, length, length, fmt(steps), fmt(c1["truth"]["objective"]), offsets[1],
                   "; ".join(angles), offsets[0]))
        for off in offsets[:2]:  # past the first offset c dominates the rewards: the same ratios
            base = r.find(label, n, off, "none")
            parts = []
            for variant in ("none+rtg", "optimal", "optimal+rtg", "value", "value+rtg"):
                c = r.find(label, n, off, variant)
                if c and c["variance"].get("exact_total"):
                    parts.append("%s %s×" % (variant, fmt(exact(base) / exact(c))))
            measured = []
            for variant in ("loo+rtg", "time+rtg", "batch_mean+rtg", "fitted_value+rtg"):
                c = r.find(label, n, off, variant)
                if c:
                    measured.append("%s %s×" % (variant, fmt(base["variance"]["total"] / c["variance"]["total"])))
            if parts:
                say("**Which baselines help, `%s`, offset %g, N = %d:** the exact total variance of the full "
                    "return with no baseline (%s) divided by that of %s; measured (Monte Carlo, no closed "
                    "form): %s."
                    % (label, off, n, fmt(exact(base)), ", ".join(parts), ", ".join(measured) or "none"))
        big = max((c for c in r.cells if c["label"] == label and c["reward_offset"] == 0
                   and c["baseline"] == "none" and not c["reward_to_go"]), key=lambda c: c["batch_size"])
        m = big["batch_size"]
        predicted = 1 / math.sqrt(1 + b / m)
        say("**Episodes for a given cosine with ∇J, `%s` (offset 0, no baseline):** with B = %s, a batch of N "
            "episodes has cos(ĝ, ∇J) about 1/√(1 + B/N) if ĝ's length did not vary, so a mean cosine of 0.5 "
            "needs N ≳ B/3 = %s episodes and 0.9 needs N ≳ 4.3·B = %s; that is a lower bound: at N = %d the "
            "formula gives %s and the report measures %s (its episodes' lengths of ĝ vary, which lowers "
            "the mean cosine). The exact value baseline with reward-to-go lowers B only to %s."
            % (label, fmt(b), fmt(b / 3), fmt(b * 0.81 / 0.19), m, fmt(predicted),
               fmt(big["cosine"]["mean"]),
               fmt(n * exact(r.find(label, n, 0, "value+rtg")) / _norm(g0) ** 2)
               if r.find(label, n, 0, "value+rtg") else "—"))
