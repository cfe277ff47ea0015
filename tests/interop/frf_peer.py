"""Peers of `bellows frf`, for tests/frf.rs.

    frf_peer.py make TABLE.csv
        A two-degree-of-freedom model (masses 1 and 0.5 kg, springs 4000 N/m to ground
        and 2000 N/m between, C = K/400) driven by a white-noise force held over each
        sample, discretised by scipy.signal.cont2discrete (zero-order hold) and run by
        dlsim, with 20 µm of sensor noise on the displacement; 800 s at 128 Hz. Prints
        the model's natural frequencies and damping ratios from its eigenvalues.
    frf_peer.py check TABLE.csv REPORT.json
        From the table's samples alone, with the report's segmenting (segment length,
        overlap, window): scipy.signal's csd and welch (H1 = Pxy/Pxx, H2 = Pyy/Pyx,
        coherence) and sdypy-FRF (pyFRF: H1, H2, Hv, coherence; its windows are numpy's
        symmetric ones, so only a boxcar report is compared with it), on the report's
        bins; and sdypy-EMA's LSCF poles of sdypy-FRF's H1 (or scipy's) in the band,
        picked near the report's modes.

Nothing here comes from Bellows but the segmenting, the band and where to look for the
modes.
"""
import csv
import json
import sys

import numpy as np
import scipy.signal as sig

FS = 128.0


def model():
    m = np.diag([1.0, 0.5])
    k = np.array([[6000.0, -2000.0], [-2000.0, 2000.0]])
    c = k / 400.0
    mi = np.linalg.inv(m)
    a = np.block([[np.zeros((2, 2)), np.eye(2)], [-mi @ k, -mi @ c]])
    b = np.array([[0.0], [0.0], [mi[0, 0]], [0.0]])
    return a, b


def make(path):
    a, b = model()
    cmat = np.array([[1.0, 0.0, 0.0, 0.0]])
    ad, bd, cd, dd, _ = sig.cont2discrete((a, b, cmat, np.zeros((1, 1))), 1.0 / FS, method="zoh")
    rng = np.random.default_rng(2631)
    n = int(800 * FS)
    force = rng.normal(0.0, 10.0, n)
    _, y, _ = sig.dlsim((ad, bd, cd, dd, 1.0 / FS), force)
    x = y[:, 0] + rng.normal(0.0, 2e-5, n)
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["time_s", "force [N]", "x [m]"])
        for i in range(n):
            w.writerow([repr(i / FS), repr(float(force[i])), repr(float(x[i]))])
    lam = np.linalg.eigvals(a)
    lam = sorted((l for l in lam if l.imag > 0), key=abs)
    json.dump({"modes": [{"natural_freq_hz": abs(l) / (2 * np.pi), "damping_ratio": -l.real / abs(l)} for l in lam]},
              sys.stdout)


def read(path):
    t, u, y = [], [], []
    with open(path) as f:
        r = csv.reader(f)
        next(r)
        for row in r:
            t.append(float(row[0]))
            u.append(float(row[1]))
            y.append(float(row[2]))
    return np.array(t), np.array(u), np.array(y)


def pairs(h):
    return [[float(v.real), float(v.imag)] for v in h]


def check(table, report_path):
    with open(report_path) as f:
        rep = json.load(f)
    _, u, y = read(table)
    fs = rep["input"]["rate_hz"]
    nper, nover = rep["segment_len"], rep["overlap"]
    window = rep["window"]
    kw = dict(fs=fs, window=window, nperseg=nper, noverlap=nover, detrend="constant")
    f, pxy = sig.csd(u, y, **kw)
    _, pxx = sig.welch(u, **kw)
    _, pyy = sig.welch(y, **kw)
    idx = [int(round(x / (fs / nper))) for x in rep["freq_hz"]]
    out = {
        "freq_hz": [float(f[i]) for i in idx],
        "scipy": {
            "h1": pairs(pxy[idx] / pxx[idx]),
            "h2": pairs(pyy[idx] / np.conj(pxy[idx])),
            "coherence": [float(v) for v in (np.abs(pxy) ** 2 / (pxx * pyy))[idx]],
        },
    }
    h_for_modes = (pxy / pxx, f)
    if window == "boxcar":
        import pyFRF
        import sdypy.FRF  # noqa: F401  (the distribution under test: sdypy-FRF re-exports pyFRF)

        # pyFRF takes a whole rate; a common factor of the spectra cancels in every estimator.
        frf = pyFRF.FRF(int(round(fs)), exc=u, resp=y, exc_type="f", resp_type="d", window="none", nperseg=nper, noverlap=nover,
                        fft_len=nper)
        fa = frf.get_f_axis()
        h1, h2, hv = frf.get_H1()[0, 0], frf.get_H2()[0, 0], frf.get_Hv()[0, 0]
        coh = frf.get_coherence()[0]
        # pyFRF's Hv, (Syy − Sxx + √((Sxx − Syy)² + 4|Sxy|²)) / (2 Syx), cancels where
        # the spectra differ by orders (a force's N² against a displacement's m²); the
        # same value from its own spectra without the cancellation, 2 Sxy / (Sxx − Syy + √…).
        sxx, syy, sxy = frf.S_FF[0, 0].real, frf._S_XX[0, 0].real, np.conj(frf.S_XF[0, 0])
        root = np.sqrt((sxx - syy) ** 2 + 4 * np.abs(sxy) ** 2)
        hv_stable = 2 * sxy / (sxx - syy + root)
        out["sdypy_frf"] = {"h1": pairs(h1[idx]), "h2": pairs(h2[idx]), "hv": pairs(hv[idx]),
                            "hv_from_its_spectra": pairs(hv_stable[idx]),
                            "coherence": [float(v) for v in np.real(coh)[idx]]}
        h_for_modes = (h1, fa)
    if rep.get("modal"):
        import sdypy.EMA as EMA

        h, fa = h_for_modes
        # Without the 0 Hz bin (0/0 after the mean is removed); sdypy-EMA fills it with zeros.
        h, fa = h[1:], fa[1:]
        lo, hi = rep["freq_hz"][0], rep["freq_hz"][-1]
        model_ = EMA.Model(frf=h[None, :], freq=fa, lower=lo, upper=hi, pol_order_high=30, frf_form="receptance")
        model_.get_poles(method="lscf", show_progress=False)
        # sdypy-EMA 0.31's select_closest_poles returns zeros on this data; its LSCF
        # poles are picked here instead: per order, the pole with positive damping
        # nearest each of the report's modes (within 2 %), the median over the orders.
        fns, zetas = [], []
        for m in rep["modal"]["modes"]:
            target = m["natural_freq_hz"]
            picked = []
            for pf, px in zip(model_.pole_freq, model_.pole_xi):
                pf, px = np.asarray(pf), np.asarray(px)
                ok = (px > 0) & (np.abs(pf / target - 1) < 0.02)
                if ok.any():
                    j = np.argmin(np.where(ok, np.abs(pf - target), np.inf))
                    picked.append((pf[j], px[j]))
            fns.append(float(np.median([p[0] for p in picked])) if picked else float("nan"))
            zetas.append(float(np.median([p[1] for p in picked])) if picked else float("nan"))
        out["sdypy_ema"] = {"natural_freq_hz": fns, "damping_ratio": zetas}
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if sys.argv[1] == "make":
        make(sys.argv[2])
    else:
        check(sys.argv[2], sys.argv[3])
