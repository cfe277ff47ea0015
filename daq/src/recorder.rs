//! The recorder daemon: one thread per source, one writer thread that owns the file, a
//! bounded channel between them, and the control API.
//!
//! ```text
//!  source thread ─┐  batches of Frame           ┌─ MCAP file (rotated)
//!  source thread ─┼──── bounded channel ──▶ writer thread
//!  control thread ┘  events, split, stop        └─ Status (atomics) ◀── ctl status
//! ```
//!
//! A live source (SocketCAN, socketcand) never blocks on the writer: when the channel is
//! full its batch is counted as dropped, and the writer reports the count as an event.
//! A file source waits instead, since waiting loses nothing.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use crossbeam_channel::{Sender, TrySendError};
use serde::Serialize;

use crate::config::{BusConfig, RecorderConfig};
use crate::control::{self, ControlServer};
use crate::error::{DaqError, Result};
use crate::source::socketcan::SocketCanSource;
use crate::source::socketcand::SocketcandSource;
use crate::source::{BusId, End, Output, Source, now_ns};
use crate::status::{BusSnapshot, Status, lock};
use crate::writer::{Event, Writer, WriterMsg};
use canlog::Sink as _;
use recording::dbc::Database;
use recording::frame::Frame;
use recording::layout::{self, EventKind, TestRun};
use recording::shutdown::Shutdown;
use recording::write::FileHeader;

/// Frames per batch sent to the writer.
pub const BATCH: usize = 256;
/// A partly filled batch is handed over at the latest after this long.
pub(crate) const BATCH_MAX_AGE: Duration = Duration::from_millis(50);

/// What a finished run reports.
#[derive(Debug, Clone, Serialize)]
pub struct RunSummary {
    /// Files written, in order.
    pub files: Vec<PathBuf>,
    /// Per bus: frames received, written, dropped, lost.
    pub buses: Vec<BusSnapshot>,
    /// Length of the run, s.
    pub duration_s: f64,
    /// Sources that ended with an error, with the error.
    pub source_errors: Vec<String>,
    /// Why writing stopped, if it did.
    pub writer_error: Option<String>,
    /// Write errors the writer came back from on a new file (`resume_after_error_s`).
    pub resumed_errors: Vec<String>,
    /// How long the writer was away from its queue at a time, and the queue.
    pub writer_stalls: crate::stall::StallStats,
    /// Rotated files that could not be finished (`bellows recover` rebuilds them).
    pub close_errors: Vec<String>,
    /// Per bus: load, error state and errors, and the messages' cycle times.
    pub health: Vec<crate::health::HealthSnapshot>,
    /// Recordings deleted to keep the folder within `max_total_bytes` or
    /// `min_free_bytes` (this run's are not in `files`).
    pub deleted: Vec<PathBuf>,
    /// The live view at the end of the run (what its viewers were sent and lost).
    pub live: Option<crate::live::LiveSnapshot>,
}

/// The [`Output`] a source thread pushes into.
struct QueueOutput {
    tx: Sender<WriterMsg>,
    status: Arc<Status>,
    source: String,
    clock: crate::source::Clock,
    dbc: Option<Arc<Database>>,
    bitrate: Option<u32>,
    live: bool,
    batches: Vec<Vec<Frame>>,
    last_send: Instant,
    pushed: u32,
    /// Set by the supervisor after a failure: (time lost, why).
    lost: Option<(u64, String)>,
    delivered: bool,
}

