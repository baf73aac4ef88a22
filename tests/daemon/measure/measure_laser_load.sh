#!/usr/bin/env bash
# deltamapd's CPU load and RSS with a SICK LMS200 at 75 Hz / 181 beams (180 deg at 1 deg) and at
# 37.5 Hz / 361 beams (0.5 deg, two interlaced sweeps), through the serial backend itself:
# deltamap-world --serial serves the scenario's robot through the byte-exact LMS200 and P2OS
# emulators on ptys (real time), the daemon's real drivers read them at 500 kbaud / 9600 baud.
# LCM is memq:// (nothing leaves the process). Prints a table and writes OUT/laser_load.csv.
#
#   tests/daemon/measure/measure_laser_load.sh BUILD_DIR OUT_DIR [SECONDS_PER_VARIANT]
#
# CPU = (utime + stime of deltamapd, /proc/PID/stat) / wall time over the measured window, in %
# of one core, after a 15 s warm-up; RSS = VmRSS sampled every second, VmHWM at the end.
set -euo pipefail
build=$(cd "$1" && pwd)
out=$2
seconds=${3:-120}
repo="$(cd "$(dirname "$0")/../../.." && pwd)"
mkdir -p "$out"
out=$(cd "$out" && pwd)
tck=$(getconf CLK_TCK)

cat > "$out/scenario.yaml" <<YAML
scenario:
  name: laser-load
  seed: 100
  duration_s: $((seconds + 120))
  layout: $repo/config/layouts/fig4.yaml
  physics_dt_s: 0.01
  odometry_period_s: 0.1
  record_period_s: 1.0
  acceptance_period_s: 60
  forklift: {period_s: 60, start_s: 30, clearance_m: 1.0}
  encoders: {ticks_per_mm: 128, left_radius_error: 0.001, right_radius_error: -0.001,
             random_sigma_per_sqrt_m: 0.0005, slip_events_per_m: 0.01, slip_fraction_max: 0.1}
  odometry: {wheel_base_m: 0.3315}
  # 361 simulated beams refreshed every 10 ms: the emulator resamples them at its own variant.
  laser: {beam_count: 361, range_max_m: 8.183, noise_sigma_m: 0.01, rate_hz: 100, mount_x_m: 0.16}
  time_map: {forgetting_time_s: 600}
  robots:
    - {name: r1, start: [2.5, 2.5, 0], brain: delta_mapper}
YAML

stat_ticks() { awk '{print $14 + $15}' "/proc/$1/stat"; }
now_s() { date +%s.%N; }

echo "variant,beams,scan_hz,scans,cpu_percent,rss_start_kb,rss_end_kb,rss_max_kb,world_cpu_percent" \
  > "$out/laser_load.csv"
for variant in "1.0 181 75 0.013333" "0.5 361 37.5 0.026667"; do
  read -r res beams hz period <<< "$variant"
  tag="${beams}beams"
  dev="$out/dev-$tag"
  world_out="$out/world-$tag"
  rm -rf "$dev" "$world_out"
  # The robots' prior map M0 (world_initial.yaml) of this scenario and seed: a 0.5 s run.
  "$build/bin/deltamap-world" "$out/scenario.yaml" --serial --serial-dir "$dev" --out "$world_out" \
    --duration 0.5 --quiet > "$out/world-$tag-m0.log" 2>&1
  "$build/bin/deltamap-world" "$out/scenario.yaml" --serial --serial-dir "$dev" \
    --quiet > "$out/world-$tag.log" 2>&1 &
  world=$!
  for _ in $(seq 100); do
    [[ -e "$dev/r1-laser" && -e "$world_out/world_initial.yaml" ]] && break
    sleep 0.1
  done
  [[ -e "$dev/r1-laser" ]] || { echo "world server did not start (see $out/world-$tag.log)"; exit 1; }
  cat > "$out/r1-$tag.yaml" <<YAML
robot_id: 1
map_file: $world_out/world_initial.yaml
initial_pose: [2.5, 2.5, 0.0]
lcm_url: "memq://"
hal: {laser: serial, laser_port: $dev/r1-laser, laser_baud: 500000, laser_resolution_deg: $res,
      base: serial, base_port: $dev/r1-base}
mapping: {tracker: {T_robot_laser: [0.16, 0.0, 0.0]}}
motion: {scan_period_s: $period}
persistence: {snapshot_dir: $out/snapshots-$tag, snapshot_period_s: 60, output_dir: $out/maps-$tag}
YAML
  rm -rf "$out/snapshots-$tag"
  "$build/bin/deltamapd" "$out/r1-$tag.yaml" > "$out/deltamapd-$tag.log" 2>&1 &
  daemon=$!
  for _ in $(seq 600); do
    grep -q "initialised at" "$out/deltamapd-$tag.log" && break
    kill -0 $daemon 2>/dev/null || { echo "deltamapd stopped:"; cat "$out/deltamapd-$tag.log"; kill $world; exit 1; }
    sleep 0.1
  done
  echo "== $tag at $hz Hz: warm-up 15 s, then $seconds s measured"
  sleep 15
  t0=$(now_s); c0=$(stat_ticks $daemon); w0=$(stat_ticks $world)
  rss_start=$(awk '/VmRSS/ {print $2}' "/proc/$daemon/status")
  rss_end=$rss_start
  : > "$out/rss-$tag.csv"
  for i in $(seq "$seconds"); do
    sleep 1
    rss_end=$(awk '/VmRSS/ {print $2}' "/proc/$daemon/status")
    echo "$i,$rss_end" >> "$out/rss-$tag.csv"
    if (( i % 30 == 0 )); then echo "   $i s: RSS $rss_end kB"; fi
  done
  t1=$(now_s); c1=$(stat_ticks $daemon); w1=$(stat_ticks $world)
  rss_max=$(awk '/VmHWM/ {print $2}' "/proc/$daemon/status")
  kill -TERM $daemon
  wait $daemon || true
  kill -TERM $world
  wait $world || true
  scans=$(grep -o "stopped: [0-9]* scans" "$out/deltamapd-$tag.log" | grep -o "[0-9]*" || echo 0)
  cpu=$(awk -v c0="$c0" -v c1="$c1" -v t0="$t0" -v t1="$t1" -v tck="$tck" \
    'BEGIN {printf "%.1f", 100 * (c1 - c0) / tck / (t1 - t0)}')
  wcpu=$(awk -v c0="$w0" -v c1="$w1" -v t0="$t0" -v t1="$t1" -v tck="$tck" \
    'BEGIN {printf "%.1f", 100 * (c1 - c0) / tck / (t1 - t0)}')
  echo "$res,$beams,$hz,$scans,$cpu,$rss_start,$rss_end,$rss_max,$wcpu" >> "$out/laser_load.csv"
  echo "   deltamapd: CPU $cpu % of one core, RSS $rss_start -> $rss_end kB (peak $rss_max kB);" \
    "$scans scans in the run; world server CPU $wcpu %"
done
echo "== $out/laser_load.csv"
column -s, -t "$out/laser_load.csv"
