#!/usr/bin/python3
"""Work-precision diagram of an `ipsph compare` sweep.

    /usr/bin/python3 app/plot_compare.py DIR/compare.csv DIR/compare.png

One panel per error metric found in the CSV (log error against log wall time). Each solver has
its colour; each of its series (an IP tolerance, a WCSPH stiffness, ...) a shade of it, and
each resolution a marker shape, so a solver's curves span step and resolution together. Each
solver's Pareto front over all its runs (no faster run of it has a lower error) is the thick
translucent staircase of its colour. Finished runs are drawn: "ok" filled, "degraded" (some
Newton step hit the iteration cap) hollow; runs over budget or failed are counted in the title.
Needs Debian's python3-matplotlib; exits non-zero with a message on stderr if it cannot plot.
"""

import csv
import math
import sys

# (column, axis label) in panel order; a panel is drawn when some run has a positive value.
PANELS = [
    ("front_rms_error", "surge front RMS error (Z, units of a)"),
    ("front_rms_error_shifted", "surge front RMS error, best T shift"),
    ("height_rms_error", "column height RMS error (H)"),
    ("semi_axis_error", "max relative semi-axis error"),
    ("pressure_rms_error", "hydrostatic pressure RMS / (rho0 g H)"),
    ("reference_position_rms_per_spacing", "position RMS vs reference at end / s"),
    ("reference_position_rms_frames_per_spacing", "position RMS vs reference, all frames / s"),
    ("max_density_error", "max compression (rho/rho0 - 1)"),
    ("mean_density_error", "mean compression"),
]

FINISHED = ("ok", "degraded")
# One colour map per solver (its series take shades of it), in the order solvers appear.
COLOUR_MAPS = ["Blues", "Reds", "Greens", "Purples", "Oranges", "Greys", "YlOrBr", "PuRd"]
MARKERS = ["o", "s", "^", "D", "v", "P", "X", "*"]


def number(text):
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def unique(values):
    out = []
    for v in values:
        if v not in out:
            out.append(v)
    return out


def pareto(points):
    """The points (x, y) no other point beats in both (<= in both, < in one), sorted by x."""
    front = [p for p in points
             if not any(q[0] <= p[0] and q[1] <= p[1] and (q[0] < p[0] or q[1] < p[1])
                        for q in points)]
    return sorted(set(front))


def knob(row):
    if number(row.get("cfl")) > 0:
        return f"λ={number(row['cfl']):.2g}"
    if number(row.get("dt")) > 0:
        return f"h={number(row['dt']):.2g}"
    return ""


def styles(rows, plt):
    """Colour of each series (by solver, shaded) and marker of each resolution."""
    solvers = unique(r["solver"] for r in rows)
    colour = {}
    for k, solver in enumerate(solvers):
        cmap = plt.get_cmap(COLOUR_MAPS[k % len(COLOUR_MAPS)])
        series = unique(r["series"] for r in rows if r["solver"] == solver)
        for j, name in enumerate(series):
            colour[name] = cmap(0.9 - 0.45 * j / max(1, len(series) - 1) if len(series) > 1 else 0.8)
        colour[solver] = cmap(0.8)
    resolutions = unique(r.get("resolution", "") for r in rows)
    marker = {res: MARKERS[k % len(MARKERS)] for k, res in enumerate(resolutions)}
    return solvers, colour, marker


def usable(x, y):
    return x > 0 and y > 0 and math.isfinite(x) and math.isfinite(y)


