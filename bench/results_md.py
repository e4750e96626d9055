#!/usr/bin/python3
"""Writes docs/results.md from the sweeps in docs/results/<case>/ (called by make_results.sh).

    /usr/bin/python3 bench/results_md.py --root ROOT 'id|title|scene|extra args' ...

Each case contributes its compare.md (scene, sweep, table, legend) and compare.png; a case not
run yet is listed as such. The text between the markers

    <!-- BEGIN INTERPRETATION <id> -->  ...  <!-- END INTERPRETATION <id> -->

is the only hand-written part: it is read back from the existing docs/results.md and kept, so
regenerating never loses an interpretation. Everything else is rewritten. Standard library only.
"""

import argparse
import datetime
import os
import re
import subprocess
import sys

INTERPRETATION = re.compile(
    r"<!-- BEGIN INTERPRETATION (\S+) -->\n(.*?)<!-- END INTERPRETATION \1 -->", re.DOTALL)

PLACEHOLDER = (
    "> **INTERPRETATION PLACEHOLDER — {what}.** To be written after a full run of "
    "`bash bench/make_results.sh`: replace this paragraph (keep the markers around it; "
    "regenerating keeps what is between them).")

METHOD = r"""
## How the comparison is made: `ipsph compare`

    ipsph compare SCENE.json --out DIR [--solvers LIST] [--resolutions LIST | --spacings LIST]
                  [--dts LIST] [--tolerances LIST] [--cfls LIST] [--dfsph-tolerances LIST]
                  [--error-target E] [--threads N] [--budget SECONDS] [--reference-dt H]
                  [--set path=value]... [--no-plot] [--quiet]

runs the scene once per setting of each solver's own accuracy knob, at each resolution asked
for, every run with the same thread count, in one invocation, and sets each run's error
against its wall time — the work-precision diagram. At one resolution every solver's error
sits on the same spatial floor (the IP front error on the dam break is 0.12–0.13 a from
h = 0.12 ms to 10 ms), so the frontier that matters spans resolution and step together.

### The solvers

`--solvers` (default `ip,wcsph`) takes the names of `app/compare_solvers.cpp`'s table — each a
solver of the registry (`solvers/solver.hpp`), the scene overrides that make it a variant, and
its sweep — or any other solver of the registry, run once at the scene's settings. Each has
its own curves, rows and Pareto front.

| name | runs | overrides | sweep |
|---|---|---|---|
| `ip` | ip | — | time step h × Newton density tolerance |
| `ip-lbfgs` | ip | `solvers.ip.minimizer=lbfgs` | as `ip` |
| `ip-linearized` | ip | `solvers.ip.bulk_model=linearized` | as `ip` |
| `wcsph` | wcsph | — | CFL factor × stiffness |
| `dfsph` | dfsph | — | CFL factor × density tolerance |

A name that is neither, a variant whose solver this build lacks, or a variant whose override
this build's scene format rejects is bad input (exit status 2) before any run.

### The resolutions

`--resolutions 10,20,40` runs the whole sweep once per resolution, given as particles across
the scene's validation length (`scenes/refine.hpp`, docs/scenes.md "Refining a scene"): the
column width a of a dam break, the radius of the elliptical drop, the width of the hydrostatic
tank, else the first block's smallest extent. `--spacings 0.005,0.0025` gives the particle
spacings in metres instead. Only `particle_spacing` changes (`--set particle_spacing=s`, after
the user's `--set`); the geometry stays. Resolutions run coarse first; run names are prefixed
with `n10_`, `n20_` (or `s0.005_`), curve labels end in `n = 10`. Without either option the
sweep runs at the scene's own spacing and names carry no prefix.

### The sweep

At each resolution the sweep is derived from the scene (after the `--set` overrides, which
apply to every run): κ its bulk modulus, c = √(κ/ρ0) the sound speed at that stiffness, v_max
the largest initial particle speed or the free-fall speed √(2 |g| H) over the fluid's extent H
along gravity, whichever is larger (a dam break: √(2 g H_column); a drop: its largest initial
speed), and h_CFL = λ r_s / (c + v_max) the step WCSPH takes at the scene's stiffness (λ the
scene's `solvers.wcsph.cfl`; r_s, and so h_CFL, shrinks with the spacing).

| solver | knob | default values |
|---|---|---|
| IP (each IP variant) | time step h (`--dts`) | up to 5 steps, geometric, at least a factor 2 apart, from h_CFL up to the output interval (the largest step the run loop takes: steps land on output times). When the output interval exceeds 81 h_CFL (real stiffness), the 5 steps are the interval divided by 81, 27, 9, 3 and 1. Rounded to 3 digits. |
| IP | Newton density tolerance ε_ρ, `solvers.ip.density_tolerance` (`--tolerances`) | the scene's (default 1e-3) at every step; 10 times it at the middle step and the next larger one, where the iterations pile up (docs/design.md §2a: the tolerance trades compression for iterations). |
| WCSPH | CFL factor λ, `solvers.wcsph.cfl` (`--cfls`) | 0.1, 0.2, 0.4 |
| WCSPH | stiffness | (a) the scene's κ (`solvers.wcsph.sound_speed` = 0: c = √(κ/ρ0)); (b) the usual artificial sound speed c = 10 v_max (`solvers.wcsph.sound_speed` = 10 v_max), left out when it is within 1 % of the scene's c or v_max = 0. |
| DFSPH | CFL factor λ, `solvers.dfsph.cfl` (`--cfls`, shared with WCSPH) | 0.1, 0.2, 0.4 |
| DFSPH | density tolerance, `solvers.dfsph.density_tolerance` (`--dfsph-tolerances`) | the scene's at every factor; further values at the middle factor and the next larger one. |

The IP solver always runs at the scene's κ: it is unconditionally stable, so real stiffness
(`--set fluid.bulk_modulus=2.2e9`) costs it iterations, not steps. WCSPH at that stiffness
needs microsecond steps; every run is capped by the wall-time budget (`--budget`, default
600 s per run, 0 for none) and a run past it stops with status `over_budget`, reported as
"over budget" rather than run for hours. Values given on the command line replace the
defaults; the swept fields override a `--set` of the same field.

### The errors

* **Against experiment or exact solutions**, where the scene has them: the summary metrics of
  each run (docs/scenes.md, "Validation metrics") — `front_rms_error`,
  `front_rms_error_shifted` (with `front_best_shift_T`), `height_rms_error` (dam break, Martin
  & Moyce 1952), `semi_axis_error` (elliptical drop, Monaghan 1994), `pressure_rms_error` and
  `residual_max_speed` (hydrostatic tank). These are the errors comparable across resolutions.
* **Against a reference run** of the same resolution, for any scene: the plain IP solver at
  the smallest step of the sweep and the first tolerance, or, with `--reference-dt H` (or when
  `--solvers` leaves out `ip`), an extra IP run at step H placed first — one per resolution.
  `reference_position_rms` is the RMS particle-position difference to the reference at the end
  time, sqrt(mean_i |x_i − x_i^ref|²), particles matched by their persistent id (the runs'
  .vtu frames are read back); `reference_position_rms_frames` is the same over every output
  frame after t = 0, sqrt(mean over frames of rms_k²) (`reference_frames` of them). Both are in
  metres and, in the `_per_spacing` columns, in the run's particle spacings. The reference is a
  run of the same discretization (docs/design.md §6), so this error measures what the time
  step, the tolerance and WCSPH's compressibility change, not the spatial error. Where
  particles splash and mix, neighbouring runs may swap particles locally, which this
  particle-wise measure counts as an error of about a spacing even between well-converged runs.
* **Compression**: `max_density_error` (the largest ρ/ρ0 − 1 over the run) and
  `mean_density_error` (its mean over particles and steps), and `penetrations` (particle-steps
  outside a wall; the IP solver's barrier makes them impossible).

A run's status is `ok`, `degraded` (it finished, but some Newton step hit the iteration cap),
`over_budget`, `interrupted` or `failed`. Finished runs — `ok` and `degraded` — have reference
errors and stand in the best values, the Pareto fronts and the headline; degraded ones are
marked as such everywhere. A run that failed or went over budget has no reference error (its
frames stop early); its scene metrics cover the time it reached. If a reference itself went
over budget, the frame-wise error uses the frames it reached and the end-time error is not
available.

### The headline and the Pareto fronts

compare.md opens with one sentence: at the error a user would accept — the scene's
`validation.error_target` (docs/scenes.md) or `--error-target`, on the scene type's headline
metric (`front_rms_error` for a dam break, `semi_axis_error` for the drop,
`pressure_rms_error` for the tank, `reference_position_rms_frames_per_spacing` for a scene
without validation) — which solver's fastest finished run within it is the fastest, with its
setting and resolution, how many times faster it is than each other solver's fastest run
within it, and which solvers do not reach it (with their lowest error); or that no run reaches
it. A solver's Pareto front of a metric is the set of its finished runs, at every resolution,
that no other run of the same solver beats in both wall time and error.

### What it writes

* `DIR/compare.csv`: one row per run. `name` (the run's folder), `solver` (the `--solvers`
  name), `series` (its curve in the figure), `setting` (its knobs for people),
  `registry_solver`, `resolution` (the name prefix), `particles_across`, `spacing`,
  `particles`, `stiffness` (`scene` or `10 v_max`), `is_reference`, `dt` (the fixed step, or a
  CFL solver's mean step: simulated time / steps), `bulk_modulus` (ρ0 c², WCSPH's effective
  stiffness at an artificial sound speed), `sound_speed`, `cfl`, `density_tolerance`, `status`,
  `wall_time_s`, `steps`, `simulated_time`, `newton_iterations_total`,
  `newton_iterations_mean`, every numeric scene metric, `max_density_error`,
  `mean_density_error`, `penetrations`, the reference errors, `reference_frames`, `message`.
  Not-applicable cells are empty; undefined values are `nan`.
* `DIR/compare.md`: the headline; the scene, each resolution and its sweep; a short table —
  one row per run, grouped by solver: particles across and particle count, setting, status,
  wall time, steps, the scene's error metrics, mean and max compression, penetrations, and ◆
  on the runs of the solver's Pareto front of the headline metric — then the full table in
  Markdown (3 digits; the best — lowest — value of every error column among each solver's
  finished runs in **bold**), and the messages of the runs that did not finish cleanly.
* `DIR/compare.png`: error (log) against wall time (log), one panel per error metric. Each
  solver has a colour, each of its series (an IP tolerance, a WCSPH stiffness, at each
  resolution) a shade of it and each resolution a marker shape; each solver's Pareto front is
  a thick translucent staircase of its colour, its points labelled with their h or λ; degraded
  runs are hollow. Drawn by `app/plot_compare.py` with Debian's `/usr/bin/python3` and
  python3-matplotlib. If plotting fails, the command says so on stderr, still writes the CSV
  and the Markdown, and exits 0 (the numbers are the result; the figure can be redrawn with
  `/usr/bin/python3 app/plot_compare.py DIR/compare.csv DIR/compare.png`).
* `DIR/runs/<name>/`: each run's own folder (summary.json, steps.csv, frames), as
  `ipsph run` writes it.

Progress goes to stderr: "run k of n: <name> (p%), elapsed …, ETA …" — redrawn in place on a
terminal, a plain line every 5 s otherwise — and a line per finished run. The ETA weighs each
remaining run by its particles × expected steps (an IP step counted as ten explicit ones) at
the seconds per unit measured on the finished runs of the same solver (capped by the budget). The final table and the headline go
to stdout (`*` marks the best of each solver); `--quiet` silences both. Exit status: 0 when
the sweep completed — runs that failed or went over budget are results, not errors of the
command; 2 on bad input (the scene, an override, a solver or an option), before any run; 3 if
the command itself failed (e.g. it could not write its output).

Every solver's wall time includes writing its frames (the same frames, at the same output
times) and building the particles; on a shared machine they are only comparable within one
sweep.
"""


