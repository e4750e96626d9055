#!/usr/bin/python3
"""Snapshots of an ipsph run: particles at a few output times, coloured by speed.

Usage: /usr/bin/python3 app/plot_frames.py RUN_DIR OUT.png [t1 t2 ...]
(Debian's python3 with python3-matplotlib; the run must have written frames.)"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from read_vtu import frame_series, read_frame  # noqa: E402


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    run_dir, out = sys.argv[1], sys.argv[2]
    series = frame_series(run_dir)
    if not series:
        sys.exit(f"{run_dir}: no frames listed in particles.pvd")
    wanted = [float(t) for t in sys.argv[3:]] or [series[int(k * (len(series) - 1) / 3)][0] for k in range(4)]
    chosen = [min(series, key=lambda f: abs(f[0] - t)) for t in wanted]
    frames = [read_frame(path) for _, path in chosen]
    points = np.concatenate([f["points"] for f in frames])
    lo, hi = points.min(axis=0), points.max(axis=0)
    speed_max = max(np.linalg.norm(f["velocity"], axis=1).max() for f in frames) or 1.0
    cols = 2 if len(frames) == 4 else len(frames)
    rows = (len(frames) + cols - 1) // cols
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 1.9 * rows + 0.6), squeeze=False)
    for ax, (t, _), f in zip(axes.flat, chosen, frames):
        speed = np.linalg.norm(f["velocity"], axis=1)
        sc = ax.scatter(f["points"][:, 0], f["points"][:, 1], c=speed, s=1.5, cmap="viridis",
                        vmin=0, vmax=speed_max, linewidths=0)
        ax.set_title(f"t = {t:.3f} s", fontsize=9)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.tick_params(labelsize=7)
    fig.colorbar(sc, ax=axes.ravel().tolist(), shrink=0.8, label="speed (m/s)")
    fig.savefig(out, dpi=150, bbox_inches="tight")


if __name__ == "__main__":
    main()