def draw_panel(ax, column, label, rows, solvers, colour, marker):
    fronts = {}
    for solver in solvers:
        # The front over all the solver's runs at every resolution (a reference run's own zero
        # error is not on the log axis).
        points = [(number(r["wall_time_s"]), number(r[column])) for r in rows
                  if r["solver"] == solver]
        points = [p for p in points if usable(*p)]
        front = pareto(points)
        fronts[solver] = set(front)
        if front:
            # Held level to the solver's slowest run: everything right of the staircase and
            # above it is beaten by a front point (a one-point front shows as a bar).
            xs = [p[0] for p in front] + [max(p[0] for p in points)]
            ys = [p[1] for p in front] + [front[-1][1]]
            ax.step(xs, ys, where="post", color=colour[solver], linewidth=6, alpha=0.3,
                    solid_capstyle="round", zorder=1)
    for name in unique(r["series"] for r in rows):
        points = [(number(r["wall_time_s"]), number(r[column]), r) for r in rows
                  if r["series"] == name]
        points = [p for p in points if usable(p[0], p[1])]
        if not points:
            continue
        c = colour[name]
        ax.plot([p[0] for p in points], [p[1] for p in points], color=c, linewidth=1.0, zorder=2)
        for x, y, r in points:
            hollow = r["status"] == "degraded"
            ax.plot([x], [y], marker=marker[r.get("resolution", "")], color=c, markersize=5.5,
                    markerfacecolor="white" if hollow else c, markeredgewidth=1.2, zorder=3)
            # Only the front's points are labelled with their knob: the rest would crowd it.
            if (x, y) in fronts[r["solver"]]:
                ax.annotate(knob(r), (x, y), fontsize=6, xytext=(3, 3),
                            textcoords="offset points", color=c)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("wall time (s)")
    ax.set_ylabel(label)
    ax.grid(True, which="both", alpha=0.3)


def legend_handles(rows, solvers, colour, marker, plt):
    from matplotlib.lines import Line2D
    handles = []
    for solver in solvers:
        handles.append(Line2D([], [], color=colour[solver], linewidth=6, alpha=0.3,
                              label=f"{solver}: Pareto front"))
        for name in unique(r["series"] for r in rows if r["solver"] == solver):
            handles.append(Line2D([], [], color=colour[name], linewidth=1.0, label=name))
    resolutions = unique(r.get("resolution", "") for r in rows)
    if len(resolutions) > 1:
        for res in resolutions:
            across = next((r.get("particles_across", "") for r in rows
                           if r.get("resolution", "") == res), "")
            particles = next((r.get("particles", "") for r in rows
                              if r.get("resolution", "") == res), "")
            text = f"n = {number(across):.3g} ({particles} particles)" if across else res
            handles.append(Line2D([], [], color="black", marker=marker[res], linestyle="none",
                                  label=text))
    handles.append(Line2D([], [], color="black", marker="o", markerfacecolor="white",
                          linestyle="none", label="degraded (hollow)"))
    return handles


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
    finished = [r for r in rows if r.get("status") in FINISHED]
    skipped = len(rows) - len(finished)

    panels = [(c, label) for c, label in PANELS
              if c in rows[0] and any(number(r[c]) > 0 for r in finished)]
    if not panels:
        panels = [("wall_time_s", "wall time (no error metric available)")]

    solvers, colour, marker = styles(finished or rows, plt)
    handles = legend_handles(finished or rows, solvers, colour, marker, plt)
    columns = min(3, len(panels))
    lines = math.ceil(len(panels) / columns)
    spare = lines * columns - len(panels)  # an empty cell holds the legend
    width = 5.0 * columns + (0 if spare else 3.2)
    figure, axes = plt.subplots(lines, columns, figsize=(width, 4.0 * lines), squeeze=False)
    for k, (column, label) in enumerate(panels):
        ax = axes[k // columns][k % columns]
        draw_panel(ax, column, label, finished, solvers, colour, marker)
        if not finished:
            ax.text(0.5, 0.5, "no run finished", transform=ax.transAxes, ha="center")
    for k in range(len(panels), lines * columns):
        axes[k // columns][k % columns].axis("off")
    title = "Work-precision: error against wall time (labels: the knob of each Pareto point)"
    if skipped:
        title += f"; {skipped} run(s) over budget or failed, not shown"
    figure.suptitle(title)
    if spare:
        axes[-1][columns - spare].legend(handles=handles, loc="center left", fontsize=7.5,
                                         frameon=False)
        figure.tight_layout()
    else:
        figure.legend(handles=handles, loc="center right", fontsize=7, frameon=False)
        figure.tight_layout(rect=(0, 0, 1 - 3.0 / width, 1))
    figure.savefig(png_path, dpi=110)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
