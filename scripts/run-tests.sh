#!/usr/bin/env bash
# Runs the CTest suite of one build folder. Usage: run-tests.sh BUILD_DIR release|asan|tsan
# Tests labelled "slow" run only in the release pass; the tsan pass runs the tests labelled
# "threads" (queues, drivers against emulators, transport); tests labelled "integration" run
# built programs (Java, Python, lcm-spy) that the sanitizer passes do not build.
set -euo pipefail
build=$1
pass=$2
jobs=${CTEST_JOBS:-2}
args=(--test-dir "$build" --output-on-failure -j "$jobs" --no-tests=error)
case "$pass" in
  release) ;;
  # Sanitizer passes build a subset of the test binaries: skip the tests of the others.
  asan) args+=(-LE "slow|integration" -E _NOT_BUILT)
        export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}
        export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1} ;;
  tsan) args+=(-L threads -LE "slow|integration" -E _NOT_BUILT)
        export TSAN_OPTIONS=${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$(cd "$(dirname "$0")" && pwd)/tsan.supp} ;;
  *) echo "run-tests.sh: unknown pass '$pass'" >&2; exit 2 ;;
esac
echo "== ctest ($pass pass) in $build"
ctest "${args[@]}"
