#!/usr/bin/python3
"""Draws the frames of an ipsph run to PNGs: particles coloured by pressure or compression,
the colliders drawn as walls. 3D runs are drawn as an orthographic projection on the x-y
plane (gravity down the page), nearer particles (larger z) drawn last.

Usage: /usr/bin/python3 app/render_frames.py RUN_DIR OUT_DIR SETTINGS.json
SETTINGS.json (written by `ipsph render`): field ("pressure" or "compression"), every (draw
every N-th frame), rest_density, spacing, dimension, colliders (the scene's, as in
docs/scenes.md). Writes OUT_DIR/frame_000000.png, ... numbered consecutively.
(Debian's python3 with python3-matplotlib.)"""
import json
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.patches as patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from read_vtu import frame_series, read_frame  # noqa: E402


def field_values(frame, field, rest_density):
    if field == "compression":
        return np.maximum(frame["density"] / rest_density - 1.0, 0.0)
    return frame["pressure"]


def collider_bounds(colliders):
    """The x-y extent of the box containers (the view), or None."""
    boxes = [c for c in colliders if c["type"] == "box"]
    if not boxes:
        return None
    lo = np.min([c["min"][:2] for c in boxes], axis=0)
    hi = np.max([c["max"][:2] for c in boxes], axis=0)
    return lo, hi


def draw_colliders(ax, colliders, t, lo, hi):
    wall = dict(edgecolor="0.35", linewidth=2.0)
    for c in colliders:
        shift = np.array(c.get("velocity") or [0.0, 0.0, 0.0])[:2] * t
        if c["type"] == "box":
            low = np.array(c["min"][:2]) + shift
            size = np.array(c["max"][:2]) - np.array(c["min"][:2])
            ax.add_patch(patches.Rectangle(low, size[0], size[1], fill=False, **wall))
        elif c["type"] == "sphere":
            center = np.array(c["center"][:2]) + shift
            ax.add_patch(patches.Circle(center, c["radius"], facecolor="0.75", **wall))
        elif c["type"] == "half_space":
            n, p = np.array(c["normal"][:2]), np.array(c["point"][:2]) + shift
            if np.linalg.norm(n) < 1e-9:
                continue  # a plane facing the viewer
            direction = np.array([-n[1], n[0]]) / np.linalg.norm(n)
            span = 2 * np.linalg.norm(hi - lo) + 1
            ends = np.array([p - span * direction, p + span * direction])
            ax.plot(ends[:, 0], ends[:, 1], color="0.35", linewidth=2.0)


def marker_area(ax, fig, spacing):
    """Scatter area (points^2) of a disk one particle spacing wide."""
    fig.canvas.draw()
    pixels = ax.transData.transform((spacing, 0))[0] - ax.transData.transform((0, 0))[0]
    return max((pixels * 72.0 / fig.dpi) ** 2, 0.5)


def main():
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    run_dir, out_dir = sys.argv[1], sys.argv[2]
    with open(sys.argv[3]) as f:
        settings = json.load(f)
    field, every = settings["field"], max(1, int(settings["every"]))
    series = frame_series(run_dir)[::every]
    if not series:
        sys.exit(f"{run_dir}: no frames listed in particles.pvd")
    frames = [read_frame(path) for _, path in series]
    values = np.concatenate([field_values(f, field, settings["rest_density"]) for f in frames])
    vmax = float(np.percentile(values, 99.5)) if values.size else 1.0
    vmax = vmax if vmax > 0 else 1.0
    vmin = min(0.0, float(np.percentile(values, 0.5))) if values.size else 0.0  # tension
    bounds = collider_bounds(settings["colliders"])
    points = np.concatenate([f["points"][:, :2] for f in frames])
    lo, hi = bounds if bounds else (points.min(axis=0), points.max(axis=0))
    pad = 0.03 * max(hi - lo)
    label = "pressure (Pa)" if field == "pressure" else "compression ρ/ρ0 − 1"
    os.makedirs(out_dir, exist_ok=True)
    aspect = (hi[1] - lo[1] + 2 * pad) / (hi[0] - lo[0] + 2 * pad)
    for k, ((t, _), frame) in enumerate(zip(series, frames)):
        width = 7.0 if aspect <= 1 else max(3.5, 7.0 / aspect)
        fig, ax = plt.subplots(figsize=(width, min(7.0, max(2.0, 6.0 * aspect)) + 0.4), dpi=120)
        ax.set_xlim(lo[0] - pad, hi[0] + pad)
        ax.set_ylim(lo[1] - pad, hi[1] + pad)
        ax.set_aspect("equal")
        x = frame["points"]
        order = np.argsort(x[:, 2]) if settings["dimension"] == 3 else np.arange(len(x))
        sc = ax.scatter(x[order, 0], x[order, 1],
                        c=field_values(frame, field, settings["rest_density"])[order], s=1.0,
                        cmap="viridis", vmin=vmin, vmax=vmax, linewidths=0)
        draw_colliders(ax, settings["colliders"], t, lo, hi)
        view = " (x-y projection)" if settings["dimension"] == 3 else ""
        ax.set_title(f"{settings.get('title', '')}  t = {t:.3f} s{view}", fontsize=10)
        ax.tick_params(labelsize=7)
        fig.colorbar(sc, ax=ax, shrink=0.8, label=label)
        fig.tight_layout()  # a fixed canvas: every PNG has the same size (the MP4 needs it)
        sc.set_sizes([marker_area(ax, fig, settings["spacing"])])
        fig.savefig(os.path.join(out_dir, f"frame_{k:06d}.png"))
        plt.close(fig)


if __name__ == "__main__":
    main()
