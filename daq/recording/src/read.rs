//! Selective, parallel reading. A read names the channels it needs; only the chunks
//! whose index lists one of them (and whose time range meets the window) are fetched.
//! Worker threads fetch (`pread`), decompress and decode chunks; the caller's sink gets
//! their results in file order, so a channel's samples arrive in the order written.
//! At most two chunks per worker are in flight, so memory is bounded by the chunk
//! size, never by the file's length.
//!
//! A chunk that cannot be read (damage, a CRC mismatch) ends the read there: what came
//! before is delivered, and the end says where and why, as the end of an incomplete
//! file does.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

use mcap::records::{Record, op};
use prost::Message as _;
use serde::Serialize;

use crate::Recording;
use crate::error::{RecordingError, Result};
use crate::frame::Frame;
use crate::layout::{self, Topic};
use crate::scan::{self, Stop};
use crate::series::{Series, Table};

/// Which part of a recording to read, in seconds since its start (both ends included).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Window {
    /// From this time, s.
    pub start_s: Option<f64>,
    /// Up to this time, s.
    pub end_s: Option<f64>,
}

impl Window {
    fn contains(&self, t_s: f64) -> bool {
        self.start_s.is_none_or(|a| t_s >= a) && self.end_s.is_none_or(|b| t_s <= b)
    }
}

pub use crate::records::Msg;

thread_local! {
    static THREADS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

/// Worker threads for the reads this thread makes from now on (0: the default). A
/// caller that runs several reads at once, each on its own thread (a campaign), gives
/// each its share of the cores instead of one worker per core each.
pub fn set_threads_for_this_thread(n: usize) {
    THREADS.with(|t| t.set(n));
}

/// Worker threads for reading: what [`set_threads_for_this_thread`] set, else
/// `BELLOWS_READ_THREADS`, else one per core (as the process's CPU affinity allows, so
/// `taskset -c 0` reads on one).
pub fn threads() -> usize {
    let own = THREADS.with(|t| t.get());
    if own > 0 {
        return own;
    }
    if let Some(n) = std::env::var("BELLOWS_READ_THREADS").ok().and_then(|v| v.parse::<usize>().ok()) {
        return n.max(1);
    }
    std::thread::available_parallelism().map_or(1, |n| n.get()).min(8)
}

/// `work(k)` for `k` in `0..n` on `threads` workers, handed to `sink` in order of `k`.
/// `sink` returns `false` to stop early. At most two items per worker are in flight.
fn ordered<T: Send>(
    n: usize,
    threads: usize,
    work: &(dyn Fn(usize) -> T + Sync),
    sink: &mut dyn FnMut(T) -> Result<bool>,
) -> Result<()> {
    if threads <= 1 || n <= 1 {
        for k in 0..n {
            if !sink(work(k))? {
                break;
            }
        }
        return Ok(());
    }
    let workers = threads.min(n);
    let window = 2 * workers;
    let next = AtomicUsize::new(0);
    let cancel = AtomicBool::new(false);
    std::thread::scope(|s| {
        let (tokens_tx, tokens_rx) = crossbeam_channel::bounded::<()>(window);
        for _ in 0..window {
            let _ = tokens_tx.send(());
        }
        let (done_tx, done_rx) = crossbeam_channel::bounded::<(usize, T)>(window);
        for _ in 0..workers {
            let (tokens_rx, done_tx, next, cancel) = (tokens_rx.clone(), done_tx.clone(), &next, &cancel);
            s.spawn(move || {
                while tokens_rx.recv().is_ok() && !cancel.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    if k >= n || done_tx.send((k, work(k))).is_err() {
                        break;
                    }
                }
            });
        }
        drop(done_tx);
        let mut pending: BTreeMap<usize, T> = BTreeMap::new();
        let mut want = 0;
        let result = 'feed: loop {
            while let Some(item) = pending.remove(&want) {
                let _ = tokens_tx.send(());
                match sink(item) {
                    Ok(true) => want += 1,
                    Ok(false) => break 'feed Ok(()),
                    Err(e) => break 'feed Err(e),
                }
            }
            if want >= n {
                break Ok(());
            }
            match done_rx.recv() {
                Ok((k, item)) => {
                    pending.insert(k, item);
                }
                Err(_) => break Ok(()),
            }
        };
        cancel.store(true, Ordering::Relaxed);
        drop(tokens_tx);
        drop(done_rx);
        result
    })
}

