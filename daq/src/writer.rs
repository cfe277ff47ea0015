//! The writer thread: the only owner of the open MCAP file.
//!
//! Source threads send batches of frames over a bounded channel; this thread encodes
//! them, writes them, flushes the open chunk on a timer so a crash loses at most one
//! flush interval, rotates files by size and duration, and turns the drop counters of
//! the buses into `/bellows/events` messages.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::Ordering::Relaxed;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, RecvTimeoutError};

use crate::config::{Fsync, OutputConfig};
use crate::error::{DaqError, Result};
use crate::source::{BusId, now_ns};
use crate::status::{Status, lock};
use recording::counter::Anomaly;
use recording::frame::Frame;
use recording::layout::{self, EventKind};
use recording::mcap_writer::McapOptions;
use recording::signals::CounterTotals;
use recording::write::{FileHeader, RecordingWriter};

/// What the writer thread receives.
#[derive(Debug)]
pub enum WriterMsg {
    /// Frames of one bus.
    Frames {
        /// The bus they came from.
        bus: BusId,
        /// The frames, in receive order.
        frames: Vec<Frame>,
    },
    /// An event to write.
    Event(Event),
    /// Close the current file and continue in a new one.
    Split,
    /// Finish the file and end the thread.
    Stop,
}

/// A recorder or operator event.
#[derive(Debug, Clone)]
pub struct Event {
    /// `time_ns` is already on the data's clock (a frame's time), so a replay keeps it.
    pub data_time: bool,
    /// When, ns since the epoch.
    pub time_ns: u64,
    /// What happened.
    pub kind: EventKind,
    /// The bus concerned, if one.
    pub bus: Option<BusId>,
    /// For people.
    pub text: String,
    /// Frames dropped or lost, the gap in ms, ... (see [`EventKind`]).
    pub count: u64,
}

impl Event {
    /// An event stamped now on the wall clock.
    pub fn now(kind: EventKind, bus: Option<BusId>, text: impl Into<String>, count: u64) -> Event {
        Event { data_time: false, time_ns: now_ns(), kind, bus, text: text.into(), count }
    }
}

/// The file underneath the MCAP writer: buffered (or, for a replay as fast as the logs
/// parse, past the page cache), and applies the fsync policy when the MCAP writer
/// flushes: with `fsync = "flush"`, through its [`Syncer`], so the writer does not
/// wait for the disk.
struct FileOut {
    inner: Out,
    sync: Option<Syncer>,
}

/// fsync on a thread of its own. An fsync can take seconds when another process
/// writes to the same disk (ext4 commits the journal for both), and the writer thread
/// must be back at its queue before the queue fills: so the writer hands each flush's
/// data over and goes on. A sync already running takes the newer data with it when it
/// runs again. Its error comes back at the next flush and fails the writer as a
/// synchronous one would, one flush interval later; the frames it put at risk are
/// counted (see `Writer::unsynced`).
struct Syncer {
    tx: Option<crossbeam_channel::Sender<()>>,
    state: Arc<SyncState>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// What the fsync thread has done, for the writer to count what is at risk.
#[derive(Debug, Default)]
struct SyncState {
    /// Flushes handed over.
    wanted: std::sync::atomic::AtomicU64,
    /// The last of them an fsync has covered, successfully.
    done: std::sync::atomic::AtomicU64,
    /// The first fsync error, until the writer takes it.
    error: std::sync::Mutex<Option<std::io::Error>>,
}

impl SyncState {
    /// Whether every flush handed over is on the disk.
    fn caught_up(&self) -> bool {
        self.done.load(Relaxed) >= self.wanted.load(Relaxed)
    }
}

impl Syncer {
    fn start(file: &File, timed: Arc<std::sync::Mutex<crate::stall::Stalls>>) -> std::io::Result<Syncer> {
        let f = file.try_clone()?;
        let state = Arc::new(SyncState::default());
        let (tx, rx) = crossbeam_channel::bounded::<()>(1);
        let st = state.clone();
        let thread = std::thread::Builder::new().name("fsync".into()).spawn(move || {
            while rx.recv().is_ok() {
                let wanted = st.wanted.load(Relaxed);
                let t = Instant::now();
                match f.sync_data() {
                    Ok(()) => {
                        st.done.fetch_max(wanted, Relaxed);
                    }
                    Err(err) => {
                        lock(&st.error).get_or_insert(err);
                    }
                }
                lock(&timed).record(t.elapsed(), crate::stall::Work::Flush, now_ns(), None);
            }
        })?;
        Ok(Syncer { tx: Some(tx), state, thread: Some(thread) })
    }

    /// Sync what was written so far, soon; the error of an earlier sync, if one failed.
    fn request(&self) -> std::io::Result<()> {
        if let Some(e) = lock(&self.state.error).take() {
            return Err(e);
        }
        self.state.wanted.fetch_add(1, Relaxed);
        if let Some(tx) = &self.tx {
            // Full: a request is already waiting, and its sync will cover this data.
            let _ = tx.try_send(());
        }
        Ok(())
    }

