#!/usr/bin/python3
"""Seconds per step against particles, log-log, one line per solver and linear path, 2D and
3D side by side; the legend gives each line's fitted exponent p (seconds per step ~ N^p, least
squares on the sizes from 10^4 particles up, where set-up and fixed costs no longer dominate).

Usage: /usr/bin/python3 bench/plot_scaling.py SCALING_CSV OUT_PNG   (needs python3-matplotlib)
"""
import csv
import math
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

FIT_FROM = 1e4


def series(rows):
    lines = {}
    for r in rows:
        if not r["seconds_per_step"] or not r["particles"]:
            continue
        name = r["solver"] if r["linear"] in ("", "-") else f"{r['solver']} {r['linear']}"
        lines.setdefault((int(r["dim"]), name), []).append(
            (float(r["particles"]), float(r["seconds_per_step"]), r["status"]))
    return {k: sorted(v) for k, v in lines.items()}


def exponent(points):
    """The least-squares slope of log(seconds) on log(particles) from FIT_FROM up, or None."""
    fit = [(math.log(n), math.log(s)) for n, s, _ in points if n >= FIT_FROM * 0.9]
    if len(fit) < 2:
        return None
    mx = sum(x for x, _ in fit) / len(fit)
    my = sum(y for _, y in fit) / len(fit)
    sxx = sum((x - mx) ** 2 for x, _ in fit)
    return sum((x - mx) * (y - my) for x, y in fit) / sxx if sxx > 0 else None


def main(csv_path, png_path):
    with open(csv_path) as f:
        lines = series(list(csv.DictReader(f)))
    dims = sorted({d for d, _ in lines})
    # One colour per solver and path in every panel.
    names = sorted({name for _, name in lines})
    colours = {name: f"C{k % 10}" for k, name in enumerate(names)}
    fig, axes = plt.subplots(1, len(dims), figsize=(6.5 * len(dims), 5), squeeze=False)
    for ax, dim in zip(axes[0], dims):
        for (d, name), points in sorted(lines.items()):
            if d != dim:
                continue
            p = exponent(points)
            label = f"{name} (p = {p:.2f})" if p is not None else f"{name} (p: < 2 sizes ≥ 1e4)"
            x = [n for n, _, _ in points]
            y = [s for _, s, _ in points]
            (line,) = ax.loglog(x, y, "o-", label=label, color=colours[name])
            # A run stopped by the time limit measured fewer steps: an open marker.
            for n, s, status in points:
                if status != "ok":
                    ax.plot(n, s, "o", mfc="white", mec=line.get_color())
            print(f"{dim}D {name}: exponent {p if p is None else round(p, 3)}")
        ax.set_title(f"{dim}D dam break, real water (K = 2.2e9 Pa), CFL 0.5")
        ax.set_xlabel("particles")
        ax.set_ylabel("seconds per step")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("bench/scaling.sh: open markers = run not 'ok' (time limit, degraded)", fontsize=9)
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    print(f"plot_scaling.py: {png_path}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
