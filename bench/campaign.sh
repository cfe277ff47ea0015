#!/usr/bin/env bash
# Campaign benchmark (figures for the campaigns issue and docs/SCALING.md): N simulated
# 60 s rides (class B random road, 30 to 80 km/h, each its own seed), recorded to
# MCAP, then `bellows campaign` over them on one core (--jobs 1, pinned with taskset)
# and on two (--jobs 2), each into a fresh folder, with and without the signals
# dataset; then a second run over the same folder (nothing to do: the hashes and kept
# results only). Prints wall time, CPU time, peak RSS, the speed-up and the cost per
# recording.
#
# Usage: bench/campaign.sh [N=100]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-100}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
work=$(mktemp -d /var/tmp/bellows-campaign.XXXXXX)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/rides"
speeds=(30 40 50 60 70 80)
for k in $(seq 1 "$n"); do
  v=${speeds[$((k % ${#speeds[@]}))]}
  "$bin" sim ride --road random --speed-kmh "$v" --seconds 60 --seed "$k" --to "$work/rides/ride_${k}_${v}kmh.mcap" > /dev/null
done
echo "$n rides of 60 s, $(du -sm "$work/rides" | cut -f1) MB of MCAP"

run() { # LABEL CMD...
  local label=$1
  shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" > "$work/out" 2> "$work/err" || {
    echo "$label: FAILED"
    cat "$work/err"
    exit 1
  }
  read -r wall user sys rss_kb < "$work/time"
  echo "$wall" > "$work/wall.$label"
  awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v r="$rss_kb" -v n="$n" \
    'BEGIN {printf "%-34s %7.2f s wall %7.2f s CPU %6.0f MB peak RSS %6.3f s CPU per recording\n", l, w, u + s, r / 1024, (u + s) / n}'
}

run one_core_signals taskset -c 0 "$bin" campaign "$work/rides" --jobs 1 --out "$work/c1"
run two_cores_signals "$bin" campaign "$work/rides" --jobs 2 --out "$work/c2"
run one_core_metrics_only taskset -c 0 "$bin" campaign "$work/rides" --jobs 1 --no-signals --out "$work/m1"
run two_cores_metrics_only "$bin" campaign "$work/rides" --jobs 2 --no-signals --out "$work/m2"
run second_run_nothing_to_do "$bin" campaign "$work/rides" --out "$work/c2"
awk -v a="$(cat "$work/wall.one_core_signals")" -v b="$(cat "$work/wall.two_cores_signals")" \
  -v c="$(cat "$work/wall.one_core_metrics_only")" -v d="$(cat "$work/wall.two_cores_metrics_only")" \
  'BEGIN {printf "speed-up on two cores: %.2f with the signals dataset, %.2f metrics only\n", a / b, c / d}'
echo "signals dataset: $(du -sm "$work/c2/signals" | cut -f1) MB, $(find "$work/c2/signals" -name '*.parquet' | wc -l) files"
