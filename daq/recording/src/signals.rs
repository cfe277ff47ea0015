//! The decoder behind the decoded channels: with a DBC, one MCAP channel per CAN
//! message, `/signals/<bus>/<Message>`, created on the message's first frame, with the
//! DBC-range and sample-counter checks. The layout of those channels (schema, metadata,
//! encoding) is `layout::signals`. The recorder's writer and `bellows decode` both
//! write through [`SignalChannels`].

use std::sync::Arc;

use crate::counter::{Anomaly, Tracker};
use std::collections::HashMap;

use crate::dbc::Database;
use crate::frame::Frame;
use crate::j1939::{self, NoticeKind, Output, Reassembler};
use crate::layout::signals::{channel_metadata, encode_value, is_counter, j1939_metadata, schema};
use crate::layout::{ENCODING, Topic};
use crate::mcap_writer::McapWriter;

/// The decoded channels of one bus in one file: created on a message's first frame.
pub struct SignalChannels {
    db: Arc<Database>,
    bus: String,
    /// Per DBC message index: its channel, once created.
    channels: Vec<Option<u16>>,
    /// Per J1939 (message index, source address): its channel, once created.
    j1939_channels: HashMap<(usize, u8), u16>,
    /// Per J1939 (message index, source address): its sample counter's tracker.
    j1939_counters: HashMap<(usize, u8), Tracker>,
    /// The transport protocol, when the DBC has J1939 messages.
    transport: Option<Reassembler>,
    transport_out: Vec<Output>,
    /// Transfers that did not complete, not yet taken by the writer (at most
    /// `anomaly_room` kept, like the counter anomalies; the totals count all).
    notices: Vec<TransportNotice>,
    /// Transport protocol totals over the file.
    pub transport_totals: TransportTotals,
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
    /// When, ns since the epoch (the frame's time).
    pub time_ns: u64,
    /// The DBC message.
    pub message: String,
    /// The counter signal.
    pub signal: String,
    /// What happened.
    pub anomaly: Anomaly,
}

/// A J1939 transfer that did not complete, for an event.
#[derive(Debug, Clone)]
pub struct TransportNotice {
    /// What the reassembler said.
    pub notice: j1939::Notice,
    /// The DBC message of its PGN, if the DBC has one.
    pub message: Option<String>,
}

impl TransportNotice {
    /// Incomplete or aborted.
    pub fn aborted(&self) -> bool {
        self.notice.kind == NoticeKind::Aborted
    }

    /// One line for the event.
    pub fn text(&self) -> String {
        self.notice.text(self.message.as_deref())
    }
}

/// J1939 transport protocol transfers over a file.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct TransportTotals {
    /// Reassembled and decoded.
    pub complete: u64,
    /// Reassembled, but of a PGN the DBC does not define.
    pub unknown_pgn: u64,
    /// Ended without their last packet.
    pub incomplete: u64,
    /// Ended by a connection abort.
    pub aborted: u64,
}

/// Sample-counter anomalies over a file.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct CounterTotals {
    /// Gaps (the counter skipped).
    pub gaps: u64,
    /// Samples missing in those gaps.
    pub missing: u64,
    /// Restarts.
    pub resets: u64,
    /// Repeated values.
    pub repeats: u64,
}

impl CounterTotals {
    /// Add another's counts.
    pub fn add(&mut self, o: &CounterTotals) {
        self.gaps += o.gaps;
        self.missing += o.missing;
        self.resets += o.resets;
        self.repeats += o.repeats;
    }
}

impl SignalChannels {
    /// Decoded channels of `bus` with `db`; none is created until its message's first frame.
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
            db: db.clone(),
            bus: bus.to_string(),
            channels: vec![None; n],
            j1939_channels: HashMap::new(),
            j1939_counters: HashMap::new(),
            transport: db.has_j1939().then(Reassembler::new),
            transport_out: Vec::new(),
            notices: Vec::new(),
            transport_totals: TransportTotals::default(),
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

    /// J1939 transfers that did not complete since the last call.
    pub fn take_transport_notices(&mut self) -> Vec<TransportNotice> {
        std::mem::take(&mut self.notices)
    }

    /// Decode a frame into its message's channel. Returns whether the DBC knew it (a
    /// J1939 transport protocol frame counts as known: its transfer is decoded).
    pub fn write<W: std::io::Write>(
        &mut self,
        mcap: &mut McapWriter<W>,
        frame: &Frame,
        sequence: u32,
    ) -> mcap::McapResult<bool> {
        let mut transport_frame = false;
        if let Some(r) = self.transport.as_mut() {
            transport_frame = r.feed(frame, &mut self.transport_out);
            if !self.transport_out.is_empty() {
                self.transport_outputs(mcap, sequence)?;
            }
        }
        let Some(idx) = self.db.message_index(frame) else {
            if !frame.is_error() && !transport_frame {
                self.unknown += 1;
            }
            return Ok(transport_frame);
        };
        let sa = self.db.messages[idx].j1939.then(|| j1939::source_address(frame.id));
        self.write_decoded(mcap, idx, sa, frame.payload(), frame.time_ns, sequence)?;
        Ok(true)
    }

