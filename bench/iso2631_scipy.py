"""The same ride analysis as `bellows leq` + `bellows psd`, in numpy/scipy.

Usage: iso2631_scipy.py TABLE.parquet XCOL YCOL ZCOL RESOLUTION_HZ
Reads the Parquet table (time_s + three axes), weights x, y with Wd and z with Wk by
the ISO 2631-1 analogue definitions bilinear-transformed without pre-warping (as
Bellows does), and computes aw, Leq, VDV, MTVV per axis, the seated total (k 1.4, 1.4,
1) and the Welch PSD of z at the given resolution. Prints JSON with the values and the
seconds the whole job took (reading included).
"""
import json
import sys
import time

t0 = time.perf_counter()
import numpy as np
import pyarrow.parquet as pq
from scipy import signal

path, cols, res = sys.argv[1], sys.argv[2:5], float(sys.argv[5])
table = pq.read_table(path)
t = table.column("time_s").to_numpy()
fs = (len(t) - 1) / (t[-1] - t[0])

Q = 1 / np.sqrt(2)


def weighting(f1, f2, f3, f4, q4, f5, q5, f6, q6, k):
    w = lambda f: 2 * np.pi * f
    num, den = np.array([1.0]), np.array([1.0])
    # high-pass s^2 / (s^2 + w1/Q s + w1^2), low-pass w2^2 / (s^2 + w2/Q s + w2^2)
    num = np.polymul(num, [1, 0, 0]); den = np.polymul(den, [1, w(f1) / Q, w(f1) ** 2])
    num = np.polymul(num, [w(f2) ** 2]); den = np.polymul(den, [1, w(f2) / Q, w(f2) ** 2])
    if f4 is not None:
        n1 = k / w(f3) if f3 is not None else 0.0
        num = np.polymul(num, [n1 * w(f4) ** 2, k * w(f4) ** 2]); den = np.polymul(den, [1, w(f4) / q4, w(f4) ** 2])
    if f5 is not None:
        g = (w(f5) / w(f6)) ** 2
        num = np.polymul(num, [g / w(f5) ** 2, g / (q5 * w(f5)), g])
        den = np.polymul(den, [1 / w(f6) ** 2, 1 / (q6 * w(f6)), 1])
    b, a = signal.bilinear(num, den, fs)
    return signal.tf2sos(b, a)


WK = weighting(0.4, 100, 12.5, 12.5, 0.63, 2.37, 0.91, 3.35, 0.91, 1.0)
WD = weighting(0.4, 100, 2.0, 2.0, 0.63, None, None, None, None, 1.0)
out = {"axes": []}
total = 0.0
for col, sos, k in zip(cols, [WD, WD, WK], [1.4, 1.4, 1.0]):
    x = table.column(col).to_numpy()
    x = x - x.mean()
    aw_t = signal.sosfilt(sos, x)
    aw = np.sqrt(np.mean(aw_t ** 2))
    vdv = (np.sum(aw_t ** 4) / fs) ** 0.25
    n = int(round(fs))
    c = np.concatenate(([0.0], np.cumsum(aw_t ** 2)))
    mtvv = np.sqrt(np.max(c[n:] - c[:-n]) / n)
    out["axes"].append({"signal": col, "aw": aw, "leq_db": 20 * np.log10(aw / 1e-6), "vdv": vdv, "mtvv": mtvv})
    total += (k * aw) ** 2
    if col == cols[2]:
        nper = int(np.ceil(fs / res * (1 - 1e-9)))
        f, p = signal.welch(x, fs=fs, nperseg=nper)
        out["psd_peak_hz"] = float(f[np.argmax(p[1:]) + 1])
        out["psd_sum"] = float(np.sum(p))
out["total_leq_db"] = 20 * np.log10(np.sqrt(total) / 1e-6)
out["seconds"] = time.perf_counter() - t0
print(json.dumps(out, default=float))
