#!/usr/bin/env bash
# ISO/TS 18571 against the TU Graz implementation (objective-rating-metrics on PyPI,
# its own venv under .cache/), on the bump responses of bench/iso18571.sh sampled at
# the standard's 10 kHz, over windows of WINDOWS_S seconds: each score of each side,
# and the wall time and peak RSS of each. The TU Graz code builds the full N x N cost
# matrix (scipy cdist) and the full cumulative one before its banded DTW: 11 GB peak
# at 2 s, 17 GB at 2.5 s, growing with N², so windows beyond 2.5 s do not fit this
# machine's 24 GB on its side. The 5 s case ran (1574 s, docs/ANALYSIS.md) with swap
# added as root, a file and a zram device (zram stores pages of one repeated value,
# such as the cumulative matrix's initial infinities, for nothing):
#   fallocate -l 33G /var/tmp/swapfile && chmod 600 /var/tmp/swapfile
#   mkswap /var/tmp/swapfile && swapon -p 10 /var/tmp/swapfile
#   echo 40G > /sys/block/zram0/disksize && mkswap /dev/zram0 && swapon -p 5 /dev/zram0
#   bench/iso18571_tugraz.sh 5
#   swapoff /var/tmp/swapfile /dev/zram0; echo 1 > /sys/block/zram0/reset; rm /var/tmp/swapfile
# Usage: bench/iso18571_tugraz.sh [WINDOWS_S="0.5 1 2 2.5"]
set -euo pipefail
cd "$(dirname "$0")/.."
windows=${1:-"0.5 1 2 2.5"}
cargo build --release -q
bin=${CARGO_TARGET_DIR:-target}/release/bellows
venv=.cache/tugraz-venv
if ! "$venv/bin/python" -c 'import objective_rating_metrics' 2>/dev/null; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check objective-rating-metrics==1.3 numpy
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for w in $windows; do
  "$venv/bin/python" - "$work" "$w" <<'PY'
import math, sys
import numpy as np
d, w = sys.argv[1], float(sys.argv[2])
n = int(round(w * 10000)) + 1
t = np.arange(n) / 10000.0
def resp(f, z, lag):
    out = np.zeros(n)
    for k in range(4):
        u = t - lag - 0.05 - 0.4 * w * k
        m = u > 0
        wn = 2 * math.pi * f
        out[m] += 2.0 * np.exp(-z * wn * u[m]) * np.sin(wn * math.sqrt(1 - z * z) * u[m])
        out[m] += 0.6 * np.exp(-0.3 * 2 * math.pi * 9 * u[m]) * np.sin(2 * math.pi * 9 * u[m])
    return out
for name, f, z, lag in (("measured", 1.3, 0.25, 0.0), ("simulated", 1.3 * 1.04, 0.25 * 0.85, 0.012)):
    np.savetxt(f"{d}/{name}.csv", np.column_stack([t, resp(f, z, lag)]), delimiter=",",
               header="time_s,seat_z_m_s2 [m/s^2]", comments="", fmt="%.10g")
PY
  end=$(python3 -c "print($w)")
  /usr/bin/time -f "%e %M" -o "$work/t_ours" \
    $bin compare "$work/measured.csv" "$work/simulated.csv" --signal seat_z_m_s2 --start 0 --end "$end" --json > "$work/ours.json"
  /usr/bin/time -f "%e %M" -o "$work/t_tug" "$venv/bin/python" - "$work" > "$work/tug.json" <<'PY'
import json, sys
import numpy as np
from objective_rating_metrics.rating import ISO18571
d = sys.argv[1]
m = np.loadtxt(f"{d}/measured.csv", delimiter=",", skiprows=1)
s = np.loadtxt(f"{d}/simulated.csv", delimiter=",", skiprows=1)
r = ISO18571(reference_curve=m, comparison_curve=s)
print(json.dumps({k: getattr(r, k + "_rating")(ndigits=-1) for k in ("corridor", "phase", "magnitude", "slope", "overall")}))
PY
  python3 - "$work" "$w" <<'PY'
import json, sys
d, w = sys.argv[1], sys.argv[2]
ours = json.load(open(f"{d}/ours.json"))["iso18571"]
tug = json.load(open(f"{d}/tug.json"))
(to, mo), (tt, mt) = (open(f"{d}/t_ours").read().split(), open(f"{d}/t_tug").read().split())
keys = ("corridor", "phase", "magnitude", "slope", "overall")
diff = max(abs(ours[k] - tug[k]) for k in keys)
print(f"{w:>4} s: bellows " + " ".join(f"{k[0].upper()} {ours[k]:.4f}" for k in keys) + f"  ({float(to):.2f} s, {int(mo) / 1024:.0f} MB)")
print(f"        TU Graz " + " ".join(f"{k[0].upper()} {tug[k]:.4f}" for k in keys) + f"  ({float(tt):.2f} s, {int(mt) / 1024:.0f} MB)")
print(f"        largest difference {diff:.1e}")
PY
done
