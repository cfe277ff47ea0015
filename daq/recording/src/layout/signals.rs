//! The decoded channels `/signals/<bus>/<Message>`: schema, channel metadata and the
//! encoding of one decoded frame, written and read here.
//!
//! The schema is generated at run time from the DBC as a protobuf `FileDescriptorSet`
//! (proto2, every field `optional double`, numbered in DBC order, so a multiplexed
//! signal a frame does not carry is absent rather than 0). The unit of each signal is in
//! the channel metadata (`unit.<signal>`) and, with the DBC comment and value table, in
//! the schema as the field's comment.

use std::collections::BTreeMap;

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::source_code_info::Location;
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet, SourceCodeInfo};

use crate::dbc::{Database, MessageDef, Mux};

/// Package prefix of every decoded schema: `bellows.signals.<bus>.<Message>`.
const SCHEMA_PREFIX: &str = "bellows.signals.";

// Channel metadata keys of a decoded channel.
const DBC: &str = "dbc";
const CAN_ID: &str = "can_id";
const EXTENDED: &str = "extended";
const UNIT: &str = "unit.";
const MIN: &str = "min.";
const MAX: &str = "max.";
const COUNTER: &str = "counter";
const COUNTER_BITS: &str = "counter_bits";
const ALIAS: &str = "alias.";
const J1939_PGN: &str = "j1939_pgn";
const J1939_SOURCE_ADDRESS: &str = "j1939_source_address";

// Channel metadata keys of a raw frames channel.
const BUS: &str = "bus";
const SOURCE: &str = "source";
const CLOCK: &str = "clock";

/// The clock a bus's frame times (`log_time`, the frames' `time_ns`) are read from, in
/// its frames channel's metadata as `clock`. Where a second clock exists (an adapter's
/// hardware time, a gateway's own stamp that was not wall time) it is in the frames'
/// `hw_time_ns`, never instead of `time_ns`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Clock {
    /// The recording machine's kernel receive time (`SO_TIMESTAMPNS`, CLOCK_REALTIME);
    /// an adapter with hardware time stamps puts them in `hw_time_ns`.
    Kernel,
    /// A socketcand gateway's own receive time, taken while it agrees with ours within
    /// 5 s; otherwise frames are stamped on arrival here (a `clock` event says so).
    Gateway,
    /// The time a log file gives each frame.
    Log,
    /// The time a generator (the simulator, reference traffic) gave each frame.
    Generated,
}

impl Clock {
    /// The metadata value.
    pub fn as_str(self) -> &'static str {
        match self {
            Clock::Kernel => "kernel",
            Clock::Gateway => "gateway",
            Clock::Log => "log",
            Clock::Generated => "generated",
        }
    }

    /// The clock a metadata value names.
    pub fn parse(s: &str) -> Option<Clock> {
        [Clock::Kernel, Clock::Gateway, Clock::Log, Clock::Generated].into_iter().find(|c| c.as_str() == s)
    }
}

/// A protobuf identifier from a DBC or bus name.
fn ident(s: &str) -> String {
    let mut out: String = s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if out.is_empty() || out.as_bytes()[0].is_ascii_digit() {
        out.insert(0, '_');
    }
    out
}

/// Whether a schema name is a decoded message's.
pub fn is_signals_schema(name: &str) -> bool {
    name.starts_with(SCHEMA_PREFIX)
}

/// Whether a signal is a sample counter (`sample_counter`, `frame_counter`, ...).
pub fn is_counter(name: &str) -> bool {
    name.to_ascii_lowercase().ends_with("counter")
}

