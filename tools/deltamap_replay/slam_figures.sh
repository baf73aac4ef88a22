#!/usr/bin/env bash
# Map-builder figures over seeds: runs `deltamap-replay --build-map --corrupt` on a log for each
# seed and prints one line per seed (from build_summary.yaml) plus mean and worst, with progress
# and an ETA on stderr. Columns: graph nodes; RMS of the corrupted odometry, of the built poses
# (gauge fixed by the first pose, which both share with the log), gauge-free (after the best
# rigid alignment) and max, all against the log's corrected poses; mean relation error (node
# pairs within 3 m and 1 rad in the log); loop-closure searches, proposed (above the score
# floor), verified (chance, runner-up, ICP), accepted (in the graph at the end), rejected (every
# reason), wrong (accepted, yet off the log's poses beyond their covariance); wall seconds.
# Usage: slam_figures.sh BUILD_DIR LOG OUT_DIR SEED... [-- extra deltamap-replay options]
# With REUSE=1 a seed whose OUT_DIR/seed-S/build_summary.yaml exists is not run again (to
# reprint a table).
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
{
printf "%-6s %6s %10s %8s %9s %7s %7s %8s %8s %8s %8s %8s %5s %7s\n" seed nodes odo_rms_m rms_m \
  aligned_m max_m rel_m searches proposed verified accepted rejected wrong seconds
for seed in "${seeds[@]}"; do
  dir="$out/seed-$seed"
  y="$dir/build_summary.yaml"
  if [[ ${REUSE:-0} != 1 || ! -f $y ]]; then
    "$bin" "$log" --build-map --corrupt --seed "$seed" --out "$dir" "${extra[@]}" > "$dir.txt" 2>&1 ||
      { echo "seed $seed failed, see $dir.txt" >&2; exit 1; }
  fi
  get() { awk -v k="$1:" '$1 == k { print $2 }' "$y"; }
  printf "%-6s %6s %10.3f %8.3f %9.3f %7.3f %7.4f %8s %8s %8s %8s %8s %5s %7.1f\n" "$seed" \
    "$(get nodes)" "$(get odometry_rms_m)" "$(get rms_m)" "$(get aligned_rms_m)" "$(get max_m)" \
    "$(get relation_translation_m)" "$(get loop_searches)" "$(get loop_proposed)" \
    "$(get loop_verified)" "$(get loop_accepted)" "$(get loop_rejected)" "$(get wrong_closures)" \
    "$(get seconds)"
  i=$((i + 1))
  now=$(date +%s)
  eta=$(( (now - start) * (n - i) / i ))
  echo "  [$i/$n seeds, $((now - start)) s elapsed, eta ${eta} s]" >&2
done
} | tee "$out/table.txt"
awk 'NR > 1 { n++; o += $3; r += $4; a += $5; if ($4 > wr) wr = $4; if ($5 > wa) wa = $5;
              if ($3 > wo) wo = $3; if ($6 > wm) wm = $6; m += $6; rel += $7; s += $14;
              se += $8; p += $9; v += $10; ac += $11; rj += $12; w += $13 }
     END { if (n) {
             printf "mean   %6s %10.3f %8.3f %9.3f %7.3f %7.4f %8s %8s %8s %8s %8s %5s %7.1f\n",
               "", o / n, r / n, a / n, m / n, rel / n, "", "", "", "", "", "", s / n
             printf "worst  %6s %10.3f %8.3f %9.3f %7.3f\n", "", wo, wr, wa, wm
             printf "total  %6s %10s %8s %9s %7s %7s %8d %8d %8d %8d %8d %5d (%d seeds)\n",
               "", "", "", "", "", "", se, p, v, ac, rj, w, n } }' \
  "$out/table.txt" | tee -a "$out/table.txt"
