#!/usr/bin/python3
"""Plots of a pgvar report (schema pgvar-report/2).

    scripts/plot_report.py REPORT [--out DIR]

Writes, per env label:
  variance_vs_n-LABEL-offsetC.png  total variance against N, log-log, one line per variant,
                                   95% CI bands, and a dashed 1/N guide;
  offset_trap-LABEL.png            total variance against the reward offset at one N, with and
                                   without a baseline (the textbook offset trap);
  scatter-LABEL.png                replicate estimates projected on the true gradient direction
                                   and on the orthogonal direction of largest spread, small and
                                   large N, with and without a baseline (cells that kept samples);
  decomposition-LABEL.png          the variance decomposition (src/stats/DECOMPOSITION_NOTES.md) at one
                                   N: per offset, stacked bars per baseline of the shares of state,
                                   action, trajectory and cross-time in tr Cov (envs with
                                   "decompose": true).
A train report (schema pgvar-train/1, `pgvar train`) gets instead, per env label:
  train-LABEL.png                  the exact (or Monte Carlo) objective J at offset 0 against the
                                   iteration, one panel per offset, one line per variant and
                                   learning rate, 95% bands over seeds, J(theta_0), the target and
                                   J* dashed; in budget mode against the episodes, per N.
Runs on Debian's python3 with python3-matplotlib (scripts/run installs it).
"""
import json
import argparse
import os
import sys
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from report_columns import column as plain_column  # noqa: E402
from report_schema import load_report  # noqa: E402


def column(cell):
    return plain_column(cell, constant_value=True)


def bias_variance(cells, label, out, n=16, offset=0):
    """Squared bias (exact, from truth_of_estimator, where the report has it; else the measured
    bias less its noise) against total variance, one curve per value source over GAE's lambda."""
    here = [c for c in cells if c["batch_size"] == n and c["reward_offset"] == offset
            and c.get("gae_lambda") is not None]
    if not here:
        return None
    fig, ax = plt.subplots(figsize=(6, 4.5))
    for b in sorted({c["baseline"] for c in here}):
        pts = sorted([c for c in here if c["baseline"] == b], key=lambda c: c["gae_lambda"])
        g2 = sum(x * x for x in pts[0]["truth"]["gradient"])
        xs, ys, exact = [], [], True
        for c in pts:
            t = c.get("truth_of_estimator")
            if t:
                b2 = t["bias_norm"] ** 2
            else:
                exact = False
                se2 = sum(s * s for s in c["bias"]["stderr"])
                b2 = max(c["bias"]["norm"] ** 2 - se2, 0.0)
            xs.append(c["variance"]["total"])
            ys.append(max(b2 / g2, 1e-8))
        ax.plot(xs, ys, "o-", label="%s (%s bias²)" % (b, "exact" if exact else "estimated"))
        for x, y, c in zip(xs, ys, pts):
            ax.annotate("%g" % c["gae_lambda"], (x, y), textcoords="offset points", xytext=(3, 3), fontsize=7)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("total variance tr Cov (N = %d)" % n)
    ax.set_ylabel("squared bias / ‖∇J‖² (floored at 1e-8)")
    ax.set_title("%s: bias–variance over GAE λ, offset %g" % (label, offset))
    ax.legend(fontsize=8)
    path = os.path.join(out, "bias_variance-%s.png" % safe(label))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def safe(label):
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)


