#!/usr/bin/env bash
# Scaling benchmark: seconds per step against particle count for the IP solver (every linear
# path), WCSPH and DFSPH on the dam-break family at real water (docs/performance.md, "Scaling").
#
# Usage: bash bench/scaling.sh [--quick] [--time-limit S] [--steps N] [--threads N]
#                              [--dims "D ..."] [--sizes "N ..."]
#                              [--out DIR] [--csv FILE] [--plot FILE]
#   (--csv alone puts the plot beside it, FILE's .csv made .png; --dims or --sizes without
#   --csv write bench/results/scaling_subset.{csv,png}, never the full table's files)
#   full:    2D 10^3 ... 10^6 particles, 3D 10^3 ... 10^5 (hours; the per-run limit caps each)
#   --quick: 2D 10^3, 10^4 and 3D 10^3 (under 3 minutes)
#   --time-limit S  wall seconds per run (default 900, quick 60): a run past it stops as
#                   over_budget (ipsph --budget) and is recorded with the steps it made; a run
#                   still going at 2 S + 30 s gets SIGTERM (interrupted), SIGKILL 10 s later
#                   (timeout)
#   --steps N       IP steps per run (default 4); WCSPH and DFSPH cover the same simulated time
#   --threads N     ipsph --threads (default 1: ipsph's own default follows the machine's
#                   load, which would mix thread counts across the rows of one table)
#   --dims "D ..."  only these dimensions (default "2 3")
#   --sizes "N ..." these particle counts instead of the mode's, in every dimension run
#
# Every size is the scene file refined by `--set particle_spacing=s` (the override `ipsph
# compare --resolutions` uses, scenes/refine.hpp), s = a (2 / N)^(1/d) for N particles in the
# a x 2a (x a) column. The IP step is h = 1 ms x s / 2.8575 mm: the dam break's 1 ms at its own
# spacing, CFL v h / s = 0.5 at 1.4 m/s. The state is not rest (from rest the first steps need
# one Newton iteration): the column starts with the divergence-free collapse flow
# u = k x, v = -k y (k = 11 /s, zero normal velocity at the back wall and floor, 1.4 m/s at the
# top corner, the dam break's peak speed), which keeps CFL 0.5 at every size.
#
# A linear path the build does not know (an "expected one of" refusal of solvers.ip.linear) is
# skipped with status "unknown_path"; any other failure is a row with its status.
set -uo pipefail
cd "$(dirname "$0")/.."

quick=0 limit="" steps=4 threads=1 out="" csv="" plot="" dims="2 3" sizes=""
while [ $# -gt 0 ]; do
  case "$1" in
    --quick) quick=1 ;;
    --time-limit) limit=$2; shift ;;
    --steps) steps=$2; shift ;;
    --threads) threads=$2; shift ;;
    --out) out=$2; shift ;;
    --csv) csv=$2; shift ;;
    --plot) plot=$2; shift ;;
    --dims) dims=$2; shift ;;
    --sizes) sizes=$2; shift ;;
    -h|--help) sed -n '2,31p' "$0"; exit 0 ;;
    *) echo "scaling.sh: unknown option $1" >&2; exit 2 ;;
  esac
  shift
done
# A CSV of one's own gets its plot beside it; a subset never overwrites the full table's files.
if [ -n "$csv" ] && [ -z "$plot" ]; then plot="${csv%.csv}.png"; fi
if { [ "$dims" != "2 3" ] || [ -n "$sizes" ]; } && [ -z "$csv" ]; then
  csv=bench/results/scaling_subset.csv; plot=${plot:-bench/results/scaling_subset.png}
  out=${out:-out/scaling_subset}
fi
if [ $quick = 1 ]; then
  sizes_2d="1000 10000"; sizes_3d="1000"
  limit=${limit:-60}; out=${out:-out/scaling_quick}
  csv=${csv:-bench/results/scaling_quick.csv}; plot=${plot:-bench/results/scaling_quick.png}
else
  sizes_2d="1000 10000 100000 1000000"; sizes_3d="1000 10000 100000"
  limit=${limit:-900}; out=${out:-out/scaling}
  csv=${csv:-bench/results/scaling.csv}; plot=${plot:-docs/img/scaling.png}
