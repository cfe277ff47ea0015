"""Where a recording's bytes go, per raw CAN frame (docs/FORMAT.md, "Where the bytes
go"): message index records, the chunks of raw frames (with the events that share
them), the chunks of decoded channels, and the rest (header, metadata, attachments,
summary). Read with the official Python mcap reader's summary, nothing from Bellows.

Usage: python bench/bytes_per_frame.py FILE.mcap
"""
import os
import sys

from mcap.reader import make_reader


def main(path):
    size = os.path.getsize(path)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        meta = {m.name: m for m in reader.iter_metadata()}
    topic = {c.id: c.topic for c in summary.channels.values()}
    schema = {c.id: summary.schemas[c.schema_id].name for c in summary.channels.values() if c.schema_id}
    counts = summary.statistics.channel_message_counts
    batched = dict(meta["bellows.frames"].metadata) if "bellows.frames" in meta else {}
    frames = 0
    for cid, n in counts.items():
        t = topic[cid]
        if t.startswith("/can/"):
            frames += int(batched[t]) if schema.get(cid) == "bellows.CanFrames" else n
    parts = {"message index records": 0, "raw frames' chunks": 0, "decoded channels' chunks": 0}
    raw_in = dec_in = 0
    for ci in summary.chunk_indexes:
        parts["message index records"] += ci.message_index_length
        decoded = all(topic[c].startswith("/signals/") for c in ci.message_index_offsets)
        key = "decoded channels' chunks" if decoded else "raw frames' chunks"
        parts[key] += ci.chunk_length
        if decoded:
            dec_in += ci.uncompressed_size
        else:
            raw_in += ci.uncompressed_size
    parts["everything else"] = size - sum(parts.values())
    print(f"{path}: {size / 1e9:.3f} GB, {frames} frames, {size / frames:.1f} bytes a frame")
    for k, v in parts.items():
        print(f"  {k:<28} {v / frames:6.1f} bytes a frame")
    raw_out, dec_out = parts["raw frames' chunks"], parts["decoded channels' chunks"]
    print(f"  compression: raw {raw_in / max(raw_out, 1):.2f}:1, decoded {dec_in / max(dec_out, 1):.2f}:1")


if __name__ == "__main__":
    main(sys.argv[1])
