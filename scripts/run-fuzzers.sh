#!/usr/bin/env bash
# Builds every libFuzzer target (tests/fuzz/*_fuzz.cpp) with clang + ASan/UBSan in a separate
# build folder and runs each for a given time or number of runs.
#
#   scripts/run-fuzzers.sh [--time SECONDS | --runs N] [--build-dir DIR] [--jobs J] [TARGET...]
#
# Defaults: --time 60, build dir <repo>/build-fuzz, all targets. Corpora and crash files go to
# <build-dir>/fuzz/corpus/<target>/ and <build-dir>/fuzz/artifacts/<target>/; the committed
# seeds in tests/fuzz/corpus/<target>/ (if any) are read as well, never written. Exit status is
# non-zero if any target crashed.
set -euo pipefail

repo="$(cd "$(dirname "$0")/.." && pwd)"
build_dir="$repo/build-fuzz"
time_s=60
runs=""
jobs=2
targets=()
while [[ $# -gt 0 ]]; do
  case "$1" in
    --time) time_s="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --build-dir) build_dir="$2"; shift 2 ;;
    --jobs) jobs="$2"; shift 2 ;;
    -h|--help) sed -n '2,10p' "$0"; exit 0 ;;
    *) targets+=("$1"); shift ;;
  esac
done

# SUNDIALS' CMake config asks for OpenMP; clang 14 here has no libomp, so point it at GCC's
# libgomp (only needed to configure; the fuzz targets do not use OpenMP).
gomp="$(gcc -print-file-name=libgomp.so)"
omp_args=()
if [[ -f "$gomp" ]]; then
  omp_args=(-DOpenMP_C_FLAGS=-fopenmp=libgomp -DOpenMP_CXX_FLAGS=-fopenmp=libgomp
            -DOpenMP_C_LIB_NAMES=gomp -DOpenMP_CXX_LIB_NAMES=gomp -DOpenMP_gomp_LIBRARY="$gomp")
fi

cmake -G Ninja -S "$repo" -B "$build_dir" "${omp_args[@]}" \
  -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS="-fsanitize=fuzzer-no-link" \
  -DDELTAMAP_SANITIZER=address -DDELTAMAP_BUILD_FUZZ=ON \
  -DDELTAMAP_BUILD_TESTS=OFF -DDELTAMAP_BUILD_BENCH=OFF >/dev/null

if [[ ${#targets[@]} -eq 0 ]]; then
  for src in "$repo"/tests/fuzz/*_fuzz.cpp; do
    targets+=("$(basename "$src" .cpp)")
  done
fi
cmake --build "$build_dir" --target "${targets[@]}" -j"$jobs"

status=0
for t in "${targets[@]}"; do
  corpus="$build_dir/fuzz/corpus/$t"
  artifacts="$build_dir/fuzz/artifacts/$t"
  mkdir -p "$corpus" "$artifacts"
  seeds=()
  [[ -d "$repo/tests/fuzz/corpus/$t" ]] && seeds=("$repo/tests/fuzz/corpus/$t")
  limit=(-max_total_time="$time_s")
  [[ -n "$runs" ]] && limit=(-runs="$runs")
  echo "== $t (${limit[*]})"
  if ! "$build_dir/fuzz/$t" "${limit[@]}" -max_len=4096 -print_final_stats=1 \
      -artifact_prefix="$artifacts/" "$corpus" "${seeds[@]}" 2>&1 | tail -n 25; then
    echo "== $t: CRASH (see $artifacts)"
    status=1
  fi
done
exit $status
