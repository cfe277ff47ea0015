//! Signals as plain series, for identification and validation: the decoded channels of
//! a recording, read back as columns of `f64`.
//!
//! Times are seconds since the recording's start (the earliest `log_time` in the
//! file), with the absolute start kept beside them. A multiplexed signal a message did
//! not carry is `None` in a [`Table`] and simply absent from a [`Series`].

use std::collections::BTreeMap;
use std::path::Path;

use mcap::records::Record;
use prost::Message as _;
use prost_types::FileDescriptorSet;

use crate::counter::{CounterReport, reconstruct};
use crate::error::{DaqError, Result};
use crate::inspect::{map, scan};

/// One decoded message's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub bus: String,
    pub message: String,
    /// Signal names, in schema order.
    pub signals: Vec<String>,
    /// Unit per signal ("" when the DBC gives none).
    pub units: Vec<String>,
    pub time_ns: Vec<u64>,
    /// `columns[i][k]`: signal `i` of sample `k`.
    pub columns: Vec<Vec<Option<f64>>>,
    /// The message's sample counter: (signal index, width in bits).
    pub counter: Option<(usize, u32)>,
}

impl Table {
    /// Times in seconds since `start_ns`: the receive times, or, with a nominal rate
    /// and a sample counter, the time base rebuilt from the counter (receive times
    /// jitter, the counter does not). Also returns the counter's gaps and resets.
    pub fn times_s(
        &self,
        start_ns: u64,
        counter_rate_hz: Option<f64>,
    ) -> Result<(Vec<f64>, Option<CounterReport>), String> {
        let received: Vec<f64> = self.time_ns.iter().map(|t| t.saturating_sub(start_ns) as f64 / 1e9).collect();
        let Some(rate) = counter_rate_hz else { return Ok((received, None)) };
        if !(rate.is_finite() && rate > 0.0) {
            return Err(format!("the nominal rate must be a positive number of Hz, not {rate}"));
        }
        let Some((i, bits)) = self.counter else {
            return Err(format!("{}/{} has no sample counter to rebuild its time base from", self.bus, self.message));
        };
        let counters: Option<Vec<u64>> =
            self.columns[i].iter().map(|v| v.filter(|x| *x >= 0.0 && x.fract() == 0.0).map(|x| x as u64)).collect();
        let counters = counters.ok_or_else(|| {
            format!("{}/{}.{} is not a whole, non-negative counter", self.bus, self.message, self.signals[i])
        })?;
        let (t, report) = reconstruct(&counters, &received, bits, rate);
        Ok((t, Some(report)))
    }
}

/// One signal over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// `bus/Message.signal`
    pub name: String,
    pub unit: String,
    /// Absolute time of `time_s = 0`, ns since the epoch.
    pub start_ns: u64,
    pub time_s: Vec<f64>,
    pub values: Vec<f64>,
}

/// Every signal of `tables` as `bus/Message.signal`, the name that is never ambiguous.
pub fn qualified_names(tables: &[Table]) -> Vec<String> {
    tables.iter().flat_map(|t| t.signals.iter().map(move |s| format!("{}/{}.{s}", t.bus, t.message))).collect()
}

