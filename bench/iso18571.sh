#!/usr/bin/env bash
# ISO/TS 18571 on long windows (figures for the long-recordings issue and
# docs/ANALYSIS.md): `bellows compare` of a measured and a simulated bump response
# (tables at 1 kHz, resampled to the standard's 10 kHz) over windows of 2, 3.5, 5 and
# 10 s. Wall time, CPU time and peak RSS of each, from /usr/bin/time; the rating
# itself is the bulk of the time (0.2 N² cells of time warping). Last, the longest
# window on two unrelated noise records: the second pass over the band recomputes
# only the cells that can be on the path, fewer the closer the curves, so this is the
# slow case.
# Usage: bench/iso18571.sh [WINDOWS_S="2 3.5 5 10"]
set -euo pipefail
cd "$(dirname "$0")/.."
windows=${1:-"2 3.5 5 10"}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# A damped 1.3 Hz body response to a bump every 4 s plus 9 Hz wheel hop; the
# "simulation" is 8 % stiffer, 15 % less damped and 12 ms late.
python3 - "$work" <<'PY'
import math, sys
d = sys.argv[1]
def resp(t, f, z, a, lag):
    out = 0.0
    for k in range(4):
        u = t - lag - 0.5 - 4.0 * k
        if u > 0:
            w = 2 * math.pi * f
            out += a * math.exp(-z * w * u) * math.sin(w * math.sqrt(1 - z * z) * u)
            out += 0.3 * a * math.exp(-0.3 * 2 * math.pi * 9 * u) * math.sin(2 * math.pi * 9 * u)
    return out
for name, f, z, lag in (("measured", 1.3, 0.25, 0.0), ("simulated", 1.3 * 1.04, 0.25 * 0.85, 0.012)):
    with open(f"{d}/{name}.csv", "w") as fh:
        fh.write("time_s,seat_z_m_s2 [m/s^2]\n")
        for i in range(12001):
            t = i / 1000
            fh.write(f"{t:.3f},{resp(t, f, z, 2.0, lag):.9f}\n")
import random
random.seed(18571)
for name in ("noise_a", "noise_b"):
    with open(f"{d}/{name}.csv", "w") as fh:
        fh.write("time_s,seat_z_m_s2 [m/s^2]\n")
        for i in range(12001):
            fh.write(f"{i / 1000:.3f},{random.gauss(0.0, 1.0):.9f}\n")
PY
longest=$(for w in $windows; do echo "$w"; done | sort -g | tail -1)
for run in $windows "noise $longest"; do
  set -- $run
  if [ "$1" = noise ]; then
    w=$2 label="noise $2" a=noise_a b=noise_b
  else
    w=$1 label=$1 a=measured b=simulated
  fi
  /usr/bin/time -f "%e %U %S %M" -o "$work/time" \
    $bin compare "$work/$a.csv" "$work/$b.csv" --signal seat_z_m_s2 --start 0 --end "$w" --json > "$work/out"
  read -r wall user sys rss_kb < "$work/time"
  python3 - "$work/out" "$label" "$wall" "$user" "$sys" "$rss_kb" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
w, wall, user, sys_, rss = sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), float(sys.argv[5]), int(sys.argv[6])
iso = r.get("iso18571")
rating = f"R {iso['overall']:.3f} (Z {iso['corridor']:.3f}, E_P {iso['phase']:.3f}, E_M {iso['magnitude']:.3f}, E_S {iso['slope']:.3f})" if iso else r.get("iso18571_note")
print(f"{w:>8} s window: {wall:6.2f} s wall {user + sys_:6.2f} s CPU {rss / 1024:6.0f} MB peak RSS  {rating}")
PY
done
