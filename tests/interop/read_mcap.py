"""Read a Bellows recording with the official MCAP reader and its protobuf decoder.

Prints one JSON object: per topic the message count, the decoded frames (as
candump-style tuples, one per frame whether the file holds them one a message or in
batches) for /can/*/frames, events, metadata and attachments. The Rust
test compares this with what it sent. Nothing here comes from Bellows: schemas are
taken from the file and decoded by google.protobuf.
"""
import json
import sys

from mcap.reader import make_reader
from mcap.records import Chunk, MessageIndex
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    out = {"topics": {}, "frames": {}, "events": [], "metadata": {}, "attachments": [], "schemas": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        out["has_summary"] = summary is not None
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out["topics"][channel.topic] = out["topics"].get(channel.topic, 0) + 1
            out["schemas"][channel.topic] = [schema.name, schema.encoding, channel.message_encoding]
            if channel.topic.startswith("/can/"):
                # One frame a message (bellows.CanFrame), or a batch of them
                # (bellows.CanFrames), each at the message's time plus its offset_ns.
                rows = out["frames"].setdefault(channel.topic, [])
                if schema.name == "bellows.CanFrames":
                    batch = [(message.log_time + f.offset_ns, f) for f in decoded.frames]
                    assert batch, f"an empty batch at {message.log_time}"
                else:
                    batch = [(message.log_time, decoded)]
                for t, f in batch:
                    rows.append([t, f.id, f.extended, f.rtr, f.error, f.fd, f.brs, f.esi, f.dlc, f.data.hex().upper()])
            elif channel.topic.startswith("/signals/"):
                out.setdefault("signals", {}).setdefault(channel.topic, []).append(
                    [message.log_time, {fd.name: v for fd, v in decoded.ListFields()}])
            elif channel.topic == "/bellows/events":
                out["events"].append([message.log_time, decoded.kind, decoded.bus, decoded.text, decoded.count])
        for m in reader.iter_metadata():
            out["metadata"][m.name] = dict(m.metadata)
        for a in reader.iter_attachments():
            out["attachments"].append([a.name, a.media_type, len(a.data)])
    if out["has_summary"]:
        # A complete file is also read front to back with every chunk's CRC and the
        # data section's CRC checked; a mismatch raises and fails the test.
        with open(path, "rb") as f:
            out["records_crc_checked"] = sum(1 for _ in StreamReader(f, validate_crcs=True).records)
        out["message_index_entries"] = check_message_indexes(path, summary)
    json.dump(out, sys.stdout)


def check_message_indexes(path, summary):
    """What Foxglove's indexed reader (@mcap/core ChunkCursor) relies on: every chunk
    with messages has message indexes, each entry's log time lies in its chunk's range
    and its offset inside the chunk, and every message is indexed once."""
    for ci in summary.chunk_indexes:
        if ci.message_start_time or ci.message_end_time:
            assert ci.message_index_length > 0 and ci.message_index_offsets, f"chunk at {ci.chunk_start_offset} has no message index"
    entries, chunk = 0, None
    with open(path, "rb") as f:
        for r in StreamReader(f, emit_chunks=True).records:
            if isinstance(r, Chunk):
                chunk = r
            elif isinstance(r, MessageIndex):
                for log_time, offset in r.records:
                    assert chunk.message_start_time <= log_time <= chunk.message_end_time, (log_time, chunk.message_start_time)
                    assert offset < chunk.uncompressed_size, (offset, chunk.uncompressed_size)
                    entries += 1
    total = sum(summary.statistics.channel_message_counts.values())
    assert entries == total, f"{entries} message index entries for {total} messages"
    return entries


if __name__ == "__main__":
    main(sys.argv[1])