def git(root, *args):
    try:
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return ""


def cpu_model():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown CPU"


def read_lines(path):
    try:
        with open(path) as f:
            return f.read().splitlines()
    except OSError:
        return []


def run_date(root, info, result):
    """The day a case ran: case.txt's fifth line (written since 2026-12-17); else the date of
    the last commit of its result (a clone's files all carry the clone's time); else the file's
    time."""
    if len(info) > 4:
        try:
            return datetime.date.fromisoformat(info[4].strip())
        except ValueError:
            pass
    try:
        day = subprocess.run(["git", "-C", root, "log", "-1", "--format=%cs", "--", os.path.relpath(result, root)],
                             capture_output=True, text=True, check=True).stdout.strip()
        if day:
            return datetime.date.fromisoformat(day)
    except (OSError, subprocess.CalledProcessError, ValueError):
        pass
    return datetime.date.fromtimestamp(os.path.getmtime(result))


def case_section(root, case_id, title, scene, extra, kept):
    folder = os.path.join("docs", "results", case_id)
    compare_md = os.path.join(root, folder, "compare.md")
    out = [f"## {title}\n"]
    info = read_lines(os.path.join(root, folder, "case.txt"))
    command = info[1] if len(info) > 1 else (
        f"ipsph compare {scene} --out {folder} --threads N --budget S {extra}".strip())
    if os.path.exists(compare_md):
        csv = os.path.join(root, folder, "compare.csv")
        when = run_date(root, info, csv if os.path.exists(csv) else compare_md)
        took = f", {int(info[2]) / 60:.1f} min" if len(info) > 2 and info[2].isdigit() else ""
        out.append(f"`{command}` (run {when:%Y-%m-%d}{took}; "
                   f"[compare.csv]({'results/' + case_id}/compare.csv)).\n")
        with open(compare_md) as f:
            body = f.read().splitlines()
        if body and body[0].startswith("# "):
            body = body[1:]
        text = "\n".join(body).strip() + "\n"
        text = text.replace("](compare.png)", f"](results/{case_id}/compare.png)")
        out.append(text)
    else:
        out.append(f"*Not run yet*: `bash bench/make_results.sh --only {case_id}` runs "
                   f"`{command}`.\n")
    out.append(f"<!-- BEGIN INTERPRETATION {case_id} -->")
    out.append(kept[case_id].rstrip("\n") if case_id in kept else PLACEHOLDER.format(what=title))
    out.append(f"<!-- END INTERPRETATION {case_id} -->\n")
    return "\n".join(out)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", required=True)
    parser.add_argument("cases", nargs="+", help="id|title|scene|extra arguments")
    args = parser.parse_args()
    path = os.path.join(args.root, "docs", "results.md")
    kept = {}
    if os.path.exists(path):
        with open(path) as f:
            kept = {m.group(1): m.group(2) for m in INTERPRETATION.finditer(f.read())}

    commit = git(args.root, "rev-parse", "--short", "HEAD")
    dirty = " with local changes" if git(args.root, "status", "--porcelain", "--untracked-files=no") else ""
    parts = [
        "# Results: the IP solver against WCSPH, error against run time\n",
        "<!-- Generated by `bash bench/make_results.sh` (bench/results_md.py). Edit only between "
        "the INTERPRETATION markers: everything else is rewritten on every regeneration. -->\n",
        "Each section is one `ipsph compare` sweep of a shipped scene: the IP solver over its "
        "time step and Newton tolerance, WCSPH over its CFL factor at the scene's stiffness and "
        "at the usual artificial sound speed, every run's error against its wall time. How the "
        "sweep is chosen and what every column means: "
        "[How the comparison is made](#how-the-comparison-is-made-ipsph-compare).\n",
        f"Regenerate with `bash bench/make_results.sh` (`--help` for its options). This page was "
        f"generated on {datetime.date.today():%Y-%m-%d} from commit {commit or 'unknown'}{dirty}, "
        f"on {cpu_model()} ({os.cpu_count()} cores); each sweep states its thread count and BLAS.\n",
        "<!-- BEGIN INTERPRETATION summary -->",
        kept["summary"].rstrip("\n") if "summary" in kept
        else PLACEHOLDER.format(what="summary of all scenes"),
        "<!-- END INTERPRETATION summary -->\n",
    ]
    for case in args.cases:
        fields = case.split("|")
        if len(fields) != 4:
            sys.exit(f"results_md.py: a case must be 'id|title|scene|extra', got '{case}'")
        parts.append(case_section(args.root, *fields, kept))
    parts.append(METHOD.strip() + "\n")
    text = "\n".join(parts)
    temp = path + ".tmp"
    with open(temp, "w") as f:
        f.write(text)
    os.replace(temp, path)


if __name__ == "__main__":
    main()
