#!/usr/bin/env bash
# Frequency-response benchmark (figures for the rig-dynamics issue's closing note): an
# hour of band-limited random excitation on the simulated rig (1024 Hz, 3.7 M samples
# of displacement and load), its dynamic stiffness by `bellows frf` streamed from the
# MCAP, and by scipy.signal (csd, welch) on the same samples exported to Parquet, in one
# run: wall time, CPU and peak RSS of each, and the largest difference of their H1.
# Usage: bench/frf.sh [SECONDS=3600]
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-3600}
# BELLOWS=path/to/bellows uses that binary (the test build's: a plain `cargo build`
# has other features unified and rebuilds polars).
bin=${BELLOWS:-}
if [ -z "$bin" ]; then
  cargo build --release -q
  bin=${CARGO_TARGET_DIR:-target}/release/bellows
fi
py=.venv/bin/python
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
t() { /usr/bin/time -f "%e %U %S %M" -o "$work/time" "$@"; read -r wall user sys rss < "$work/time"; }
cpu() { awk -v u="$user" -v s="$sys" 'BEGIN{print u+s}'; }
t $bin -q sim rig --program random --seconds "$seconds" --fast --to "$work/rig.mcap" > /dev/null
echo "bellows sim rig --program random, ${seconds} s: ${wall} s wall, peak RSS $((rss / 1024)) MB, $(stat -c %s "$work/rig.mcap" | awk '{printf "%.0f", $1/1e6}') MB of MCAP"
sync
t $bin frf "$work/rig.mcap" --input actuator_displacement_m --output load_n --json > "$work/ours.json"
echo "bellows frf (the MCAP, streamed): ${wall} s wall, $(cpu) s CPU, peak RSS $((rss / 1024)) MB"
$bin -q export "$work/rig.mcap" --format parquet --signals actuator_displacement_m,load_n -o "$work/tables"
t "$py" - "$work/tables" "$work/ours.json" "$work/peer.json" <<'PY'
import glob, json, sys
import numpy as np
import pyarrow.parquet as pq
import scipy.signal as sig

table = pq.read_table(glob.glob(sys.argv[1] + "/*RigMotion*.parquet")[0])
col = lambda name: table.column(next(c for c in table.column_names if c.split(" [")[0] == name)).to_numpy()
x, y = col("actuator_displacement_m"), col("load_n")
rep = json.load(open(sys.argv[2]))
fs, n, o = rep["input"]["rate_hz"], rep["segment_len"], rep["overlap"]
kw = dict(fs=fs, window=rep["window"], nperseg=n, noverlap=o, detrend="constant")
f, pxy = sig.csd(x, y, **kw)
_, pxx = sig.welch(x, **kw)
idx = [int(round(v / (fs / n))) for v in rep["freq_hz"]]
json.dump({"samples": len(x), "h1": [[float(v.real), float(v.imag)] for v in (pxy / pxx)[idx]]}, open(sys.argv[3], "w"))
PY
echo "scipy.signal 1.14 csd + welch (the samples from Parquet, in memory): ${wall} s wall, $(cpu) s CPU, peak RSS $((rss / 1024)) MB"
"$py" - "$work/ours.json" "$work/peer.json" <<'PY'
import json, sys
import numpy as np
a, p = (json.load(open(f)) for f in sys.argv[1:3])
ours = np.array([complex(*v) for v in a["h1"]])
theirs = np.array([complex(*v) for v in p["h1"]])
k1 = a["freq_hz"].index(min(a["freq_hz"], key=lambda f: abs(f - 1.0)))
k20 = a["freq_hz"].index(min(a["freq_hz"], key=lambda f: abs(f - 20.0)))
print(f"{p['samples']} samples, {a['segments']} segments; |K*| {a['magnitude'][k1]:.0f} N/m at 1 Hz, "
      f"{a['magnitude'][k20]:.0f} N/m at 20 Hz; H1 largest relative difference {np.max(np.abs(ours / theirs - 1)):.2e}")
PY
