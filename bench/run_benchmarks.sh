#!/usr/bin/env bash
# Builds and runs the Google Benchmark targets; writes out/bench/bench.json and a text table.
#   bash bench/run_benchmarks.sh [THREADS] [FILTER]
# THREADS (default 1) sets OpenMP (and so OpenBLAS-OpenMP) threads. Numbers in docs/results.md
# and the README were produced with this script.
set -euo pipefail
cd "$(dirname "$0")/.."
threads=${1:-1}
filter=${2:-.}
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build -j2 --target ipsph_bench >/dev/null
mkdir -p out/bench
OMP_NUM_THREADS=$threads ./build/ipsph_bench --benchmark_filter="$filter" --benchmark_min_time=0.2 \
  --benchmark_out=out/bench/bench_t${threads}.json --benchmark_out_format=json | tee out/bench/bench_t${threads}.txt
