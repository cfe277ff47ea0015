"""The Python pair the signals benchmark compares with: python-can reads a candump
log, cantools decodes every frame the DBC defines. Prints frames and seconds."""
import sys
import time

import can
import cantools

t0 = time.perf_counter()
db = cantools.database.load_file(sys.argv[2])
by_id = {m.frame_id: m for m in db.messages}
n = decoded = 0
for msg in can.LogReader(sys.argv[1]):
    n += 1
    m = by_id.get(msg.arbitration_id)
    if m is not None:
        m.decode(msg.data)
        decoded += 1
print(n, decoded, time.perf_counter() - t0)
