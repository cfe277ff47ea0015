"""Read a CAN log with python-can and print its frames as JSON rows:
[time_us, channel, id, extended, remote, error, fd, brs, esi, dlc, DATA_HEX]."""
import json
import sys

import can

path = sys.argv[1]
if path.endswith(".asc"):
    reader = can.ASCReader(path, relative_timestamp=False)
elif path.endswith(".blf"):
    reader = can.BLFReader(path)
elif path.endswith(".csv"):
    reader = can.CSVReader(path)
else:
    reader = can.LogReader(path)
rows = []
for m in reader:
    rows.append([round(m.timestamp * 1e6), m.channel, m.arbitration_id, m.is_extended_id, m.is_remote_frame,
                 m.is_error_frame, m.is_fd, m.bitrate_switch, m.error_state_indicator, m.dlc, m.data.hex().upper()])
json.dump(rows, sys.stdout)