fi
python=/usr/bin/python3
mkdir -p "$out" "$(dirname "$csv")" "$(dirname "$plot")"
if [ ! -x build/ipsph ]; then
  cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null && cmake --build build -j2 --target ipsph >/dev/null
fi

column=0.05715        # a: the column width of both dam-break scenes (m)
base_spacing=0.0028575
k=11                  # collapse-flow rate (1/s)
runs="$out/runs.tsv"
printf 'dim\ttarget\tsolver\tlinear\tdir\texit_code\tstatus\n' > "$runs"

# run_one DIM TARGET SOLVER LINEAR: one ipsph run into $out/<name>, one line of runs.tsv.
run_one() {
  local dim=$1 target=$2 solver=$3 linear=$4
  local spacing dt span scene velocity gradient
  spacing=$(awk -v a=$column -v n="$target" -v d="$dim" 'BEGIN { printf "%.17g", a * (2 / n) ^ (1 / d) }')
  dt=$(awk -v s="$spacing" -v s0=$base_spacing 'BEGIN { printf "%.17g", 1e-3 * s / s0 }')
  span=$(awk -v h="$dt" -v n="$steps" 'BEGIN { printf "%.17g", h * n }')
  if [ "$dim" = 2 ]; then
    scene=scenes/dam_break_2d.json
    velocity=$(awk -v a=$column -v k=$k 'BEGIN { printf "[%.6g,%.6g]", k * a / 2, -k * a }')
    gradient="[$k,0,0,-$k]"
  else
    scene=scenes/dam_break_3d.json
    velocity=$(awk -v a=$column -v k=$k 'BEGIN { printf "[%.6g,%.6g,0]", k * a / 2, -k * a }')
    gradient="[$k,0,0,0,-$k,0,0,0,0]"
  fi
  local name="${dim}d_${target}_${solver}${linear:+_$linear}"
  local dir="$out/$name"
  rm -rf "$dir"; mkdir -p "$dir"
  local args=(run "$scene" --solver "$solver" --out "$dir" --quiet --no-frames --budget "$limit"
    --set "particle_spacing=$spacing" --set fluid.bulk_modulus=2.2e9
    --set "end_time=$span" --set "output_interval=$span"
    --set "blocks[0].velocity=$velocity" --set "blocks[0].velocity_gradient=$gradient")
  [ "$solver" = ip ] && args+=(--dt "$dt" --set "solvers.ip.linear=$linear")
  [ -n "$threads" ] && args+=(--threads "$threads")
  local start code status
  start=$(date +%s)
  /usr/bin/time -v -o "$dir/time.txt" timeout -k 10 $((2 * limit + 30)) ./build/ipsph "${args[@]}" \
    > "$dir/log.txt" 2>&1
  code=$?
  if [ -f "$dir/summary.json" ]; then
    status=$("$python" -c 'import json,sys; print(json.load(open(sys.argv[1]))["status"])' "$dir/summary.json")
  elif [ $code = 2 ] && grep -q "solvers.ip.linear" "$dir/log.txt"; then
    status=unknown_path
  elif [ $code = 124 ] || [ $code = 137 ]; then
    status=timeout
  else
    status=failed
  fi
  printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$dim" "$target" "$solver" "${linear:--}" "$dir" "$code" "$status" >> "$runs"
  printf '%-28s %-12s %4ss\n' "$name" "$status" $(($(date +%s) - start)) >&2
}

started=$(date +%s)
for dim in $dims; do
  these=$sizes_2d; [ $dim = 3 ] && these=$sizes_3d
  [ -n "$sizes" ] && these=$sizes
  for target in $these; do
    # WCSPH first: the IP rows' step ratio is taken against it.
    run_one $dim "$target" wcsph ""
    run_one $dim "$target" dfsph ""
    for linear in schur full pcg; do run_one $dim "$target" ip $linear; done
  done
done
"$python" bench/scaling_table.py "$runs" "$csv" "$out/scaling.md" || exit 1
"$python" bench/plot_scaling.py "$csv" "$plot" || echo "scaling.sh: no plot (matplotlib?)" >&2
echo "scaling.sh: $(($(date +%s) - started)) s; $csv, $plot, $out/scaling.md" >&2