impl QueueOutput {
    fn send(&mut self, bus: BusId) {
        let batch = std::mem::replace(&mut self.batches[bus as usize], Vec::with_capacity(BATCH));
        if batch.is_empty() {
            return;
        }
        let Some(stats) = self.status.bus(bus) else {
            return;
        };
        let n = batch.len() as u64;
        stats.frames.fetch_add(n, Relaxed);
        stats.error_frames.fetch_add(batch.iter().filter(|f| f.is_error()).count() as u64, Relaxed);
        if let Some(last) = batch.last() {
            stats.last_frame_ns.store(last.time_ns, Relaxed);
        }
        let msg = WriterMsg::Frames { bus, frames: batch };
        let sent = if self.live {
            match self.tx.try_send(msg) {
                Ok(()) => true,
                Err(TrySendError::Full(_)) => false,
                Err(TrySendError::Disconnected(_)) => false,
            }
        } else {
            self.tx.send(msg).is_ok()
        };
        if !sent {
            stats.dropped.fetch_add(n, Relaxed);
        }
    }

    fn send_event(&self, e: Event) {
        // Events are rare; waiting for the writer is fine and never loses one.
        let _ = self.tx.send(WriterMsg::Event(e));
    }
}

impl canlog::Sink for QueueOutput {
    fn open_bus(&mut self, name: &str) -> BusId {
        let id = self.status.open_bus(name, &self.source, Some(self.clock), self.dbc.clone());
        if let (Some(b), Some(s)) = (self.bitrate, self.status.bus(id)) {
            s.bitrate.store(b, Relaxed);
        }
        if self.batches.len() <= id as usize {
            self.batches.resize_with(id as usize + 1, || Vec::with_capacity(BATCH));
        }
        id
    }

    fn frame(&mut self, bus: BusId, frame: &Frame) {
        if let Some((since, why)) = self.lost.take() {
            let gap_s = (frame.time_ns.saturating_sub(since)) as f64 / 1e9;
            if let Some(s) = self.status.bus(bus) {
                *lock(&s.state) = "recording".into();
            }
            let text = format!("{} delivering again after a gap of {gap_s:.3} s ({why})", self.source);
            self.send_event(Event::now(EventKind::SourceRestored, Some(bus), text, (gap_s * 1000.0) as u64));
        }
        self.delivered = true;
        let b = &mut self.batches[bus as usize];
        b.push(*frame);
        if b.len() >= BATCH {
            self.send(bus);
        }
        self.pushed = self.pushed.wrapping_add(1);
        if self.pushed.is_multiple_of(64) && self.last_send.elapsed() >= BATCH_MAX_AGE {
            self.flush();
        }
    }

    fn event(&mut self, kind: EventKind, bus: Option<BusId>, text: &str, count: u64) {
        self.send_event(Event::now(kind, bus, text, count));
    }

    fn flush(&mut self) {
        for bus in 0..self.batches.len() {
            self.send(bus as BusId);
        }
        self.last_send = Instant::now();
    }
}

impl Output for QueueOutput {
    fn lost_upstream(&mut self, bus: BusId, count: u64) {
        if let Some(s) = self.status.bus(bus) {
            s.lost_upstream.fetch_add(count, Relaxed);
        }
    }
}

fn build_source(bus: &BusConfig) -> Box<dyn Source> {
    match bus {
        BusConfig::Socketcan(c) => Box::new(SocketCanSource::new(c.clone())),
        BusConfig::Socketcand(c) => Box::new(SocketcandSource::new(c.clone())),
        BusConfig::Log(c) => Box::new(crate::source::log::LogSource::new(c.clone())),
    }
}

/// A DBC as a recording takes it: parsed to decode with, and its bytes, attached to
/// the file under its name.
#[derive(Debug, Clone)]
pub struct Dbc {
    /// The name it is attached under (its file name).
    pub name: String,
    /// The file's bytes.
    pub bytes: Vec<u8>,
    /// Parsed.
    pub db: Arc<Database>,
}

impl Dbc {
    /// Read and parse a DBC file.
    pub fn load(path: &Path) -> Result<Dbc> {
        let bytes = std::fs::read(path).map_err(|e| DaqError::io(path, "cannot read the DBC", e))?;
        let db = Database::load(path)?;
        let name = path.file_name().map_or_else(|| "bus.dbc".into(), |n| n.to_string_lossy().into_owned());
        Ok(Dbc { name, bytes, db: Arc::new(db) })
    }

