"""Read a MAT-file with scipy.io.loadmat and print every variable as JSON: a struct as
an object of its fields, a numeric array as a list (NaN as null), text as a string."""
import json
import math
import sys

import numpy as np
import scipy.io as sio


def plain(v):
    if isinstance(v, sio.matlab.mat_struct):
        return {f: plain(getattr(v, f)) for f in v._fieldnames}
    if isinstance(v, str):
        return v
    a = np.asarray(v)
    if a.dtype.kind in "US":
        return "".join(a.ravel().tolist())
    return [None if math.isnan(x) else x for x in a.astype(float).ravel().tolist()]


m = sio.loadmat(sys.argv[1], squeeze_me=True, struct_as_record=False, chars_as_strings=True)
json.dump({k: plain(v) for k, v in m.items() if not k.startswith("__")}, sys.stdout)
