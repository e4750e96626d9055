#!/usr/bin/env bash
# Builds and runs every test: the GCC build with warnings as errors (tests, benchmarks, the
# executable), then, where clang is installed, a second build with clang (its own folder,
# warnings as errors, OpenMP from libomp, the libFuzzer target and its bounded run) and its tests.
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
cmake -S . -B build -DCMAKE_BUILD_TYPE=Release -DIPSPH_WARNINGS_AS_ERRORS=ON
cmake --build build -j"$jobs"
ctest --test-dir build --output-on-failure -j"$jobs"
if command -v clang++ >/dev/null 2>&1; then
  CXX=clang++ cmake -S . -B build-clang -DCMAKE_BUILD_TYPE=Release -DIPSPH_WARNINGS_AS_ERRORS=ON \
    -DIPSPH_BUILD_BENCH=OFF -DIPSPH_BUILD_FUZZ=ON
  cmake --build build-clang -j"$jobs"
  ctest --test-dir build-clang --output-on-failure -j"$jobs"
fi
