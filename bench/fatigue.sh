#!/usr/bin/env bash
# Durability benchmark (figures for the durability issue's closing note): an
# eight-hour load channel (a 16-bit RPC III response file written by rpc3-file, 1024 Hz,
# 29.5 M points) counted by `bellows fatigue` and by fatpack on the same data, in one
# run: wall time, CPU and peak RSS of each, and whether their counts agree.
# Usage: bench/fatigue.sh [HOURS=8]
set -euo pipefail
cd "$(dirname "$0")/.."
hours=${1:-8}
# BELLOWS=path/to/bellows uses that binary (the test build's, say: a plain `cargo build`
# has other features unified and rebuilds polars).
bin=${BELLOWS:-}
if [ -z "$bin" ]; then
  cargo build --release -q
  bin=${CARGO_TARGET_DIR:-target}/release/bellows
fi
py=.venv/bin/python
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The load: two AR(2) resonances (1.5 Hz body, 2 kN r.m.s.; 11 Hz axle, 0.5 kN) driven
# by Gaussian noise about a 20 kN static load, written by rpc3-file (not by Bellows).
"$py" - "$work/load.rsp" "$hours" <<'PY'
import sys
import numpy as np
import rpc3
import rpc3.rpc3 as m
from scipy.signal import lfilter

m.progressbar = False
path, hours = sys.argv[1], float(sys.argv[2])
rate = 1024.0
n = int(hours * 3600 * rate)
rng = np.random.default_rng(11)
e = rng.standard_normal(n)
def ar2(f_hz, r):
    w = 2 * np.pi * f_hz / rate
    return lfilter([1.0], [1.0, -2 * r * np.cos(w), r * r], e)
body, axle = ar2(1.5, 0.995), ar2(11.0, 0.97)
y = 20000.0 + 2000.0 * body / body.std() + 500.0 * axle / axle.std()
rpc3.write(path, [rpc3.Channel("Spring_load", "N", 1.0 / rate, y)], datatype=int, pts_per_group=1024, overwrite=True)
print(f"wrote {n} points")
PY
ls -l "$work/load.rsp" | awk '{printf "load.rsp: %.1f MB\n", $5/1e6}'
sync
t() { /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@"; read -r wall user sys rss < "$work/time"; }
t $bin -q import "$work/load.rsp" -o "$work/load.mcap"
echo "bellows import (RPC III to MCAP): ${wall} s wall, $(awk -v u=$user -v s=$sys 'BEGIN{print u+s}') s CPU, peak RSS $((rss / 1024)) MB"
sync
# Four-point counting with the residue as half cycles: fatpack's method.
how="--method four-point --residue half-cycles"
t $bin fatigue "$work/load.mcap" --signal Spring_load $how --json > "$work/ours.json"
echo "bellows fatigue (the MCAP, streamed): ${wall} s wall, $(awk -v u=$user -v s=$sys 'BEGIN{print u+s}') s CPU, peak RSS $((rss / 1024)) MB"
t $bin fatigue "$work/load.rsp" --signal Spring_load $how --json > "$work/ours_rsp.json"
echo "bellows fatigue (the RPC file, read whole as a table): ${wall} s wall, $(awk -v u=$user -v s=$sys 'BEGIN{print u+s}') s CPU, peak RSS $((rss / 1024)) MB"
t "$py" - "$work/load.rsp" "$work/peer.json" <<'PY'
import json, sys
import fatpack
import numpy as np
import rpc3
import rpc3.rpc3 as m
m.progressbar = False
chans, _ = rpc3.read(sys.argv[1])
y = np.asarray(chans[0].data, float)
# Turning points with numpy (fatpack's own find_reversals bins them into k levels).
keep = np.concatenate(([True], np.diff(y) != 0))
z = y[keep]
d = np.sign(np.diff(z))
rev = z[np.concatenate(([True], d[1:] != d[:-1], [True]))]
closed, residue = fatpack.find_rainflow_cycles(rev)
full = np.abs(closed[:, 1] - closed[:, 0])
half = np.abs(np.diff(residue))
json.dump({"points": len(y), "cycles": len(full) + 0.5 * len(half), "half_cycles": len(half),
           "pseudo_damage": float(np.sum(full**5) + 0.5 * np.sum(half**5)),
           "max_range": float(max(full.max(), half.max()))}, open(sys.argv[2], "w"))
PY
echo "fatpack 0.7.8 (four-point, the residue as half cycles; the whole record in memory): ${wall} s wall, $(awk -v u=$user -v s=$sys 'BEGIN{print u+s}') s CPU, peak RSS $((rss / 1024)) MB"
"$py" - "$work/ours.json" "$work/ours_rsp.json" "$work/peer.json" <<'PY'
import json, sys
a, b, p = (json.load(open(f)) for f in sys.argv[1:4])
print(f"points {p['points']}; bellows: {a['cycles']} cycles, max range {a['max_range']:.3f} N, "
      f"pseudo-damage {a['pseudo_damage']:.6e}, DEL {a['del_range']:.4f} N, residue held at most {a['max_residue']}")
print(f"fatpack: {p['cycles']} cycles, max range {p['max_range']:.3f} N, pseudo-damage {p['pseudo_damage']:.6e}")
print(f"equal counts: {a['cycles'] == p['cycles'] and a['half_cycles'] == p['half_cycles']}; "
      f"pseudo-damage relative difference {abs(a['pseudo_damage'] / p['pseudo_damage'] - 1):.2e}")
print(f"the MCAP and the RPC file give the same count: {a['cycles'] == b['cycles'] and a['pseudo_damage'] == b['pseudo_damage']}")
PY