/// One decoded signal of a recording, resolved to where it is stored.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct SignalRef {
    /// Its channel.
    #[serde(skip)]
    pub channel: u16,
    /// Its field number in the message.
    #[serde(skip)]
    pub field: u32,
    /// The bus.
    pub bus: String,
    /// The DBC message.
    pub message: String,
    /// The signal.
    pub signal: String,
    /// Its unit ("" when the DBC gives none).
    pub unit: String,
    /// The short name of a signal whose DBC gives a long one (`SystemSignalLongSymbol`):
    /// it names the signal too.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub alias: Option<String>,
}

impl SignalRef {
    /// `bus/Message.signal`, the name that is never ambiguous.
    pub fn qualified(&self) -> String {
        format!("{}/{}.{}", self.bus, self.message, self.signal)
    }

    /// Whether `name` (`signal`, `Message.signal`, `bus/Message.signal` or
    /// `bus/signal`) names it. A J1939 channel's message, `EEC1@0x00`, is also named
    /// by `EEC1`: one sender's is found by it, several senders' are an ambiguity.
    pub fn is_named(&self, name: &str) -> bool {
        let (bus, rest) = match name.split_once('/') {
            Some((b, r)) => (Some(b), r),
            None => (None, name),
        };
        let (message, signal) = match rest.split_once('.') {
            Some((m, s)) => (Some(m), s),
            None => (None, rest),
        };
        (signal == self.signal || self.alias.as_deref() == Some(signal))
            && bus.is_none_or(|b| b == self.bus)
            && message.is_none_or(|m| m == self.message || m == layout::signals::dbc_message_name(&self.message))
    }
}

/// What [`Recording::stream_signals`] hands samples to: `(signal, time_s, values)`.
pub type SampleSink<'a> = dyn FnMut(usize, &[f64], &[f64]) -> Result<()> + 'a;

/// What [`Recording::stream_tables`] hands rows to: `(table, time_ns, columns)`.
pub type TableSink<'a> = dyn FnMut(usize, &[u64], &[Vec<Option<f64>>]) -> Result<()> + 'a;

/// Channel -> (table, field number -> column).
type TablePlan = BTreeMap<u16, (usize, BTreeMap<u32, usize>)>;

/// Signals read into memory.
#[derive(Debug, Clone)]
pub struct Signals {
    /// One per name asked for, in that order.
    pub series: Vec<Series>,
    /// Where the readable part ended early, if it did.
    pub stopped: Option<Stop>,
}

