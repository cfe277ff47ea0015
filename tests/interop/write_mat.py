"""Write MAT-files with scipy.io.savemat as MATLAB and Simulink leave them, and print
what was written as JSON. argv: OUT_DIR. Files:
- simulink.mat (compressed, as MATLAB's default v7 save): a "structure with time"
  `simout` (time column, signals.values with two columns), a time vector `tout`;
- plain.mat (uncompressed): `t`, `seat_z_g` (doubles), `counts` (int16), `M` (a 3 x 2
  matrix), a text variable and a cell that the reader leaves out."""
import json
import os
import sys

import numpy as np
import scipy.io as sio

out = sys.argv[1]
t = np.linspace(0.0, 1.0, 101)
values = np.column_stack([np.sin(2 * np.pi * 1.5 * t), 0.25 * np.cos(2 * np.pi * 3.0 * t)])
simout = {"time": t.reshape(-1, 1), "signals": {"values": values, "dimensions": 2}, "blockName": "model/To Workspace"}
sio.savemat(os.path.join(out, "simulink.mat"), {"simout": simout, "tout": t.reshape(-1, 1)}, do_compression=True)
counts = np.arange(-50, 51, dtype=np.int16)
sio.savemat(
    os.path.join(out, "plain.mat"),
    {
        "t": t,
        "seat_z_g": 0.1 * np.sin(t),
        "counts": counts,
        "M": np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]),
        "note": "a text",
        "c": np.array([[1.0], ["x"]], dtype=object),
    },
)
json.dump(
    {
        "t": t.tolist(),
        "v1": values[:, 0].tolist(),
        "v2": values[:, 1].tolist(),
        "seat_z_g": (0.1 * np.sin(t)).tolist(),
        "counts": counts.astype(float).tolist(),
    },
    sys.stdout,
)
