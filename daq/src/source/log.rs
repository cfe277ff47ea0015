//! A CAN log replayed as a source: any format of [`canlog::FORMATS`], as fast as it
//! parses (an import) or paced by its own time stamps (`realtime`, standing in for a
//! live bus). The format's reader does the parsing; this module only opens the file and
//! paces, so every format can be paced and a new format needs nothing here.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use canlog::{LogFormat, Sink};
use recording::frame::{BusId, Frame};
use recording::layout::EventKind;
use recording::shutdown::Shutdown;

use super::{End, Output, Source};
use crate::error::Result;

/// A log to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct LogConfig {
    /// Its format (the config's `kind`, or told from the file name).
    pub format: LogFormat,
    /// The log (gzip-compressed when its name ends in `.gz`).
    pub path: PathBuf,
    /// Record every frame under this bus name instead of the log's own channels.
    pub bus: Option<String>,
    /// Pace the replay by the log's time stamps.
    pub realtime: bool,
    /// DBC to decode the frames with (and attach to the recording).
    pub dbc: Option<PathBuf>,
}

impl LogConfig {
    /// A log of `format` at `path`, replayed as fast as it parses, not decoded.
    pub fn new(format: LogFormat, path: impl Into<PathBuf>) -> LogConfig {
        LogConfig { format, path: path.into(), bus: None, realtime: false, dbc: None }
    }

    /// The log at `path` in the format `format` says, else the one its name says.
    pub fn of(path: &Path, format: Option<LogFormat>) -> Result<LogConfig> {
        Ok(LogConfig::new(LogFormat::of(path, format)?, path))
    }
}

/// Replays a log.
#[derive(Debug)]
pub struct LogSource {
    config: LogConfig,
}

impl LogSource {
    /// The source for `config`.
    pub fn new(config: LogConfig) -> Self {
        LogSource { config }
    }
}

impl Source for LogSource {
    fn describe(&self) -> String {
        format!("{}:{}", self.config.format.name(), self.config.path.display())
    }

    fn is_live(&self) -> bool {
        false
    }

    fn clock(&self) -> super::Clock {
        super::Clock::Log
    }

    fn is_paced(&self) -> bool {
        self.config.realtime
    }

    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let c = &self.config;
        let end = if c.realtime {
            let mut paced = Paced { out, shutdown, start: None, stopped: false };
            c.format.read(&c.path, c.bus.as_deref(), &mut paced, shutdown)?
        } else {
            c.format.read(&c.path, c.bus.as_deref(), &mut Plain(out), shutdown)?
        };
        Ok(end)
    }
}

/// The output as a log reader's sink, unpaced.
struct Plain<'a>(&'a mut dyn Output);

impl Sink for Plain<'_> {
    fn open_bus(&mut self, name: &str) -> BusId {
        self.0.open_bus(name)
    }
    fn frame(&mut self, bus: BusId, frame: &Frame) {
        self.0.frame(bus, frame);
    }
    fn event(&mut self, kind: EventKind, bus: Option<BusId>, text: &str, count: u64) {
        self.0.event(kind, bus, text, count);
    }
    fn flush(&mut self) {
        self.0.flush();
    }
}

/// The output, with every frame held back until its time: the log's first frame goes
/// out at once, each later one as long after it as the log says. Once shutdown is
/// requested the frames still coming (until the reader sees the request) are not
/// passed on: they lie after the stop.
struct Paced<'a> {
    out: &'a mut dyn Output,
    shutdown: &'a Shutdown,
    /// The first frame's time in the log and when it went out.
    start: Option<(u64, Instant)>,
    stopped: bool,
}

impl Sink for Paced<'_> {
    fn open_bus(&mut self, name: &str) -> BusId {
        self.out.open_bus(name)
    }

    fn frame(&mut self, bus: BusId, frame: &Frame) {
        if self.stopped {
            return;
        }
        let (t0, start) = *self.start.get_or_insert((frame.time_ns, Instant::now()));
        let due = Duration::from_nanos(frame.time_ns.saturating_sub(t0));
        let elapsed = start.elapsed();
        if due > elapsed {
            self.out.flush();
            if self.shutdown.sleep(due - elapsed) {
                self.stopped = true;
                return;
            }
        }
        self.out.frame(bus, frame);
    }

    fn event(&mut self, kind: EventKind, bus: Option<BusId>, text: &str, count: u64) {
        if !self.stopped {
            self.out.event(kind, bus, text, count);
        }
    }

    fn flush(&mut self) {
        self.out.flush();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::source::Collect;

    /// Every format can be paced: an ASC log of three frames 150 ms apart takes 300
    /// ms paced and none unpaced, and gives the same frames either way.
    #[test]
    fn any_format_is_paced_by_its_time_stamps() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.asc");
        std::fs::write(
            &path,
            "base hex  timestamps absolute\nBegin Triggerblock Mon Dec 14 00:00:00.0 2026\n 0.000 1 123 Rx d 1 01\n 0.150 1 123 Rx d 1 02\n 0.300 2 123 Rx d 1 03\nEnd TriggerBlock\n",
        )
        .unwrap();
        let mut config = LogConfig::of(&path, None).unwrap();
        assert_eq!(config.format.name(), "asc");
        let run = |config: &LogConfig| {
            let mut out = Collect::default();
            let t = Instant::now();
            assert_eq!(LogSource::new(config.clone()).run(&mut out, &Shutdown::new()).unwrap(), End::Exhausted);
            (t.elapsed(), out)
        };
        let (fast, a) = run(&config);
        config.realtime = true;
        let (paced, b) = run(&config);
        assert!(fast < Duration::from_millis(100), "{fast:?}");
        assert!(paced >= Duration::from_millis(300), "{paced:?}");
        assert_eq!((a.frames.len(), a.buses.clone()), (3, vec!["can0".to_string(), "can1".to_string()]));
        assert_eq!(a.frames, b.frames);
    }

    /// Shutdown during a long wait ends the replay at once.
    #[test]
    fn shutdown_ends_a_paced_wait() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("gap.log");
        std::fs::write(&path, "(100.000000) can0 123#01\n(200.000000) can0 123#02\n").unwrap();
        let config = LogConfig { realtime: true, ..LogConfig::of(&path, None).unwrap() };
        let stop = Shutdown::new();
        let s = stop.clone();
        std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(100));
            s.request();
        });
        let mut out = Collect::default();
        let t = Instant::now();
        LogSource::new(config).run(&mut out, &stop).unwrap();
        assert!(t.elapsed() < Duration::from_secs(5), "{:?}", t.elapsed());
        assert_eq!(out.frames.len(), 1, "the frame due after the stop is not passed on");
    }
}
