// Read a Bellows recording with Foxglove's own reader stack: @mcap/core's
// McapIndexedReader (the summary, chunk indexes and message indexes, as the Foxglove
// app seeks through a file), Foxglove's wasm zstd for the chunks, and protobufjs with
// its descriptor extension, building each type from the FileDescriptorSet in the
// file's schema record, as the app's protobuf decoder does. Nothing here comes from
// Bellows.
//
// Prints one JSON object in the shape of ../read_mcap.py (the official Python
// reader), so the Rust test compares the two readers message for message: per topic
// the message count and schema, the raw frames, the decoded signals and the events.
// A decoded signal message lists the fields on the wire, as the Python reader's
// ListFields() does.
import { open } from "node:fs/promises";

import { McapIndexedReader } from "@mcap/core";
import * as zstd from "@foxglove/wasm-zstd";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import { frameRows } from "./frames.mjs";

const path = process.argv[2];
await zstd.isLoaded;
const fh = await open(path, "r");
const size = (await fh.stat()).size;
const readable = {
  size: async () => BigInt(size),
  read: async (offset, length) => {
    const buf = new Uint8Array(Number(length));
    const { bytesRead } = await fh.read(buf, 0, Number(length), Number(offset));
    if (bytesRead !== Number(length)) throw new Error(`short read at ${offset}`);
    return buf;
  },
};
const reader = await McapIndexedReader.Initialize({
  readable,
  decompressHandlers: { zstd: (data, decompressedSize) => zstd.decompress(data, Number(decompressedSize)) },
});

const types = new Map();
function typeOf(schema) {
  let t = types.get(schema.id);
  if (!t) {
    if (schema.encoding !== "protobuf") throw new Error(`schema ${schema.name}: encoding ${schema.encoding}`);
    const root = protobuf.Root.fromDescriptor(descriptor.FileDescriptorSet.decode(schema.data));
    t = root.lookupType(schema.name);
    types.set(schema.id, t);
  }
  return t;
}

const out = { topics: {}, frames: {}, signals: {}, events: [], schemas: {} };
for await (const m of reader.readMessages()) {
  const channel = reader.channelsById.get(m.channelId);
  const schema = reader.schemasById.get(channel.schemaId);
  const type = typeOf(schema);
  const msg = type.decode(m.data);
  const d = type.toObject(msg, { longs: String, bytes: Array, defaults: true });
  const topic = channel.topic;
  const logTime = String(m.logTime); // u64 ns: beyond a double's 53 bits
  out.topics[topic] = (out.topics[topic] ?? 0) + 1;
  out.schemas[topic] = [schema.name, schema.encoding, channel.messageEncoding];
  if (topic.startsWith("/can/")) {
    (out.frames[topic] ??= []).push(...frameRows(schema.name, logTime, d));
  } else if (topic.startsWith("/signals/")) {
    // Without defaults: the fields on the wire, so a multiplexed signal that is
    // absent from a frame stays absent.
    (out.signals[topic] ??= []).push([logTime, type.toObject(msg, { longs: String })]);
  } else if (topic === "/bellows/events") {
    out.events.push([logTime, d.kind, d.bus, d.text, Number(d.count)]);
  }
}
await fh.close();
process.stdout.write(JSON.stringify(out));