    /// Wait for the syncs asked for, and end the thread; the error of any of them.
    fn stop(mut self) -> std::io::Result<()> {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        match lock(&self.state.error).take() {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

enum Out {
    Buffered(BufWriter<File>),
    /// Imports: a log is replayed as fast as it parses, and at that rate the copy into
    /// the page cache is an eighth of the import's CPU (see `direct`). The live
    /// recorder writes a few hundred kB/s and stays buffered, and so does a replay
    /// paced in real time: it stands in for a live bus, and with `fsync = "none"` a
    /// direct write would make its data durable where a live recording's is not.
    Direct(crate::direct::DirectFile),
}

impl Out {
    fn file(&self) -> &File {
        match self {
            Out::Buffered(w) => w.get_ref(),
            Out::Direct(w) => w.get_ref(),
        }
    }
}

impl Write for Out {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        match self {
            Out::Buffered(w) => w.write(buf),
            Out::Direct(w) => w.write(buf),
        }
    }
    fn flush(&mut self) -> std::io::Result<()> {
        match self {
            Out::Buffered(w) => w.flush(),
            Out::Direct(w) => w.flush(),
        }
    }
}

impl Write for FileOut {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.inner.write(buf)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()?;
        if let Some(s) = &self.sync {
            s.request()?;
        }
        Ok(())
    }
}

/// One open recording file.
struct OpenFile {
    rec: RecordingWriter<FileOut>,
    path: PathBuf,
    opened: Instant,
}

/// The writer's state across files.
pub struct Writer {
    config: OutputConfig,
    header: FileHeader,
    status: Arc<Status>,
    file: Option<OpenFile>,
    file_index: u32,
    /// Per bus: dropped and lost counts already reported as events.
    reported: Vec<(u64, u64)>,
    failed: bool,
    /// Replaying logs only: events go on the log's timeline (the time of the latest
    /// frame), not the wall clock, so the file's time range is the log's.
    replay: bool,
    /// Replaying logs as fast as they parse (an import; no source paced in real
    /// time): the file is written past the page cache and the compressors run below
    /// the threads that feed them.
    fast_replay: bool,
    /// log_time of the latest frame written.
    data_clock_ns: Option<u64>,
    /// Replay events that arrived before the first frame.
    pending: Vec<Event>,
    /// Counter events written to the current file (capped; the summary counts all).
    counter_events: u32,
    /// Per bus: frames written to the current file since its last successful flush.
    unflushed: Vec<u64>,
    /// Per bus: frames the last flush handed to the fsync thread (with `fsync =
    /// "flush"`), at risk until the next flush finds that fsync went well.
    unsynced: Vec<u64>,
    /// Finishes rotated files off this thread.
    closer: Closer,
    /// The open file's fsync thread, with `fsync = "flush"`.
    sync_state: Option<Arc<SyncState>>,
    /// How long each fsync took on the fsync threads.
    fsyncs: Arc<std::sync::Mutex<crate::stall::Stalls>>,
    /// How long finishing each rotated file took on the closer's thread.
    closes: Arc<std::sync::Mutex<crate::stall::Stalls>>,
    /// With `resume_after_error_s`: when to try a new file, and the error to resume from.
    retry: Option<(Instant, String)>,
    /// The live view, which sees everything written.
    live: Option<Arc<crate::live::Hub>>,
    /// Live values and limits.
    monitor: crate::monitor::Monitor,
    crossings: Vec<crate::monitor::Crossing>,
    /// Stopped by a limit with `action = "stop"`.
    stop: Option<recording::shutdown::Shutdown>,
    published: Instant,
    /// With a `[trigger]`: files only around its crossings.
    gate: Option<Gate>,
    /// Record into this one file (created new) instead of the folder's rotated files.
    target_file: Option<PathBuf>,
    /// How long each piece of work kept the writer from its queue.
    stalls: crate::stall::Stalls,
    /// The queue's bound, peak and rate.
    queue: crate::stall::QueueFigures,
    /// Batches received since the last tick.
    batches_since_tick: u64,
    /// Per bus: cycle times, error state, load ([`crate::health`]).
    health: Vec<Option<crate::health::BusHealth>>,
    /// Per bus: its frame times, checked (crate::clock).
    times: Vec<crate::clock::BusTime>,
    /// `time_backwards` events in the open file.
    time_events: u32,
    /// This machine's wall clock against its boot clock, looked at each tick (live).
    steps: crate::clock::StepWatch,
    /// `max_total_bytes` and `min_free_bytes`, when set.
    retention: Option<crate::retention::Limits>,
    /// When the folder was last held to them.
    retained: Option<Instant>,
}

/// Events kept while armed, for the next window's file.
const MAX_GATED_EVENTS: usize = 1000;

/// How far one bus's frames may lag another's (they arrive in batches): a window's
/// file stays open until this long past its end for a bus that has gone quiet, and the
/// pre-trigger ring keeps this much more than `pre_s`.
const LATE_NS: u64 = 1_000_000_000;

/// Triggered storage: what is kept between windows, and the open window.
struct Gate {
    pre_ns: u64,
    post_ns: u64,
    /// Frames of the last `pre_s`, in arrival order.
    ring: std::collections::VecDeque<(BusId, Frame)>,
    /// Events since the last window.
    events: Vec<Event>,
    /// The open window, from and to (data time), if one is open.
    window: Option<(u64, u64)>,
    /// Per bus: the latest frame time seen.
    bus_clock: Vec<Option<u64>>,
    /// `signal rising through level unit`, for the trigger event.
    describe: String,
}

/// Counter gap/reset events per file; the `counter_summary` event at close counts all.
const MAX_COUNTER_EVENTS: u32 = 1000;
/// `time_backwards` events per file, the same way (the count of all is in the status).
const MAX_TIME_EVENTS: u32 = 1000;

fn mcap_err<'a>(
    path: &'a Path,
    action: &'static str,
) -> impl FnOnce(recording::mcap_writer::McapError) -> DaqError + 'a {
    move |source| recording::RecordingError::Mcap { path: path.to_path_buf(), action, source }.into()
}

impl Writer {
    /// `replay`: every source is a log file, so events are stamped on the log's clock.
    pub fn new(config: OutputConfig, header: FileHeader, status: Arc<Status>, replay: bool) -> Writer {
        Writer {
            config,
            header,
            status,
            file: None,
            file_index: 0,
            reported: Vec::new(),
            failed: false,
            replay,
            fast_replay: false,
            data_clock_ns: None,
            pending: Vec::new(),
            counter_events: 0,
            unflushed: Vec::new(),
            unsynced: Vec::new(),
            closer: Closer::default(),
            sync_state: None,
            fsyncs: Default::default(),
            closes: Default::default(),
            retry: None,
            live: None,
            monitor: crate::monitor::Monitor::new(Vec::new(), None),
            crossings: Vec::new(),
            stop: None,
            published: Instant::now(),
            gate: None,
            target_file: None,
            stalls: crate::stall::Stalls::default(),
            queue: crate::stall::QueueFigures::default(),
            batches_since_tick: 0,
            health: Vec::new(),
            times: Vec::new(),
            time_events: 0,
            steps: crate::clock::StepWatch::default(),
            retention: None,
            retained: None,
        }
    }

    /// The bound of the queue the writer reads (for the stall figures).
    pub fn with_queue_capacity(mut self, batches: usize) -> Writer {
        self.queue.capacity_batches = batches;
        self
    }

    /// Keep the folder within `max_total_bytes` and `min_free_bytes` (not for a
    /// recording into one file, which has no folder of its own).
    fn retention_limits(&self) -> Option<crate::retention::Limits> {
        let c = &self.config;
        let l = crate::retention::Limits {
            dir: c.dir.clone(),
            prefix: c.prefix.clone(),
            max_total_bytes: c.max_total_bytes,
            min_free_bytes: c.min_free_bytes,
            delete_other_runs: c.delete_other_runs,
        };
        (l.any() && self.target_file.is_none()).then_some(l)
    }

    /// Record into this one file, created new (never over an existing one), instead
    /// of the folder's rotated files: no rotation, no split, no second file after an
    /// error.
    pub fn with_target_file(mut self, path: Option<PathBuf>) -> Writer {
        self.target_file = path;
        self
    }

    /// Watch these limits (a crossing with `action = "stop"` requests `stop`), and
    /// with a trigger write files only around its crossings.
    pub fn with_limits(
        mut self,
        limits: Vec<crate::monitor::LimitConfig>,
        trigger: Option<crate::monitor::TriggerConfig>,
        stop: recording::shutdown::Shutdown,
    ) -> Writer {
        self.gate = trigger.as_ref().map(|t| Gate {
            pre_ns: (t.pre_s * 1e9) as u64,
            post_ns: (t.post_s * 1e9) as u64,
            ring: Default::default(),
            events: Vec::new(),
            window: None,
            bus_clock: Vec::new(),
            describe: format!("{} {:?} through {}", t.signal, t.edge, t.level).to_lowercase(),
        });
        self.monitor = crate::monitor::Monitor::new(limits, trigger);
        self.stop = Some(stop);
        self
    }

    /// Nothing reads the live values (no control socket): the monitor then decodes
    /// frames only for limits and a trigger.
    pub fn without_live_values(mut self) -> Writer {
        self.monitor = self.monitor.without_live_values();
        self
    }

    /// Every source is a log replayed as fast as it parses (an import): write the
    /// files past the page cache and run the compressors below the feeding threads.
    pub fn fast_replay(mut self, fast: bool) -> Writer {
        self.fast_replay = fast;
        self
    }