    /// A DBC held in memory (the simulator's, compiled in), named `name`.
    pub fn from_text(name: &str, text: &str) -> Result<Dbc> {
        let db = Database::parse(Path::new(name), text)?;
        Ok(Dbc { name: name.to_string(), bytes: text.as_bytes().to_vec(), db: Arc::new(db) })
    }
}

/// What a recording records: a source, the name of its bus when it has one (limits
/// and triggers name signals by it), and the DBC its frames are decoded with.
pub struct Input<'a> {
    /// The source.
    pub source: Box<dyn Source + 'a>,
    /// Its bus's name, for a source of one bus.
    pub bus: Option<String>,
    /// The DBC its frames are decoded with (and which is attached to the file).
    pub dbc: Option<Dbc>,
    /// Its bus's bitrate, bit/s, when configured (for the bus load).
    pub bitrate: Option<u32>,
}

impl<'a> Input<'a> {
    /// A source without a DBC.
    pub fn new(source: impl Source + 'a) -> Input<'a> {
        Input { source: Box::new(source), bus: None, dbc: None, bitrate: None }
    }

    /// Decoded with `dbc`.
    pub fn with_dbc(mut self, dbc: Option<Dbc>) -> Input<'a> {
        self.dbc = dbc;
        self
    }
}

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// The folder of `[output]`, files named by prefix, time and index, rotated by
    /// size or duration, split on request.
    Folder,
    /// This one file, created new (never over an existing one): no rotation, no
    /// split, no trigger windows (an import, a simulated run).
    File(PathBuf),
}

/// Every source replays a log as fast as it parses (none live, none paced in real
/// time): an import. Its file is written past the page cache and its compressors run
/// below the threads that feed them; a replay paced in real time stands in for a
/// live bus and is written as a live recording is.
pub fn is_fast_replay(sources: &[&dyn Source]) -> bool {
    !sources.is_empty() && sources.iter().all(|s| !s.is_live() && !s.is_paced())
}

/// Run one source until it ends, retrying a live source with backoff (0.5 s doubling
/// to 10 s) and recording the loss and the gap as events. Returns the final error of
/// a source that gave up (file sources do not retry: a parse error is final).
fn supervise(mut source: Box<dyn Source + '_>, mut out: QueueOutput, stop: Shutdown) -> Option<String> {
    let name = source.describe();
    let mut backoff = Duration::from_millis(500);
    loop {
        out.delivered = false;
        match source.run(&mut out, &stop) {
            Ok(End::Exhausted) => {
                out.flush();
                out.event(EventKind::SourceEnd, None, &format!("{name}: end of input"), 0);
                return None;
            }
            Ok(End::Shutdown) => {
                out.flush();
                return None;
            }
            Err(e) => {
                out.flush();
                let text = e.to_string();
                for b in 0..out.batches.len() {
                    if let Some(s) = out.status.bus(b as BusId) {
                        *lock(&s.state) = format!("lost: {text}");
                    }
                }
                if !source.is_live() {
                    tracing::error!("{text}");
                    out.event(
                        EventKind::SourceLost,
                        None,
                        &format!("{text} (this source is not retried; the other buses keep recording)"),
                        0,
                    );
                    return Some(text);
                }
                if out.delivered {
                    backoff = Duration::from_millis(500);
                }
                if out.lost.is_none() {
                    tracing::warn!("{text}; retrying");
                    out.event(
                        EventKind::SourceLost,
                        None,
                        &format!("{text}; retrying every {:.1}-10 s", backoff.as_secs_f64()),
                        0,
                    );
                    out.lost = Some((now_ns(), text));
                }
                if stop.sleep(backoff) {
                    return None;
                }
                backoff = (backoff * 2).min(Duration::from_secs(10));
            }
        }
    }
}