/// Schema name and `FileDescriptorSet` bytes for one message of one bus.
pub fn schema(bus: &str, m: &MessageDef) -> (String, Vec<u8>) {
    let package = format!("{SCHEMA_PREFIX}{}", ident(bus));
    let mut locations = Vec::new();
    let fields = m
        .signals
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let mut comment = if s.unit.is_empty() { String::new() } else { format!(" unit: {}", s.unit) };
            if let Some(c) = &s.comment {
                comment.push_str(&format!(" {c}"));
            }
            if !s.choices.is_empty() {
                let table: Vec<String> = s.choices.iter().map(|(v, l)| format!("{v}={l}")).collect();
                comment.push_str(&format!(" values: {}", table.join(", ")));
            }
            if !comment.is_empty() {
                // Path to message 0, field i of the file (FileDescriptorProto field 4,
                // DescriptorProto field 2).
                locations.push(Location {
                    path: vec![4, 0, 2, i as i32],
                    span: vec![0, 0, 0],
                    leading_comments: Some(comment),
                    ..Default::default()
                });
            }
            FieldDescriptorProto {
                name: Some(ident(&s.name)),
                number: Some(i as i32 + 1),
                label: Some(Label::Optional as i32),
                r#type: Some(Type::Double as i32),
                json_name: Some(ident(&s.name)),
                ..Default::default()
            }
        })
        .collect();
    let name = ident(&m.name);
    let set = FileDescriptorSet {
        file: vec![FileDescriptorProto {
            name: Some(format!("{}/{}.proto", package.replace('.', "/"), name)),
            package: Some(package.clone()),
            message_type: vec![DescriptorProto { name: Some(name.clone()), field: fields, ..Default::default() }],
            syntax: Some("proto2".into()),
            source_code_info: Some(SourceCodeInfo { location: locations }),
            ..Default::default()
        }],
    };
    (format!("{package}.{name}"), set.encode_to_vec())
}

/// The fields of a decoded schema: (field number, signal name), in schema order.
pub fn schema_fields(data: &[u8]) -> Result<Vec<(u32, String)>, String> {
    let set = FileDescriptorSet::decode(data).map_err(|e| e.to_string())?;
    let message = set.file.first().and_then(|f| f.message_type.first()).ok_or("no message in the schema")?;
    Ok(message.field.iter().map(|f| (f.number() as u32, f.name().to_string())).collect())
}

/// Channel metadata of a decoded message: the DBC file, ids and units.
pub fn channel_metadata(db: &Database, m: &MessageDef) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    meta.insert(DBC.into(), db.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
    meta.insert(CAN_ID.into(), format!("{:#X}", m.id));
    meta.insert(EXTENDED.into(), m.extended.to_string());
    for s in &m.signals {
        if !s.unit.is_empty() {
            meta.insert(format!("{UNIT}{}", s.name), s.unit.clone());
        }
        if s.min < s.max {
            meta.insert(format!("{MIN}{}", s.name), s.min.to_string());
            meta.insert(format!("{MAX}{}", s.name), s.max.to_string());
        }
        // A long name (SystemSignalLongSymbol) is the field's; the short name of the
        // SG_ line finds it too.
        if let Some(a) = &s.alias {
            meta.insert(format!("{ALIAS}{}", s.name), a.clone());
        }
    }
    // The sample counter and its width, so a reader can unwrap it and rebuild the
    // time base (daq::counter::reconstruct).
    if let Some(c) = m.signals.iter().find(|s| is_counter(&s.name) && s.mux == Mux::Plain) {
        meta.insert(COUNTER.into(), c.name.clone());
        meta.insert(COUNTER_BITS.into(), c.size.to_string());
    }
    meta
}

/// A decoded message that no DBC defines (the channels of an imported time history):
/// every signal a double, with its unit. Its schema is [`schema`]'s; its channel
/// metadata is [`values_metadata`].
pub fn values_message(name: &str, signals: &[(String, String)]) -> MessageDef {
    let signals = signals
        .iter()
        .map(|(n, unit)| crate::dbc::SignalDef {
            name: n.clone(),
            start_bit: 0,
            size: 64,
            little_endian: true,
            kind: crate::dbc::RawKind::Float64,
            factor: 1.0,
            offset: 0.0,
            min: 0.0,
            max: 0.0,
            unit: unit.clone(),
            mux: Mux::Plain,
            is_switch: false,
            alias: None,
            choices: Vec::new(),
            comment: None,
        })
        .collect();
    MessageDef {
        name: name.to_string(),
        alias: None,
        id: 0,
        extended: false,
        size: 0,
        signals,
        switches: Vec::new(),
        comment: None,
        cycle_time_ms: None,
        j1939: false,
    }
}

