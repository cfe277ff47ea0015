//! Decoded channels: with a DBC, one MCAP channel per CAN message,
//! `/signals/<bus>/<Message>`, one field per signal.
//!
//! The schema is generated at run time from the DBC as a protobuf `FileDescriptorSet`
//! (proto2, every field `optional double`, so a multiplexed signal that a frame does not
//! carry is absent rather than 0). The unit of each signal is in the channel metadata
//! (`unit.<signal>`) and, with the DBC comment, in the schema as the field's comment.
//! Both the recorder's writer and `bellows decode` use [`SignalChannels`].

use std::collections::BTreeMap;
use std::sync::Arc;

use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::source_code_info::Location;
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet, SourceCodeInfo};

use crate::counter::{Anomaly, Tracker};
use crate::dbc::{Database, MessageDef};
use crate::frame::Frame;
use crate::layout::ENCODING;
use crate::mcap_writer::McapWriter;

/// Topic of a decoded message.
pub fn topic(bus: &str, message: &str) -> String {
    format!("/signals/{bus}/{message}")
}

/// A protobuf identifier from a DBC or bus name.
fn ident(s: &str) -> String {
    let mut out: String = s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if out.is_empty() || out.as_bytes()[0].is_ascii_digit() {
        out.insert(0, '_');
    }
    out
}

