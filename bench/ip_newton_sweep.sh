#!/usr/bin/env bash
# Newton iterations per step of the IP solver on the 2D dam break at real water stiffness,
# for every bulk model, Hessian model, line search and step (docs/solver.md, large steps).
# Usage: bash bench/ip_newton_sweep.sh [OUT_DIR] [THREADS]    (writes OUT_DIR/newton_sweep.md)
#   IPSPH_SWEEP_DTS="0.001 0.005"  IPSPH_SWEEP_MODELS="gauss_newton"  IPSPH_SWEEP_BULK="nonlinear"
#   IPSPH_SWEEP_LINE_SEARCH="auto"
# restrict the sweep (defaults: h = 1, 2, 5, 10, 20 ms; every Hessian and bulk model this
# build accepts; the line search as solvers.ip.curvature_step = "auto" chooses it per step
# (the default), halving from the full step (false) and with the curvature step (true)).
# A run that fails is a row with its status.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/newton_sweep}
threads=${2:-1}
mkdir -p "$out"
[ -x build/ipsph ] || { cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null && cmake --build build -j2 --target ipsph >/dev/null; }
table="$out/newton_sweep.md"
{
  echo "| bulk model | Hessian model | line search | h (ms) | status | CFL v_max h / r_s (max) | Newton its/step mean | max | cap hits | backtracks | max compression | front RMS (a) | wall (s) | s per iteration (ms) | discarded solves (their its) |"
  echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
} > "$table"
for bulk in ${IPSPH_SWEEP_BULK:-nonlinear linearized hybrid}; do
 for model in ${IPSPH_SWEEP_MODELS:-gauss_newton lumped projected}; do
 for search in ${IPSPH_SWEEP_LINE_SEARCH:-auto halving curvature}; do
  case "$search" in auto) curvature=auto ;; curvature) curvature=true ;; *) curvature=false ;; esac
  for dt in ${IPSPH_SWEEP_DTS:-0.001 0.002 0.005 0.010 0.020}; do
    run="$out/${bulk}_${model}_${search}_${dt}"
    # The run loop cuts a step at the next output time: a step above the scene's 10 ms output
    # interval needs the interval raised, or the 20 ms row is the 10 ms run again.
    interval=$(awk -v h="$dt" 'BEGIN { print (h > 0.01 ? h : 0.01) }')
    rm -rf "$run"
    ./build/ipsph run scenes/dam_break_2d.json --solver ip --dt "$dt" --threads "$threads" --quiet --no-frames \
      --set fluid.bulk_modulus=2.2e9 --set output_interval="$interval" --set solvers.ip.hessian="$model" --set solvers.ip.bulk_model="$bulk" \
      --set solvers.ip.curvature_step="$curvature" --out "$run" 2> "$run.log" || true
    /usr/bin/python3 - "$run" "$model" "$dt" "$bulk" "$run.log" "$search" >> "$table" <<'PY'
import csv, json, os, sys
run, model, dt, bulk, log, search = sys.argv[1], sys.argv[2], float(sys.argv[3]), sys.argv[4], sys.argv[5], sys.argv[6]
if not os.path.exists(f"{run}/summary.json"):
    why = open(log).read().strip().splitlines()
    print(f"| {bulk} | {model} | {search} | {dt*1e3:g} | not run: {why[-1] if why else '?'} |" + " |" * 10)
    sys.exit(0)
s = json.load(open(f"{run}/summary.json"))
rows = list(csv.DictReader(open(f"{run}/steps.csv")))
cfl = max(float(r["cfl"]) for r in rows) if rows else float("nan")
its = s.get("newton_iterations_total", 0)
per = 1e3 * s["wall_time_s"] / its if its else float("nan")
front = s.get("metrics", {}).get("front_rms_error")
halved = s.get("halved_steps", {})
print(f"| {bulk} | {model} | {search} | {dt*1e3:g} | {s.get('status')} | {cfl:.2f} | {s.get('newton_iterations_mean', 0):.2f} | {s.get('newton_iterations_max', 0)} | "
      f"{s.get('iteration_cap_hits', 0)} | {s.get('line_search_backtracks', 0)} | {s.get('max_density_error', 0):.1e} | "
      f"{front if front is None else round(front, 3)} | {s['wall_time_s']:.1f} | {per:.2f} | "
      f"{halved.get('discarded_solves', 0)} ({halved.get('discarded_iterations', 0)}) |")
PY
  done
 done
 done
done
cat "$table"
