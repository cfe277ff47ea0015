"""Receive frames from a socketcand server with python-can's socketcand interface.

Usage: socketcand_client.py HOST PORT CHANNEL COUNT
Prints a JSON list of [arbitration_id, is_extended_id, DATA_HEX, timestamp].
"""
import json
import sys
import time

import can

host, port, channel, count = sys.argv[1], int(sys.argv[2]), sys.argv[3], int(sys.argv[4])
bus = can.Bus(interface="socketcand", host=host, port=port, channel=channel)
print("connected", file=sys.stderr, flush=True)
out = []
deadline = time.time() + 30
while len(out) < count and time.time() < deadline:
    m = bus.recv(timeout=1.0)
    if m is not None:
        out.append([m.arbitration_id, m.is_extended_id, m.data.hex().upper(), m.timestamp])
bus.shutdown()
json.dump(out, sys.stdout)
