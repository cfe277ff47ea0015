//! Live counters shared by the source threads, the writer and the control API.
//!
//! Sources and the writer only touch atomics here on their hot paths; the mutexes are
//! taken once per batch or per second.

use std::path::PathBuf;
use std::sync::atomic::{AtomicU64, Ordering::Relaxed};
use std::sync::{Arc, Mutex};

use serde::Serialize;

use crate::source::BusId;

/// Counters of one bus.
#[derive(Debug, Default)]
pub struct BusStats {
    /// The bus's name.
    pub name: String,
    /// The source it comes from (`socketcan:can0`).
    pub source: String,
    /// The clock the source stamps its frames from.
    pub clock: Option<recording::layout::signals::Clock>,
    /// Frames received from the source.
    pub frames: AtomicU64,
    /// Error frames among them.
    pub error_frames: AtomicU64,
    /// Frames the recorder could not queue because the writer was behind.
    pub dropped: AtomicU64,
    /// Frames lost before they reached us (kernel socket overflow).
    pub lost_upstream: AtomicU64,
    /// Frames written to MCAP.
    pub written: AtomicU64,
    /// Frames written (and counted in `written`) after the last successful flush of a
    /// file whose writing then failed: they may be missing from it, or `bellows
    /// recover` may find them in a chunk that reached the disk. The bound on a loss.
    pub unflushed_at_error: AtomicU64,
    /// Receive time of the last frame, ns since the epoch.
    pub last_frame_ns: AtomicU64,
    /// Frames per second over the last writer tick, as f64 bits.
    pub rate_bits: AtomicU64,
    /// `recording`, or why the source is not delivering.
    pub state: Mutex<String>,
    /// The bus's DBC, when it has one: the writer adds decoded channels.
    pub dbc: Option<Arc<recording::dbc::Database>>,
    /// Frames whose id the DBC does not define (kept in the raw channel only).
    pub unknown_ids: AtomicU64,
    /// The configured bitrate, bit/s; 0 when not given.
    pub bitrate: std::sync::atomic::AtomicU32,
}

/// What the writer reports.
#[derive(Debug, Default, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct WriterStatus {
    /// The file being written.
    pub current_file: Option<PathBuf>,
    /// Its size so far, bytes.
    pub current_file_bytes: u64,
    /// Every file of the run, in order.
    pub files: Vec<PathBuf>,
    /// The writer's error, while it cannot write.
    pub error: Option<String>,
    /// Write errors the writer came back from (with `resume_after_error_s`), oldest
    /// first.
    pub resumed_errors: Vec<String>,
    /// How long the writer was away from its queue at a time, and the queue.
    #[serde(default)]
    pub stalls: crate::stall::StallStats,
    /// Rotated files that could not be finished (their summary is missing; `bellows
    /// recover` rebuilds it).
    #[serde(default)]
    pub close_errors: Vec<String>,
    /// Recordings deleted to keep within `max_total_bytes` / `min_free_bytes` (this
    /// run's leave `files` then).
    #[serde(default)]
    pub deleted: Vec<PathBuf>,
}

/// Everything `bellows ctl status` shows.
#[derive(Debug, Default)]
pub struct Status {
    buses: Mutex<Vec<Arc<BusStats>>>,
    /// The writer's state.
    pub writer: Mutex<WriterStatus>,
    /// When the recorder started, ns since the epoch.
    pub started_ns: AtomicU64,
    /// The live view, when it runs.
    pub live: std::sync::OnceLock<Arc<crate::live::Hub>>,
    /// Every decoded signal's latest, smallest and largest value (the writer's
    /// monitor copies them here a few times a second).
    pub signals: Mutex<Vec<crate::monitor::SignalValue>>,
    /// Bumped by `ctl reset-stats`: the monitor starts the minima and maxima again.
    pub reset_generation: AtomicU64,
    /// Per bus: load, error state and errors, and the messages' cycle times (the
    /// writer's health watch copies them here every tick).
    pub health: Mutex<Vec<crate::health::HealthSnapshot>>,
    /// When the writer last came round its loop (took a message or its flush timer),
    /// ns since the epoch: the service watchdog is fed only while this moves.
    pub writer_alive_ns: AtomicU64,
}

/// A snapshot of one bus for status output.
#[derive(Debug, Clone, Serialize, serde::Deserialize, PartialEq)]
pub struct BusSnapshot {
    /// The bus's name.
    pub name: String,
    /// The source it comes from.
    pub source: String,
    /// `recording`, or why the source is not delivering.
    pub state: String,
    /// Frames received.
    pub frames: u64,
    /// Frames per second over the last second.
    pub frames_per_s: f64,
    /// Error frames among them.
    pub error_frames: u64,
    /// Frames dropped because the writer was behind.
    pub dropped: u64,
    /// Frames lost before they reached us (kernel queue).
    pub lost_upstream: u64,
    /// Frames written.
    pub written: u64,
    /// Written after the last flush of a file that then failed: at risk.
    pub unflushed_at_error: u64,
    /// Receive time of the last frame, ns since the epoch.
    pub last_frame_ns: u64,
    /// Frames with ids the bus's DBC does not define.
    pub unknown_ids: u64,
}

impl Status {
    /// The id of the bus called `name`, registering it (for `source`) if new.
    pub fn open_bus(
        &self,
        name: &str,
        source: &str,
        clock: Option<recording::layout::signals::Clock>,
        dbc: Option<Arc<recording::dbc::Database>>,
    ) -> BusId {
        let mut buses = lock(&self.buses);
        if let Some(i) = buses.iter().position(|b| b.name == name) {
            return i as BusId;
        }
        buses.push(Arc::new(BusStats {
            name: name.to_string(),
            source: source.to_string(),
            clock,
            state: Mutex::new("recording".into()),
            dbc,
            ..BusStats::default()
        }));
        (buses.len() - 1) as BusId
    }

    /// The counters of bus `id`.
    pub fn bus(&self, id: BusId) -> Option<Arc<BusStats>> {
        lock(&self.buses).get(id as usize).cloned()
    }

    /// Every bus's counters.
    pub fn buses(&self) -> Vec<Arc<BusStats>> {
        lock(&self.buses).clone()
    }

    /// Every bus's counters, copied for `ctl status`.
    pub fn snapshot(&self) -> Vec<BusSnapshot> {
        self.buses()
            .iter()
            .map(|b| BusSnapshot {
                name: b.name.clone(),
                source: b.source.clone(),
                state: lock(&b.state).clone(),
                frames: b.frames.load(Relaxed),
                frames_per_s: f64::from_bits(b.rate_bits.load(Relaxed)),
                error_frames: b.error_frames.load(Relaxed),
                dropped: b.dropped.load(Relaxed),
                lost_upstream: b.lost_upstream.load(Relaxed),
                written: b.written.load(Relaxed),
                unflushed_at_error: b.unflushed_at_error.load(Relaxed),
                last_frame_ns: b.last_frame_ns.load(Relaxed),
                unknown_ids: b.unknown_ids.load(Relaxed),
            })
            .collect()
    }
}

/// Lock, recovering the data if another thread panicked while holding it: counters
/// stay meaningful and a status request must never take the recorder down.
pub fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}
