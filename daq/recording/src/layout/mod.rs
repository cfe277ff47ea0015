//! The MCAP layout of a Bellows recording: topics ([`Topic`]), event kinds
//! ([`EventKind`]), the test-run metadata ([`TestRun`]), the time map ([`TimeMap`]),
//! schemas and message encoding.
//! This module is the only place that knows it; `docs/FORMAT.md` describes the same
//! thing for people, and the tidy test (`tests/tidy.rs`) fails when a topic prefix,
//! event kind or metadata key is spelt out anywhere else.
//!
//! Messages are protobuf, with the schema stored as a `FileDescriptorSet`, so the
//! official readers (`mcap` + `mcap-protobuf-support` in Python, Foxglove) decode them
//! without anything from Bellows.

pub mod event;
pub mod signals;
pub mod test_run;
pub mod time_map;
pub mod topic;

pub use event::EventKind;
pub use test_run::{TestKind, TestRun};
pub use time_map::{TIME_MAP_METADATA, TimeMap};
pub use topic::{Topic, own_chunks};

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};

use crate::frame::Frame;

/// Schema name of raw CAN frames, one per message (files written before batches, and
/// with `batch_frames = false`).
pub const FRAME_SCHEMA: &str = "bellows.CanFrame";
/// Schema name of raw CAN frames in batches: one message holds a run of one bus's
/// frames (see [`encode_batched_frame`]).
pub const FRAMES_SCHEMA: &str = "bellows.CanFrames";
/// A batch holds at most this many frames...
pub const BATCH_MAX_FRAMES: usize = 256;
/// ...received at most this long after its first: a reader that wants the frames from
/// time `t` on starts at the messages from `t - BATCH_MAX_SPAN_NS`.
pub const BATCH_MAX_SPAN_NS: u64 = 100_000_000;
/// Schema name of recorder and operator events.
pub const EVENT_SCHEMA: &str = "bellows.Event";
/// Schema name of the events again as log lines, Foxglove's own `foxglove.Log`, so
/// the Log panel lists them with no set-up.
pub const LOG_SCHEMA: &str = "foxglove.Log";
/// Name of the metadata record, written as a file is finished, that gives the frames
/// in each batched frames channel (topic -> count): the summary counts its messages,
/// which are batches.
pub const FRAME_COUNTS_METADATA: &str = "bellows.frames";
/// Name of the metadata record that describes the test run.
pub const TEST_RUN_METADATA: &str = "bellows.test_run";
/// Name of the metadata record of an imported RPC III file's header: every parameter
/// as the file had it (keyword -> value).
pub const RPC3_HEADER_METADATA: &str = "bellows.rpc3_header";
/// The bus of an imported RPC III file's decoded channel (`/signals/rpc3/<file>`).
pub const RPC3_BUS: &str = "rpc3";
/// Media type of an attached DBC file.
pub const DBC_MEDIA_TYPE: &str = "text/x-dbc";
/// Media type of the attached recorder config.
pub const CONFIG_MEDIA_TYPE: &str = "application/toml";
/// MCAP profile string written in the header.
pub const PROFILE: &str = "";
/// Message and schema encoding.
pub const ENCODING: &str = "protobuf";

/// The wire form of one raw frame (`bellows.CanFrame`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct CanFrameMsg {
    #[prost(uint32, tag = "1")]
    /// Identifier without flag bits; for error frames, the SocketCAN error class bits.
    pub id: u32,
    #[prost(bool, tag = "2")]
    /// 29-bit identifier.
    pub extended: bool,
    #[prost(bool, tag = "3")]
    /// Remote request.
    pub rtr: bool,
    #[prost(bool, tag = "4")]
    /// Error frame (`data` holds the SocketCAN error details).
    pub error: bool,
    #[prost(bool, tag = "5")]
    /// CAN FD frame.
    pub fd: bool,
    #[prost(bool, tag = "6")]
    /// FD bit-rate switch.
    pub brs: bool,
    #[prost(bool, tag = "7")]
    /// FD error-state indicator.
    pub esi: bool,
    #[prost(uint32, tag = "8")]
    /// The 4-bit DLC code as on the wire.
    pub dlc: u32,
    #[prost(bytes = "vec", tag = "9")]
    /// Payload (none for a remote request).
    pub data: Vec<u8>,
    #[prost(uint64, tag = "10")]
    /// The adapter's raw hardware receive time, else 0.
    pub hw_time_ns: u64,
}