impl Recording {
    /// Run `decode` on every message of the channels `wanted` says yes to, chunk by chunk
    /// on worker threads, each chunk into a fresh `T`; `sink` gets the `T`s in file
    /// order. Returns where the readable part ended early, if it did.
    pub fn read_messages<T: Send>(
        &self,
        wanted: &(dyn Fn(u16) -> bool + Sync),
        span_ns: (u64, u64),
        make: &(dyn Fn() -> T + Sync),
        decode: &(dyn Fn(&mut T, &Msg<'_>) -> std::result::Result<(), String> + Sync),
        sink: &mut dyn FnMut(T) -> Result<()>,
    ) -> Result<Option<Stop>> {
        if self.loose_messages {
            return self.read_linear(wanted, make, decode, sink);
        }
        let chunks: Vec<_> = self
            .chunks
            .iter()
            // A chunk index without message indexes does not say which channels the
            // chunk holds: such a chunk is read for every read.
            .filter(|c| c.channels.is_empty() || c.channels.iter().any(|id| wanted(*id)))
            .filter(|c| c.end_ns >= span_ns.0 && c.start_ns <= span_ns.1)
            .collect();
        let work = |k: usize| -> std::result::Result<T, String> {
            let c = chunks[k];
            let raw = self.read_at(c.offset, c.length)?;
            let chunk = crate::records::Records::new(&raw, c.offset).next().and_then(Result::ok);
            let Some(Ok(Record::Chunk { header, data })) =
                chunk.filter(|r| r.op == op::CHUNK).map(|r| crate::records::parse(r.op, r.body))
            else {
                return Err("the index points at something that is not a chunk".into());
            };
            let content = crate::records::chunk_content(&header, &data)?;
            let mut t = make();
            crate::records::for_each(&content, |opcode, body| {
                if opcode == op::MESSAGE {
                    let m = crate::records::message(body)?;
                    if wanted(m.channel) {
                        decode(&mut t, &m)
                            .map_err(|e| format!("message {} on channel {}: {e}", m.sequence, m.channel))?;
                    }
                }
                Ok(())
            })?;
            Ok(t)
        };
        let mut stopped = None;
        let mut k = 0;
        ordered(chunks.len(), threads(), &work, &mut |r| match r {
            Ok(t) => {
                k += 1;
                sink(t).map(|_| true)
            }
            Err(why) => {
                stopped = Some(Stop { offset: chunks[k].offset, reason: format!("chunk cannot be read: {why}") });
                Ok(false)
            }
        })?;
        Ok(stopped.or_else(|| self.stopped().cloned()))
    }

    /// The same, for a file with messages outside chunks: one walk, in file order.
    fn read_linear<T: Send>(
        &self,
        wanted: &(dyn Fn(u16) -> bool + Sync),
        make: &(dyn Fn() -> T + Sync),
        decode: &(dyn Fn(&mut T, &Msg<'_>) -> std::result::Result<(), String> + Sync),
        sink: &mut dyn FnMut(T) -> Result<()>,
    ) -> Result<Option<Stop>> {
        let mut map = scan::Map::open(self.path())?;
        let mut t = make();
        let mut held = 0usize;
        let path = self.path().to_path_buf();
        let s = map
            .scan(&mut |r| {
                if let Record::Message { header, data } = r
                    && wanted(header.channel_id)
                {
                    let m = Msg {
                        channel: header.channel_id,
                        sequence: header.sequence,
                        log_time: header.log_time,
                        data: &data,
                    };
                    decode(&mut t, &m).map_err(|message| RecordingError::BadMcap { path: path.clone(), message })?;
                    held += 1;
                    if held == 65_536 {
                        sink(std::mem::replace(&mut t, make()))?;
                        held = 0;
                    }
                }
                Ok(())
            })
            .map_err(|e| e.into_daq(self.path()))?;
        sink(t)?;
        Ok(s.stopped)
    }

    /// Every decoded signal in the file, by channel then schema order.
    pub fn signal_refs(&self) -> Vec<SignalRef> {
        let mut out = Vec::new();
        for c in self.channels() {
            let Some(Topic::Signals { bus, message }) = &c.layout else { continue };
            let meta = layout::signals::SignalsMeta::from_map(&c.metadata);
            for (field, signal) in &c.fields {
                out.push(SignalRef {
                    channel: c.id,
                    field: *field,
                    bus: bus.clone(),
                    message: message.clone(),
                    signal: signal.clone(),
                    unit: meta.units.get(signal).cloned().unwrap_or_default(),
                    alias: meta.aliases.get(signal).cloned(),
                });
            }
        }
        out
    }

    /// Every decoded signal as `bus/Message.signal`, sorted, for messages.
    pub fn signal_names(&self) -> Vec<String> {
        let mut names: Vec<String> = self.signal_refs().iter().map(SignalRef::qualified).collect();
        names.sort();
        names
    }

    /// The signal `name` names: `signal`, `Message.signal` or `bus/Message.signal`.
    /// A missing or ambiguous name is an error that lists what the file has.
    pub fn resolve(&self, name: &str) -> Result<SignalRef> {
        let refs = self.signal_refs();
        let hits: Vec<&SignalRef> = refs.iter().filter(|r| r.is_named(name)).collect();
        let bad = |message: String| RecordingError::NotInFile { path: self.path().to_path_buf(), message };
        match hits.as_slice() {
            [one] => Ok((*one).clone()),
            [] => {
                // A truncated file may have lost the very records that define its channels.
                let incomplete = self.stopped().map_or(String::new(), |st| {
                    format!(
                        " (the file is incomplete: readable up to byte {} ({}); `bellows recover {} OUT.mcap` rebuilds what is left)",
                        st.offset,
                        st.reason,
                        self.path().display()
                    )
                });
                let all = self.signal_names();
                Err(bad(if all.is_empty() {
                    format!(
                        "no signal `{name}`: the file has no decoded channels (decode it with `bellows decode FILE --dbc X.dbc -o OUT.mcap`){incomplete}"
                    )
                } else {
                    format!("no signal `{name}`; the file has: {}{incomplete}", all.join(", "))
                }))
            }
            many => {
                let mut names: Vec<String> = many.iter().map(|r| r.qualified()).collect();
                names.sort();
                Err(bad(format!("`{name}` is ambiguous: {}; give bus/Message.signal", names.join(", "))))
            }
        }
    }

    /// The time span of a window, ns since the epoch as stored, for skipping chunks (a
    /// little wider than the window: the exact test is on seconds, as the samples get
    /// them).
    fn span_ns(&self, w: &Window) -> (u64, u64) {
        let start = self.origin_ns() as f64;
        let lo = w.start_s.map_or(0, |s| self.stored((start + s * 1e9 - 1e3).max(0.0) as u64).saturating_sub(1_000));
        let hi = w.end_s.map_or(u64::MAX, |e| {
            let v = start + e * 1e9 + 1e3;
            let v = if v < 0.0 { 0 } else { v.min(u64::MAX as f64) as u64 };
            if v == u64::MAX { v } else { self.stored(v).saturating_add(1_000) }
        });
        (lo, hi)
    }

    /// Stream the samples of `signals` in `window`: `sink(i, time_s, values)` gets
    /// signal `i`'s samples chunk by chunk, in file order. Times are seconds since
    /// [`Recording::origin_ns`]; a multiplexed signal a frame did not carry has no sample.
    pub fn stream_signals(
        &self,
        signals: &[SignalRef],
        window: &Window,
        sink: &mut SampleSink<'_>,
    ) -> Result<Option<Stop>> {
        // channel -> field number -> output slots.
        let mut plan: BTreeMap<u16, Vec<(u32, usize)>> = BTreeMap::new();
        for (i, s) in signals.iter().enumerate() {
            plan.entry(s.channel).or_default().push((s.field, i));
        }
        let by_channel: Vec<Option<Vec<(u32, usize)>>> = {
            let max = plan.keys().max().copied().map_or(0, |m| m as usize + 1);
            let mut v = vec![None; max];
            for (c, p) in &plan {
                v[*c as usize] = Some(p.clone());
            }
            v
        };
        let wanted = |c: u16| by_channel.get(c as usize).is_some_and(Option::is_some);
        let n = signals.len();
        let make = || vec![(Vec::<f64>::new(), Vec::<f64>::new()); n];
        let decode = |out: &mut Vec<(Vec<f64>, Vec<f64>)>, m: &Msg<'_>| {
            let t = self.time_s(self.stamp(m.log_time));
            if !window.contains(t) {
                return Ok(());
            }
            let slots = by_channel[m.channel as usize].as_ref().expect("a wanted channel");
            layout::signals::decode(m.data, |field, v| {
                for (f, i) in slots {
                    if *f == field {
                        out[*i].0.push(t);
                        out[*i].1.push(v);
                    }
                }
            })
        };
        self.read_messages(&wanted, self.span_ns(window), &make, &decode, &mut |chunk| {
            for (i, (t, v)) in chunk.iter().enumerate() {
                if !t.is_empty() {
                    sink(i, t, v)?;
                }
            }
            Ok(())
        })
    }

    /// Read the signals `names` into memory, in one pass over the chunks that hold
    /// them.
    pub fn read_signals(&self, names: &[&str], window: &Window) -> Result<Signals> {
        let refs: Vec<SignalRef> = names.iter().map(|n| self.resolve(n)).collect::<Result<_>>()?;
        let mut series: Vec<Series> = refs
            .iter()
            .map(|r| Series {
                name: r.qualified(),
                unit: r.unit.clone(),
                start_ns: self.origin_ns(),
                time_s: Vec::new(),
                values: Vec::new(),
            })
            .collect();
        let stopped = self.stream_signals(&refs, window, &mut |i, t, v| {
            series[i].time_s.extend_from_slice(t);
            series[i].values.extend_from_slice(v);
            Ok(())
        })?;
        Ok(Signals { series, stopped })
    }

    /// One signal, whole (see [`Recording::read_signals`]).
    pub fn read_signal(&self, name: &str) -> Result<Series> {
        let mut s = self.read_signals(&[name], &Window::default())?;
        Ok(s.series.remove(0))
    }

    /// The decoded messages `include` says yes to (by bus and message), as tables with
    /// every signal, in one pass.
    pub fn read_tables(&self, include: &dyn Fn(&str, &str) -> bool) -> Result<(Vec<Table>, Option<Stop>)> {
        self.read_tables_and_frames(include, None)
    }

    /// [`Self::read_tables`], and in the same pass every raw frame of every bus handed to
    /// `frames` in file order (`frames(bus, frame)`), so the chunks are read and
    /// decompressed once for both.
    pub fn read_tables_and_frames(
        &self,
        include: &dyn Fn(&str, &str) -> bool,
        frames: Option<&mut FrameSink<'_>>,
    ) -> Result<(Vec<Table>, Option<Stop>)> {
        let mut tables = self.table_schemas(include);
        let stopped = self.stream_tables(include, frames, &mut |i, times, cols| {
            let t = &mut tables[i];
            t.time_ns.extend_from_slice(times);
            for (dst, src) in t.columns.iter_mut().zip(cols) {
                dst.extend_from_slice(src);
            }
            Ok(())
        })?;
        Ok((tables, stopped))
    }

    /// The tables [`Self::stream_tables`] fills, without rows: bus, message, signals,
    /// units and counter of each decoded message `include` says yes to, in the order
    /// whose index `stream_tables` hands its rows with.
    pub fn table_schemas(&self, include: &dyn Fn(&str, &str) -> bool) -> Vec<Table> {
        self.table_plan(include).0
    }

    fn table_plan(&self, include: &dyn Fn(&str, &str) -> bool) -> (Vec<Table>, TablePlan) {
        let mut tables: Vec<Table> = Vec::new();
        let mut plan = TablePlan::new();
        for c in self.channels() {
            let Some(Topic::Signals { bus, message }) = &c.layout else { continue };
            if c.fields.is_empty() || !include(bus, message) {
                continue;
            }
            let meta = layout::signals::SignalsMeta::from_map(&c.metadata);
            let idx = match tables.iter().position(|t| t.bus == *bus && t.message == *message) {
                Some(i) => i,
                None => {
                    let signals: Vec<String> = c.fields.iter().map(|(_, n)| n.clone()).collect();
                    let units = signals.iter().map(|s| meta.units.get(s).cloned().unwrap_or_default()).collect();
                    let counter = meta
                        .counter
                        .as_ref()
                        .and_then(|(name, bits)| Some((signals.iter().position(|s| s == name)?, *bits)));
                    tables.push(Table {
                        bus: bus.clone(),
                        message: message.clone(),
                        columns: vec![Vec::new(); signals.len()],
                        signals,
                        units,
                        time_ns: Vec::new(),
                        counter,
                    });
                    tables.len() - 1
                }
            };
            let by_number = c.fields.iter().enumerate().map(|(i, (num, _))| (*num, i)).collect();
            plan.insert(c.id, (idx, by_number));
        }
        (tables, plan)
    }

    /// Stream the decoded messages `include` says yes to: `rows(table, time_ns,
    /// columns)` gets each table's rows chunk by chunk, in file order (the table is the
    /// index into [`Self::table_schemas`], a column `None` where a frame did not carry
    /// the signal), and every raw frame goes to `frames` in the same pass. Memory is a
    /// few chunks' rows, however long the recording.
    pub fn stream_tables(
        &self,
        include: &dyn Fn(&str, &str) -> bool,
        mut frames: Option<&mut FrameSink<'_>>,
        rows: &mut TableSink<'_>,
    ) -> Result<Option<Stop>> {
        let mut frame_bus: BTreeMap<u16, (String, bool)> = BTreeMap::new();
        if frames.is_some() {
            frame_bus = self.frame_channels(None);
        }
        let (tables, plan) = self.table_plan(include);
        let wanted = |c: u16| plan.contains_key(&c) || frame_bus.contains_key(&c);
        type Part = (Vec<(usize, Vec<u64>, Vec<Vec<Option<f64>>>)>, Vec<(u16, Frame)>);
        let widths: Vec<usize> = tables.iter().map(|t| t.signals.len()).collect();
        let make = || -> Part {
            (widths.iter().enumerate().map(|(i, w)| (i, Vec::new(), vec![Vec::new(); *w])).collect(), Vec::new())
        };
        let decode = |part: &mut Part, m: &Msg<'_>| {
            let Some((idx, by_number)) = plan.get(&m.channel) else {
                let batched = frame_bus.get(&m.channel).is_some_and(|b| b.1);
                frames_of(self, m, batched, &mut |f| part.1.push((m.channel, f)))?;
                return Ok(());
            };
            let (_, times, cols) = &mut part.0[*idx];
            times.push(self.stamp(m.log_time));
            for col in cols.iter_mut() {
                col.push(None);
            }
            layout::signals::decode(m.data, |num, v| {
                if let Some(&i) = by_number.get(&num) {
                    *cols[i].last_mut().expect("pushed above") = Some(v);
                }
            })
        };
        self.read_messages(&wanted, (0, u64::MAX), &make, &decode, &mut |(part, raw)| {
            for (i, times, cols) in &part {
                if !times.is_empty() {
                    rows(*i, times, cols)?;
                }
            }
            if let Some(sink) = frames.as_mut() {
                for (c, f) in &raw {
                    sink(&frame_bus[c].0, f)?;
                }
            }
            Ok(())
        })
    }

    /// The raw-frame channels (of `bus`, or of every bus), their buses and whether
    /// they hold batches.
    fn frame_channels(&self, bus: Option<&str>) -> BTreeMap<u16, (String, bool)> {
        let mut names = BTreeMap::new();
        for c in self.channels() {
            if let Some(Topic::Frames { bus: b }) = &c.layout
                && c.message_encoding == layout::ENCODING
                && bus.is_none_or(|want| want == b)
            {
                names.insert(c.id, (b.clone(), c.is_batched()));
            }
        }
        names
    }

    /// Every raw frame of `bus` (or of every bus), in file order: `sink(bus, frame)`.
    pub fn for_each_frame(
        &self,
        bus: Option<&str>,
        sink: &mut dyn FnMut(&str, &Frame) -> Result<()>,
    ) -> Result<Option<Stop>> {
        let names = self.frame_channels(bus);
        let wanted = |c: u16| names.contains_key(&c);
        let make = Vec::<(u16, Frame)>::new;
        let decode = |out: &mut Vec<(u16, Frame)>, m: &Msg<'_>| {
            let batched = names.get(&m.channel).is_some_and(|b| b.1);
            frames_of(self, m, batched, &mut |f| out.push((m.channel, f)))?;
            Ok(())
        };
        self.read_messages(&wanted, (0, u64::MAX), &make, &decode, &mut |frames| {
            for (c, f) in &frames {
                sink(&names[c].0, f)?;
            }
            Ok(())
        })
    }
}

/// What takes raw frames as they are read: `sink(bus, frame)`.
pub type FrameSink<'a> = dyn FnMut(&str, &Frame) -> Result<()> + 'a;

/// The frames of a raw-frame message: the one it holds, or a batch's, each at its
/// time as reads give it ([`Recording::stamp`]).
fn frames_of(
    rec: &Recording,
    m: &Msg<'_>,
    batched: bool,
    each: &mut dyn FnMut(Frame),
) -> std::result::Result<(), String> {
    let mut each = |mut f: Frame| {
        f.time_ns = rec.stamp(f.time_ns);
        each(f)
    };
    if batched {
        return layout::decode_batch(m.data, m.log_time, &mut each);
    }
    let msg = layout::CanFrameMsg::decode(m.data).map_err(|e| format!("frame does not decode: {e}"))?;
    each(msg.to_frame(m.log_time).ok_or("frame is out of range")?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// In order, whatever the number of workers and however the work is spread.
    #[test]
    fn ordered_hands_items_on_in_order_and_stops_early() {
        for threads in [1, 2, 5] {
            let mut got = Vec::new();
            ordered(
                200,
                threads,
                &|k| {
                    // Uneven work, so later items often finish first.
                    std::thread::sleep(std::time::Duration::from_micros((k as u64 * 7919) % 300));
                    k * 3
                },
                &mut |v| {
                    got.push(v);
                    Ok(v < 150 * 3)
                },
            )
            .unwrap();
            assert_eq!(got, (0..=150).map(|k| k * 3).collect::<Vec<_>>(), "{threads} threads");
        }
    }

    #[test]
    fn names_match_in_their_three_forms() {
        let r = SignalRef {
            channel: 1,
            field: 2,
            bus: "rig".into(),
            message: "RigMotion".into(),
            signal: "load_n".into(),
            unit: "N".into(),
            alias: Some("ld".into()),
        };
        for yes in ["load_n", "RigMotion.load_n", "rig/RigMotion.load_n", "rig/load_n", "ld", "rig/RigMotion.ld"] {
            assert!(r.is_named(yes), "{yes}");
        }
        for no in ["load", "Other.load_n", "seats/RigMotion.load_n", "seats/load_n"] {
            assert!(!r.is_named(no), "{no}");
        }
        assert_eq!(r.qualified(), "rig/RigMotion.load_n");
    }
}
