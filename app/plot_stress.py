#!/usr/bin/python3
"""Stability map of an `ipsph stress` suite.

    /usr/bin/python3 app/plot_stress.py DIR/stability.csv DIR/stability.png

One panel per solver: the bulk modulus x step grid of the matrix cases, each cell coloured by
its outcome (ok, degraded, over_budget, failed, or a broken contract) with the maximum
compression written in it. Needs Debian's python3-matplotlib.
"""

import csv
import math
import sys

COLOURS = {
    "ok": "#4caf50",
    "degraded": "#ffc107",
    "over_budget": "#64b5f6",
    "failed": "#e57373",
    "interrupted": "#bdbdbd",
}
VIOLATION = "#212121"


def main():
    if len(sys.argv) != 3:
        sys.exit("usage: plot_stress.py stability.csv stability.png")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    with open(sys.argv[1], newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["group"] == "matrix"]
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    if not solvers:
        sys.exit("plot_stress.py: no matrix cases in " + sys.argv[1])
    kappas = sorted({float(r["bulk_modulus"]) for r in rows})
    steps = sorted({float(r["step"]) for r in rows})
    fig, axes = plt.subplots(1, len(solvers), figsize=(4.2 * len(solvers) + 1, 4.4), squeeze=False)
    for ax, solver in zip(axes[0], solvers):
        for r in rows:
            if r["solver"] != solver:
                continue
            i = kappas.index(float(r["bulk_modulus"]))
            j = steps.index(float(r["step"]))
            outcome = r["outcome"]
            colour = COLOURS.get(outcome, VIOLATION)
            ax.add_patch(plt.Rectangle((j, i), 1, 1, facecolor=colour, edgecolor="white", lw=2))
            c = float(r["max_compression"]) if r["max_compression"] != "nan" else math.nan
            label = "—" if math.isnan(c) else ("%.3g %%" % (100 * c))
            if outcome not in ("ok",):
                label += "\n" + outcome
            ax.text(j + 0.5, i + 0.5, label, ha="center", va="center", fontsize=8,
                    color="white" if colour == VIOLATION else "black")
        ax.set_xlim(0, len(steps))
        ax.set_ylim(0, len(kappas))
        ax.set_xticks([k + 0.5 for k in range(len(steps))])
        ax.set_xticklabels(["%g" % h for h in steps])
        ax.set_yticks([k + 0.5 for k in range(len(kappas))])
        ax.set_yticklabels(["%g" % k for k in kappas])
        ax.set_xlabel("step h (s)  (IP: the step; others: a cap)")
        ax.set_ylabel("bulk modulus κ (Pa)")
        kept = sum(1 for r in rows if r["solver"] == solver and r["outcome"] != "VIOLATION")
        total = sum(1 for r in rows if r["solver"] == solver)
        ax.set_title("%s: %d / %d cells keep the contract" % (solver, kept, total), fontsize=10)
    handles = [Patch(facecolor=c, label=k) for k, c in COLOURS.items()]
    handles.append(Patch(facecolor=VIOLATION, label="contract broken"))
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=8)
    fig.suptitle("Dam break over κ × h: outcome and max compression (ρ/ρ0 − 1)", fontsize=11)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    fig.savefig(sys.argv[2], dpi=110)


if __name__ == "__main__":
    main()
