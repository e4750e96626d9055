#!/usr/bin/env bash
# Regenerates docs/results.md: builds ipsph if needed, runs `ipsph compare` on every shipped
# scene into docs/results/<case>/ and writes docs/results.md from the compare.md tables and
# compare.png figures (bench/results_md.py). The interpretation paragraphs of docs/results.md
# (between the INTERPRETATION markers) are kept across regenerations.
#
#   bash bench/make_results.sh [options]
#
#   --threads N        OpenMP threads of every run (default: all cores, nproc)
#   --budget S         wall-time budget of each run in seconds (default: 600)
#   --only A,B         run only these cases (ids below); the others keep their results
#   --force            re-run cases that already have docs/results/<case>/compare.csv
#   --generate-only    run nothing: rewrite docs/results.md from the results that exist
#   --keep-frames      keep the runs' .vtu frames (default: deleted after each compare;
#                      summary.json and steps.csv of every run are kept)
#   --build-dir DIR    where to build (default: build-results in the source tree)
#
# A case whose compare.csv exists is skipped unless --force, so an interrupted
# regeneration resumes where it stopped. A full regeneration takes of the order of an hour on
# two cores (the WCSPH runs at the stiffness of water and the smallest IP steps dominate).
set -euo pipefail

root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
threads=$(nproc)
budget=600
only=""
force=0
generate_only=0
keep_frames=0
build_dir="$root/build-results"

while [[ $# -gt 0 ]]; do
  case "$1" in
    --threads) threads="$2"; shift 2 ;;
    --budget) budget="$2"; shift 2 ;;
    --only) only="$2"; shift 2 ;;
    --force) force=1; shift ;;
    --generate-only) generate_only=1; shift ;;
    --keep-frames) keep_frames=1; shift ;;
    --build-dir) build_dir="$2"; shift 2 ;;
    -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "${BASH_SOURCE[0]}"; exit 0 ;;
    *) echo "make_results.sh: unknown option '$1' (see --help)" >&2; exit 2 ;;
  esac
done

# The cases: id | title | scene | extra arguments of `ipsph compare` (word-split).
cases=(
  "dam_break_2d|2D dam break (Martin & Moyce 1952), 10 and 20 particles across|scenes/dam_break_2d.json|--solvers ip,dfsph,wcsph --resolutions 10,20"
  "dam_break_2d_water|2D dam break at the stiffness of water (2.2 GPa), 10 and 20 particles across|scenes/dam_break_2d.json|--set fluid.bulk_modulus=2.2e9 --solvers ip,ip-lbfgs,ip-linearized,dfsph,wcsph --resolutions 10,20"
  "elliptical_drop_2d|Elliptical drop (Monaghan 1994)|scenes/elliptical_drop_2d.json|--solvers ip,dfsph,wcsph"
  "hydrostatic_2d|Hydrostatic tank, 20 and 40 particles across|scenes/hydrostatic_2d.json|--solvers ip,dfsph,wcsph --resolutions 20,40"
  "dam_break_3d|3D dam break, 8 particles across (coarse)|scenes/dam_break_3d.json|--solvers ip,dfsph,wcsph"
)

cd "$root"
results="docs/results"


selected() {
  [[ -z "$only" ]] && return 0
  [[ ",$only," == *",$1,"* ]]
}

if [[ $generate_only -eq 0 ]]; then
  echo "== building ipsph in $build_dir" >&2
  mkdir -p "$build_dir"
  # A build folder that is already configured (--build-dir build) keeps its own options: this
  # script only needs the ipsph target, and must not switch someone's tests off.
  if [[ ! -f "$build_dir/CMakeCache.txt" ]]; then
    cmake -S "$root" -B "$build_dir" -DCMAKE_BUILD_TYPE=Release -DIPSPH_BUILD_TESTS=OFF \
      -DIPSPH_BUILD_BENCH=OFF > "$build_dir/configure.log" 2>&1 ||
      { cat "$build_dir/configure.log" >&2; exit 1; }
  fi
  cmake --build "$build_dir" --target ipsph -j "$threads"
  ipsph="$build_dir/ipsph"

  mkdir -p "$results"
  for entry in "${cases[@]}"; do
    IFS='|' read -r id title scene extra <<< "$entry"
    selected "$id" || continue
    out="$results/$id"
    if [[ -f "$out/compare.csv" && $force -eq 0 ]]; then
      echo "== $id: results exist, skipped (--force to re-run)" >&2
      continue
    fi
    rm -rf "$out"
    mkdir -p "$out"
    read -r -a extra_args <<< "$extra"
    command=(ipsph compare "$scene" --out "$out" --threads "$threads" --budget "$budget" "${extra_args[@]}")
    echo "== $id: ${command[*]}" >&2
    start=$SECONDS
    status=0
    "$ipsph" "${command[@]:1}" > "$out/compare.txt" || status=$?
    printf '%s\n%s\n%s\n%s\n%s\n' "$title" "${command[*]}" "$((SECONDS - start))" "$status" "$(date +%F)" > "$out/case.txt"
    if [[ $status -ne 0 ]]; then
      echo "== $id: ipsph compare exited with status $status (see $out/compare.txt)" >&2
      rm -f "$out/compare.csv"  # not a result: run again next time
      continue
    fi
    if [[ $keep_frames -eq 0 ]]; then
      find "$out/runs" -mindepth 2 -maxdepth 2 \( -name frames -o -name particles.pvd \) \
        -exec rm -rf {} +
    fi
  done
fi

/usr/bin/python3 "$root/bench/results_md.py" --root "$root" "${cases[@]}"
echo "== wrote docs/results.md" >&2
