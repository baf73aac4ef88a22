#!/usr/bin/env bash
# deltamapd's resident memory over a long run: deltamap-world serves one robot of the paper's
# warehouse (forklift every 60 s) over LCM at SPEED x real time for SIM_HOURS simulated hours,
# the daemon (sample configuration sim-r1.yaml) runs against it with snapshots every 10
# simulated minutes. Both run inside a network namespace of their own (unshare -n, loopback
# multicast only), so no traffic leaves it. Writes OUT/rss.csv (wall s, simulated s, VmRSS kB)
# and prints RSS after the first simulated hour and at the end, and the growth between.
#
#   tests/daemon/measure/measure_rss_soak.sh BUILD_DIR OUT_DIR [SIM_HOURS] [SPEED]
#
# At high speed the loop's deadlines are in simulated time: the run relaxes max_scan_age_ms and
# watchdog_deadline_ms (a machine shared with other jobs stalls for tens of ms), which changes
# how often the robot stops, not what is allocated.
set -euo pipefail
build=$(cd "$1" && pwd)
out=$2
hours=${3:-10}
speed=${4:-30}
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
mkdir -p "$out"
out=$(cd "$out" && pwd)
duration=$(awk -v h="$hours" 'BEGIN {printf "%d", h * 3600}')

if [[ "${DELTAMAP_IN_NETNS:-}" != 1 ]]; then
  exec unshare -n env DELTAMAP_IN_NETNS=1 "$0" "$@"
fi
ip link set lo up multicast on
ip route add 224.0.0.0/4 dev lo
url='udpm://239.255.76.67:7667?ttl=0'

sed -e "s#layout: layouts/fig4.yaml#layout: $repo/config/layouts/fig4.yaml#" \
    -e "s#duration_s: 7200#duration_s: $duration#" "$repo/config/single-robot.yaml" \
    > "$out/scenario.yaml"
rm -rf "$out/world" "$out/m0" "$out/r1"
# The robot's prior map M0 (world_initial.yaml) of this scenario and seed: a 1 s run.
"$build/bin/deltamap-world" "$out/scenario.yaml" --speed 50 --lcm-url "$url" --duration 1 \
  --out "$out/m0" --quiet > "$out/world-m0.log" 2>&1
"$build/bin/deltamap-world" "$out/scenario.yaml" --speed "$speed" --lcm-url "$url" \
  --out "$out/world" > "$out/world.log" 2>&1 &
world=$!
"$build/bin/deltamapd" "$repo/config/deltamapd/sim-r1.yaml" --map "$out/m0/world_initial.yaml" \
  --lcm-url "$url" --snapshot-dir "$out/r1/snapshots" --output-dir "$out/r1" \
  --set persistence.snapshot_period_s=600 --set loop.max_scan_age_ms=2000 \
  --set loop.watchdog_deadline_ms=5000 > "$out/deltamapd.log" 2>&1 &
daemon=$!
sim_seconds() {  # the world server's latest progress line: "world sim H:MM:SS / ..."
  { grep -o "world sim [0-9:]*" "$out/world.log" || true; } | tail -n 1 | awk '{split($3, t, ":");
    if (length(t) == 3) print t[1] * 3600 + t[2] * 60 + t[3]; else print 0} END {if (NR == 0) print 0}'
}
echo "wall_s,sim_s,rss_kb" > "$out/rss.csv"
start=$(date +%s)
while kill -0 $world 2>/dev/null && kill -0 $daemon 2>/dev/null; do
  sleep 10
  rss=$(awk '/VmRSS/ {print $2}' "/proc/$daemon/status" 2>/dev/null || echo 0)
  sim=$(sim_seconds)
  echo "$(( $(date +%s) - start )),$sim,$rss" >> "$out/rss.csv"
  echo "   wall $(( $(date +%s) - start )) s, simulated ${sim:-?} s: RSS $rss kB"
done
peak=$(awk '/VmHWM/ {print $2}' "/proc/$daemon/status" 2>/dev/null || echo 0)
kill -TERM $daemon 2>/dev/null || true
wait $daemon || true
wait $world || true
awk -F, 'NR > 1 && $2 >= 3600 && first == "" {first = $3; first_sim = $2}
         NR > 1 {last = $3; last_sim = $2}
         END {printf "RSS at %d s simulated: %d kB; at %d s: %d kB; growth %+d kB\n",
              first_sim, first, last_sim, last, last - first}' "$out/rss.csv"
echo "peak (VmHWM) $peak kB; $(tail -n 1 "$out/deltamapd.log")"
