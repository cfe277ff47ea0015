"""RPC III files with two independent Python implementations, for tests/rpc3.rs.

    rpc3_peer.py write PATH SAMPLES int|float   rpc3-file writes a known record
    rpc3_peer.py read PATH                      rpc3-file and rpc-reader read a file

`write` writes three channels (a load in N, a displacement in mm, an acceleration in
m/s^2) of SAMPLES points at 512 Hz, in groups of 1024 points, and prints the values it
meant to write. `read` prints what each reader gives: the header parameters, the
channels' names, units and values. Nothing here comes from Bellows.
"""
import contextlib
import io
import json
import math
import sys

import numpy as np
import rpc3
import rpc3.rpc3 as rpc3_module
from rpc_reader.rpc_reader import ReadRPC

RATE_HZ = 512.0


def signals(n):
    t = np.arange(n) / RATE_HZ
    rng = np.random.default_rng(7)
    return {
        "Spring load": ("N", 1500.0 + 4000.0 * np.sin(2 * math.pi * 1.3 * t) + 50.0 * rng.standard_normal(n)),
        "Actuator disp": ("mm", 25.0 * np.sin(2 * math.pi * 0.4 * t + 0.3)),
        "Body accel": ("m/s^2", 3.0 * np.sin(2 * math.pi * 9.0 * t) * np.exp(-t / 5.0)),
    }


def write(path, n, kind):
    rpc3_module.progressbar = False
    chans = [rpc3.Channel(name, unit, 1.0 / RATE_HZ, data) for name, (unit, data) in signals(n).items()]
    rpc3.write(path, chans, datatype=int if kind == "int" else float, pts_per_group=1024, overwrite=True)
    json.dump({name: list(map(float, data)) for name, (_, data) in signals(n).items()}, sys.stdout)


def read(path):
    rpc3_module.progressbar = False
    chans, params = rpc3.read(path)
    out = {
        "params": {k: str(v) for k, v in params.items()},
        "rpc3_file": [{"name": c.name, "unit": c.unit, "dt": c.dt, "data": [float(v) for v in c.data]} for c in chans],
    }
    # rpc-reader prints as it goes; its output is not the result.
    with contextlib.redirect_stdout(io.StringIO()):
        r = ReadRPC(path)
        r.import_rpc_data_from_file()
    data = r.get_data()
    out["rpc_reader"] = [
        {"name": c["Description"], "unit": c["Units"], "data": [float(v) for v in data[:, i]]}
        for i, c in sorted(r.get_channels().items())
    ]
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2], int(sys.argv[3]), sys.argv[4])
    else:
        read(sys.argv[2])