/// Channel metadata of a [`values_message`]: the units and where the values came from
/// (no DBC, no CAN id).
pub fn values_metadata(m: &MessageDef, source: &str) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::from([(SOURCE.to_string(), source.to_string())]);
    for s in &m.signals {
        if !s.unit.is_empty() {
            meta.insert(format!("{UNIT}{}", s.name), s.unit.clone());
        }
    }
    meta
}

/// The message part of a J1939 decoded channel's topic: the DBC message and its
/// sender, `EEC1@0x00`.
pub fn j1939_message_name(message: &str, source_address: u8) -> String {
    format!("{message}@0x{source_address:02X}")
}

/// The DBC message a topic's message part names: `EEC1` of `EEC1@0x00`.
pub fn dbc_message_name(topic_message: &str) -> &str {
    topic_message.split_once("@0x").map_or(topic_message, |(m, _)| m)
}

/// Add a J1939 channel's PGN and source address (decimal) to its metadata.
pub fn j1939_metadata(meta: &mut BTreeMap<String, String>, pgn: u32, source_address: u8) {
    meta.insert(J1939_PGN.into(), pgn.to_string());
    meta.insert(J1939_SOURCE_ADDRESS.into(), source_address.to_string());
}

/// What a reader takes from a decoded channel's metadata.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SignalsMeta {
    /// The DBC file's name.
    pub dbc: Option<String>,
    /// Unit per signal (absent when the DBC gives none).
    pub units: BTreeMap<String, String>,
    /// The message's sample counter: (signal name, width in bits).
    pub counter: Option<(String, u32)>,
    /// Short names of signals with a long name (`SystemSignalLongSymbol`): long
    /// name to short.
    pub aliases: BTreeMap<String, String>,
}

impl SignalsMeta {
    /// Read a decoded channel's metadata.
    pub fn from_map(meta: &BTreeMap<String, String>) -> SignalsMeta {
        let units = meta.iter().filter_map(|(k, v)| Some((k.strip_prefix(UNIT)?.to_string(), v.clone()))).collect();
        let counter = meta
            .get(COUNTER)
            .and_then(|name| Some((name.clone(), meta.get(COUNTER_BITS)?.parse().ok().filter(|b| *b <= 64)?)));
        let aliases = meta.iter().filter_map(|(k, v)| Some((k.strip_prefix(ALIAS)?.to_string(), v.clone()))).collect();
        SignalsMeta { dbc: meta.get(DBC).cloned(), units, counter, aliases }
    }
}

/// Channel metadata of a raw frames channel.
pub fn frames_metadata(bus: &str, source: Option<&str>, clock: Option<Clock>) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    meta.insert(BUS.to_string(), bus.to_string());
    if let Some(s) = source {
        meta.insert(SOURCE.to_string(), s.to_string());
    }
    if let Some(c) = clock {
        meta.insert(CLOCK.to_string(), c.as_str().to_string());
    }
    meta
}

/// The clock a frames channel's times come from, when the writer said.
pub fn frames_clock(meta: &BTreeMap<String, String>) -> Option<Clock> {
    meta.get(CLOCK).and_then(|c| Clock::parse(c))
}

/// The source a frames channel was recorded from (`socketcan:can0`, ...).
pub fn frames_source(meta: &BTreeMap<String, String>) -> Option<&str> {
    meta.get(SOURCE).map(String::as_str)
}

/// Encode the value of signal `i` as field `i + 1`, a double, appended to `buf`. A
/// decoded message is the values of the signals the frame carries, in DBC order.
#[inline]
pub fn encode_value(i: usize, v: f64, buf: &mut Vec<u8>) {
    prost::encoding::encode_key(i as u32 + 1, prost::encoding::WireType::SixtyFourBit, buf);
    buf.extend_from_slice(&v.to_le_bytes());
}

