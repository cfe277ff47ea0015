#!/usr/bin/env bash
# MDF 4 benchmark (figures for the interchange issue's closing note and
# docs/RECORDING.md): the signals benchmark's recording (a candump log of the three rig
# messages, imported with the DBC, so it holds raw frames and decoded channels) exported
# to MDF 4 by Bellows, against asammdf doing its own part of the same job on the same
# data: open the bus-logging file, decode it with the DBC (extract_bus_logging), save.
# Then the import of the MDF file back into MCAP. One core each (taskset), in one run.
# Usage: bench/mdf.sh [FRAMES_MILLIONS=10]
set -euo pipefail
cd "$(dirname "$0")/.."
millions=${1:-10}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=.venv/bin/python
dbc=datasets/dbc/mts_rig.dbc
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
secs=$(awk "BEGIN {print $millions * 1e6 / 300000}")
$bin -q gen --out "$work/rig.log" --buses 1 --ids 3 --rate-hz 100000 --seconds "$secs"
$bin -q import "$work/rig.log" --dbc "$dbc" -o "$work/rig.mcap"
frames=$(wc -l < "$work/rig.log")
rm "$work/rig.log"
sync
echo "== $frames frames: $(du -m "$work/rig.mcap" | cut -f1) MB MCAP with decoded channels, $dbc"
# Wall, CPU (user + system) and peak RSS of each run (its own output discarded).
timed() {
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" taskset -c 0 "$@" > /dev/null
  read -r wall user sys rss < "$work/time"
  awk -v w="$wall" -v u="$user" -v s="$sys" -v r="$rss" -v n="$frames" \
    'BEGIN {printf "%.2f s wall, %.2f s CPU, %.0f MB peak RSS, %.2f M frames/s\n", w, u+s, r/1024, n/w/1e6}'
}
printf "bellows export --format mf4 (signals + raw frames): "
timed $bin -q export "$work/rig.mcap" --format mf4 -o "$work/rig.mf4"
ls -l "$work/rig.mf4" | awk '{printf "mf4: %.1f MB\n", $5/1e6}'
sync
printf "asammdf %s: MDF(bus logging) + extract_bus_logging(DBC) + save: " "$("$py" -c 'import asammdf; print(asammdf.__version__)')"
timed "$py" - "$work/rig.mf4" "$dbc" "$work/asammdf.mf4" <<'PY'
import sys
from asammdf import MDF
with MDF(sys.argv[1]) as mdf:
    out = mdf.extract_bus_logging({"CAN": [(sys.argv[2], 0)]})
    out.save(sys.argv[3], overwrite=True)
PY
ls -l "$work/asammdf.mf4" | awk '{printf "mf4 decoded by asammdf: %.1f MB\n", $5/1e6}'
sync
printf "bellows import of the mf4 (raw frames into MCAP): "
timed $bin -q import "$work/rig.mf4" -o "$work/back.mcap"
printf "bellows import --dbc of the mf4 (frames and decoded channels): "
timed $bin -q import "$work/rig.mf4" --dbc "$dbc" -o "$work/back-decoded.mcap"