    /// Show everything written to the live view's viewers too.
    pub fn with_live(mut self, hub: Option<Arc<crate::live::Hub>>) -> Writer {
        self.live = hub;
        self
    }

    fn open(&mut self, first_event: Option<Event>) -> Result<()> {
        let path = match &self.target_file {
            Some(p) if self.file_index > 0 => {
                return Err(DaqError::Config {
                    path: p.clone(),
                    message: "a recording into one file cannot continue in a second (record to a folder to rotate, \
                              split or resume after an error)"
                        .into(),
                });
            }
            Some(p) => {
                let dir = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
                std::fs::create_dir_all(dir).map_err(|e| DaqError::io(dir, "cannot create output directory", e))?;
                self.file_index += 1;
                p.clone()
            }
            None => {
                let dir = &self.config.dir;
                std::fs::create_dir_all(dir).map_err(|e| DaqError::io(dir, "cannot create output directory", e))?;
                self.file_index += 1;
                dir.join(crate::config::file_name(&self.config.prefix, now_ns(), self.file_index))
            }
        };
        // create_new: a recording never replaces a file, not even one that appeared
        // since the run started.
        let file = File::options().write(true).create_new(true).open(&path).map_err(|e| {
            let what = if e.kind() == std::io::ErrorKind::AlreadyExists {
                "already exists; a recording never replaces a file"
            } else {
                "cannot create recording file"
            };
            DaqError::io(&path, what, e)
        })?;
        let sync = match self.config.fsync {
            Fsync::Flush => {
                let timed = self.fsyncs.clone();
                let s =
                    Syncer::start(&file, timed).map_err(|e| DaqError::io(&path, "cannot start the fsync thread", e))?;
                self.sync_state = Some(s.state.clone());
                Some(s)
            }
            _ => None,
        };
        let out = FileOut {
            inner: if self.fast_replay {
                Out::Direct(crate::direct::DirectFile::new(file, 1 << 20))
            } else {
                Out::Buffered(BufWriter::with_capacity(1 << 20, file))
            },
            sync,
        };
        let options = McapOptions {
            profile: layout::PROFILE.into(),
            library: concat!("bellows ", env!("CARGO_PKG_VERSION")).into(),
            zstd_level: match self.config.compression {
                crate::config::Compression::Zstd => Some(self.config.zstd_level as i32),
                crate::config::Compression::None => None,
            },
            chunk_bytes: self.config.chunk_bytes,
            group: layout::own_chunks,
            background: true,
            // In an import zstd waits for the source and this thread; live (or paced
            // in real time) the load is light and the compressors must keep up
            // whatever else the PC runs.
            background_low_priority: self.fast_replay,
            tap: self.live.as_ref().map(|h| h.tap()),
        };
        let mut header = self.header.clone();
        header.test_run.file_index = Some(self.file_index);
        // Metadata and attachments first: they go between chunks, and the schemas
        // then open the first chunk together with the first messages.
        let rec = RecordingWriter::create(out, &options, &header).map_err(mcap_err(&path, "create"))?;
        tracing::info!(file = %path.display(), "recording to new file");
        {
            let mut w = lock(&self.status.writer);
            w.current_file = Some(path.clone());
            w.current_file_bytes = 0;
            w.files.push(path.clone());
        }
        self.file = Some(OpenFile { rec, path, opened: Instant::now() });
        if let Some(e) = first_event {
            self.write_event(&e)?;
        }
        Ok(())
    }

    /// Add `bus` to the open file on its first frames.
    fn add_bus(&mut self, bus: BusId) -> Result<()> {
        let f = self.file.as_mut().expect("a file is open while writing");
        if f.rec.has_bus(bus) {
            return Ok(());
        }
        let stats = self.status.bus(bus);
        let name = stats.as_ref().map(|s| s.name.clone()).unwrap_or_else(|| format!("bus{bus}"));
        let source = stats.as_ref().map(|s| s.source.clone());
        let clock = stats.as_ref().and_then(|s| s.clock);
        let dbc = stats.as_ref().and_then(|s| s.dbc.clone());
        f.rec.add_bus(bus, &name, source.as_deref(), clock, dbc).map_err(mcap_err(&f.path, "add channel"))
    }

    /// Frames from a source: written, or with a `[trigger]` kept or written as the
    /// trigger's windows say; then watched by the monitor.
    fn take_frames(&mut self, bus: BusId, frames: &[Frame]) -> Result<()> {
        self.watch_time(bus, frames)?;
        self.watch_health(bus, frames)?;
        if let Some(last) = frames.last() {
            let first = self.data_clock_ns.is_none();
            self.data_clock_ns = Some(self.data_clock_ns.map_or(last.time_ns, |t| t.max(last.time_ns)));
            if first && self.replay {
                let t0 = frames[0].time_ns;
                for mut e in std::mem::take(&mut self.pending) {
                    e.time_ns = t0;
                    self.write_event(&e)?;
                }
            }
        }
        if self.gate.is_some() {
            let mut triggers = Vec::new();
            self.watch(bus, frames, &mut triggers)?;
            return self.gated(bus, frames, &triggers);
        }
        self.write_frames(bus, frames)?;
        self.watch(bus, frames, &mut Vec::new())
    }

    /// With a `[trigger]`: frames outside a window go to the pre-trigger ring; a
    /// crossing at `t` opens a file for the window from `t - pre_s` to `t + post_s`
    /// (a crossing inside a window extends it). Buses arrive in batches, so one bus's
    /// frames can come after another's later ones: a frame is written when its own
    /// time is in the window, and the file closes once every bus has gone past the
    /// window's end (or the latest frame is [`LATE_NS`] past it, for a bus gone quiet).
    fn gated(&mut self, bus: BusId, frames: &[Frame], triggers: &[usize]) -> Result<()> {
        let mut run: Vec<Frame> = Vec::new();
        let mut next = triggers.iter().copied().peekable();
        for (i, f) in frames.iter().enumerate() {
            let gate = self.gate.as_mut().expect("gated frames have a gate");
            let b = bus as usize;
            if gate.bus_clock.len() <= b {
                gate.bus_clock.resize(b + 1, None);
            }
            gate.bus_clock[b] = Some(gate.bus_clock[b].map_or(f.time_ns, |c| c.max(f.time_ns)));
            let latest = gate.bus_clock.iter().flatten().copied().max().unwrap_or(f.time_ns);
            if let Some((_, end)) = gate.window
                && (gate.bus_clock.iter().flatten().all(|&c| c > end) || latest > end.saturating_add(LATE_NS))
            {
                self.write_run(bus, &mut run)?;
                self.end_window()?;
            }
            if next.peek() == Some(&i) {
                next.next();
                let gate = self.gate.as_mut().expect("gated frames have a gate");
                match &mut gate.window {
                    Some((_, end)) => *end = (*end).max(f.time_ns.saturating_add(gate.post_ns)),
                    None => self.begin_window(f.time_ns)?,
                }
            }
            let gate = self.gate.as_mut().expect("gated frames have a gate");
            match gate.window {
                Some((start, end)) if (start..=end).contains(&f.time_ns) => run.push(*f),
                _ => {
                    gate.ring.push_back((bus, *f));
                    let keep = gate.pre_ns.saturating_add(LATE_NS);
                    while gate.ring.front().is_some_and(|(_, g)| g.time_ns.saturating_add(keep) < latest) {
                        gate.ring.pop_front();
                    }
                }
            }
        }
        self.write_run(bus, &mut run)
    }

