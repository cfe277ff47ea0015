"""The offset and drift between the clocks of two tables of one motion, by SciPy: an
independent implementation for tests/align.rs to compare `bellows align` with.

usage: align_peer.py FIRST.csv SECOND.csv COLUMN WINDOW_S WINDOWS MAX_DRIFT_PPM

Both tables have time_s and COLUMN. The second is brought to the first's rate by
numpy.interp; the coarse lag is the peak of scipy.signal.correlate over the whole
records (scipy.signal.correlation_lags); then WINDOWS windows of WINDOW_S seconds
spread over the overlap each give a lag: the peak of the Pearson correlation of the
window with every stretch of the second within the drift's reach (scipy.signal.correlate
for the products, running sums for each stretch's mean and energy), refined by a
parabola through the peak and its neighbours; numpy.polyfit of the delays against the
windows' centres is the drift and the offset. Prints JSON: offset_s, drift_ppm,
offset_std_s, drift_std_ppm, delays.
"""

import json
import sys

import numpy as np
from scipy import signal


def read(path, column):
    data = np.genfromtxt(path, delimiter=",", names=True)
    return data["time_s"], data[column]


def main():
    first, second, column = sys.argv[1], sys.argv[2], sys.argv[3]
    window_s, windows, max_drift = float(sys.argv[4]), int(sys.argv[5]), float(sys.argv[6]) * 1e-6
    ta, xa = read(first, column)
    tb, xb = read(second, column)
    rate_a = (len(ta) - 1) / (ta[-1] - ta[0])
    rate_b = (len(tb) - 1) / (tb[-1] - tb[0])
    rate = min(rate_a, rate_b)
    grid_a = ta[0] + np.arange(int((ta[-1] - ta[0]) * rate) + 1) / rate
    grid_b = tb[0] + np.arange(int((tb[-1] - tb[0]) * rate) + 1) / rate
    a = np.interp(grid_a, ta, xa)
    b = np.interp(grid_b, tb, xb)
    a -= a.mean()
    b -= b.mean()
    # Coarse: b[i + lag] matches a[i].
    cc = signal.correlate(b, a, mode="full", method="fft")
    lags = signal.correlation_lags(len(b), len(a), mode="full")
    overlap = np.minimum(len(a), len(b) - lags) - np.maximum(0, -lags)
    ok = overlap >= min(len(a), len(b)) / 2
    score = np.where(ok, cc / np.maximum(overlap, 1), 0.0)
    k = int(np.argmax(np.abs(score)))
    coarse, sign = int(lags[k]), np.sign(score[k])
    w = int(round(window_s * rate))
    margin = int(np.ceil(max_drift * min(len(a), len(b)))) + 2
    lo = max(0, margin - coarse)
    hi = min(len(a), len(b) - coarse - margin)
    count = min(windows, (hi - lo) // w)
    centres, delays = [], []
    for j in range(count):
        i0 = lo + j * (hi - lo - w) // (count - 1)
        aw = a[i0:i0 + w] - a[i0:i0 + w].mean()
        start = max(0, i0 + coarse - margin)
        stop = min(len(b), i0 + coarse + margin + w)
        seg = b[start:stop]
        prod = signal.correlate(seg, aw, mode="valid", method="fft")
        csum = np.concatenate([[0.0], np.cumsum(seg)])
        csq = np.concatenate([[0.0], np.cumsum(seg * seg)])
        s = csum[w:] - csum[:-w]
        energy = csq[w:] - csq[:-w] - s * s / w
        rho = sign * prod / np.sqrt(np.dot(aw, aw) * np.maximum(energy, 1e-300))
        m = int(np.argmax(rho))
        if m == 0 or m == len(rho) - 1:
            continue
        left, mid, right = rho[m - 1], rho[m], rho[m + 1]
        frac = 0.5 * (left - right) / (left - 2 * mid + right)
        lag = start + m + frac - i0
        centre = i0 + (w - 1) / 2
        centres.append(grid_a[0] + centre / rate)
        delays.append(grid_b[0] - grid_a[0] + lag / rate)
    (drift, offset), cov = np.polyfit(centres, delays, 1, cov=True)
    print(json.dumps({
        "offset_s": offset,
        "drift_ppm": drift * 1e6,
        "offset_std_s": float(np.sqrt(cov[1, 1])),
        "drift_std_ppm": float(np.sqrt(cov[0, 0]) * 1e6),
        "delays": delays,
    }))


if __name__ == "__main__":
    main()