def variance_vs_n(cells, label, offset, out):
    by_variant = defaultdict(list)
    for c in cells:
        by_variant[column(c)].append(c)
    fig, ax = plt.subplots(figsize=(8, 5.5))
    ax.set_prop_cycle(color=plt.cm.tab20(np.linspace(0, 1, 20)))
    all_n = sorted({c["batch_size"] for c in cells})
    for name, cs in by_variant.items():
        cs = sorted((c for c in cs if c["variance"]["total"] > 0), key=lambda c: c["batch_size"])
        if not cs:
            continue
        n = np.array([c["batch_size"] for c in cs])
        v = np.array([c["variance"]["total"] for c in cs])
        biased = any(c["bias"]["significant"] for c in cs)
        line, = ax.plot(n, v, marker="o", ms=3, label=name + (" (biased)" if biased else ""),
                        linestyle=":" if biased else "-")
        ci = [c["variance"]["ci95"] for c in cs]
        if all(x is not None for x in ci):
            lo = np.maximum([x[0] for x in ci], v * 1e-3)
            ax.fill_between(n, lo, [x[1] for x in ci], color=line.get_color(), alpha=0.15)
    ref = [c for c in cells if c["batch_size"] == all_n[0] and c["variance"]["total"] > 0]
    if ref:
        v0 = np.median([c["variance"]["total"] for c in ref])
        ns = np.array(all_n, dtype=float)
        ax.plot(ns, v0 * ns[0] / ns, "k--", lw=1, label="1/N guide")
    ax.set_xscale("log", base=2)
    ax.set_yscale("log")
    ax.set_xlabel("batch size N")
    ax.set_ylabel("total variance tr Cov(ĝ)")
    ax.set_title("%s, reward offset %g" % (label, offset))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = os.path.join(out, "variance_vs_n-%s-offset%g.png" % (safe(label), offset))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def offset_trap(cells, label, out):
    sizes = sorted({c["batch_size"] for c in cells})
    n = 16 if 16 in sizes else sizes[len(sizes) // 2]
    chosen = [c for c in cells if c["batch_size"] == n]
    offsets = sorted({c["reward_offset"] for c in chosen})
    if len(offsets) < 2:
        return None
    by_variant = defaultdict(dict)
    for c in chosen:
        by_variant[column(c)][c["reward_offset"]] = c
    fig, ax = plt.subplots(figsize=(8, 5.5))
    ax.set_prop_cycle(color=plt.cm.tab20(np.linspace(0, 1, 20)))
    x = np.arange(len(offsets))
    for name, per in by_variant.items():
        if len(per) < len(offsets):
            continue
        v = [per[o]["variance"]["total"] for o in offsets]
        ci = [per[o]["variance"]["ci95"] for o in offsets]
        kind = "-" if name.split("+")[0] != "none" else "--"
        ax.plot(x, v, kind, marker="o", ms=4, label=name)
        if all(c is not None for c in ci):
            ax.errorbar(x, v, yerr=[[vv - c[0] for vv, c in zip(v, ci)], [c[1] - vv for vv, c in zip(v, ci)]],
                        fmt="none", ecolor="gray", alpha=0.5)
    ax.set_xticks(x, ["%g" % o for o in offsets])
    ax.set_yscale("log")
    ax.set_xlabel("reward offset c (added to every reward)")
    ax.set_ylabel("total variance tr Cov(ĝ)")
    ax.set_title("%s, N = %d: the offset trap (dashed: no baseline)" % (label, n))
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = os.path.join(out, "offset_trap-%s.png" % safe(label))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def scatter(cells, label, out):
    kept = [c for c in cells if c.get("samples")]
    if not kept:
        return None
    sizes = sorted({c["batch_size"] for c in kept})
    small, large = sizes[0], sizes[-1]
    offsets = sorted({c["reward_offset"] for c in kept})
    offset = next((o for o in offsets if o > 0), offsets[-1])  # an offset shows the contrast best
    panels = []
    for n in (small, large):
        here = [c for c in kept if c["batch_size"] == n and c["reward_offset"] == offset]
        none = [c for c in here if c["baseline"] == "none" and not c["reward_to_go"]]
        other = [c for c in here if c["baseline"] != "none" and not c["reward_to_go"]
                 and not c["bias"]["significant"]]
        if none and other:
            panels.append((n, none[0], other[0]))
    if not panels:
        return None
    g = np.array(panels[0][1]["truth"]["gradient"])
    u = g / np.linalg.norm(g)
    pooled = np.vstack([np.array(c["samples"]) for _, a, b in panels for c in (a, b)])
    resid = pooled - np.outer(pooled @ u, u)
    resid -= resid.mean(axis=0)
    v = np.linalg.svd(resid, full_matrices=False)[2][0]  # largest spread orthogonal to u
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 5), squeeze=False)
    for ax, (n, a, b) in zip(axes[0], panels):
        for cell, colour, z in ((a, "tab:red", 1), (b, "tab:blue", 2)):
            s = np.array(cell["samples"])
            ax.scatter(s @ u, s @ v, s=8, alpha=0.6, color=colour, zorder=z,
                       label="%s (%d estimates)" % (column(cell), len(s)))
        ax.scatter([np.linalg.norm(g)], [0.0], marker="x", s=60, color="k", zorder=3,
                   label="true gradient")
        ax.axhline(0, color="gray", lw=0.5)
        ax.axvline(0, color="gray", lw=0.5)
        ax.set_xlabel("component along ∇J")
        ax.set_ylabel("component along the widest orthogonal direction")
        ax.set_title("%s, N = %d, offset %g" % (label, n, offset))
        ax.legend(fontsize=8)
    fig.suptitle("A baseline tightens the cloud around the same centre")
    fig.tight_layout()
    path = os.path.join(out, "scatter-%s.png" % safe(label))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train_curves(report, out):
    """Learning curves of a train report, one figure per env label, one panel per offset."""
    written = []
    budget = "budget" in report
    for env in report["envs"]:
        label = env["label"]
        runs = [r for r in report["runs"] if r["label"] == label]
        offsets = sorted({r["reward_offset"] for r in runs})
        fig, axes = plt.subplots(1, len(offsets), figsize=(6.5 * len(offsets), 4.8), squeeze=False)
        for ax, offset in zip(axes[0], offsets):
            chosen = [r for r in runs if r["reward_offset"] == offset]
            ax.set_prop_cycle(color=plt.cm.tab20(np.linspace(0, 1, 20)))
            for r in chosen:
                c = r["curve"]
                x = np.array(c["episodes"] if budget else c["iteration"], dtype=float)
                y = np.array([np.nan if v is None else v for v in c["objective_mean"]], dtype=float)
                ci = np.array([0 if v is None else v for v in c["objective_ci95"]], dtype=float)
                name = column(r) + (" N=%d" % r["batch_size"] if budget else "")
                if len({q["learning_rate"] for q in chosen}) > 1:
                    name += " lr %g" % r["learning_rate"]
                line, = ax.plot(x, y, lw=1.3, label=name)
                ax.fill_between(x, y - ci, y + ci, color=line.get_color(), alpha=0.15, lw=0)
            for value, what in ((env["objective_start"], "J(θ₀)"), (env["target_value"], "target"),
                                (env["objective_best"], "J*")):
                if value is not None:
                    ax.axhline(value, color="gray", ls="--" if what != "target" else ":", lw=0.8)
                    ax.annotate(what, (0, value), fontsize=7, color="gray", va="bottom")
            ax.set_xlabel("episodes" if budget else "iteration")
            ax.set_ylabel("J at offset 0 (%s)" % env["evaluation"])
            ax.set_title("%s, trained at offset %g" % (label, offset))
            ax.legend(fontsize=7, ncol=2)
        fig.suptitle("Learning curves: mean over %d seeds, 95%% bands" % runs[0]["seeds"])
        fig.tight_layout()
        path = os.path.join(out, "train-%s%s.png" % ("budget-" if budget else "", safe(label)))
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)
    return written


