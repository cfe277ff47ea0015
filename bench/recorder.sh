#!/usr/bin/env bash
# Recorder benchmarks (figures for the recorder issue's closing note). Not part of
# the test suite: speed targets live here, never in timed tests.
#
# 1. Replay throughput: a candump log into zstd MCAP, pinned to one core, versus
#    python-can's `can.logconvert` of the same log to BLF, in the same run.
# 2. Live load: 4 buses at about 8,000 frames/s each (a full 1 Mbit/s bus) for
#    DURATION seconds from `bellows gen --serve` (socketcand on loopback, core 1) into
#    `bellows record` (core 0): frames dropped, CPU and memory of the recorder.
#
# Usage: bench/recorder.sh [FRAMES_MILLIONS=1] [DURATION=60]
set -euo pipefail
cd "$(dirname "$0")/.."
millions=${1:-1}
duration=${2:-60}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=.venv/bin/python
[ -x "$py" ] || { echo "run scripts/setup.sh first" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

# 8 ids at 12.5 kHz on one bus: 100 k frames per second of log.
secs=$(awk "BEGIN {print $millions * 10}")
$bin -q gen --out "$work/big.log" --buses 1 --ids 8 --rate-hz 12500 --seconds "$secs"
frames=$(wc -l < "$work/big.log")
sync # the log's own writeback must not overlap the timed runs
echo "== replay: $frames frames, $(du -m "$work/big.log" | cut -f1) MB of candump log"
# Wall and CPU time (user + system) of each run: on a disk still writing back earlier
# runs' files the wall time grows while the CPU time does not.
for i in 1 2 3; do
  rm -rf "$work/rec"
  /usr/bin/time -f "%e %U %S" -o "$work/time" \
    taskset -c 0 $bin -q record --no-control --out "$work/rec" --source "candump:$work/big.log" --json > "$work/sum.json"
  read -r wall user sys < "$work/time"
  awk -v n="$frames" -v w="$wall" -v u="$user" -v s="$sys" -v i="$i" \
    'BEGIN {printf "bellows run %d: %.2f s wall, %.2f M frames/s (one core, zstd level 1); %.2f s CPU\n", i, w, n/w/1e6, u+s}'
done
ls -l "$work"/rec/*.mcap | awk '{printf "mcap size: %.1f MB (%.1f bytes/frame)\n", $5/1e6, $5/'"$frames"'}'
t0=$(date +%s.%N)
taskset -c 0 "$py" -m can.logconvert "$work/big.log" "$work/big.blf" > /dev/null 2>&1
t1=$(date +%s.%N)
awk -v n="$frames" -v a="$t0" -v b="$t1" 'BEGIN {printf "python-can logconvert to BLF: %.2f s, %.3f M frames/s\n", b-a, n/(b-a)/1e6}'

echo "== live: 4 buses x 8000 frames/s for $duration s through socketcand on loopback; recorder on core 0, server on core 1"
rm -rf "$work/rec"
taskset -c 1 $bin gen --serve 127.0.0.1:0 --wait-clients 4 --buses 4 --ids 8 --rate-hz 1000 --seconds "$duration" 2> "$work/gen.err" &
gen=$!
for _ in $(seq 100); do grep -q 'socketcand server on' "$work/gen.err" 2>/dev/null && break; sleep 0.1; done
addr=$(grep -o '127.0.0.1:[0-9]*' "$work/gen.err" | head -1)
sources=()
for b in 0 1 2 3; do sources+=(--source "socketcand:$addr/can$b"); done
/usr/bin/time -f "%U %S %e %M" -o "$work/time" taskset -c 0 $bin -q record --out "$work/rec" --socket "$work/ctl.sock" "${sources[@]}" --json > "$work/sum.json" &
rec=$!
wait $gen
sleep 1
$bin ctl --socket "$work/ctl.sock" stop
wait $rec || true
read -r user sys wall maxrss < "$work/time"
"$py" - "$work/sum.json" "$user" "$sys" "$wall" "$maxrss" "$duration" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))
user, sys_, wall, rss, dur = map(float, sys.argv[2:7])
sent = int(dur * 8 * 1000)
for b in s["buses"]:
    print(f"bus {b['name']}: sent {sent}, received {b['frames']}, written {b['written']}, dropped {b['dropped']}")
cpu = user + sys_
print(f"recorder CPU {cpu:.2f} s over {wall:.1f} s = {100 * cpu / wall:.1f} % of one core, {100 * cpu / wall / 4:.1f} % per bus; max RSS {rss / 1024:.1f} MB")
PY
