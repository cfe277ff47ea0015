// A live viewer as the Foxglove stack builds one: @foxglove/ws-protocol's
// FoxgloveClient over the `ws` package, offering one subprotocol, subscribing to every
// channel the server advertises, and decoding each message with protobufjs from the
// advertised schema (base64 FileDescriptorSet), as the app's protobuf decoder does.
// Nothing here comes from Bellows.
//
// Usage: node live_client.mjs URL SUBPROTOCOL read|count|stall
//   read:  receive until the server closes, then print one JSON object in the shape
//          of read_mcap.mjs (frames, signals, events per topic), plus the server info,
//          the negotiated subprotocol and the advertised channels;
//   count: the same, but keep only the count per topic (for bench/live.sh);
//   stall: subscribe, then stop reading the socket (a viewer on a dead link); print
//          {"stalled":true} once it has, and stay connected until killed.
// A refused handshake prints {"refused": STATUS} and exits 3.
import WebSocket from "ws";
import wsProtocol from "@foxglove/ws-protocol";
import protobuf from "protobufjs";
import descriptor from "protobufjs/ext/descriptor/index.js";
import { frameRows } from "./frames.mjs";

const { FoxgloveClient } = wsProtocol;
const [url, subprotocol, mode] = process.argv.slice(2);
const ws = new WebSocket(url, [subprotocol]);
ws.on("unexpected-response", (_req, res) => {
  process.stdout.write(JSON.stringify({ refused: res.statusCode }), () => process.exit(3));
});
const client = new FoxgloveClient({ ws });

const channels = new Map(); // subscription id -> { topic, type }
const out = { topics: {}, frames: {}, signals: {}, events: [], schemas: {}, serverInfo: null, protocol: null };
let stalled = false;

client.on("open", () => {
  out.protocol = ws.protocol;
});
client.on("serverInfo", (info) => {
  out.serverInfo = info;
});
client.on("advertise", (list) => {
  for (const c of list) {
    if (c.schemaEncoding !== "protobuf" || c.encoding !== "protobuf") throw new Error(`${c.topic}: not protobuf`);
    const set = descriptor.FileDescriptorSet.decode(Buffer.from(c.schema, "base64"));
    const type = protobuf.Root.fromDescriptor(set).lookupType(c.schemaName);
    const id = client.subscribe(c.id);
    channels.set(id, { topic: c.topic, type, schemaName: c.schemaName });
    out.schemas[c.topic] = [c.schemaName, c.schemaEncoding, c.encoding];
  }
});
client.on("message", ({ subscriptionId, timestamp, data }) => {
  if (mode === "stall") {
    if (!stalled) {
      stalled = true;
      ws.pause();
      // A paused socket does not keep node running: this does, until the test kills it.
      setInterval(() => {}, 1000);
      process.stdout.write(JSON.stringify({ stalled: true }) + "\n");
    }
    return;
  }
  const { topic, type, schemaName } = channels.get(subscriptionId);
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const msg = type.decode(bytes);
  if (mode === "count") {
    out.topics[topic] = (out.topics[topic] ?? 0) + 1;
    return;
  }
  const d = type.toObject(msg, { longs: String, bytes: Array, defaults: true });
  const logTime = String(timestamp);
  out.topics[topic] = (out.topics[topic] ?? 0) + 1;
  if (topic.startsWith("/can/")) {
    (out.frames[topic] ??= []).push(...frameRows(schemaName, logTime, d));
  } else if (topic.startsWith("/signals/")) {
    (out.signals[topic] ??= []).push([logTime, type.toObject(msg, { longs: String })]);
  } else if (topic === "/bellows/events") {
    out.events.push([logTime, d.kind, d.bus, d.text, Number(d.count)]);
  }
});
client.on("error", (e) => {
  process.stderr.write(`live client error: ${e}\n`);
});
client.on("close", () => {
  // Exit once the pipe has taken everything (an exit right after write cuts it at 64 KiB).
  if (mode !== "stall") process.stdout.write(JSON.stringify(out), () => process.exit(0));
  else process.exit(0);
});