fn file_header(config: &RecorderConfig, inputs: &[Input<'_>]) -> FileHeader {
    let mut test_run = TestRun::from_map(&config.metadata.to_map());
    test_run.bellows_version = Some(env!("CARGO_PKG_VERSION").into());
    test_run.start_time_ns = Some(now_ns());
    let mut attachments = Vec::new();
    let (name, text) = match &config.origin {
        Some((path, text)) => (
            path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "config.toml".into()),
            text.clone(),
        ),
        None => ("config.toml".to_string(), toml::to_string(config).unwrap_or_default()),
    };
    test_run.config = Some(name.clone());
    attachments.push((name, layout::CONFIG_MEDIA_TYPE.to_string(), text.into_bytes()));
    for dbc in inputs.iter().filter_map(|i| i.dbc.as_ref()) {
        if !attachments.iter().any(|(n, _, b)| *n == dbc.name && *b == dbc.bytes) {
            attachments.push((dbc.name.clone(), layout::DBC_MEDIA_TYPE.into(), dbc.bytes.clone()));
        }
    }
    FileHeader { test_run, attachments, batch_frames: config.output.batch_frames }
}

/// What every live viewer is told about the run (its `serverInfo` metadata): the
/// test-run metadata of the config, and the Bellows version.
fn live_metadata(config: &RecorderConfig) -> Vec<(String, String)> {
    let mut m: Vec<(String, String)> = config.metadata.to_map().into_iter().collect();
    m.push((recording::layout::test_run::key::bellows_version.name.to_string(), env!("CARGO_PKG_VERSION").to_string()));
    m
}

/// Record what `config` says, into its `[output]` folder, until every file source is
/// exhausted (when there are only file sources), `shutdown` is set, or `bellows ctl
/// stop` is received.
pub fn run(config: RecorderConfig, shutdown: Shutdown) -> Result<RunSummary> {
    // A log that cannot be opened is a mistake in the config or the command line, not a
    // source to wait for: it stops the run before a file is made. DBCs are parsed
    // before anything starts, so a malformed one stops the run at once.
    for path in config.buses.iter().filter_map(BusConfig::log_path) {
        std::fs::File::open(path).map_err(|e| DaqError::io(path, "cannot open log", e))?;
    }
    let mut inputs = Vec::with_capacity(config.buses.len());
    for bus in &config.buses {
        let dbc = bus.dbc().map(Dbc::load).transpose()?;
        inputs.push(Input {
            source: build_source(bus),
            bus: bus.bus_name().map(str::to_string),
            dbc,
            bitrate: bus.bitrate(),
        });
    }
    record(inputs, Target::Folder, &config, shutdown)
}

