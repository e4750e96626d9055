#!/usr/bin/python3
"""Work-precision diagram of an `ipsph compare` sweep.

    /usr/bin/python3 app/plot_compare.py DIR/compare.csv DIR/compare.png

One panel per error metric found in the CSV (log error against log wall time), one curve per
series (the IP solver per Newton tolerance, WCSPH per stiffness), each point labelled with
its knob (the IP step h or the WCSPH CFL factor). Only runs with status "ok" are drawn; the
others are counted in the title. Needs Debian's python3-matplotlib; exits non-zero with a
message on stderr if it cannot plot.
"""

import csv
import math
import sys

# (column, axis label) in panel order; a panel is drawn when some run has a positive value.
PANELS = [
    ("reference_position_rms_per_spacing", "position RMS vs reference at end / s"),
    ("reference_position_rms_frames_per_spacing", "position RMS vs reference, all frames / s"),
    ("front_rms_error", "surge front RMS error (Z, units of a)"),
    ("front_rms_error_shifted", "surge front RMS error, best T shift"),
    ("height_rms_error", "column height RMS error (H)"),
    ("semi_axis_error", "max relative semi-axis error"),
    ("pressure_rms_error", "hydrostatic pressure RMS / (rho0 g H)"),
    ("max_density_error", "max compression (rho/rho0 - 1)"),
    ("mean_density_error", "mean compression"),
]


def number(text):
    try:
        value = float(text)
    except (TypeError, ValueError):
        return math.nan
    return value


def main(argv):
    if len(argv) != 3:
        print("usage: plot_compare.py compare.csv compare.png", file=sys.stderr)
        return 2
    csv_path, png_path = argv[1], argv[2]
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as error:
        print(f"plot_compare.py: cannot import matplotlib ({error}); install python3-matplotlib",
              file=sys.stderr)
        return 1

    with open(csv_path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        print(f"plot_compare.py: {csv_path} has no runs", file=sys.stderr)
        return 1
    finished = [r for r in rows if r.get("status") == "ok"]
    skipped = len(rows) - len(finished)

    panels = []
    for column, label in PANELS:
        if column in rows[0] and any(number(r[column]) > 0 for r in finished):
            panels.append((column, label))
    if not panels:
        panels = [("wall_time_s", "wall time (no error metric available)")]

    series = []
    for r in finished:
        if r["series"] not in series:
            series.append(r["series"])

    columns = min(3, len(panels))
    lines = math.ceil(len(panels) / columns)
    figure, axes = plt.subplots(lines, columns, figsize=(5.2 * columns, 4.0 * lines), squeeze=False)
    ip_colours = ["#1f77b4", "#17becf", "#2ca02c", "#9467bd"]
    wcsph_colours = ["#d62728", "#ff7f0e", "#8c564b", "#e377c2"]
    style = {}
    for name in series:
        if name.startswith("wcsph"):
            style[name] = (wcsph_colours[sum(1 for s in style if s.startswith("wcsph")) % 4], "s")
        else:
            style[name] = (ip_colours[sum(1 for s in style if not s.startswith("wcsph")) % 4], "o")

    for k, (column, label) in enumerate(panels):
        ax = axes[k // columns][k % columns]
        for name in series:
            points = []
            for r in finished:
                if r["series"] != name:
                    continue
                x, y = number(r["wall_time_s"]), number(r[column])
                if x > 0 and y > 0 and math.isfinite(x) and math.isfinite(y):
                    knob = f"h={float(r['dt']):.2g}" if r["solver"] == "ip" else f"λ={float(r['cfl']):.2g}"
                    points.append((x, y, knob, r.get("is_reference") == "yes"))
            if not points:
                continue
            colour, marker = style[name]
            ax.plot([p[0] for p in points], [p[1] for p in points], marker=marker, color=colour,
                    label=name, linewidth=1.2, markersize=5)
            for x, y, knob, reference in points:
                ax.annotate(knob + (" (ref)" if reference else ""), (x, y), fontsize=6,
                            xytext=(3, 3), textcoords="offset points", color=colour)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("wall time (s)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
        if k == 0 and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7)
        if not finished:
            ax.text(0.5, 0.5, "no run finished", transform=ax.transAxes, ha="center")
    for k in range(len(panels), lines * columns):
        axes[k // columns][k % columns].axis("off")
    title = "Work-precision: error against wall time"
    if skipped:
        title += f" ({skipped} run(s) failed or over budget, not shown)"
    figure.suptitle(title)
    figure.tight_layout()
    figure.savefig(png_path, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