/// Every decoded channel of a recording, plus the recording's start (ns).
pub fn read_tables(path: &Path) -> Result<(Vec<Table>, u64)> {
    let buf = map(path)?;
    let bad = |message: String| DaqError::BadMcap { path: path.to_path_buf(), message };
    // schema id -> field number -> (index, name)
    let mut schemas: BTreeMap<u16, Vec<(u32, String)>> = BTreeMap::new();
    // channel id -> (table index, field number -> column)
    let mut channels: BTreeMap<u16, (usize, BTreeMap<u32, usize>)> = BTreeMap::new();
    let mut tables: Vec<Table> = Vec::new();
    let mut start = u64::MAX;
    let mut err: Option<DaqError> = None;
    scan(&buf, &mut |r| {
        match r {
            Record::Schema { header, data } if header.name.starts_with("bellows.signals.") => {
                let set =
                    FileDescriptorSet::decode(&data[..]).map_err(|e| bad(format!("schema {}: {e}", header.name)))?;
                let fields = set
                    .file
                    .first()
                    .and_then(|f| f.message_type.first())
                    .map(|m| m.field.iter().map(|f| (f.number() as u32, f.name().to_string())).collect())
                    .unwrap_or_default();
                schemas.insert(header.id, fields);
            }
            Record::Channel(c) if c.topic.starts_with("/signals/") => {
                let Some(fields) = schemas.get(&c.schema_id) else { return Ok(()) };
                let mut parts = c.topic.splitn(4, '/').skip(2);
                let (bus, message) = (parts.next().unwrap_or("").to_string(), parts.next().unwrap_or("").to_string());
                let idx = match tables.iter().position(|t| t.bus == bus && t.message == message) {
                    Some(i) => i,
                    None => {
                        let signals: Vec<String> = fields.iter().map(|(_, n)| n.clone()).collect();
                        let units = signals
                            .iter()
                            .map(|s| c.metadata.get(&format!("unit.{s}")).cloned().unwrap_or_default())
                            .collect();
                        let n = signals.len();
                        let counter = c.metadata.get("counter").and_then(|name| {
                            let i = signals.iter().position(|s| s == name)?;
                            Some((i, c.metadata.get("counter_bits")?.parse().ok()?))
                        });
                        tables.push(Table {
                            bus,
                            message,
                            signals,
                            units,
                            time_ns: Vec::new(),
                            columns: vec![Vec::new(); n],
                            counter,
                        });
                        tables.len() - 1
                    }
                };
                let by_number = fields.iter().enumerate().map(|(i, (num, _))| (*num, i)).collect();
                channels.insert(c.id, (idx, by_number));
            }
            Record::Message { header, data } => {
                start = start.min(header.log_time);
                let Some((idx, by_number)) = channels.get(&header.channel_id) else { return Ok(()) };
                let t = &mut tables[*idx];
                t.time_ns.push(header.log_time);
                for col in &mut t.columns {
                    col.push(None);
                }
                let mut b = &data[..];
                while !b.is_empty() {
                    let key = prost::encoding::decode_varint(&mut b)
                        .map_err(|e| bad(format!("decoded message {}: {e}", header.sequence)))?;
                    let (num, wire) = ((key >> 3) as u32, key & 7);
                    match wire {
                        1 if b.len() >= 8 => {
                            let v = f64::from_le_bytes(b[..8].try_into().expect("8 bytes"));
                            b = &b[8..];
                            if let Some(&i) = by_number.get(&num) {
                                *t.columns[i].last_mut().expect("pushed above") = Some(v);
                            }
                        }
                        _ => {
                            err.get_or_insert_with(|| {
                                bad(format!(
                                    "decoded message {} on {}/{} is not a Bellows signal message (wire type {wire})",
                                    header.sequence, t.bus, t.message
                                ))
                            });
                            break;
                        }
                    }
                }
            }
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| match e {
        crate::inspect::ScanError::NotMcap(m) => bad(m),
        crate::inspect::ScanError::Visit(e) => e,
    })?;
    if let Some(e) = err {
        return Err(e);
    }
    Ok((tables, if start == u64::MAX { 0 } else { start }))
}

/// One signal by name: `signal`, `Message.signal` or `bus/Message.signal`. Errors say
/// what the file has when the name is missing or ambiguous.
pub fn read_signal(path: &Path, name: &str) -> Result<Series> {
    let (tables, start_ns) = read_tables(path)?;
    let (bus, rest) = match name.split_once('/') {
        Some((b, r)) => (Some(b), r),
        None => (None, name),
    };
    let (message, signal) = match rest.split_once('.') {
        Some((m, s)) => (Some(m), s),
        None => (None, rest),
    };
    let hits: Vec<(&Table, usize)> = tables
        .iter()
        .filter(|t| bus.is_none_or(|b| b == t.bus) && message.is_none_or(|m| m == t.message))
        .filter_map(|t| t.signals.iter().position(|s| s == signal).map(|i| (t, i)))
        .collect();
    let bad = |message: String| DaqError::NotInFile { path: path.to_path_buf(), message };
    match hits.as_slice() {
        [(t, i)] => {
            let (mut time_s, mut values) = (Vec::new(), Vec::new());
            for (k, v) in t.columns[*i].iter().enumerate() {
                if let Some(v) = v {
                    time_s.push(t.time_ns[k].saturating_sub(start_ns) as f64 / 1e9);
                    values.push(*v);
                }
            }
            Ok(Series {
                name: format!("{}/{}.{}", t.bus, t.message, t.signals[*i]),
                unit: t.units[*i].clone(),
                start_ns,
                time_s,
                values,
            })
        }
        [] => {
            // A truncated file may have lost the very records that define its channels.
            let incomplete = crate::inspect::info(path).ok().and_then(|i| i.stopped).map_or(String::new(), |st| {
                format!(
                    " (the file is incomplete: readable up to byte {} ({}); `bellows recover {} OUT.mcap` rebuilds what is left)",
                    st.offset,
                    st.reason,
                    path.display()
                )
            });
            let all = qualified_names(&tables);
            Err(bad(if all.is_empty() {
                format!(
                    "no signal `{name}`: the file has no decoded channels (decode it with `bellows decode FILE --dbc X.dbc -o OUT.mcap`){incomplete}"
                )
            } else {
                format!("no signal `{name}`; the file has: {}{incomplete}", all.join(", "))
            }))
        }
        many => Err(bad(format!(
            "`{name}` is ambiguous: {}; give bus/Message.signal",
            many.iter()
                .map(|(t, i)| format!("{}/{}.{}", t.bus, t.message, t.signals[*i]))
                .collect::<Vec<_>>()
                .join(", ")
        ))),
    }
}
