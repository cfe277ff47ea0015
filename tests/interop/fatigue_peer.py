"""Rainflow counts of a table's column by two independent implementations, for
tests/fatigue.rs.

    fatigue_peer.py TABLE.csv COLUMN SLOPE_M DEL_CYCLES RANGE_EDGES_JSON

Prints, for the `rainflow` package (ASTM E1049-85, the residue as half cycles) and
for fatpack (four points at a time; the residue closed by repetition, and the residue
as half cycles): the cycles counted, the half cycles, the largest range, the
damage-equivalent range for SLOPE_M and DEL_CYCLES, and the cycles per range bin of
the edges given. Nothing here comes from Bellows: the turning points for fatpack are
found with numpy.
"""
import json
import sys

import fatpack
import numpy as np
import rainflow


def reversals(x):
    """First point, every peak and valley (a plateau once), last point."""
    keep = np.concatenate(([True], np.diff(x) != 0))
    y = x[keep]
    d = np.sign(np.diff(y))
    turn = np.concatenate(([True], d[1:] != d[:-1], [True]))
    return y[turn]


def summary(ranges, counts, slope, n_eq, edges):
    ranges, counts = np.asarray(ranges, float), np.asarray(counts, float)
    bins = len(edges) - 1
    k = np.clip(np.floor((ranges - edges[0]) / (edges[-1] - edges[0]) * bins), 0, bins - 1).astype(int)
    hist = np.zeros(bins)
    np.add.at(hist, k, counts)
    return {
        "cycles": float(counts.sum()),
        "half_cycles": int((counts == 0.5).sum()),
        "max_range": float(ranges.max()),
        "del_range": float((np.sum(counts * ranges**slope) / n_eq) ** (1.0 / slope)),
        "per_range_bin": hist.tolist(),
    }


def main(path, column, slope, n_eq, edges):
    with open(path) as f:
        header = f.readline().strip().split(",")
    x = np.loadtxt(path, delimiter=",", skiprows=1, usecols=[header.index(column)])
    out = {}
    c = list(rainflow.extract_cycles(x))
    out["rainflow_astm"] = summary([r for r, _, _, _, _ in c], [n for _, _, n, _, _ in c], slope, n_eq, edges)
    rev = reversals(x)
    closed, residue = fatpack.find_rainflow_cycles(rev)
    again, _ = fatpack.find_rainflow_cycles(fatpack.concatenate_reversals(residue, residue))
    full = np.vstack([closed, again])
    r = np.abs(full[:, 1] - full[:, 0])
    out["fatpack_repeat"] = summary(r, np.ones(len(r)), slope, n_eq, edges)
    half = np.abs(np.diff(residue))
    r2 = np.concatenate([np.abs(closed[:, 1] - closed[:, 0]), half])
    n2 = np.concatenate([np.ones(len(closed)), np.full(len(half), 0.5)])
    out["fatpack_half"] = summary(r2, n2, slope, n_eq, edges)
    out["reversals"] = int(len(rev))
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], float(sys.argv[3]), float(sys.argv[4]), np.asarray(json.loads(sys.argv[5]), float))