/// The one way to record: `inputs` into `target`, with the file settings, metadata,
/// control socket, live view, limits and trigger of `config` (its `buses` are not
/// read: `inputs` are the sources). A source can be a bus, a log or frames made in
/// memory (the simulator's). Returns when every source has ended (when none is live),
/// `shutdown` is set, or `bellows ctl stop` is received.
pub fn record(
    inputs: Vec<Input<'_>>,
    target: Target,
    config: &RecorderConfig,
    shutdown: Shutdown,
) -> Result<RunSummary> {
    let started = Instant::now();
    let status = Arc::new(Status::default());
    status.started_ns.store(now_ns(), Relaxed);
    let config_path = || config.origin.as_ref().map(|(p, _)| p.clone()).unwrap_or_else(|| "command line".into());
    if let Target::File(path) = &target
        && config.trigger.is_some()
    {
        return Err(DaqError::Config {
            path: config_path(),
            message: format!(
                "a [trigger] writes a file per window, so it records to a folder, not to the one file {}",
                path.display()
            ),
        });
    }
    let header = file_header(config, &inputs);
    // Limits name signals of the DBCs: checked now, so a typo stops the run at once.
    let named: Vec<(Option<String>, Option<Arc<Database>>)> =
        inputs.iter().map(|i| (i.bus.clone(), i.dbc.as_ref().map(|d| d.db.clone()))).collect();
    crate::monitor::resolve(&config.limits, config.trigger.as_ref(), &named).map_err(|m| {
        let at = config.limits.iter().map(|l| &l.signal).chain(config.trigger.as_ref().map(|t| &t.signal));
        let at = at.clone().find(|s| m.contains(&format!("`{s}`"))).cloned();
        DaqError::Config {
            path: config_path(),
            message: match at {
                Some(needle) => config.at_line(&format!("\"{needle}\""), m),
                None => m,
            },
        }
    })?;
    let queue = config.output.queue_capacity(inputs.len());
    let (tx, rx) = crossbeam_channel::bounded::<WriterMsg>(queue);
    let stop = Shutdown::new();

    // The control socket first: a second recorder on the same socket stops here,
    // before it has created a file.
    let control = if config.control.disabled {
        None
    } else {
        let path = config.control.socket.clone().unwrap_or_else(control::default_socket_path);
        Some(ControlServer::start(&path, status.clone(), tx.clone(), stop.clone())?)
    };
    let live = crate::live::LiveServer::start(&config.live, live_metadata(config))?;
    if let Some(l) = &live {
        let _ = status.live.set(l.hub().clone());
    }
    let sources: Vec<&dyn Source> = inputs.iter().map(|i| i.source.as_ref()).collect();
    let replay = sources.iter().all(|s| !s.is_live());
    let fast = is_fast_replay(&sources);
    let file = match &target {
        Target::File(p) => Some(p.clone()),
        Target::Folder => None,
    };
    let writer = Writer::new(config.output.clone(), header, status.clone(), replay)
        .with_queue_capacity(queue)
        .with_target_file(file)
        .fast_replay(fast)
        .with_live(live.as_ref().map(|l| l.hub().clone()))
        .with_limits(config.limits.clone(), config.trigger.clone(), stop.clone());
    // The live values are for the control socket's `status`: without one (an import)
    // the monitor does not decode every frame a second time.
    let mut writer = if control.is_none() { writer.without_live_values() } else { writer };
    let n = inputs.len();
    let text = format!("recording started with {n} configured sources");
    if let Err(e) = writer.start(Event::now(EventKind::Start, None, text, n as u64)) {
        if let Some(c) = control {
            c.stop();
        }
        live.map(crate::live::LiveServer::stop);
        return Err(e);
    }
    let where_ = match &target {
        Target::File(p) => p.clone(),
        Target::Folder => config.output.dir.clone(),
    };
    // Scoped: a source may borrow what it reads (the simulator's frames in memory).
    let (source_errors, writer_error) = std::thread::scope(|scope| -> Result<(Vec<String>, Option<String>)> {
        let writer_thread = std::thread::Builder::new()
            .name("writer".into())
            .spawn_scoped(scope, move || writer.run(rx))
            .map_err(|e| DaqError::io(&where_, "cannot start writer thread", e))?;
        let mut threads = Vec::new();
        for input in inputs {
            let source = input.source;
            let live = source.is_live();
            let out = QueueOutput {
                tx: tx.clone(),
                status: status.clone(),
                source: source.describe(),
                clock: source.clock(),
                dbc: input.dbc.map(|d| d.db),
                bitrate: input.bitrate,
                live,
                batches: Vec::new(),
                last_send: Instant::now(),
                pushed: 0,
                lost: None,
                delivered: false,
            };
            let stop = stop.clone();
            let name = source.describe();
            let handle = std::thread::Builder::new()
                .name(format!("src {name}"))
                .spawn_scoped(scope, move || supervise(source, out, stop))
                .map_err(|e| DaqError::io(&where_, "cannot start source thread", e))?;
            threads.push((live, handle));
        }
        let any_live = threads.iter().any(|(live, _)| *live);
        // Under systemd (Type=notify): ready now, the watchdog fed while the writer
        // comes round its loop (it does at least every flush interval).
        let notifier = crate::notify::Notifier::from_env();
        notifier.send(&format!("READY=1\nSTATUS=recording {n} sources to {}", where_.display()));
        let mut fed = Instant::now();
        let alive_within = config.output.flush_interval() + notifier.watchdog_interval().unwrap_or_default();
        loop {
            if let Some(every) = notifier.watchdog_interval()
                && fed.elapsed() >= every
            {
                let alive_ns = status.writer_alive_ns.load(Relaxed);
                if crate::source::now_ns().saturating_sub(alive_ns) <= alive_within.as_nanos() as u64 {
                    notifier.send("WATCHDOG=1");
                } else {
                    tracing::warn!(
                        "the writer has not come round its loop for {:?}: the watchdog is not fed",
                        alive_within
                    );
                }
                fed = Instant::now();
            }
            if shutdown.requested() {
                stop.request();
            }
            if stop.requested() || (!any_live && threads.iter().all(|(_, t)| t.is_finished())) {
                break;
            }
            if writer_thread.is_finished() {
                stop.request();
                break;
            }
            // A live recording is stopped by a person or a signal, where a tenth of a
            // second is not noticed and fewer wake-ups are; a replay's end is waited for.
            std::thread::sleep(Duration::from_millis(if any_live { 100 } else { 20 }));
        }
        stop.request();
        notifier.send("STOPPING=1\nSTATUS=stopping: finishing the file");
        let mut source_errors = Vec::new();
        for (_, t) in threads {
            match t.join() {
                Ok(Some(e)) => source_errors.push(e),
                Ok(None) => {}
                Err(_) => source_errors.push("a source thread panicked".into()),
            }
        }
        let _ = tx.send(WriterMsg::Stop);
        drop(tx);
        let writer_error = match writer_thread.join() {
            Ok(Ok(())) => None,
            Ok(Err(e)) => Some(e.to_string()),
            Err(_) => Some("writer thread panicked".into()),
        };
        Ok((source_errors, writer_error))
    })?;
    if let Some(c) = control {
        c.stop();
    }
    let live = live.map(crate::live::LiveServer::stop);
    let (files, resumed_errors, writer_stalls, close_errors, deleted) = {
        let w = lock(&status.writer);
        (w.files.clone(), w.resumed_errors.clone(), w.stalls.clone(), w.close_errors.clone(), w.deleted.clone())
    };
    Ok(RunSummary {
        files,
        buses: status.snapshot(),
        duration_s: started.elapsed().as_secs_f64(),
        source_errors,
        writer_error,
        resumed_errors,
        writer_stalls,
        close_errors,
        deleted,
        health: lock(&status.health).clone(),
        live,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::parse_source_spec;

    /// Only an import (logs replayed as fast as they parse) writes past the page
    /// cache: a replay paced in real time, or one beside a live bus, is written as a
    /// live recording is, so `fsync = "none"` means the same there (the power-cut VM
    /// test depends on it).
    #[test]
    fn only_unpaced_log_replays_are_fast() {
        let fast = |specs: &[(&str, bool)]| {
            let sources: Vec<Box<dyn Source>> =
                specs.iter().map(|&(s, paced)| build_source(&parse_source_spec(s, paced).unwrap())).collect();
            is_fast_replay(&sources.iter().map(|s| s.as_ref()).collect::<Vec<_>>())
        };
        assert!(fast(&[("candump:a.log", false)]));
        assert!(fast(&[("candump:a.log", false), ("asc:b.asc", false)]));
        assert!(!fast(&[("candump:a.log", true)]));
        assert!(!fast(&[("trc:a.trc", true)]), "every log format can be paced");
        assert!(!fast(&[("candump:a.log", false), ("candump:b.log", true)]));
        assert!(!fast(&[("candump:a.log", false), ("socketcan:vcan0", false)]));
        assert!(!fast(&[("socketcand:gw.local/can1", false)]));
        assert!(!fast(&[]));
    }
}
