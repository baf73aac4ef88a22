#!/usr/bin/env bash
# The main job: the simulated warehouse team. Usage: demo.sh BUILD_DIR OUT_DIR
# Runs the paper's warehouse (35 m x 35 m, fork-lift moving containers) with three robots in
# simulated time and writes maps, time-maps, metrics (CSV) and plots (PNG) into OUT_DIR.
set -euo pipefail
build=$1
out=$2
bin="$build/bin"
shared="$(cd "$(dirname "$0")/.." && pwd)/../shared"
mkdir -p "$out"

if [ ! -x "$bin/deltamap-sim" ]; then
  echo "demo: $bin/deltamap-sim is missing (build failed?)" >&2
  exit 1
fi
echo "== warehouse team simulation (config/demo.yaml) -> $out/sim"
"$bin/deltamap-sim" config/demo.yaml --out "$out/sim"

if [ -d "$shared/data/maps" ] && [ -x "$bin/deltamap-map" ]; then
  echo "== real ROS maps: info and PNG snapshots -> $out/maps"
  mkdir -p "$out/maps"
  for y in "$shared"/data/maps/*/*.yaml; do
    name=$(basename "$y" .yaml)
    "$bin/deltamap-map" info "$y"
    "$bin/deltamap-map" png "$y" "$out/maps/$name.png"
  done
fi
echo "demo: results in $out/ (open the PNG files; CSV metrics are in $out/sim)"