/// Decode one decoded message: `found(field number, value)` for each field. Fails on a
/// field that is not a double (not a Bellows signal message).
#[inline]
pub fn decode(mut b: &[u8], mut found: impl FnMut(u32, f64)) -> Result<(), String> {
    while !b.is_empty() {
        // Keys of fields 1..=15 are one byte; read longer ones as varints.
        let key = if b[0] < 0x80 {
            let k = u64::from(b[0]);
            b = &b[1..];
            k
        } else {
            prost::encoding::decode_varint(&mut b).map_err(|e| e.to_string())?
        };
        let (num, wire) = ((key >> 3) as u32, key & 7);
        if wire != 1 || b.len() < 8 {
            return Err(format!("field {num} has wire type {wire}, not a double"));
        }
        let (v, rest) = b.split_at(8);
        found(num, f64::from_le_bytes(v.try_into().expect("8 bytes")));
        b = rest;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn encode(values: &[Option<f64>], buf: &mut Vec<u8>) {
        for (i, v) in values.iter().enumerate() {
            if let Some(v) = v {
                encode_value(i, *v, buf);
            }
        }
    }

    /// The bytes are what prost writes for an `optional double` field, with one-byte
    /// keys (fields 1 to 15) and longer ones.
    #[test]
    fn a_value_is_encoded_as_prost_encodes_a_double_field() {
        for i in 0..40 {
            let v = -1.25e-3 * (i as f64 + 0.5);
            let (mut ours, mut theirs) = (Vec::new(), Vec::new());
            encode_value(i, v, &mut ours);
            prost::encoding::double::encode(i as u32 + 1, &v, &mut theirs);
            assert_eq!(ours, theirs, "signal {i}");
        }
    }

    #[test]
    fn values_round_trip_and_bad_wire_types_are_refused() {
        let values = [Some(1.5), None, Some(-2.25), Some(0.0)];
        let mut buf = Vec::new();
        encode(&values, &mut buf);
        let mut got = Vec::new();
        decode(&buf, |n, v| got.push((n, v))).unwrap();
        assert_eq!(got, [(1, 1.5), (3, -2.25), (4, 0.0)]);
        // A field number above 15 takes a two-byte key.
        let mut many = vec![None; 20];
        many[19] = Some(7.0);
        buf.clear();
        encode(&many, &mut buf);
        got.clear();
        decode(&buf, |n, v| got.push((n, v))).unwrap();
        assert_eq!(got, [(20, 7.0)]);
        // A varint field (wire type 0) is not a Bellows signal.
        assert!(decode(&[0x08, 0x01], |_, _| {}).unwrap_err().contains("wire type 0"));
        assert!(decode(&[0x09, 1, 2], |_, _| {}).is_err(), "a double cut short");
    }

    #[test]
    fn channel_metadata_reads_back() {
        let db = Database::parse(
            std::path::Path::new("t.dbc"),
            "VERSION \"\"\nBO_ 256 M: 8 X\n SG_ load_n : 0|16@1- (0.5,0) [-100|100] \"N\" X\n SG_ sample_counter : 16|8@1+ (1,0) [0|255] \"\" X\n",
        )
        .unwrap();
        let m = db.message("M").unwrap();
        let meta = SignalsMeta::from_map(&channel_metadata(&db, m));
        assert_eq!(meta.dbc.as_deref(), Some("t.dbc"));
        assert_eq!(meta.units["load_n"], "N");
        assert_eq!(meta.counter, Some(("sample_counter".into(), 8)));
        assert!(meta.aliases.is_empty());
        let long = Database::parse(
            std::path::Path::new("t.dbc"),
            "VERSION \"\"\nBO_ 256 M: 8 X\n SG_ short : 0|16@1- (0.5,0) [-100|100] \"N\" X\nBA_ \"SystemSignalLongSymbol\" SG_ 256 short \"a_longer_name\";\n",
        )
        .unwrap();
        let meta = SignalsMeta::from_map(&channel_metadata(&long, &long.messages[0]));
        assert_eq!(meta.aliases["a_longer_name"], "short");
        assert_eq!(meta.units["a_longer_name"], "N");
        let (name, data) = schema("rig", m);
        assert!(is_signals_schema(&name) && name == "bellows.signals.rig.M");
        assert_eq!(schema_fields(&data).unwrap(), [(1, "load_n".into()), (2, "sample_counter".into())]);
    }
}