    fn write_run(&mut self, bus: BusId, run: &mut Vec<Frame>) -> Result<()> {
        if run.is_empty() || self.file.is_none() {
            run.clear();
            return Ok(());
        }
        let r = self.write_frames(bus, run);
        run.clear();
        r
    }

    /// A trigger at `t`: a new file, with the events and frames of the last `pre_s`.
    fn begin_window(&mut self, t: u64) -> Result<()> {
        let gate = self.gate.as_mut().expect("a window needs a gate");
        let (pre, post) = (gate.pre_ns, gate.post_ns);
        gate.window = Some((t.saturating_sub(pre), t.saturating_add(post)));
        let ring = std::mem::take(&mut gate.ring);
        let events = std::mem::take(&mut gate.events);
        let text = format!(
            "{}: recording {:.3} s before to {:.3} s after (or after the last crossing within the window)",
            gate.describe,
            pre as f64 / 1e9,
            post as f64 / 1e9
        );
        tracing::info!("trigger: {text}");
        self.open(Some(Event { data_time: true, time_ns: t, kind: EventKind::Trigger, bus: None, text, count: 0 }))?;
        for e in events {
            self.write_event(&e)?;
        }
        let mut run = Vec::new();
        let mut run_bus = None;
        for (b, f) in ring.into_iter().filter(|(_, f)| f.time_ns.saturating_add(pre) >= t && f.time_ns <= t + post) {
            if run_bus != Some(b) {
                if let Some(rb) = run_bus {
                    self.write_run(rb, &mut run)?;
                }
                run_bus = Some(b);
            }
            run.push(f);
        }
        if let Some(rb) = run_bus {
            self.write_run(rb, &mut run)?;
        }
        Ok(())
    }

    /// The window is over: finish its file and wait for the next crossing.
    fn end_window(&mut self) -> Result<()> {
        if let Some(g) = self.gate.as_mut() {
            g.window = None;
        }
        self.close()
    }

    /// Hand frames just taken to the monitor: live values, limits (crossings become
    /// events, `stop` stops the run) and, with a `[trigger]`, its crossings.
    fn watch(&mut self, bus: BusId, frames: &[Frame], triggers: &mut Vec<usize>) -> Result<()> {
        self.monitor.feed_with_trigger(bus, frames, &self.status, &mut self.crossings, triggers);
        for c in std::mem::take(&mut self.crossings) {
            tracing::warn!("limit: {}", c.text);
            if let Some(h) = &self.live {
                h.notify(crate::live::protocol::Level::Warning, &format!("limit: {}", c.text));
            }
            let e = Event {
                data_time: true,
                time_ns: c.time_ns,
                kind: EventKind::Limit,
                bus: Some(c.bus),
                text: c.text,
                count: 0,
            };
            self.write_event(&e)?;
            if c.action == crate::monitor::LimitAction::Stop
                && let Some(s) = &self.stop
            {
                s.request();
            }
        }
        Ok(())
    }

    fn write_frames(&mut self, bus: BusId, frames: &[Frame]) -> Result<()> {
        self.add_bus(bus)?;
        let f = self.file.as_mut().expect("a file is open while writing");
        if let Some(sig) = f.rec.decoder(bus) {
            sig.anomaly_room = MAX_COUNTER_EVENTS.saturating_sub(self.counter_events) as usize;
        }
        let unknown = f.rec.write_frames(bus, frames).map_err(mcap_err(&f.path, "write"))?;
        if self.unflushed.len() <= bus as usize {
            self.unflushed.resize(bus as usize + 1, 0);
        }
        self.unflushed[bus as usize] += frames.len() as u64;
        if let Some(s) = self.status.bus(bus) {
            s.written.fetch_add(frames.len() as u64, Relaxed);
            s.unknown_ids.fetch_add(unknown, Relaxed);
        }
        let f = self.file.as_mut().expect("a file is open while writing");
        let anomalies = f.rec.decoder(bus).map(|s| s.take_anomalies());
        for a in anomalies.unwrap_or_default() {
            if self.counter_events >= MAX_COUNTER_EVENTS {
                break;
            }
            self.counter_events += 1;
            let (kind, text, count) = match a.anomaly {
                Anomaly::Gap { missing } => (
                    EventKind::CounterGap,
                    format!("{}.{}: {missing} samples missing before this one", a.message, a.signal),
                    missing,
                ),
                Anomaly::Reset { from, to } => (
                    EventKind::CounterReset,
                    format!("{}.{}: counter restarted ({from} then {to})", a.message, a.signal),
                    0,
                ),
                Anomaly::Repeat => (
                    EventKind::CounterRepeat,
                    format!("{}.{}: the same value twice (a duplicated frame?)", a.message, a.signal),
                    0,
                ),
            };
            self.write_event(&Event { data_time: true, time_ns: a.time_ns, kind, bus: Some(bus), text, count })?;
        }
        self.transport_events(bus)
    }

    /// The J1939 transfers of `bus` that did not complete, as events.
    fn transport_events(&mut self, bus: BusId) -> Result<()> {
        let Some(f) = self.file.as_mut() else { return Ok(()) };
        let notices = f.rec.decoder(bus).map(|s| s.take_transport_notices()).unwrap_or_default();
        for n in notices {
            let kind = if n.aborted() { EventKind::TransportAborted } else { EventKind::TransportIncomplete };
            let e =
                Event { data_time: true, time_ns: n.notice.time_ns, kind, bus: Some(bus), text: n.text(), count: 0 };
            self.write_event(&e)?;
        }
        Ok(())
    }

    fn write_event(&mut self, e: &Event) -> Result<()> {
        let mut e = e.clone();
        if self.replay && !e.data_time {
            match self.data_clock_ns {
                Some(t) => e.time_ns = t,
                None => {
                    self.pending.push(e);
                    return Ok(());
                }
            }
        }
        let e = &e;
        let Some(f) = self.file.as_mut() else {
            // Armed for a trigger, between windows: the event goes into the next
            // window's file (the latest ones, if there are very many).
            tracing::info!(kind = %e.kind, text = %e.text, count = e.count, "event");
            if let Some(g) = self.gate.as_mut() {
                if g.events.len() >= MAX_GATED_EVENTS {
                    g.events.remove(0);
                }
                g.events.push(e.clone());
            }
            return Ok(());
        };
        let bus = e.bus.and_then(|b| self.status.bus(b)).map(|s| s.name.clone()).unwrap_or_default();
        f.rec.write_event(e.time_ns, e.kind, &bus, &e.text, e.count).map_err(mcap_err(&f.path, "write event"))?;
        tracing::info!(kind = %e.kind, text = %e.text, count = e.count, "event");
        Ok(())
    }

    /// Close the current file cleanly: finish the summary, flush and fsync.
    fn close(&mut self) -> Result<()> {
        if self.file.is_none() {
            return Ok(());
        }
        // What the closer has in hand first (files end in order), and its news
        // (deletions) into this file while it is open.
        self.closer.wait();
        let news = std::mem::take(&mut *lock(&self.closer.events));
        for e in news {
            self.write_event(&e)?;
        }
        let Some((f, _)) = self.seal()? else {
            return Ok(());
        };
        finish_file(f, self.config.fsync)?;
        self.sync_state = None;
        lock(&self.status.writer).current_file = None;
        Ok(())
    }

