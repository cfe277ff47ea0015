#!/usr/bin/env bash
# Long-recordings benchmark (figures for the long-recordings issue and
# docs/RECORDING.md): simulated rides of HOURS and LONG_HOURS, recorded to MCAP, then
# `info`, `leq` and `psd` straight from the MCAP on both cores and on one, against
# `leq` on a Parquet export of the same three signals. Wall time, CPU time (user +
# system) and peak RSS of each, from /usr/bin/time.
#
# Usage: bench/long.sh [HOURS=1] [LONG_HOURS=8]   (LONG_HOURS=0 skips the long ride)
# The files go to BENCH_DIR (default: a fresh directory under /var/tmp, removed at
# the end); an hour of ride is about 1.6 GB of MCAP.
set -euo pipefail
cd "$(dirname "$0")/.."
hours=${1:-1}
long_hours=${2:-8}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
if [ -n "${BENCH_DIR:-}" ]; then
  work=$BENCH_DIR
  mkdir -p "$work"
else
  work=$(mktemp -d /var/tmp/bellows-long.XXXXXX)
  trap 'rm -rf "$work"' EXIT
fi
seat=seat_front
axes=(--x "${seat}_x_m_s2" --y "${seat}_y_m_s2" --z "${seat}_z_m_s2")

# run LABEL CMD...: one timed run, one result line.
run() {
  local label=$1
  shift
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@" > "$work/out" 2> "$work/err" || {
    echo "$label: FAILED"
    cat "$work/err"
    exit 1
  }
  read -r wall user sys rss_kb < "$work/time"
  awk -v l="$label" -v w="$wall" -v u="$user" -v s="$sys" -v r="$rss_kb" \
    'BEGIN {printf "%-44s %7.2f s wall %7.2f s CPU %7.0f MB peak RSS\n", l, w, u + s, r / 1024}'
}

ride() {
  local h=$1 file=$2
  local secs=$((h * 3600))
  if [ ! -f "$file" ]; then
    run "sim ride --seconds $secs" $bin -q sim ride --seconds "$secs" --speed-kmh 50 --to "$file"
  fi
  local frames
  frames=$($bin info "$file" --json | python3 -c "import json,sys; d=json.load(sys.stdin); print(sum(c.get(\"frames\", c[\"messages\"]) for c in d[\"channels\"] if c[\"topic\"].startswith(\"/can/\")))")
  ls -l "$file" | awk -v f="$frames" -v h="$h" '{printf "  %s: %.2f GB (%.2f GB per hour), %.1f bytes per frame over %d frames\n", $9, $5/1e9, $5/1e9/h, (f > 0 ? $5/f : 0), f}'
  sync
}

echo "== $hours-hour ride: 21 accelerometer channels (7 triaxial sensors) at 1280 Hz on two buses"
one=$work/ride_${hours}h.mcap
ride "$hours" "$one"
run "info (summary section)" $bin info "$one"
run "info --verify (every CRC)" $bin info --verify "$one"
run "leq from the MCAP, both cores" $bin leq "$one" "${axes[@]}" --json
cp "$work/out" "$work/leq_mcap.json"
run "leq from the MCAP, one core" env BELLOWS_READ_THREADS=1 taskset -c 0 $bin leq "$one" "${axes[@]}" --json
run "psd from the MCAP, both cores" $bin psd "$one" --signal "${seat}_z_m_s2" --json
run "export the 3 signals to Parquet" $bin export "$one" --format parquet -o "$work/pq" \
  --signals "${seat}_x_m_s2,${seat}_y_m_s2,${seat}_z_m_s2"
pq=$(ls "$work"/pq/*.parquet | head -1)
run "leq from the Parquet table" $bin leq "$pq" "${axes[@]}" --json
cp "$work/out" "$work/leq_pq.json"
python3 - "$work/leq_mcap.json" "$work/leq_pq.json" <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
d = max(abs(x["aw_m_s2"] - y["aw_m_s2"]) / y["aw_m_s2"] for x, y in zip(a["axes"], b["axes"]))
print(f"  aw from the MCAP and from the Parquet table differ by at most {d:.1e} (relative)")
PY

if [ "$long_hours" -gt 0 ]; then
  echo "== $long_hours-hour ride"
  long=$work/ride_${long_hours}h.mcap
  ride "$long_hours" "$long"
  run "info (summary section)" $bin info "$long"
  run "leq from the MCAP, both cores" $bin leq "$long" "${axes[@]}" --json
  run "leq from the MCAP, one core" env BELLOWS_READ_THREADS=1 taskset -c 0 $bin leq "$long" "${axes[@]}" --json
  run "psd from the MCAP, both cores" $bin psd "$long" --signal "${seat}_z_m_s2" --json
fi
