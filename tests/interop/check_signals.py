"""Check a recording's decoded channels against cantools decoding of its raw frames.

Usage: check_signals.py MCAP DBC
Reads the file with the official MCAP reader (protobuf schemas from the file), decodes
every raw frame whose id the DBC defines with cantools, and compares, per bus in order
of log time and message name (each decoded message has chunks of its own, so file order
interleaves them by chunk, not by frame), with the /signals/<bus>/<Message> messages:
same message, same log_time, same signals present, values equal to 1e-9. Prints a JSON
summary.
"""
import json
import math
import sys

import cantools
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

db = cantools.database.load_file(sys.argv[2], strict=False)
by_id = {(m.frame_id, m.is_extended_frame): m for m in db.messages}
raw, dec, units, schemas, unknown = {}, {}, {}, {}, {}
with open(sys.argv[1], "rb") as f:
    reader = make_reader(f, decoder_factories=[DecoderFactory()])
    for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        t = channel.topic
        if t.startswith("/can/") and t.endswith("/frames"):
            bus = t.split("/")[2]
            # One frame a message, or a batch (bellows.CanFrames) at time + offset_ns.
            if schema.name == "bellows.CanFrames":
                frames = [(message.log_time + f.offset_ns, f) for f in decoded.frames]
            else:
                frames = [(message.log_time, decoded)]
            for time, fr in frames:
                m = by_id.get((fr.id, fr.extended))
                if m is None or fr.error or fr.rtr:
                    unknown[bus] = unknown.get(bus, 0) + (0 if fr.error else 1)
                    continue
                values = m.decode(fr.data, decode_choices=False, allow_truncated=True)
                raw.setdefault(bus, []).append([time, m.name, {k: float(v) for k, v in values.items()}])
        elif t.startswith("/signals/"):
            _, _, bus, name = t.split("/")
            schemas[t] = schema.name
            units.update({f"{t}:{k[5:]}": v for k, v in channel.metadata.items() if k.startswith("unit.")})
            dec.setdefault(bus, []).append([message.log_time, name, {fd.name: v for fd, v in decoded.ListFields()}])

summary = {"buses": {}, "units": units, "schemas": schemas, "unknown": unknown}
for bus in sorted(set(raw) | set(dec)):
    # Stable sorts: frames of one message at one time keep their file order.
    r = sorted(raw.get(bus, []), key=lambda x: (x[0], x[1]))
    d = sorted(dec.get(bus, []), key=lambda x: (x[0], x[1]))
    bad = []
    for a, b in zip(r, d):
        same = a[0] == b[0] and a[1] == b[1] and set(a[2]) == set(b[2]) and all(
            math.isclose(a[2][k], b[2][k], rel_tol=1e-9, abs_tol=1e-12) for k in a[2])
        if not same and len(bad) < 5:
            bad.append([a, b])
    summary["buses"][bus] = {"raw_known": len(r), "decoded": len(d), "mismatches": bad}
json.dump(summary, sys.stdout)
