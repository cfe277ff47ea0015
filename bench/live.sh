#!/usr/bin/env bash
# Live-view benchmark (figures for the live-view issue's closing note): 4 buses at
# about 8,000 frames/s each (a full 1 Mbit/s bus) from `bellows gen --serve`
# (socketcand on loopback, core 1), recorded with DBC decoding by `bellows record`
# (core 0), once without the live view and once with it and one viewer
# (@foxglove/ws-protocol's FoxgloveClient, decoding every message with protobufjs)
# subscribed to every channel. Prints the recorder's CPU per bus for each, the frames
# dropped from the file, and the viewer's own drop count.
#
# Usage: bench/live.sh [DURATION=60]
set -euo pipefail
cd "$(dirname "$0")/.."
duration=${1:-60}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=.venv/bin/python
[ -x "$py" ] && [ -d tests/interop/js/node_modules/@foxglove/ws-protocol ] || { echo "run scripts/setup.sh first" >&2; exit 1; }
dbc=datasets/dbc/mts_rig.dbc
work=$(mktemp -d)
trap 'rm -rf "$work"; kill $(jobs -p) 2>/dev/null || true' EXIT

run() { # $1: with or without
  rm -rf "$work/rec" "$work/gen.err"
  # ids 0x100-0x102 are the rig DBC's three messages: every frame is decoded.
  taskset -c 1 $bin gen --serve 127.0.0.1:0 --wait-clients 4 --buses 4 --ids 3 --rate-hz 2667 --seconds "$duration" 2> "$work/gen.err" &
  gen=$!
  for _ in $(seq 100); do grep -q 'socketcand server on' "$work/gen.err" 2>/dev/null && break; sleep 0.1; done
  addr=$(grep -o '127.0.0.1:[0-9]*' "$work/gen.err" | head -1)
  sources=()
  for b in 0 1 2 3; do sources+=(--source "socketcand:$addr/can$b"); done
  live=()
  port=$((20000 + RANDOM % 20000))
  [ "$1" = with ] && live=(--live "127.0.0.1:$port")
  /usr/bin/time -f "%U %S %e %M" -o "$work/time" taskset -c 0 $bin -q record --out "$work/rec" --socket "$work/ctl.sock" \
    --dbc "$dbc" "${sources[@]}" "${live[@]}" --json > "$work/sum.json" &
  rec=$!
  if [ "$1" = with ]; then
    for _ in $(seq 100); do $bin ctl --socket "$work/ctl.sock" status > /dev/null 2>&1 && break; sleep 0.1; done
    taskset -c 1 node tests/interop/js/live_client.mjs "ws://127.0.0.1:$port" foxglove.websocket.v1 count > "$work/viewer.json" &
    viewer=$!
  fi
  wait $gen
  sleep 1
  $bin ctl --socket "$work/ctl.sock" stop
  wait $rec || true
  [ "$1" = with ] && wait $viewer
  read -r user sys wall maxrss < "$work/time"
  "$py" - "$work/sum.json" "$user" "$sys" "$wall" "$maxrss" "$1" "$work/viewer.json" <<'PY'
import json, os, sys
s = json.load(open(sys.argv[1]))
user, sys_, wall, rss = map(float, sys.argv[2:6])
mode, viewer = sys.argv[6], sys.argv[7]
frames = sum(b["frames"] for b in s["buses"])
written = sum(b["written"] for b in s["buses"])
dropped = sum(b["dropped"] for b in s["buses"])
cpu = user + sys_
print(f"{mode} live view: {frames} frames received, {written} written, {dropped} dropped from the file; "
      f"recorder CPU {cpu:.2f} s over {wall:.1f} s = {100 * cpu / wall:.1f} % of one core, "
      f"{100 * cpu / wall / 4:.2f} % per bus; max RSS {rss / 1024:.1f} MB")
if mode == "with":
    live = s["live"]
    got = sum(json.load(open(viewer))["topics"].values()) if os.path.getsize(viewer) else 0
    for c in live["past_clients"]:
        print(f"  viewer {c['subprotocol']}: {c['subscriptions']} channels, {c['sent']} messages sent, "
              f"{c['dropped']} dropped from its queue; it decoded {got}")
PY
}
echo "== 4 buses x 8000 frames/s for $duration s, DBC decoding; recorder on core 0, server and viewer on core 1"
run without
run with