TERMS = (("state", "tab:blue"), ("action", "tab:orange"), ("trajectory", "tab:green"),
         ("cross_time", "tab:gray"))


def decomposition(cells, label, out, n=16):
    cells = [c for c in cells if isinstance(c["variance"].get("decomposition"), dict)]
    if not cells:
        return None
    sizes = sorted({c["batch_size"] for c in cells})
    n = n if n in sizes else sizes[len(sizes) // 2]
    cells = [c for c in cells if c["batch_size"] == n]
    offsets = sorted({c["reward_offset"] for c in cells})
    fig, axes = plt.subplots(1, len(offsets), figsize=(4.2 * len(offsets) + 1, 4.8), squeeze=False, sharey=True)
    for ax, offset in zip(axes[0], offsets):
        cs = [c for c in cells if c["reward_offset"] == offset]
        names = [column(c) for c in cs]
        up = np.zeros(len(cs))
        down = np.zeros(len(cs))
        for term, color in TERMS:
            share = np.array([c["variance"]["decomposition"][term] / c["variance"]["decomposition"]["sum"]
                              for c in cs])
            bottom = np.where(share >= 0, up, down)
            ax.bar(range(len(cs)), share * 100, bottom=bottom * 100, color=color, label=term.replace("_", "-"))
            up += np.maximum(share, 0)
            down += np.minimum(share, 0)
        for k, c in enumerate(cs):
            ax.text(k, up[k] * 100 + 2, "%.3g" % c["variance"]["decomposition"]["sum"], ha="center",
                    va="bottom", fontsize=7, rotation=90)
        ax.axhline(0, color="black", lw=0.6)
        ax.set_ylim(min(0.0, down.min() * 100) - 5, max(up.max() * 100, 100) + 30)
        ax.set_xticks(range(len(cs)))
        ax.set_xticklabels(names, rotation=45, ha="right", fontsize=8)
        ax.set_title("offset %g" % offset)
    method = cells[0]["variance"]["decomposition"]["method"]
    axes[0][0].set_ylabel("share of tr Cov (%)")
    axes[0][-1].legend(fontsize=8, loc="lower right")
    fig.suptitle("%s: where the variance comes from, N = %d (%s; tr Cov above each bar)" % (label, n, method))
    fig.tight_layout()
    path = os.path.join(out, "decomposition-%s.png" % safe(label))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("report")
    parser.add_argument("--out", default="results/plots")
    args = parser.parse_args()
    try:
        with open(args.report) as f:
            peek = json.load(f)
    except (OSError, ValueError) as e:
        print("plot_report: %s: %s" % (args.report, e), file=sys.stderr)
        return 2
    if isinstance(peek, dict) and peek.get("schema") == "pgvar-train/1":
        os.makedirs(args.out, exist_ok=True)
        for path in train_curves(peek, args.out):
            print(path)
        return 0
    report = load_report(args.report, "plot_report")  # exits 2, one message, on a bad report
    os.makedirs(args.out, exist_ok=True)
    by_label = defaultdict(list)
    for c in report["cells"]:
        by_label[c["label"]].append(c)
    written = []
    for label, cells in by_label.items():
        for offset in sorted({c["reward_offset"] for c in cells}):
            written.append(variance_vs_n([c for c in cells if c["reward_offset"] == offset], label, offset, args.out))
        written.append(offset_trap(cells, label, args.out))
        written.append(scatter(cells, label, args.out))
        written.append(decomposition(cells, label, args.out))
        written.append(bias_variance(cells, label, args.out))
    for path in filter(None, written):
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
