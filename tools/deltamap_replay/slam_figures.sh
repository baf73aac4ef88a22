#!/usr/bin/env bash
# Map-builder figures over seeds: runs `deltamap-replay --build-map --corrupt` on a log for each
# seed and prints one line per seed (from build_summary.yaml) plus mean and worst, with progress
# and an ETA on stderr.
# Usage: slam_figures.sh BUILD_DIR LOG OUT_DIR SEED... [-- extra deltamap-replay options]
set -euo pipefail
build=$1 log=$2 out=$3
shift 3
seeds=()
while [[ $# -gt 0 && $1 != "--" ]]; do seeds+=("$1"); shift; done
[[ $# -gt 0 ]] && shift
extra=("$@")
bin="$build/bin/deltamap-replay"
mkdir -p "$out"
start=$(date +%s)
n=${#seeds[@]}
i=0
printf "%-6s %6s %10s %10s %10s %10s %9s %8s %8s %8s %6s %8s\n" seed nodes odo_rms_m rms_m \
  aligned_m max_m rel_m searches verified accepted wrong seconds
for seed in "${seeds[@]}"; do
  dir="$out/seed-$seed"
  "$bin" "$log" --build-map --corrupt --seed "$seed" --out "$dir" "${extra[@]}" > "$dir.txt" 2>&1 ||
    { echo "seed $seed failed, see $dir.txt" >&2; exit 1; }
  y="$dir/build_summary.yaml"
  get() { awk -v k="$1:" '$1 == k { print $2 }' "$y"; }
  printf "%-6s %6s %10.3f %10.3f %10.3f %10.3f %9.4f %8s %8s %8s %6s %8.1f\n" "$seed" "$(get nodes)" \
    "$(get odometry_rms_m)" "$(get rms_m)" "$(get aligned_rms_m)" "$(get max_m)" \
    "$(get relation_translation_m)" "$(get loop_searches)" "$(get loop_verified)" \
    "$(get loop_accepted)" "$(get wrong_closures)" "$(get seconds)"
  i=$((i + 1))
  now=$(date +%s)
  eta=$(( (now - start) * (n - i) / i ))
  echo "  [$i/$n seeds, $((now - start)) s elapsed, eta ${eta} s]" >&2
done | tee "$out/table.txt"
awk 'NR > 1 { n++; o += $3; r += $4; a += $5; if ($4 > wr) wr = $4; if ($5 > wa) wa = $5;
              if ($3 > wo) wo = $3; m += $6; rel += $7; s += $12; w += $11 }
     END { if (n) printf "mean   %6s %10.3f %10.3f %10.3f %10.3f %9.4f %26s %6d %8.1f\nworst  %6s %10.3f %10.3f %10.3f\n",
             "", o / n, r / n, a / n, m / n, rel / n, "", w, s / n, "", wo, wr, wa }' \
  "$out/table.txt" | tee -a "$out/table.txt"
