"""Findings of the network policies (src/policy/POLICY_NOTES.md) for results/FINDINGS.md: a network
over one-hot states against the tabular softmax with the same action probabilities (its "twin":
a label of the same env whose env_params.logits are the network's z(s) and that has no network),
what each baseline removes in either parametrisation, and the variance by layer. Every number
comes from the report (exact where the oracle gives it); scripts/findings.py calls
network_findings(r, say, fmt, share_pct)."""
import math


def _norm(v):
    return math.sqrt(sum(x * x for x in v))


def _network_labels(r):
    seen = []
    for c in r.cells:
        p = c["env_params"].get("policy")
        if isinstance(p, dict) and p.get("type") == "mlp" and c["label"] not in seen:
            seen.append(c["label"])
    return seen


def _twin(r, cell):
    """The label of a tabular-policy block of the same env with the same logits and every other
    parameter equal (the network's own "policy" and the table's "actions" aside)."""
    mine = {k: v for k, v in cell["env_params"].items() if k not in ("policy", "states", "actions")}
    for c in r.cells:
        theirs = {k: v for k, v in c["env_params"].items() if k not in ("policy", "states", "actions")}
        if (c["env"] == cell["env"] and not isinstance(c["env_params"].get("policy"), dict)
                and theirs == mine):
            return c["label"]
    return None


def network_findings(r, say, fmt, share_pct, n=16):
    tiny_share = lambda x: share_pct(x) if x >= 1e-3 else "%s%%" % fmt(100 * x)  # noqa: E731
    for label in _network_labels(r):
        plain = r.find(label, n, 0, "none+rtg")
        if not plain or plain["variance"].get("exact_total") is None:
            continue
        p = plain["env_params"]["policy"]
        shape = "%s %s" % ("×".join(str(h) for h in p["hidden"]) or "no hidden layer", p["activation"])
        params = sum(b["params"] for b in plain["variance"]["by_block"])
        twin = _twin(r, plain)
        exact = lambda c: c["variance"]["exact_total"]  # noqa: E731
        rel = lambda c: exact(c) / _norm(c["truth"]["gradient"]) ** 2  # noqa: E731
        if twin:
            t = r.find(twin, n, 0, "none+rtg")
            j_net, j_tab = plain["truth"]["objective"], t["truth"]["objective"]
            if abs(j_net - j_tab) > 1e-9 * (1 + abs(j_net)):
                raise SystemExit("network_findings.py: `%s` and its twin `%s` have J %r and %r: not the "
                                 "same policy" % (label, twin, j_net, j_tab))
            say("**A network against the tabular softmax it acts as, `%s` (%s, %d parameters) and `%s` (%d "
                "logits):** the same action probabilities, so the same J = %s and the same episodes' law; "
                "‖∇J‖ is %s in the network's parameters and %s in the logits. Per unit of gradient the "
                "network is %s: tr Cov/‖∇J‖² of reward-to-go with no baseline (exact, N = %d) is %s against "
                "%s."
                % (label, shape, params, twin, len(t["truth"]["gradient"]), fmt(plain["truth"]["objective"]),
                   fmt(_norm(plain["truth"]["gradient"])), fmt(_norm(t["truth"]["gradient"])),
                   "noisier" if rel(plain) > rel(t) else "less noisy", n, fmt(rel(plain)), fmt(rel(t))))
            offsets = sorted({c["reward_offset"] for c in r.cells if c["label"] == label})
            for off in offsets[:2]:
                parts = []
                for variant in ("value+rtg", "optimal+rtg", "optimal"):
                    a, b = r.find(label, n, off, variant), r.find(twin, n, off, variant)
                    base_a = r.find(label, n, off, "none" if "+rtg" not in variant else "none+rtg")
                    base_b = r.find(twin, n, off, "none" if "+rtg" not in variant else "none+rtg")
                    if a and b and base_a and base_b and exact(a) and exact(b):
                        parts.append("%s %s× (tabular %s×)" % (variant, fmt(exact(base_a) / exact(a)),
                                                               fmt(exact(base_b) / exact(b))))
                measured = []
                for variant in ("loo+rtg", "time+rtg", "fitted_value+rtg"):
                    a, b = r.find(label, n, off, variant), r.find(twin, n, off, variant)
                    base_a, base_b = r.find(label, n, off, "none+rtg"), r.find(twin, n, off, "none+rtg")
                    if a and b and base_a and base_b:
                        measured.append("%s %s× (tabular %s×)" % (
                            variant, fmt(base_a["variance"]["total"] / a["variance"]["total"]),
                            fmt(base_b["variance"]["total"] / b["variance"]["total"])))
                if parts:
                    say("**What a baseline removes, network against tabular, `%s`, offset %g, N = %d:** exact "
                        "total variance without a baseline over that with it: %s; measured: %s. b* is each "
                        "parametrisation's own (the network's metric MᵀM weighs the states otherwise)."
                        % (label, off, n, "; ".join(parts), "; ".join(measured) or "none"))
        blocks = plain["variance"]["by_block"]
        if len(blocks) > 1 and all("exact_share" in b for b in blocks):
            noisiest = max((b for b in blocks if b.get("exact_relative_variance") is not None),
                           key=lambda b: b["exact_relative_variance"])
            say("**Variance by layer, `%s` (reward-to-go, no baseline, offset 0, N = %d, exact):** %s. The "
                "noisiest per unit of its own gradient is `%s` (tr Cov/‖∇J‖² = %s); the measured shares "
                "are within %s (absolute, in fractions of tr Cov) of the exact ones."
                % (label, n, "; ".join("`%s` %s of tr Cov (relative variance %s)"
                                       % (b["block"], tiny_share(b["exact_share"]),
                                          fmt(b["exact_relative_variance"])
                                          if b.get("exact_relative_variance") is not None else "—")
                                       for b in blocks),
                   noisiest["block"], fmt(noisiest["exact_relative_variance"]),
                   fmt(max(abs(b["share"] - b["exact_share"]) for b in blocks))))
