#!/usr/bin/env bash
# The main job: the warehouse team over the wire. Usage: demo.sh BUILD_DIR OUT_DIR
#
# Starts the world server (the paper's Fig. 4 warehouse, 35 m x 35 m, with the fork-lift) and
# three deltamapd processes, one per robot, talking LCM UDP multicast exactly as robots do, plus
# deltamap-view recording the team against the ground truth. Everything runs inside a private
# network namespace when the machine allows it (nothing leaves it), else on this host with
# ttl=0. At the end OUT_DIR holds each robot's map and time-map (ROS map + PNG), the ground
# truth, localisation error and acceptance index over time (CSV + PNG), the bytes exchanged, the
# view's frames, every process's log and summary.txt.
#
# Environment: DEMO_SPEED (simulated seconds per wall second, default 5), DEMO_DURATION
# (simulated seconds, default 600), DEMO_SCENARIO (default config/demo.yaml), DEMO_NETNS
# (auto | 0: on this host | 1: require a namespace), DEMO_FRAME_EVERY (simulated seconds
# between frames, default 10).
set -euo pipefail
# The whole script is one function, read completely before it runs: editing the file while a
# demo runs cannot change what the running demo does.
main() {

build=$(cd "${1:?usage: demo.sh BUILD_DIR OUT_DIR}" && pwd)
mkdir -p "${2:?usage: demo.sh BUILD_DIR OUT_DIR}"
out=$(cd "$2" && pwd)
repo=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
bin="$build/bin"
speed=${DEMO_SPEED:-5}
duration=${DEMO_DURATION:-600}
scenario=${DEMO_SCENARIO:-$repo/config/demo.yaml}
frame_every=${DEMO_FRAME_EVERY:-10}
netns=${DEMO_NETNS:-auto}
robots=(r1 r2 r3)

die() {
  echo "demo: $*" >&2
  exit 1
}

for b in deltamap-world deltamapd deltamap-view deltamap-map; do
  [ -x "$bin/$b" ] || die "$bin/$b is missing (build failed?)"
done

# Re-run inside a private network namespace: lo up, multicast routed to it. Every process of the
# demo shares that lo, so ttl=0 reaches them all and nothing reaches any other machine.
if [ -z "${DEMO_INSIDE_NETNS:-}" ] && [ "$netns" != 0 ]; then
  flag=-n
  [ "$(id -u)" = 0 ] || flag=-rn
  if unshare "$flag" true 2>/dev/null; then
    exec env DEMO_INSIDE_NETNS=1 unshare "$flag" bash -c \
      'ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo && exec "$0" "$@"' \
      "${BASH_SOURCE[0]}" "$build" "$out"
  fi
  [ "$netns" = 1 ] && die "DEMO_NETNS=1 but this machine cannot make a network namespace"
  echo "demo: no network namespace here (needs root or user namespaces); using this host's" \
    "multicast with ttl=0 (never leaves the host)"
fi
url='udpm://239.255.76.67:7667?ttl=0'

rm -rf "$out/truth" "$out/robots" "$out/metrics" "$out/frames" "$out/logs"
mkdir -p "$out/truth" "$out/robots" "$out/metrics" "$out/frames" "$out/logs"
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill -9 "$p" 2>/dev/null || true; done
}
trap cleanup EXIT
trap 'echo; echo "demo: interrupted"; exit 130' INT TERM

if [ -n "${DEMO_INSIDE_NETNS:-}" ]; then
  echo "== in a private network namespace (pid $$); watch it live from another terminal with"
  echo "   sudo nsenter -t $$ -n $repo/tools/lcm-spy"
  echo "   sudo nsenter -t $$ -n $bin/deltamap-view"
fi
echo "== world server: $(basename "$scenario"), ${duration} s simulated at ${speed}x real time"
"$bin/deltamap-world" "$scenario" --speed "$speed" --duration "$duration" --lcm-url "$url" \
  --out "$out/truth" --progress-period 1 >"$out/logs/world.log" 2>"$out/logs/world-progress.log" &