    /// Per bus: frames written since the last flush, and those of the last flush
    /// whose fsync has not been seen to succeed.
    fn at_risk(&self) -> Vec<u64> {
        // The last flush's frames are safe once its fsync is seen to have gone well.
        let synced = self.sync_state.as_ref().is_none_or(|s| s.caught_up());
        let unsynced = |b: usize| if synced { 0 } else { self.unsynced.get(b).copied().unwrap_or(0) };
        (0..self.unflushed.len().max(self.unsynced.len()))
            .map(|b| self.unflushed.get(b).copied().unwrap_or(0) + unsynced(b))
            .collect()
    }

    /// The events that end a file (its counters' totals), then the file, taken, with
    /// the frames at risk until it is finished ([`Writer::at_risk`]): what is left is
    /// to finish it ([`finish_file`]).
    fn seal(&mut self) -> Result<Option<(OpenFile, Vec<u64>)>> {
        // J1939 transfers still open end with this file.
        let end_ns = if self.replay { self.data_clock_ns.unwrap_or(0) } else { now_ns() };
        let buses: Vec<BusId> =
            self.file.as_ref().map(|f| f.rec.decoders().map(|(b, _)| b).collect()).unwrap_or_default();
        for bus in buses {
            if let Some(s) = self.file.as_mut().and_then(|f| f.rec.decoder(bus)) {
                s.finish_transport(end_ns);
            }
            self.transport_events(bus)?;
        }
        let mut events = Vec::new();
        if let Some(f) = &self.file {
            for (bus, s) in f.rec.decoders() {
                let t = &s.counter_totals;
                if *t != CounterTotals::default() {
                    let text = format!(
                        "sample counters in this file: {} gaps ({} samples missing), {} resets, {} repeats",
                        t.gaps, t.missing, t.resets, t.repeats
                    );
                    events.push(Event::now(EventKind::CounterSummary, Some(bus), text, t.missing));
                }
            }
            for (bus, s) in f.rec.decoders() {
                if let Some((text, count)) = s.out_of_range_summary() {
                    let text = format!("decoded values outside their DBC range in this file: {text}");
                    events.push(Event::now(EventKind::OutOfRange, Some(bus), text, count));
                }
            }
            for (bus, s) in f.rec.decoders().filter(|(_, s)| s.unknown > 0) {
                let text = format!(
                    "{} frames in this file have ids that {} does not define; they are in the raw channel only",
                    s.unknown,
                    s.dbc_name()
                );
                events.push(Event::now(EventKind::UnknownIds, Some(bus), text, s.unknown));
            }
        }
        for e in events {
            self.write_event(&e)?;
        }
        self.counter_events = 0;
        self.time_events = 0;
        let Some(f) = self.file.take() else { return Ok(None) };
        let at_risk = self.at_risk();
        self.unflushed.iter_mut().for_each(|n| *n = 0);
        self.unsynced.iter_mut().for_each(|n| *n = 0);
        Ok(Some((f, at_risk)))
    }

    /// End the open chunk so everything so far is readable after a crash.
    fn flush(&mut self) -> Result<()> {
        if let Some(f) = self.file.as_mut() {
            f.rec.flush().map_err(mcap_err(&f.path, "flush"))?;
        }
        // Flushed, and (with fsync = "flush") being synced: at risk until the next
        // flush says that sync went well.
        let flushed = std::mem::take(&mut self.unflushed);
        if self.sync_state.as_ref().is_none_or(|s| s.caught_up()) {
            self.unsynced = flushed;
        } else {
            // The earlier flush's fsync is still running (or failed): both at risk.
            if self.unsynced.len() < flushed.len() {
                self.unsynced.resize(flushed.len(), 0);
            }
            self.unsynced.iter_mut().zip(flushed).for_each(|(a, b)| *a += b);
        }
        Ok(())
    }

    fn rotate(&mut self, reason: &str) -> Result<()> {
        let old = self.file.as_ref().map(|f| f.path.clone());
        let next_index = self.file_index + 1;
        self.write_event(&Event::now(EventKind::Split, None, format!("{reason}: continues in file {next_index}"), 0))?;
        // The old file is finished (its last chunks, the summary, the fsync) on the
        // closer's thread, while this one goes back to its queue.
        if let Some((f, at_risk)) = self.seal()? {
            self.closer.close(Closing {
                file: f,
                fsync: self.config.fsync,
                status: self.status.clone(),
                at_risk,
                timed: self.closes.clone(),
            });
            // A file is complete: the folder may be over its limits.
            if let Some(l) = self.retention_limits() {
                self.closer.send(Job::Retain(l, self.status.clone()));
                self.retained = Some(Instant::now());
            }
        }
        let text = format!("{reason}: continued from {}", old.map(|p| p.display().to_string()).unwrap_or_default());
        self.open(Some(Event::now(EventKind::Split, None, text, 0)))
    }

