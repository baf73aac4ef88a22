#!/usr/bin/env bash
# Runs every benchmark binary of a build folder (bench_*) and prints its figures.
set -euo pipefail
build=$1
shopt -s nullglob
found=0
for b in "$build"/bench/*/bench_* "$build"/bin/bench_*; do
  [ -x "$b" ] || continue
  found=1
  echo "== $(basename "$b")"
  "$b" --benchmark_min_time=0.2 "${@:2}"
done
[ $found -eq 1 ] || { echo "run-bench.sh: no benchmark binaries in $build" >&2; exit 1; }