impl CanFrameMsg {
    /// Fill `self` from a frame, reusing the data buffer. The recorder encodes frames
    /// with [`encode_frame`]; this prost path is the reference it is tested against.
    pub fn set(&mut self, f: &Frame) {
        self.id = f.id;
        self.extended = f.is_extended();
        self.rtr = f.is_rtr();
        self.error = f.is_error();
        self.fd = f.is_fd();
        self.brs = f.is_brs();
        self.esi = f.is_esi();
        self.dlc = f.dlc as u32;
        self.data.clear();
        self.data.extend_from_slice(f.payload());
        self.hw_time_ns = f.hw_time_ns;
    }

    /// Rebuild the frame; `time_ns` is the message's `log_time`.
    pub fn to_frame(&self, time_ns: u64) -> Option<Frame> {
        use crate::frame::flags;
        if self.data.len() > crate::frame::MAX_DATA_LEN || self.dlc > 15 {
            return None;
        }
        let mut f = Frame {
            time_ns,
            id: self.id,
            dlc: self.dlc as u8,
            len: self.data.len() as u8,
            hw_time_ns: self.hw_time_ns,
            ..Frame::default()
        };
        for (set, bit) in [
            (self.extended, flags::EXTENDED),
            (self.rtr, flags::RTR),
            (self.error, flags::ERROR),
            (self.fd, flags::FD),
            (self.brs, flags::BRS),
            (self.esi, flags::ESI),
        ] {
            if set {
                f.flags |= bit;
            }
        }
        f.data[..self.data.len()].copy_from_slice(&self.data);
        Some(f)
    }

    /// Encode into `buf`, replacing what it held.
    pub fn encode_into(&self, buf: &mut Vec<u8>) {
        buf.clear();
        // Vec<u8> grows as needed, so encoding cannot fail.
        self.encode(buf).expect("Vec<u8> has unbounded capacity");
    }
}

/// Append the `bellows.CanFrame` encoding of `f` to `buf`: the bytes prost makes for
/// [`CanFrameMsg`] set from `f` (fields in tag order, defaults left out), without
/// filling a message first. The recorder writes every frame through this.
#[inline]
pub fn encode_frame(f: &Frame, buf: &mut Vec<u8>) {
    if f.id != 0 {
        buf.push(0x08);
        push_varint(buf, u64::from(f.id));
    }
    for (set, key) in [
        (f.is_extended(), 0x10),
        (f.is_rtr(), 0x18),
        (f.is_error(), 0x20),
        (f.is_fd(), 0x28),
        (f.is_brs(), 0x30),
        (f.is_esi(), 0x38),
    ] {
        if set {
            buf.extend_from_slice(&[key, 1]);
        }
    }
    if f.dlc != 0 {
        buf.extend_from_slice(&[0x40, f.dlc]);
    }
    let data = f.payload();
    if !data.is_empty() {
        // At most 64 bytes: the length is one varint byte.
        buf.extend_from_slice(&[0x4A, data.len() as u8]);
        buf.extend_from_slice(data);
    }
    if f.hw_time_ns != 0 {
        buf.push(0x50);
        push_varint(buf, f.hw_time_ns);
    }
}

