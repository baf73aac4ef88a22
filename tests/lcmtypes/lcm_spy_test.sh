#!/usr/bin/env bash
# Checks that tools/lcm-spy starts lcm-spy with every deltamap type loaded ("Found N LCM
# types"), on the ttl=0 default URL, and that it fails clearly without a jar. Runs the spy in a
# private network namespace (only lo, multicast routed there) under a virtual X server, so
# joining the multicast group sends nothing to any real network; the private PID namespace
# makes sure no spy, JVM or X server outlives the test.
# usage: lcm_spy_test.sh <repo> <deltamap_lcmtypes.jar> <expected-type-count>
set -euo pipefail
repo="$1" jar="$2" expected="$3"
spy="$repo/tools/lcm-spy"
out="$(mktemp)"
trap 'rm -f "$out"' EXIT

# 1. A missing jar is a clear error, not a spy without types.
if "$spy" --jar /nonexistent/deltamap_lcmtypes.jar >"$out" 2>&1; then
  echo "FAIL: lcm-spy started without a jar"; exit 1
fi
grep -q "deltamap_lcmtypes.jar not found" "$out" || { echo "FAIL: unclear error:"; cat "$out"; exit 1; }

# 2. The spy loads the types.
unshare --net --pid --fork bash -c '
  set -euo pipefail
  ip link set lo up
  ip link set lo multicast on
  ip route add 224.0.0.0/4 dev lo
  xvfb-run -a "$0" --jar "$1" >"$2" 2>&1 &
  pid=$!
  for _ in $(seq 1 600); do
    grep -q "Found [0-9]* LCM types" "$2" && break
    kill -0 "$pid" 2>/dev/null || break
    sleep 0.1
  done
  kill "$pid" 2>/dev/null || true
  wait "$pid" 2>/dev/null || true
' "$spy" "$jar" "$out"
cat "$out"
grep -q "Found $expected LCM types" "$out" || { echo "FAIL: expected $expected LCM types"; exit 1; }
grep -q "listening on udpm://239.255.76.67:7667?ttl=0" "$out" || { echo "FAIL: default URL is not ttl=0"; exit 1; }
echo "PASS: lcm-spy found $expected deltamap LCM types"