    fn needs_rotation(&self) -> Option<&'static str> {
        if self.target_file.is_some() {
            return None;
        }
        let f = self.file.as_ref()?;
        let bytes = f.rec.bytes_estimate();
        if self.config.rotate_bytes.is_some_and(|max| bytes >= max) {
            return Some("rotation by size");
        }
        if self.config.rotate_duration().is_some_and(|max| f.opened.elapsed() >= max) {
            return Some("rotation by duration");
        }
        None
    }

    /// Once per tick: frame rates, file size, and events for new drops.
    fn tick(&mut self, dt: Duration, last_written: &mut Vec<u64>) -> Result<()> {
        let buses = self.status.buses();
        if self.reported.len() < buses.len() {
            self.reported.resize(buses.len(), (0, 0));
            last_written.resize(buses.len(), 0);
        }
        let mut events = Vec::new();
        for (i, b) in buses.iter().enumerate() {
            let frames = b.frames.load(Relaxed);
            let rate = (frames - last_written[i].min(frames)) as f64 / dt.as_secs_f64().max(1e-9);
            b.rate_bits.store(rate.to_bits(), Relaxed);
            last_written[i] = frames;
            let (dropped, lost) = (b.dropped.load(Relaxed), b.lost_upstream.load(Relaxed));
            let (rd, rl) = self.reported[i];
            if dropped > rd {
                let why = if self.retry.is_some() || !lock(&self.status.writer).resumed_errors.is_empty() {
                    "the writer fell behind or could not write"
                } else {
                    "the writer fell behind"
                };
                let text = format!("{} frames dropped: {why} (total {dropped})", dropped - rd);
                events.push(Event::now(EventKind::Drops, Some(i as BusId), text, dropped - rd));
            }
            if lost > rl {
                let text = format!("{} frames lost in the socket receive queue (total {lost})", lost - rl);
                events.push(Event::now(EventKind::KernelDrops, Some(i as BusId), text, lost - rl));
            }
            self.reported[i] = (dropped, lost);
        }
        for e in events {
            tracing::warn!(text = %e.text, "frames lost");
            self.write_event(&e)?;
        }
        if let Some(f) = &self.file {
            lock(&self.status.writer).current_file_bytes = f.mcap_len();
        }
        if self.retention.is_none() {
            self.retention = self.retention_limits();
        }
        if let Some(l) = &self.retention
            && self.retained.is_none_or(|t| t.elapsed() >= Duration::from_secs(5))
        {
            self.closer.send(Job::Retain(l.clone(), self.status.clone()));
            self.retained = Some(Instant::now());
        }
        let deletions = std::mem::take(&mut *lock(&self.closer.events));
        for e in deletions {
            self.write_event(&e)?;
        }
        self.tick_health(dt)?;
        if !self.replay
            && let Some(step) = self.steps.look()
        {
            let (dir, by) = if step > 0 { ("forward", step as u64) } else { ("back", step.unsigned_abs()) };
            let text = format!(
                "this machine's clock stepped {dir} by {} (NTP or a manual change): frames stamped by the kernel \
                 before and after it are on different timelines",
                crate::clock::span_text(by)
            );
            tracing::warn!("{text}");
            self.write_event(&Event::now(EventKind::ClockStep, None, text, by / 1_000_000))?;
        }
        let rate = self.batches_since_tick as f64 / dt.as_secs_f64().max(1e-9);
        self.batches_since_tick = 0;
        self.queue.batches_per_s = rate;
        self.queue.holds_s = (rate > 0.0).then(|| self.queue.capacity_batches as f64 / rate);
        Ok(())
    }

    fn publish_stalls(&self) {
        let mut s = self.stalls.snapshot(self.queue);
        s.fsync = lock(&self.fsyncs).timings();
        s.close = lock(&self.closes).timings();
        lock(&self.status.writer).stalls = s;
    }

    /// The frames' times: going backwards within the bus, or implausible (before 2000,
    /// more than a day ahead of this machine). Events, stamped with the frame's time;
    /// the frames are written as stamped.
    fn watch_time(&mut self, bus: BusId, frames: &[Frame]) -> Result<()> {
        use crate::clock::{TimeFinding, span_text};
        let b = bus as usize;
        if self.times.len() <= b {
            self.times.resize_with(b + 1, Default::default);
        }
        let mut found = Vec::new();
        self.times[b].feed(frames, now_ns(), &mut found);
        if found.is_empty() {
            return Ok(());
        }
        let name = self.status.bus(bus).map(|s| s.name.clone()).unwrap_or_default();
        for f in found {
            let (kind, time_ns, text, count) = match f {
                TimeFinding::Backwards { time_ns, previous_ns } => {
                    if self.time_events >= MAX_TIME_EVENTS {
                        continue;
                    }
                    self.time_events += 1;
                    let back = previous_ns - time_ns;
                    let text = format!(
                        "{name}: a frame stamped {} before the frame ahead of it ({}, then {}); time went backwards on \
                         this bus (a clock step, or a source that merges clocks)",
                        span_text(back),
                        recording::time::utc_text(previous_ns),
                        recording::time::utc_text(time_ns)
                    );
                    (EventKind::TimeBackwards, time_ns, text, back / 1_000_000)
                }
                TimeFinding::Implausible { time_ns, before_2000 } => {
                    let when =
                        if before_2000 { "before 2000" } else { "more than a day ahead of this machine's clock" };
                    let text = format!(
                        "{name}: frames stamped {when} ({}): the source's clock is not set? They are recorded as \
                         stamped",
                        recording::time::utc_text(time_ns)
                    );
                    (EventKind::TimeImplausible, time_ns, text, 0)
                }
                TimeFinding::PlausibleAgain { time_ns, frames } => {
                    let text = format!("{name}: plausible stamps again after {frames} implausible ones");
                    (EventKind::TimeImplausible, time_ns, text, frames)
                }
            };
            tracing::warn!("{text}");
            self.write_event(&Event { data_time: true, time_ns, kind, bus: Some(bus), text, count })?;
        }
        Ok(())
    }

    /// Bus health from frames just taken: error-state changes and returning messages
    /// are events at once.
    fn watch_health(&mut self, bus: BusId, frames: &[Frame]) -> Result<()> {
        let b = bus as usize;
        if self.health.len() <= b {
            self.health.resize_with(b + 1, || None);
        }
        if self.health[b].is_none() {
            let stats = self.status.bus(bus);
            let bitrate = stats.as_ref().map(|s| s.bitrate.load(Relaxed)).filter(|r| *r > 0);
            let dbc = stats.as_ref().and_then(|s| s.dbc.clone());
            self.health[b] = Some(crate::health::BusHealth::new(bitrate, dbc.as_deref()));
        }
        let mut changes = Vec::new();
        if let Some(h) = self.health[b].as_mut() {
            h.feed(frames, &mut changes);
        }
        let at = frames.last().map(|f| f.time_ns);
        self.health_events(bus, changes, at)
    }

    /// What the health watch found, as events (stamped on the frames' clock).
    fn health_events(&mut self, bus: BusId, changes: Vec<crate::health::Change>, at: Option<u64>) -> Result<()> {
        use crate::health::Change;
        let name = self.status.bus(bus).map(|s| s.name.clone()).unwrap_or_default();
        for c in changes {
            let (kind, text, count) = match c {
                Change::Timeout { message, cycle_ms, missing_ms } => (
                    EventKind::Timeout,
                    format!("{name}: {message} missing for {missing_ms:.0} ms, over three of its {cycle_ms} ms cycles"),
                    missing_ms as u64,
                ),
                Change::Back { message, gap_ms } => (
                    EventKind::TimeoutEnd,
                    format!("{name}: {message} received again after {gap_ms:.0} ms"),
                    gap_ms as u64,
                ),
                Change::ErrorState { from, to } => {
                    (EventKind::ErrorState, format!("{name}: the controller went from error {from} to {to}"), 0)
                }
            };
            tracing::warn!("{text}");
            let time_ns = at.unwrap_or_else(now_ns);
            self.write_event(&Event { data_time: true, time_ns, kind, bus: Some(bus), text, count })?;
        }
        Ok(())
    }

    /// Every bus's health at the tick: the load, the timeouts; then into the status.
    fn tick_health(&mut self, dt: Duration) -> Result<()> {
        // On the frames' clock: a replay's time is the log's.
        let now = if self.replay { self.data_clock_ns.unwrap_or(0) } else { now_ns() };
        let mut found = Vec::new();
        let mut snapshots = Vec::new();
        for (b, h) in self.health.iter_mut().enumerate() {
            let Some(h) = h else { continue };
            let mut changes = Vec::new();
            h.tick(now, dt.as_secs_f64(), &mut changes);
            found.push((b as BusId, changes));
            let name = self.status.bus(b as BusId).map(|s| s.name.clone()).unwrap_or_default();
            snapshots.push(h.snapshot(&name));
        }
        *lock(&self.status.health) = snapshots;
        for (bus, changes) in found {
            self.health_events(bus, changes, Some(now))?;
        }
        Ok(())
    }

    /// Time one turn of the loop took away from the queue: into the figures, and a
    /// `stall` event when it was more than half of what the queue holds.
    fn timed(&mut self, parts: [(crate::stall::Work, Duration); 3]) -> Result<()> {
        let total: Duration = parts.iter().map(|p| p.1).sum();
        let (work, _) = parts.iter().copied().max_by_key(|p| p.1).expect("three parts");
        let half = self.queue.holds_s.map(|h| Duration::from_secs_f64(h / 2.0));
        if self.stalls.record(total, work, now_ns(), half) {
            let text = format!(
                "the writer was away from its queue for {:.3} s ({}), more than half of the {:.1} s the queue \
                 holds at {:.0} batches/s; frames drop if it is away for all of it",
                total.as_secs_f64(),
                work.as_str(),
                self.queue.holds_s.unwrap_or(0.0),
                self.queue.batches_per_s
            );
            tracing::warn!("{text}");
            self.write_event(&Event::now(EventKind::Stall, None, text, total.as_millis() as u64))?;
        }
        Ok(())
    }

    /// Count frames that could not be written after a failure, so nothing is lost silently.
    fn count_unwritten(&self, msg: &WriterMsg) {
        if let WriterMsg::Frames { bus, frames } = msg
            && let Some(s) = self.status.bus(*bus)
        {
            s.dropped.fetch_add(frames.len() as u64, Relaxed);
        }
    }

    fn fail(&mut self, e: &DaqError) {
        let retry = self.config.resume_after_error();
        match retry {
            Some(d) => tracing::error!(
                "{e}; writing paused (frames count as dropped), a new file is tried every {:.1} s; the file so far \
                 stays recoverable with `bellows recover`",
                d.as_secs_f64()
            ),
            None => tracing::error!("{e}; recording stopped, the file so far stays recoverable with `bellows recover`"),
        }
        lock(&self.status.writer).error = Some(e.to_string());
        self.failed = true;
        self.retry = retry.map(|d| (Instant::now() + d, e.to_string()));
        // What was written since the last flush may not have reached the disk, nor
        // what the last flush handed to an fsync that has not said it went well.
        for (bus, n) in self.at_risk().into_iter().enumerate() {
            if let Some(s) = self.status.bus(bus as BusId) {
                s.unflushed_at_error.fetch_add(n, Relaxed);
            }
        }
        self.unflushed.iter_mut().for_each(|n| *n = 0);
        self.unsynced.iter_mut().for_each(|n| *n = 0);
        // Leave the file as it is: everything up to the last flush is intact and
        // recoverable. Finishing would append to a file that just failed to write.
        if let Some(f) = self.file.take() {
            drop(f.rec.into_inner());
        }
        if let Some(g) = self.gate.as_mut() {
            g.window = None;
        }
    }

    /// After a write error: open a new file and flush its header at once, so a disk
    /// that is still full fails here, not later with frames in the buffer.
    fn try_resume(&mut self, error: &str) {
        if self.gate.is_some() {
            // Armed for a trigger: the next crossing opens the next file.
            tracing::warn!("writing again at the next trigger after: {error}");
            lock(&self.status.writer).resumed_errors.push(error.to_string());
            lock(&self.status.writer).error = None;
            self.failed = false;
            self.retry = None;
            return;
        }
        let text = format!("writing again after: {error}; frames that arrived meanwhile are counted as dropped");
        let event = Event::now(EventKind::Resumed, None, text, 0);
        let opened = self.open(Some(event)).and_then(|_| self.flush());
        match opened {
            Ok(()) => {
                tracing::warn!("writing again after: {error}");
                let mut w = lock(&self.status.writer);
                w.error = None;
                w.resumed_errors.push(error.to_string());
                drop(w);
                self.failed = false;
                self.retry = None;
            }
            Err(e) => {
                // The new file holds no frames; leave no empty file behind.
                if let Some(f) = self.file.take() {
                    let path = f.path.clone();
                    drop(f.rec.into_inner());
                    let _ = std::fs::remove_file(&path);
                    lock(&self.status.writer).files.retain(|p| *p != path);
                }
                let d = self.config.resume_after_error().unwrap_or(Duration::from_secs(1));
                tracing::debug!("still cannot write: {e}");
                self.retry = Some((Instant::now() + d, error.to_string()));
            }
        }
    }

    /// Open the first file, in the caller's thread, so a recorder that cannot create
    /// its output fails before any source starts.
    pub fn start(&mut self, start: Event) -> Result<()> {
        if let Some(g) = self.gate.as_mut() {
            // Armed: the first file opens at the first crossing. The output directory
            // is made now, so a path that cannot be written fails before anything runs.
            g.events.push(start);
            let dir = &self.config.dir;
            return std::fs::create_dir_all(dir).map_err(|e| DaqError::io(dir, "cannot create output directory", e));
        }
        self.open(Some(start)).inspect_err(|e| lock(&self.status.writer).error = Some(e.to_string()))
    }

    /// The thread body, after [`Writer::start`].
    pub fn run(mut self, rx: Receiver<WriterMsg>) -> Result<()> {
        let interval = self.config.flush_interval();
        let mut next_flush = Instant::now() + interval;
        let mut last_tick = Instant::now();
        let mut last_frames = Vec::new();
        let mut first_error = None;
        loop {
            let wait = next_flush.saturating_duration_since(Instant::now());
            let msg = match rx.recv_timeout(wait) {
                Ok(m) => Some(m),
                Err(RecvTimeoutError::Timeout) => None,
                Err(RecvTimeoutError::Disconnected) => Some(WriterMsg::Stop),
            };
            self.status.writer_alive_ns.store(now_ns(), Relaxed);
            // The queue as the writer comes back to it: what waited, and this message.
            self.queue.peak_batches = self.queue.peak_batches.max(rx.len() + usize::from(msg.is_some()));
            let began = Instant::now();
            use crate::stall::Work;
            let work = match &msg {
                Some(WriterMsg::Frames { .. }) => {
                    self.batches_since_tick += 1;
                    Work::Frames
                }
                Some(WriterMsg::Split) => Work::Rotation,
                _ => Work::Event,
            };
            if self.failed {
                match msg {
                    Some(WriterMsg::Stop) => break,
                    Some(m) => self.count_unwritten(&m),
                    None => {}
                }
                next_flush = Instant::now() + interval;
                if let Some((at, error)) = self.retry.clone()
                    && Instant::now() >= at
                {
                    self.try_resume(&error);
                    if !self.failed {
                        first_error = None;
                    }
                }
                continue;
            }
            let result = match msg {
                Some(WriterMsg::Frames { bus, frames }) => self.take_frames(bus, &frames).inspect_err(|_| {
                    self.count_unwritten(&WriterMsg::Frames { bus, frames });
                }),
                Some(WriterMsg::Event(e)) => self.write_event(&e),
                Some(WriterMsg::Split) if self.file.is_none() => {
                    tracing::info!("split requested while armed for a trigger: no file is open");
                    Ok(())
                }
                Some(WriterMsg::Split) => self.rotate("split requested"),
                Some(WriterMsg::Stop) => {
                    if self.data_clock_ns.is_none() {
                        // A replay that delivered nothing: its events keep wall-clock time.
                        self.replay = false;
                        for e in std::mem::take(&mut self.pending) {
                            if let Err(err) = self.write_event(&e) {
                                tracing::error!("{err}");
                            }
                        }
                    }
                    let r = self.write_event(&Event::now(EventKind::Stop, None, "recording stopped", 0));
                    let r = r.and_then(|_| {
                        let dt = last_tick.elapsed();
                        self.tick(dt, &mut last_frames)
                    });
                    let r = r.and_then(|_| self.close());
                    if let Err(e) = r {
                        self.fail(&e);
                        first_error.get_or_insert(e);
                    }
                    break;
                }
                None => Ok(()),
            };
            let handled = began.elapsed();
            let (mut flushed, mut rotated) = (Duration::ZERO, Duration::ZERO);
            let result = result.and_then(|_| {
                if Instant::now() >= next_flush {
                    let t = Instant::now();
                    let dt = last_tick.elapsed();
                    last_tick = Instant::now();
                    next_flush = Instant::now() + interval;
                    self.tick(dt, &mut last_frames)?;
                    self.flush()?;
                    flushed = t.elapsed();
                }
                let t = Instant::now();
                let r = match self.needs_rotation() {
                    Some(reason) => self.rotate(reason),
                    None => Ok(()),
                };
                rotated = t.elapsed();
                r
            });
            let result =
                result.and_then(|_| self.timed([(work, handled), (Work::Flush, flushed), (Work::Rotation, rotated)]));
            if let Err(e) = result {
                self.fail(&e);
                first_error.get_or_insert(e);
            }
            if let Some(h) = &self.live {
                h.publish();
            }
            if self.published.elapsed() >= Duration::from_millis(200) {
                self.monitor.publish(&self.status);
                self.publish_stalls();
                self.published = Instant::now();
            }
        }
        // Rotated files the closer still has (after a failure, or while armed for a
        // trigger, no close waited for them): finished before the run ends.
        self.closer.wait();
        self.monitor.publish(&self.status);
        self.publish_stalls();
        match first_error {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

/// Finish `f`: its last chunks, the summary and footer, the buffer, the fsync
/// thread's last sync, and with `fsync` other than `none` a full fsync.
fn finish_file(f: OpenFile, fsync: Fsync) -> Result<()> {
    let OpenFile { mut rec, path, .. } = f;
    rec.finish().map_err(mcap_err(&path, "finish"))?;
    let FileOut { mut inner, sync } = rec.into_inner();
    inner.flush().map_err(|e| DaqError::io(&path, "cannot flush", e))?;
    if let Some(s) = sync {
        s.stop().map_err(|e| DaqError::io(&path, "cannot fsync", e))?;
    }
    if fsync != Fsync::None {
        inner.file().sync_all().map_err(|e| DaqError::io(&path, "cannot fsync", e))?;
    }
    Ok(())
}

/// Rotated files finished on a thread of their own: finishing writes the last chunks
/// and the summary and fsyncs them, which on a busy disk takes seconds that the
/// writer thread must spend at its queue. One file at a time, in order; a file that
/// cannot be finished is an error in the log and the run summary, and the frames of
/// its last flush interval count as at risk (`unflushed_at_error`); `bellows recover`
/// rebuilds its summary. The same thread keeps the folder within `max_total_bytes`
/// and `min_free_bytes` ([`crate::retention`]): deleting a large file takes time too.
#[derive(Default)]
struct Closer {
    tx: Option<crossbeam_channel::Sender<Job>>,
    thread: Option<std::thread::JoinHandle<()>>,
    /// This run's files that are finished, oldest first (what retention may delete).
    finished: Arc<std::sync::Mutex<Vec<PathBuf>>>,
    /// Events of the closer's thread for the writer to write (deletions).
    events: Arc<std::sync::Mutex<Vec<Event>>>,
}

/// Work for the closer's thread.
enum Job {
    // Boxed: a file being closed is large, and jobs wait in the channel.
    Close(Box<Closing>),
    Retain(crate::retention::Limits, Arc<Status>),
}

/// A file for the closer, with what it needs to report a failure.
struct Closing {
    file: OpenFile,
    fsync: Fsync,
    status: Arc<Status>,
    at_risk: Vec<u64>,
    timed: Arc<std::sync::Mutex<crate::stall::Stalls>>,
}

impl Closing {
    /// Finish the file; whether it went well.
    fn finish(self) -> Option<PathBuf> {
        let path = self.file.path.clone();
        let t = Instant::now();
        let r = finish_file(self.file, self.fsync);
        lock(&self.timed).record(t.elapsed(), crate::stall::Work::Rotation, now_ns(), None);
        match r {
            Ok(()) => Some(path),
            Err(e) => {
                tracing::error!("{e}; `bellows recover {}` rebuilds the file's summary", path.display());
                for (bus, n) in self.at_risk.into_iter().enumerate() {
                    if let Some(s) = self.status.bus(bus as BusId) {
                        s.unflushed_at_error.fetch_add(n, Relaxed);
                    }
                }
                lock(&self.status.writer).close_errors.push(e.to_string());
                None
            }
        }
    }
}

/// Keep the folder within its limits: delete, and tell the writer (events) and the
/// status; a warning when the limits cannot be met, once until it changes.
fn retain(
    limits: &crate::retention::Limits,
    status: &Status,
    finished: &std::sync::Mutex<Vec<PathBuf>>,
    events: &std::sync::Mutex<Vec<Event>>,
    warned: &mut Option<String>,
) {
    let done = lock(finished).clone();
    let ours = lock(&status.writer).files.clone();
    let (gone, warning) = limits.apply(&done, &ours);
    for d in gone {
        let text = format!("deleted {} ({} bytes): {}", d.path.display(), d.bytes, d.why);
        tracing::warn!("{text}");
        lock(finished).retain(|p| *p != d.path);
        {
            let mut w = lock(&status.writer);
            w.files.retain(|p| *p != d.path);
            w.deleted.push(d.path.clone());
        }
        lock(events).push(Event::now(EventKind::Deleted, None, text, d.bytes));
    }
    if warning != *warned {
        if let Some(w) = &warning {
            tracing::warn!("{w}");
        }
        *warned = warning;
    }
}

impl Closer {
    fn send(&mut self, job: Job) {
        if self.tx.is_none() {
            let (tx, rx) = crossbeam_channel::unbounded::<Job>();
            let (finished, events) = (self.finished.clone(), self.events.clone());
            let spawned = std::thread::Builder::new().name("closer".into()).spawn(move || {
                let mut warned = None;
                for job in rx {
                    match job {
                        Job::Close(c) => {
                            if let Some(p) = (*c).finish() {
                                lock(&finished).push(p);
                            }
                        }
                        Job::Retain(limits, status) => retain(&limits, &status, &finished, &events, &mut warned),
                    }
                }
            });
            match spawned {
                Ok(t) => {
                    self.tx = Some(tx);
                    self.thread = Some(t);
                }
                Err(e) => {
                    tracing::warn!("cannot start the closer thread ({e}); finishing files on the writer's");
                    return self.inline(job);
                }
            }
        }
        if let Some(tx) = &self.tx
            && let Err(crossbeam_channel::SendError(job)) = tx.send(job)
        {
            self.inline(job);
        }
    }

    /// A job on the caller's thread, when the closer's cannot take it.
    fn inline(&self, job: Job) {
        match job {
            Job::Close(c) => {
                if let Some(p) = (*c).finish() {
                    lock(&self.finished).push(p);
                }
            }
            Job::Retain(limits, status) => retain(&limits, &status, &self.finished, &self.events, &mut None),
        }
    }

    fn close(&mut self, c: Closing) {
        self.send(Job::Close(Box::new(c)));
    }

    /// Wait until every job handed over is done (the thread starts again on the next).
    fn wait(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl OpenFile {
    /// Size of the file once the buffer is flushed.
    fn mcap_len(&self) -> u64 {
        self.rec.bytes_written()
    }
}