world_pid=$!
pids+=("$world_pid")
for _ in $(seq 100); do
  [ -f "$out/truth/world_initial.yaml" ] && break
  sleep 0.1
done
[ -f "$out/truth/world_initial.yaml" ] || die "the world server wrote no world_initial.yaml (see $out/logs/world.log)"

echo "== robots: ${robots[*]} (deltamapd, prior map = the world at t = 0)"
for i in "${!robots[@]}"; do
  r=${robots[$i]}
  mkdir -p "$out/robots/$r"
  "$bin/deltamapd" "$repo/config/deltamapd/sim-$r.yaml" --map "$out/truth/world_initial.yaml" \
    --lcm-url "$url" --output-dir "$out/robots/$r" --snapshot-dir "$out/robots/$r/snapshots" \
    >"$out/logs/deltamapd-$r.log" 2>&1 &
  pids+=("$!")
  daemon_pids[$i]=$!
done
"$bin/deltamap-view" --headless --lcm-url "$url" --frames "$out/frames" --every "$frame_every" \
  --metrics "$out/metrics" --quiet >"$out/logs/view.log" 2>&1 &
view_pid=$!
pids+=("$view_pid")

# Progress with ETA: the world server's own line (simulated time, achieved speed, ETA), redrawn
# every second on a terminal, else a line every 30 s.
tick=0
while kill -0 "$world_pid" 2>/dev/null; do
  line=$(tail -n 1 "$out/logs/world-progress.log" 2>/dev/null || true)
  if [ -n "$line" ]; then
    if [ -t 1 ]; then
      printf '\r%s ' "$line"
    elif [ $((tick % 30)) = 0 ]; then
      echo "$line"
    fi
  fi
  tick=$((tick + 1))
  for i in "${!robots[@]}"; do
    kill -0 "${daemon_pids[$i]}" 2>/dev/null || die "deltamapd ${robots[$i]} exited early: $(tail -n 5 "$out/logs/deltamapd-${robots[$i]}.log")"
  done
  sleep 1
done
wait "$world_pid" || die "the world server failed (see $out/logs/world-progress.log)"
echo
grep '^deltamap-world:' "$out/logs/world-progress.log" | sed 's/^/   /' || true

echo "== stopping the robots (each writes its map and time-map) and the view"
for i in "${!robots[@]}"; do kill -TERM "${daemon_pids[$i]}" 2>/dev/null || true; done
status=0
for i in "${!robots[@]}"; do
  if ! wait "${daemon_pids[$i]}"; then
    echo "demo: deltamapd ${robots[$i]} did not exit cleanly (see $out/logs/deltamapd-${robots[$i]}.log)" >&2
    status=1
  fi
done
kill -TERM "$view_pid" 2>/dev/null || true
wait "$view_pid" || status=1
"$bin/deltamap-map" png "$out/truth/world_truth.yaml" "$out/truth/world_truth.png" >/dev/null
"$bin/deltamap-map" png "$out/truth/world_initial.yaml" "$out/truth/world_initial.png" >/dev/null

{
  echo "deltamap demo: $(basename "$scenario"), ${duration} s simulated at ${speed}x, $(date -u +%FT%TZ)"
  echo "forklift changes: $(($(wc -l <"$out/truth/changes.csv") - 1))"
  grep -v '^#' "$out/logs/view.log" | grep -E '^(R[0-9]+|team|monitor):' || true
  for r in "${robots[@]}"; do
    m=$(ls "$out/robots/$r"/*.yaml 2>/dev/null | grep -v timemap | head -n 1 || true)
    if [ -n "$m" ]; then
      echo "$r final map vs ground truth: $("$bin/deltamap-map" diff "$m" "$out/truth/world_truth.yaml" 2>&1 | grep -E '^(acceptance index|agree|disagree):' | tr -s ' ' | paste -sd ' ')"
    fi
  done
} | tee "$out/summary.txt"
echo "demo: results in $out/ (robots/<r>/ maps and time-maps, truth/, metrics/*.csv and *.png," \
  "frames/, logs/)"
exit $status
}
main "$@"
exit
