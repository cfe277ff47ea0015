#!/usr/bin/env bash
# Identification benchmarks (figures for the identification issue's closing note):
# 1. a one-hour, three-axis 1280 Hz seat record: `bellows leq` + `bellows psd` against
#    the same analysis in numpy/scipy (sosfilt + welch), both reading one Parquet file,
#    each pinned to one core; results compared to 0.01 dB;
# 2. the joint physical air-spring fit on nine tests of 100,000 points (criterion).
# Usage: bench/identify.sh [SECONDS=3600]
set -euo pipefail
cd "$(dirname "$0")/.."
secs=${1:-3600}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
py=.venv/bin/python
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "== simulating a ${secs} s ride (class C, 50 km/h) and exporting the driver seat to Parquet"
$bin -q sim ride --seconds "$secs" --speed-kmh 50 --to "$work/ride.mcap" > /dev/null
$bin -q export "$work/ride.mcap" --format parquet -o "$work/t" --signals seat_front_x_m_s2,seat_front_y_m_s2,seat_front_z_m_s2 > /dev/null
table="$work/t/AccelSeatFront.parquet"
ls -l "$table" | awk '{printf "table: %.1f MB\n", $5/1e6}'
t0=$(date +%s.%N)
taskset -c 0 $bin -q leq "$table" --x seat_front_x_m_s2 --y seat_front_y_m_s2 --z seat_front_z_m_s2 --json > "$work/leq.json"
taskset -c 0 $bin -q psd "$table" --signal seat_front_z_m_s2 --resolution-hz 0.05 --json > "$work/psd.json"
t1=$(date +%s.%N)
ours=$(awk -v a="$t0" -v b="$t1" 'BEGIN {print b-a}')
taskset -c 0 "$py" bench/iso2631_scipy.py "$table" "seat_front_x_m_s2 [m/s^2]" "seat_front_y_m_s2 [m/s^2]" "seat_front_z_m_s2 [m/s^2]" 0.05 > "$work/scipy.json"
"$py" - "$work/leq.json" "$work/psd.json" "$work/scipy.json" "$ours" <<'PY'
import json, sys
leq, psd, sp, ours = json.load(open(sys.argv[1])), json.load(open(sys.argv[2])), json.load(open(sys.argv[3])), float(sys.argv[4])
worst = 0.0
for a, b in zip(leq["axes"], sp["axes"]):
    d = abs(a["leq_db"] - b["leq_db"]); worst = max(worst, d)
    print(f"{a['axis']}: Leq bellows {a['leq_db']:.4f} dB, scipy {b['leq_db']:.4f} dB; VDV {a['vdv_m_s175']:.4f} / {b['vdv']:.4f}; MTVV {a['mtvv_m_s2']:.4f} / {b['mtvv']:.4f}")
d = abs(leq["total_leq_db"] - sp["total_leq_db"]); worst = max(worst, d)
print(f"total Leq bellows {leq['total_leq_db']:.4f} dB, scipy {sp['total_leq_db']:.4f} dB; largest difference {worst:.5f} dB")
print(f"PSD peak bellows {psd['peak']['freq_hz']:.3f} Hz (interpolated), scipy {sp['psd_peak_hz']:.3f} Hz (bin)")
print(f"time, one core, reading included: bellows {ours:.2f} s, numpy/scipy {sp['seconds']:.2f} s ({sp['seconds']/ours:.1f}x)")
PY
echo "== joint air-spring fit, 9 tests x 100,000 points (criterion)"
cargo bench -q -p bellows-identify --bench airspring_fit 2>&1 | grep -E "time:|airspring" || true
