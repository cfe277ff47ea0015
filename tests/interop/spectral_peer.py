"""Spectral fatigue of a PSD by FLife (PyPI), for tests/fatigue.rs.

    spectral_peer.py REPORT.json

REPORT is `bellows fatigue --json`; its `spectral.freq_hz` and `spectral.density` are
given to FLife as the PSD, with the report's S-N slope. Prints FLife's damage per
second by the narrow-band, Dirlik and Tovo-Benasciutti (2005, FLife's "method 2")
methods, for the S-N curve in amplitudes N = s^-m (C = 1): FLife's own convention,
which the test converts. Nothing here comes from Bellows but the PSD.
"""
import json
import sys

import FLife
import numpy as np


def main(path):
    with open(path) as f:
        report = json.load(f)
    s = report["spectral"]
    sd = FLife.SpectralData(input={"PSD": np.asarray(s["density"]), "f": np.asarray(s["freq_hz"])})
    k = report["slope_m"]
    out = {
        "narrow_band": 1.0 / FLife.Narrowband(sd).get_life(C=1.0, k=k),
        "dirlik": 1.0 / FLife.Dirlik(sd).get_life(C=1.0, k=k),
        "tovo_benasciutti": 1.0 / FLife.TovoBenasciutti(sd).get_life(C=1.0, k=k),
        "moments": [float(m) for m in sd.moments],
    }
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1])
