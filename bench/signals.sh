#!/usr/bin/env bash
# Signals benchmark (figures for the signals issue's closing note): import plus DBC
# decode of a candump log into MCAP with decoded channels, pinned to one core, versus
# python-can reading the same log plus cantools decoding it, in one run.
# Usage: bench/signals.sh [FRAMES_MILLIONS=10]
set -euo pipefail
cd "$(dirname "$0")/.."
millions=${1:-10}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=.venv/bin/python
dbc=datasets/dbc/mts_rig.dbc
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The three rig messages (0x100-0x102) at 100 kHz each: 300 k frames per second of log.
secs=$(awk "BEGIN {print $millions * 1e6 / 300000}")
$bin -q gen --out "$work/rig.log" --buses 1 --ids 3 --rate-hz 100000 --seconds "$secs"
frames=$(wc -l < "$work/rig.log")
sync # the log's own writeback must not overlap the timed runs
echo "== import + decode: $frames frames, $(du -m "$work/rig.log" | cut -f1) MB candump log, $dbc"
# Wall time, and CPU time (user + system): on a disk that is still writing back the
# previous runs' files the two part, and the CPU figure is the one that compares.
/usr/bin/time -f "%e %U %S" -o "$work/time" taskset -c 0 $bin -q import "$work/rig.log" --dbc "$dbc" -o "$work/rig.mcap"
read -r wall user sys < "$work/time"
ours=$wall
awk -v n="$frames" -v w="$wall" -v c="$(awk -v u="$user" -v s="$sys" 'BEGIN {print u+s}')" \
  'BEGIN {printf "bellows import --dbc: %.2f s wall, %.2f M frames/s (one core); %.2f s CPU, %.2f M frames/s of CPU\n", w, n/w/1e6, c, n/c/1e6}'
ls -l "$work/rig.mcap" | awk '{printf "mcap: %.1f MB\n", $5/1e6}'
# Both cores: parsing and decoding on the source and writer threads, zstd on the
# MCAP writer's compressor thread (four runs, each after the previous file's writeback
# has settled: without the pause a run competes with it and spreads 2.6 to 3.2 s).
for run in 1 2 3 4; do
  rm -f "$work/rig2.mcap"
  sync
  sleep 2
  /usr/bin/time -f "%e %U %S" -o "$work/time" $bin -q import "$work/rig.log" --dbc "$dbc" -o "$work/rig2.mcap"
  read -r wall user sys < "$work/time"
  awk -v n="$frames" -v w="$wall" -v u="$user" -v s="$sys" -v r="$run" \
    'BEGIN {printf "bellows import --dbc, both cores, run %d: %.2f s wall, %.2f M frames/s; %.2f s CPU\n", r, w, n/w/1e6, u+s}'
done
rm -f "$work/rig2.mcap"
read -r n dec secs_py < <(taskset -c 0 "$py" bench/pycan_cantools.py "$work/rig.log" "$dbc")
awk -v n="$n" -v s="$secs_py" -v o="$ours" 'BEGIN {printf "python-can + cantools: %.1f s, %.3f M frames/s; bellows is %.1fx faster (wall)\n", s, n/s/1e6, s/o}'

echo "== export of that recording to Parquet vs the official Python mcap reader iterating it"
t0=$(date +%s.%N)
taskset -c 0 $bin export "$work/rig.mcap" --format parquet -o "$work/parquet" > /dev/null
t1=$(date +%s.%N)
awk -v a="$t0" -v b="$t1" 'BEGIN {printf "bellows export --format parquet: %.2f s\n", b-a}'
du -sm "$work/parquet" | awk '{print "parquet: " $1 " MB"}'
taskset -c 0 "$py" - "$work/rig.mcap" <<'PY'
import sys, time
from mcap.reader import make_reader
t0 = time.perf_counter()
n = 0
with open(sys.argv[1], "rb") as f:
    for _ in make_reader(f).iter_messages(log_time_order=False):
        n += 1
print(f"python mcap iter_messages (no decoding): {time.perf_counter() - t0:.2f} s for {n} messages")
PY