/// Schema name and `FileDescriptorSet` bytes for one message of one bus.
pub fn schema(bus: &str, m: &MessageDef) -> (String, Vec<u8>) {
    let package = format!("bellows.signals.{}", ident(bus));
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

/// Channel metadata of a decoded message: the DBC file, ids and units.
pub fn channel_metadata(db: &Database, m: &MessageDef) -> BTreeMap<String, String> {
    let mut meta = BTreeMap::new();
    meta.insert("dbc".into(), db.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
    meta.insert("can_id".into(), format!("{:#X}", m.id));
    meta.insert("extended".into(), m.extended.to_string());
    for s in &m.signals {
        if !s.unit.is_empty() {
            meta.insert(format!("unit.{}", s.name), s.unit.clone());
        }
        if s.min < s.max {
            meta.insert(format!("min.{}", s.name), s.min.to_string());
            meta.insert(format!("max.{}", s.name), s.max.to_string());
        }
    }
    // The sample counter and its width, so a reader can unwrap it and rebuild the
    // time base (daq::counter::reconstruct).
    if let Some(c) = m.signals.iter().find(|s| is_counter(&s.name) && s.mux == crate::dbc::Mux::Plain) {
        meta.insert("counter".into(), c.name.clone());
        meta.insert("counter_bits".into(), c.size.to_string());
    }
    meta
}

/// Encode decoded values: field `i + 1` is a double for every `Some`, appended to `buf`.
pub fn encode(values: &[Option<f64>], buf: &mut Vec<u8>) {
    for (i, v) in values.iter().enumerate() {
        if let Some(v) = v {
            prost::encoding::encode_key(i as u32 + 1, prost::encoding::WireType::SixtyFourBit, buf);
            buf.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// The decoded channels of one bus in one file: created on a message's first frame.
pub struct SignalChannels {
    db: Arc<Database>,
    bus: String,
    /// Per DBC message index: its channel, once created.
    channels: Vec<Option<u16>>,
    values: Vec<Option<f64>>,
    /// Frames whose id the DBC does not define.
    pub unknown: u64,
    /// Per DBC message: its sample counter (signal index and tracker), if it has one.
    counters: Vec<Option<(usize, Tracker)>>,
    /// Counter gaps and resets not yet taken by the writer.
    anomalies: Vec<CounterAnomaly>,
    /// How many more anomalies to keep the details of (the writer caps its counter
    /// events per file; the totals count every one regardless).
    pub anomaly_room: usize,
    /// Totals over the file.
    pub counter_totals: CounterTotals,
    /// Per (message, signal) index: decoded values outside the DBC's [min, max].
    pub out_of_range: std::collections::BTreeMap<(usize, usize), u64>,
}

/// One counter gap or reset, for an event.
#[derive(Debug, Clone)]
pub struct CounterAnomaly {
    pub time_ns: u64,
    pub message: String,
    pub signal: String,
    pub anomaly: Anomaly,
}

#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CounterTotals {
    pub gaps: u64,
    pub missing: u64,
    pub resets: u64,
    pub repeats: u64,
}

/// Whether a signal is a sample counter (`sample_counter`, `frame_counter`, ...).
pub fn is_counter(name: &str) -> bool {
    name.to_ascii_lowercase().ends_with("counter")
}

impl SignalChannels {
    pub fn new(db: Arc<Database>, bus: &str) -> Self {
        let n = db.messages.len();
        let counters = db
            .messages
            .iter()
            .map(|m| {
                let i = m.signals.iter().position(|s| is_counter(&s.name) && s.mux == crate::dbc::Mux::Plain)?;
                Some((i, Tracker::new(m.signals[i].size)))
            })
            .collect();
        SignalChannels {
            db,
            bus: bus.to_string(),
            channels: vec![None; n],
            values: Vec::new(),
            unknown: 0,
            counters,
            anomalies: Vec::new(),
            anomaly_room: 10_000,
            counter_totals: CounterTotals::default(),
            out_of_range: Default::default(),
        }
    }

    /// `Message.signal: count` for every signal that left its DBC range, and the total.
    pub fn out_of_range_summary(&self) -> Option<(String, u64)> {
        if self.out_of_range.is_empty() {
            return None;
        }
        let parts: Vec<String> = self
            .out_of_range
            .iter()
            .map(|(&(m, i), n)| {
                let (m, sd) = (&self.db.messages[m], &self.db.messages[m].signals[i]);
                format!("{}.{} {n} (range {} to {} {})", m.name, sd.name, sd.min, sd.max, sd.unit)
            })
            .collect();
        Some((parts.join("; "), self.out_of_range.values().sum()))
    }

    /// Counter gaps and resets since the last call.
    pub fn take_anomalies(&mut self) -> Vec<CounterAnomaly> {
        std::mem::take(&mut self.anomalies)
    }

    /// File name of the DBC, for messages.
    pub fn dbc_name(&self) -> String {
        self.db.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default()
    }

    /// Decode a frame into its message's channel. Returns whether the DBC knew it.
    pub fn write<W: std::io::Write>(
        &mut self,
        mcap: &mut McapWriter<W>,
        frame: &Frame,
        sequence: u32,
    ) -> mcap::McapResult<bool> {
        let Some(idx) = self.db.message_index(frame) else {
            if !frame.is_error() {
                self.unknown += 1;
            }
            return Ok(false);
        };
        let m = &self.db.messages[idx];
        let channel = match self.channels[idx] {
            Some(c) => c,
            None => {
                let (name, data) = schema(&self.bus, m);
                let schema_id = mcap.add_schema(&name, ENCODING, &data)?;
                let c =
                    mcap.add_channel(schema_id, &topic(&self.bus, &m.name), ENCODING, &channel_metadata(&self.db, m))?;
                self.channels[idx] = Some(c);
                c
            }
        };
        m.decode(frame.payload(), &mut self.values);
        // A DBC range with min < max is a physical limit: values outside are kept but
        // counted (a sensor fault, a wrong DBC, or an overload). min = max = 0 means none.
        for (i, (sd, v)) in m.signals.iter().zip(&self.values).enumerate() {
            if let Some(v) = v
                && sd.min < sd.max
                && !(sd.min..=sd.max).contains(v)
            {
                *self.out_of_range.entry((idx, i)).or_default() += 1;
            }
        }
        if let Some((i, tracker)) = self.counters[idx].as_mut()
            && let Some(raw) = m.signals[*i].raw(frame.payload())
            && let Some(a) = tracker.feed(raw)
        {
            let t = &mut self.counter_totals;
            match a {
                Anomaly::Gap { missing } => {
                    t.gaps += 1;
                    t.missing += missing;
                }
                Anomaly::Reset { .. } => t.resets += 1,
                Anomaly::Repeat => t.repeats += 1,
            }
            if self.anomalies.len() < self.anomaly_room {
                let signal = m.signals[*i].name.clone();
                self.anomalies.push(CounterAnomaly {
                    time_ns: frame.time_ns,
                    message: m.name.clone(),
                    signal,
                    anomaly: a,
                });
            }
        }
        let values = &self.values;
        mcap.write_message_with(channel, sequence, frame.time_ns, frame.time_ns, |b| encode(values, b))?;
        Ok(true)
    }
}
