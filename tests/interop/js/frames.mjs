// The raw frames of one /can/<bus>/frames message, as candump-style rows
// [logTime, id, extended, rtr, error, fd, brs, esi, dlc, DATA]: the message's one
// frame (bellows.CanFrame), or each frame of a batch (bellows.CanFrames) at the
// message's time plus its offset_ns. `d` is protobufjs's toObject(msg, { longs:
// String, bytes: Array, defaults: true }); times stay strings (u64 ns).
const hex = (bytes) => Buffer.from(bytes).toString("hex").toUpperCase();

export function frameRows(schemaName, logTime, d) {
  const row = (t, f) => [t, f.id, f.extended, f.rtr, f.error, f.fd, f.brs, f.esi, f.dlc, hex(f.data)];
  if (schemaName !== "bellows.CanFrames") return [row(logTime, d)];
  if (d.frames.length === 0) throw new Error(`an empty batch at ${logTime}`);
  return d.frames.map((f) => row(String(BigInt(logTime) + BigInt(f.offset_ns ?? f.offsetNs)), f));
}