/// Append `v` as a protobuf varint.
#[inline]
fn push_varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push(v as u8 | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Append one frame of a batch (`bellows.CanFrames`, field 1) to `buf`: the frame's
/// `bellows.CanFrame` fields, then `offset_ns` (11), its time after the batch
/// message's `log_time`, which must not be later than the frame's.
#[inline]
pub fn encode_batched_frame(f: &Frame, log_time: u64, buf: &mut Vec<u8>) {
    debug_assert!(f.time_ns >= log_time, "a batch starts at its first frame");
    buf.push(0x0A);
    let at = buf.len();
    buf.push(0);
    encode_frame(f, buf);
    let offset = f.time_ns - log_time;
    if offset != 0 {
        buf.push(0x58);
        push_varint(buf, offset);
    }
    // At most 109 bytes (an FD frame with every field at its widest), so the length
    // is one varint byte; the wider form is kept for safety.
    let len = buf.len() - at - 1;
    if len < 0x80 {
        buf[at] = len as u8;
    } else {
        buf.splice(at..at + 1, [len as u8 | 0x80, (len >> 7) as u8]);
    }
}

/// The frames of a `bellows.CanFrames` message whose `log_time` is `log_time`, in
/// order, each with its time; an error says what does not decode.
pub fn decode_batch(data: &[u8], log_time: u64, each: &mut dyn FnMut(Frame)) -> Result<(), String> {
    #[derive(Clone, PartialEq, prost::Message)]
    struct Offset {
        #[prost(uint64, tag = "11")]
        offset_ns: u64,
    }
    let mut n = 0usize;
    batch_frames(data, &mut |body| {
        let bad = |e: prost::DecodeError| format!("frame {n} of the batch does not decode: {e}");
        let msg = CanFrameMsg::decode(body).map_err(bad)?;
        let offset = Offset::decode(body).map_err(bad)?.offset_ns;
        let time = log_time.checked_add(offset).ok_or_else(|| format!("frame {n} of the batch: time overflows"))?;
        each(msg.to_frame(time).ok_or_else(|| format!("frame {n} of the batch is out of range"))?);
        n += 1;
        Ok(())
    })
}

/// Frames in a `bellows.CanFrames` message, counted without decoding them.
pub fn batch_len(data: &[u8]) -> Result<u64, String> {
    let mut n = 0;
    batch_frames(data, &mut |_| {
        n += 1;
        Ok(())
    })?;
    Ok(n)
}

/// Each frame's bytes (field 1) of a `bellows.CanFrames` message; other fields, which a
/// later version may add, are skipped as protobuf skips them.
fn batch_frames(data: &[u8], each: &mut dyn FnMut(&[u8]) -> Result<(), String>) -> Result<(), String> {
    let varint =
        |buf: &mut &[u8]| prost::encoding::decode_varint(buf).map_err(|e| format!("batch does not decode: {e}"));
    let mut buf = data;
    while !buf.is_empty() {
        let key = varint(&mut buf)?;
        let len = match key & 7 {
            0 => {
                varint(&mut buf)?;
                0
            }
            1 => 8,
            5 => 4,
            2 => usize::try_from(varint(&mut buf)?).unwrap_or(usize::MAX),
            w => return Err(format!("batch has a field of wire type {w}")),
        };
        let body = buf.get(..len).ok_or("batch ends inside a field")?;
        buf = &buf[len..];
        if key == 0x0A {
            each(body)?;
        }
    }
    Ok(())
}

/// The wire form of an event (`bellows.Event`).
#[derive(Clone, PartialEq, prost::Message)]
pub struct EventMsg {
    /// An [`EventKind`] as its string.
    #[prost(string, tag = "1")]
    pub kind: String,
    /// Bus the event concerns, empty for the whole recorder.
    #[prost(string, tag = "2")]
    pub bus: String,
    /// Human-readable text.
    #[prost(string, tag = "3")]
    pub text: String,
    /// A count when the event has one (frames dropped, for example).
    #[prost(uint64, tag = "4")]
    pub count: u64,
}

/// The wire form of `foxglove.Log` (<https://docs.foxglove.dev/docs/sdk/schemas/log>):
/// each event once more, as Foxglove's Log panel reads it.
#[derive(Clone, PartialEq, prost::Message)]
pub struct LogMsg {
    /// When.
    #[prost(message, optional, tag = "1")]
    pub timestamp: Option<prost_types::Timestamp>,
    /// 1 debug, 2 info, 3 warning, 4 error, 5 fatal ([`EventKind::log_level`]).
    #[prost(int32, tag = "2")]
    pub level: i32,
    /// `kind: text`.
    #[prost(string, tag = "3")]
    pub message: String,
    /// The bus concerned, or `bellows` for the whole recorder.
    #[prost(string, tag = "4")]
    pub name: String,
    /// Unused (the source file of a program's log line).
    #[prost(string, tag = "5")]
    pub file: String,
    /// Unused (its line).
    #[prost(fixed32, tag = "6")]
    pub line: u32,
}

impl LogMsg {
    /// The log line of an event.
    pub fn of_event(time_ns: u64, kind: EventKind, bus: &str, text: &str) -> LogMsg {
        LogMsg {
            timestamp: Some(prost_types::Timestamp {
                seconds: (time_ns / 1_000_000_000) as i64,
                nanos: (time_ns % 1_000_000_000) as i32,
            }),
            level: kind.log_level(),
            message: format!("{kind}: {text}"),
            name: if bus.is_empty() { "bellows".into() } else { bus.into() },
            file: String::new(),
            line: 0,
        }
    }
}

/// `FileDescriptorSet` bytes of `foxglove.Log` as Foxglove publishes it, with
/// `google/protobuf/timestamp.proto`, which it imports; kept in step with [`LogMsg`].
pub fn log_schema() -> Vec<u8> {
    let timestamp = FileDescriptorProto {
        name: Some("google/protobuf/timestamp.proto".into()),
        package: Some("google.protobuf".into()),
        message_type: vec![DescriptorProto {
            name: Some("Timestamp".into()),
            field: vec![field("seconds", 1, Type::Int64), field("nanos", 2, Type::Int32)],
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    let level = prost_types::EnumDescriptorProto {
        name: Some("LogLevel".into()),
        value: ["UNKNOWN", "DEBUG", "INFO", "WARNING", "ERROR", "FATAL"]
            .iter()
            .enumerate()
            .map(|(i, n)| prost_types::EnumValueDescriptorProto {
                name: Some((*n).into()),
                number: Some(i as i32),
                ..Default::default()
            })
            .collect(),
        ..Default::default()
    };
    let typed = |name: &str, number: i32, ty: Type, type_name: &str| FieldDescriptorProto {
        type_name: Some(type_name.into()),
        ..field(name, number, ty)
    };
    let log = FileDescriptorProto {
        name: Some("foxglove/Log.proto".into()),
        package: Some("foxglove".into()),
        dependency: vec!["google/protobuf/timestamp.proto".into()],
        message_type: vec![DescriptorProto {
            name: Some("Log".into()),
            field: vec![
                typed("timestamp", 1, Type::Message, ".google.protobuf.Timestamp"),
                typed("level", 2, Type::Enum, ".foxglove.Log.LogLevel"),
                field("message", 3, Type::String),
                field("name", 4, Type::String),
                field("file", 5, Type::String),
                field("line", 6, Type::Fixed32),
            ],
            enum_type: vec![level],
            ..Default::default()
        }],
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![timestamp, log] }.encode_to_vec()
}

fn field(name: &str, number: i32, ty: Type) -> FieldDescriptorProto {
    FieldDescriptorProto {
        name: Some(name.into()),
        number: Some(number),
        label: Some(Label::Optional as i32),
        r#type: Some(ty as i32),
        json_name: Some(name.into()),
        ..Default::default()
    }
}

fn descriptor_set(message: DescriptorProto) -> Vec<u8> {
    let name = message.name.clone().unwrap_or_default();
    let set = FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some(format!("bellows/{}.proto", name)),
            package: Some("bellows".into()),
            message_type: vec![message],
            syntax: Some("proto3".into()),
            ..Default::default()
        }],
    };
    set.encode_to_vec()
}

/// `FileDescriptorSet` bytes of `bellows.CanFrame`, kept in step with [`CanFrameMsg`].
pub fn frame_schema() -> Vec<u8> {
    descriptor_set(DescriptorProto { name: Some("CanFrame".into()), field: frame_fields(), ..Default::default() })
}

/// `FileDescriptorSet` bytes of `bellows.CanFrames`: `repeated Frame frames = 1`, where
/// the nested `Frame` has `bellows.CanFrame`'s fields and `offset_ns` (11).
pub fn frames_schema() -> Vec<u8> {
    let mut fields = frame_fields();
    fields.push(field("offset_ns", 11, Type::Uint64));
    let frames = FieldDescriptorProto {
        label: Some(Label::Repeated as i32),
        type_name: Some(".bellows.CanFrames.Frame".into()),
        ..field("frames", 1, Type::Message)
    };
    descriptor_set(DescriptorProto {
        name: Some("CanFrames".into()),
        field: vec![frames],
        nested_type: vec![DescriptorProto { name: Some("Frame".into()), field: fields, ..Default::default() }],
        ..Default::default()
    })
}

fn frame_fields() -> Vec<FieldDescriptorProto> {
    vec![
        field("id", 1, Type::Uint32),
        field("extended", 2, Type::Bool),
        field("rtr", 3, Type::Bool),
        field("error", 4, Type::Bool),
        field("fd", 5, Type::Bool),
        field("brs", 6, Type::Bool),
        field("esi", 7, Type::Bool),
        field("dlc", 8, Type::Uint32),
        field("data", 9, Type::Bytes),
        field("hw_time_ns", 10, Type::Uint64),
    ]
}

/// `FileDescriptorSet` bytes of `bellows.Event`, kept in step with [`EventMsg`].
pub fn event_schema() -> Vec<u8> {
    descriptor_set(DescriptorProto {
        name: Some("Event".into()),
        field: vec![
            field("kind", 1, Type::String),
            field("bus", 2, Type::String),
            field("text", 3, Type::String),
            field("count", 4, Type::Uint64),
        ],
        ..Default::default()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The descriptor we embed and the prost struct we encode with must agree field by
    /// field; a drift would make Foxglove and Python decode garbage.
    #[test]
    fn frame_descriptor_matches_encoding() {
        let set = FileDescriptorSet::decode(frame_schema().as_slice()).unwrap();
        let fields = &set.file[0].message_type[0].field;
        // Encode a message with every field set to a distinct value, decode it by the
        // descriptor's field numbers and check each lands under its own name.
        let msg = CanFrameMsg {
            id: 0x123,
            extended: true,
            rtr: true,
            error: true,
            fd: true,
            brs: true,
            esi: true,
            dlc: 13,
            data: vec![1, 2, 3],
            hw_time_ns: 77,
        };
        let bytes = msg.encode_to_vec();
        let mut seen = Vec::new();
        let mut buf = bytes.as_slice();
        while !buf.is_empty() {
            let key = prost::encoding::decode_varint(&mut buf).unwrap();
            let (num, wire) = ((key >> 3) as i32, key & 7);
            let name = fields.iter().find(|f| f.number == Some(num)).and_then(|f| f.name.clone()).unwrap();
            match wire {
                0 => {
                    prost::encoding::decode_varint(&mut buf).unwrap();
                }
                2 => {
                    let n = prost::encoding::decode_varint(&mut buf).unwrap() as usize;
                    buf = &buf[n..];
                }
                _ => panic!("unexpected wire type {wire}"),
            }
            seen.push(name);
        }
        assert_eq!(seen, ["id", "extended", "rtr", "error", "fd", "brs", "esi", "dlc", "data", "hw_time_ns"]);
    }

    /// Frames of every kind (classic, FD, extended, error, RTR-free, with and without
    /// hardware times, id 0), from a seeded xorshift; times as the xorshift gives them.
    fn random_frames(n: usize, seed: u64) -> Vec<Frame> {
        let mut rng = seed;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng
        };
        (0..n)
            .map(|i| {
                let r = next();
                let len = [0, 1, 8, 12, 64][(r % 5) as usize];
                let data: Vec<u8> = (0..len).map(|_| next() as u8).collect();
                let extended = r & 0x200 != 0;
                let id = (r >> 20) as u32 & if extended { 0x1FFF_FFFF } else { 0x7FF };
                let mut f = if len > 8 || r & 0x100 != 0 {
                    Frame::fd_frame(r, id, extended, r & 0x400 != 0, r & 0x800 != 0, &data)
                } else {
                    Frame::data_frame(r, id, extended, &data)
                }
                .unwrap();
                if i % 7 == 0 {
                    f.flags |= crate::frame::flags::ERROR;
                }
                if i % 3 == 0 {
                    f.hw_time_ns = next() >> (i % 60);
                }
                if i % 11 == 0 {
                    f.id = 0;
                }
                f
            })
            .collect()
    }

    /// The hand-written encoder makes prost's bytes for every kind of frame.
    #[test]
    fn encode_frame_matches_prost() {
        let mut m = CanFrameMsg::default();
        let (mut ours, mut theirs) = (Vec::new(), Vec::new());
        for (i, f) in random_frames(20_000, 0x9E37_79B9_7F4A_7C15).iter().enumerate() {
            m.set(f);
            m.encode_into(&mut theirs);
            ours.clear();
            encode_frame(f, &mut ours);
            assert_eq!(ours, theirs, "frame {i}: {f:?}");
        }
    }

    /// prost's form of `bellows.CanFrames`, the reference for the batch encoder.
    #[derive(Clone, PartialEq, prost::Message)]
    struct BatchRef {
        #[prost(message, repeated, tag = "1")]
        frames: Vec<BatchFrameRef>,
    }

    #[derive(Clone, PartialEq, prost::Message)]
    struct BatchFrameRef {
        #[prost(uint32, tag = "1")]
        id: u32,
        #[prost(bool, tag = "2")]
        extended: bool,
        #[prost(bool, tag = "3")]
        rtr: bool,
        #[prost(bool, tag = "4")]
        error: bool,
        #[prost(bool, tag = "5")]
        fd: bool,
        #[prost(bool, tag = "6")]
        brs: bool,
        #[prost(bool, tag = "7")]
        esi: bool,
        #[prost(uint32, tag = "8")]
        dlc: u32,
        #[prost(bytes = "vec", tag = "9")]
        data: Vec<u8>,
        #[prost(uint64, tag = "10")]
        hw_time_ns: u64,
        #[prost(uint64, tag = "11")]
        offset_ns: u64,
    }

    /// Batches of every kind of frame: our bytes are prost's for `bellows.CanFrames`
    /// (so the schema's readers decode them), they decode back to the same frames at
    /// the same times, and `batch_len` counts them.
    #[test]
    fn batches_match_prost_and_round_trip() {
        let frames = random_frames(5_000, 0x2545_F491_4F6C_DD1D);
        for (k, group) in frames.chunks(BATCH_MAX_FRAMES).enumerate() {
            // Times from the batch's start, 0 to 2^40 ns after it (one-byte and wide offsets).
            let t0 = 1_797_206_400_000_000_000 + k as u64;
            let batch: Vec<Frame> = group
                .iter()
                .enumerate()
                .map(|(i, f)| Frame { time_ns: t0 + if i == 0 { 0 } else { f.time_ns >> (24 + i % 40) }, ..*f })
                .collect();
            let mut ours = Vec::new();
            for f in &batch {
                encode_batched_frame(f, t0, &mut ours);
            }
            let reference = BatchRef {
                frames: batch
                    .iter()
                    .map(|f| BatchFrameRef {
                        id: f.id,
                        extended: f.is_extended(),
                        rtr: f.is_rtr(),
                        error: f.is_error(),
                        fd: f.is_fd(),
                        brs: f.is_brs(),
                        esi: f.is_esi(),
                        dlc: u32::from(f.dlc),
                        data: f.payload().to_vec(),
                        hw_time_ns: f.hw_time_ns,
                        offset_ns: f.time_ns - t0,
                    })
                    .collect(),
            };
            assert_eq!(ours, reference.encode_to_vec(), "batch {k}");
            let mut back = Vec::new();
            decode_batch(&ours, t0, &mut |f| back.push(f)).unwrap();
            assert_eq!(back, batch, "batch {k}");
            assert_eq!(batch_len(&ours), Ok(batch.len() as u64));
        }
    }

    /// The widest frame there is still has a one-byte length in its batch.
    #[test]
    fn the_widest_frame_fits_a_one_byte_length() {
        let mut f = Frame::fd_frame(u64::MAX, 0x1FFF_FFFF, true, true, true, &[0xFF; 64]).unwrap();
        f.flags |= crate::frame::flags::ERROR;
        f.hw_time_ns = u64::MAX;
        let mut buf = Vec::new();
        encode_batched_frame(&f, 0, &mut buf);
        assert!(buf[1] < 0x80 && buf.len() == 2 + buf[1] as usize, "{} bytes", buf.len());
        let mut back = Vec::new();
        decode_batch(&buf, 0, &mut |f| back.push(f)).unwrap();
        assert_eq!(back, [f]);
    }

    /// A damaged batch is an error or fewer frames, never a panic or a wrong frame:
    /// every prefix and every single-byte change of a real batch.
    #[test]
    fn damaged_batches_are_errors() {
        let frames = random_frames(40, 7);
        let t0 = frames.iter().map(|f| f.time_ns).min().unwrap();
        let mut buf = Vec::new();
        for f in &frames {
            encode_batched_frame(f, t0, &mut buf);
        }
        for cut in 0..buf.len() {
            let mut n = 0;
            let r = decode_batch(&buf[..cut], t0, &mut |f| {
                assert_eq!(f, frames[n], "prefix {cut}");
                n += 1;
            });
            assert!(r.is_err() || n < frames.len(), "prefix {cut}");
            assert!(batch_len(&buf[..cut]).is_err() || r.is_ok());
        }
        for at in 0..buf.len() {
            let mut bad = buf.clone();
            bad[at] ^= 0xA5;
            let _ = decode_batch(&bad, t0, &mut |_| {});
            let _ = batch_len(&bad);
        }
        let e = decode_batch(&[0x0A, 0x05, 0x08], t0, &mut |_| {}).unwrap_err();
        assert!(e.contains("batch ends inside"), "{e}");
    }

    /// The schema's nested frame has `bellows.CanFrame`'s fields and `offset_ns`, and
    /// `frames` is a repeated field of that type.
    #[test]
    fn batch_descriptor_matches_encoding() {
        let set = FileDescriptorSet::decode(frames_schema().as_slice()).unwrap();
        let single = FileDescriptorSet::decode(frame_schema().as_slice()).unwrap();
        let file = &set.file[0];
        assert_eq!(file.package.as_deref(), Some("bellows"));
        let batch = &file.message_type[0];
        assert_eq!(format!("bellows.{}", batch.name()), FRAMES_SCHEMA);
        let frames = &batch.field[0];
        assert_eq!((frames.name(), frames.number(), frames.label()), ("frames", 1, Label::Repeated));
        assert_eq!(frames.type_name(), ".bellows.CanFrames.Frame");
        let nested = &batch.nested_type[0];
        assert_eq!(nested.name(), "Frame");
        let names =
            |fs: &[FieldDescriptorProto]| fs.iter().map(|f| (f.name().to_string(), f.number())).collect::<Vec<_>>();
        let mut want = names(&single.file[0].message_type[0].field);
        want.push(("offset_ns".into(), 11));
        assert_eq!(names(&nested.field), want);
    }

    #[test]
    fn frame_round_trips_through_message() {
        let f = Frame::fd_frame(1_700_000_000_123_456_789, 0x1ABCDE, true, true, false, &[9; 12]).unwrap();
        let mut m = CanFrameMsg::default();
        m.set(&f);
        let mut buf = Vec::new();
        m.encode_into(&mut buf);
        let back = CanFrameMsg::decode(buf.as_slice()).unwrap().to_frame(f.time_ns).unwrap();
        assert_eq!(back, f);
    }
}