    /// The end of this file's frames (at `end_ns`): transfers still open become
    /// notices (one across a file's end is not carried into the next file).
    pub fn finish_transport(&mut self, end_ns: u64) {
        if let Some(r) = self.transport.as_mut() {
            let mut out = Vec::new();
            r.finish(end_ns, "still open where this file ends", &mut out);
            for o in out {
                if let Output::Notice(n) = o {
                    self.notice(n);
                }
            }
        }
    }

    fn notice(&mut self, n: j1939::Notice) {
        match n.kind {
            NoticeKind::Aborted => self.transport_totals.aborted += 1,
            NoticeKind::Incomplete => self.transport_totals.incomplete += 1,
        }
        if self.notices.len() < self.anomaly_room {
            let message = self.db.message_of_pgn(n.pgn).map(|i| self.db.messages[i].name.clone());
            self.notices.push(TransportNotice { notice: n, message });
        }
    }

    fn transport_outputs<W: std::io::Write>(
        &mut self,
        mcap: &mut McapWriter<W>,
        sequence: u32,
    ) -> mcap::McapResult<()> {
        for o in std::mem::take(&mut self.transport_out) {
            match o {
                Output::Transfer(x) => match self.db.message_of_pgn(x.pgn) {
                    Some(idx) => {
                        self.transport_totals.complete += 1;
                        self.write_decoded(mcap, idx, Some(x.source_address), &x.data, x.time_ns, sequence)?;
                    }
                    None => self.transport_totals.unknown_pgn += 1,
                },
                Output::Notice(n) => self.notice(n),
            }
        }
        Ok(())
    }

    /// The channel of message `idx` (from source address `sa`, for J1939), created on
    /// first use.
    fn channel<W: std::io::Write>(
        &mut self,
        mcap: &mut McapWriter<W>,
        idx: usize,
        sa: Option<u8>,
    ) -> mcap::McapResult<u16> {
        let existing = match sa {
            None => self.channels[idx],
            Some(sa) => self.j1939_channels.get(&(idx, sa)).copied(),
        };
        if let Some(c) = existing {
            return Ok(c);
        }
        let m = &self.db.messages[idx];
        let (name, data) = schema(&self.bus, m);
        let schema_id = mcap.add_schema(&name, ENCODING, &data)?;
        let mut meta = channel_metadata(&self.db, m);
        let topic = match sa {
            None => Topic::signals(&self.bus, &m.name),
            Some(sa) => {
                j1939_metadata(&mut meta, j1939::pgn(m.id), sa);
                Topic::signals(&self.bus, &crate::layout::signals::j1939_message_name(&m.name, sa))
            }
        };
        let c = mcap.add_channel(schema_id, &topic.to_string(), ENCODING, &meta)?;
        match sa {
            None => self.channels[idx] = Some(c),
            Some(sa) => {
                self.j1939_channels.insert((idx, sa), c);
            }
        }
        Ok(c)
    }

    /// Decode one payload of message `idx` into its channel.
    fn write_decoded<W: std::io::Write>(
        &mut self,
        mcap: &mut McapWriter<W>,
        idx: usize,
        sa: Option<u8>,
        payload: &[u8],
        time_ns: u64,
        sequence: u32,
    ) -> mcap::McapResult<()> {
        let channel = self.channel(mcap, idx, sa)?;
        let m = &self.db.messages[idx];
        let tracker = match (sa, self.counters[idx].as_mut()) {
            (_, None) => None,
            (None, Some((i, t))) => Some((*i, t)),
            (Some(sa), Some((i, t))) => {
                let _ = t;
                let fresh = Tracker::new(m.signals[*i].size);
                Some((*i, self.j1939_counters.entry((idx, sa)).or_insert(fresh)))
            }
        };
        if let Some((i, tracker)) = tracker
            && let Some(raw) = m.signals[i].raw(payload)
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
                let signal = m.signals[i].name.clone();
                let message = match sa {
                    None => m.name.clone(),
                    Some(sa) => crate::layout::signals::j1939_message_name(&m.name, sa),
                };
                self.anomalies.push(CounterAnomaly { time_ns, message, signal, anomaly: a });
            }
        }
        // Decoded straight into the message. A DBC range with min < max is a physical
        // limit: values outside are kept but counted (a sensor fault, a wrong DBC, or
        // an overload). min = max = 0 means none.
        let out_of_range = &mut self.out_of_range;
        mcap.write_message_with(channel, sequence, time_ns, time_ns, |b| {
            m.decode_each(payload, |i, sd, v| {
                if sd.min < sd.max && !(sd.min..=sd.max).contains(&v) {
                    *out_of_range.entry((idx, i)).or_default() += 1;
                }
                encode_value(i, v, b);
            })
        })?;
        Ok(())
    }
}
