#!/usr/bin/python3
"""bench/scaling.sh's table: one CSV row per run of OUT/runs.tsv (docs/performance.md, "Scaling").

Usage: /usr/bin/python3 bench/scaling_table.py RUNS_TSV OUT_CSV [OUT_MD]   (OUT_MD: the same as a
Markdown table, for docs/performance.md)

seconds_per_step is the run loop's wall time (steps.csv, cumulative, first step included) over
its steps; seconds_per_later_step the same without the first step (the steps after it over their
count; empty for a one-step run): the first step also pays what a run pays once, such as MPI's
start on the pcg path (about 0.2 s) and the first neighbour grid, which a 2-step IP run would
otherwise spread over its steps while WCSPH spreads it over a thousand; newton_per_step the mean
Newton iterations of an IP step; seconds_per_iteration their quotient; peak_memory_mib the
largest resident set (/usr/bin/time -v, else summary.json); step_ratio_vs_wcsph a row's seconds
per step over WCSPH's at the same dimension and size, later_step_ratio_vs_wcsph the same for the
later steps. A run that failed, was skipped or killed keeps its row with its status and empty
figures.
"""
import csv
import json
import os
import re
import sys

FIELDS = ["dim", "target_particles", "particles", "solver", "linear", "threads", "status",
          "steps", "simulated_time", "dt", "seconds_per_step", "newton_per_step",
          "seconds_per_iteration", "peak_memory_mib", "step_ratio_vs_wcsph", "exit_code",
          "seconds_per_later_step", "later_step_ratio_vs_wcsph"]


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return {}


def read_steps(path):
    try:
        with open(path) as f:
            return list(csv.DictReader(f))
    except OSError:
        return []


def peak_memory(run_dir, summary):
    try:
        with open(os.path.join(run_dir, "time.txt")) as f:
            found = re.search(r"Maximum resident set size \(kbytes\): (\d+)", f.read())
        if found:
            return int(found.group(1)) / 1024.0
    except OSError:
        pass
    return summary.get("peak_memory_mib")


def figures(run):
    summary = read_json(os.path.join(run["dir"], "summary.json"))
    steps = read_steps(os.path.join(run["dir"], "steps.csv"))
    row = {"dim": run["dim"], "target_particles": run["target"], "solver": run["solver"],
           "linear": run["linear"], "status": run["status"], "exit_code": run["exit_code"],
           "particles": summary.get("particles", ""), "threads": summary.get("threads", ""),
           "peak_memory_mib": "" if run["status"] == "unknown_path"
           else peak_memory(run["dir"], summary)}
    # A failed run writes the step it failed in (steps.csv, NaN iterations): not a measured step.
    if steps and run["status"] not in ("failed", "timeout", "unknown_path"):
        n = len(steps)
        per_step = float(steps[-1]["wall_time_s"]) / n
        row.update(steps=n, simulated_time=float(steps[-1]["time"]),
                   dt=float(steps[-1]["time"]) / n, seconds_per_step=per_step)
        if n >= 2:
            row["seconds_per_later_step"] = (float(steps[-1]["wall_time_s"]) -
                                             float(steps[0]["wall_time_s"])) / (n - 1)
        if "newton_iterations" in steps[0]:
            its = sum(float(s["newton_iterations"]) for s in steps) / n
            row.update(newton_per_step=its, seconds_per_iteration=per_step / its if its else "")
    return row


def cell(value, digits=3):
    if value in ("", None):
        return ""
    return f"{value:.{digits}g}" if isinstance(value, float) else str(value)


def write_markdown(rows, md_path):
    head = ["dim", "particles", "solver", "linear", "threads", "status", "steps", "s/step",
            "Newton/step", "s/iteration", "peak MiB", "× WCSPH step", "s/later step",
            "later × WCSPH"]
    keys = ["dim", "particles", "solver", "linear", "threads", "status", "steps",
            "seconds_per_step", "newton_per_step", "seconds_per_iteration", "peak_memory_mib",
            "step_ratio_vs_wcsph", "seconds_per_later_step", "later_step_ratio_vs_wcsph"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        shown = dict(r, particles=r.get("particles") or f"({r['target_particles']})")
        lines.append("| " + " | ".join(cell(shown.get(k, "")) for k in keys) + " |")
    with open(md_path, "w") as f:
        f.write("\n".join(lines) + "\n")


def main(runs_path, csv_path, md_path=None):
    with open(runs_path) as f:
        runs = list(csv.DictReader(f, delimiter="\t"))
    rows = [figures(r) for r in runs]
    for figure, ratio in (("seconds_per_step", "step_ratio_vs_wcsph"),
                          ("seconds_per_later_step", "later_step_ratio_vs_wcsph")):
        wcsph = {(r["dim"], r["target_particles"]): r.get(figure)
                 for r in rows if r["solver"] == "wcsph"}
        for r in rows:
            base = wcsph.get((r["dim"], r["target_particles"]))
            if base and r.get(figure):
                r[ratio] = r[figure] / base
    with open(csv_path, "w", newline="") as f:
        out = csv.DictWriter(f, FIELDS, restval="")
        out.writeheader()
        for r in rows:
            out.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})
    if md_path:
        write_markdown(rows, md_path)
    print(f"scaling_table.py: {len(rows)} rows in {csv_path}", file=sys.stderr)


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit(__doc__)
    main(*sys.argv[1:])
