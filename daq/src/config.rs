//! Recorder configuration: the TOML file of `bellows record --config`, and the
//! `--source` shorthands that build the same thing without a file.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use canlog::LogFormat;

use crate::error::{DaqError, Result};
use crate::source::log::LogConfig;
use crate::source::socketcan::SocketCanConfig;
use crate::source::socketcand::{DEFAULT_PORT, SocketcandConfig};

/// When the recorder calls fsync.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Fsync {
    /// Never (the OS writes back in its own time; a power cut may lose ~30 s).
    None,
    /// After every chunk flush (default): a power cut loses at most one flush interval.
    #[default]
    Flush,
    /// Only when a file is closed or rotated.
    Rotate,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
/// Chunk compression.
pub enum Compression {
    #[default]
    /// zstd at `zstd_level` (the default).
    Zstd,
    /// Uncompressed chunks.
    None,
}

/// Where and how files are written.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputConfig {
    /// Output directory (created if missing).
    pub dir: PathBuf,
    /// File names are `<prefix>-<UTC time>-<index>.mcap`.
    pub prefix: String,
    /// Start a new file when the current one reaches this many bytes.
    pub rotate_bytes: Option<u64>,
    /// Start a new file after this many seconds.
    pub rotate_seconds: Option<f64>,
    /// Keep the folder's recordings (of this prefix) within this many bytes together,
    /// deleting the oldest complete ones (see `daq::retention`).
    pub max_total_bytes: Option<u64>,
    /// Keep at least this much free space on the folder's file system, deleting the
    /// oldest complete recordings.
    pub min_free_bytes: Option<u64>,
    /// Let the two limits above delete recordings of other runs in the folder too
    /// (by default only this run's).
    pub delete_other_runs: bool,
    /// Close the open chunk this often, bounding what a crash can lose.
    pub flush_interval_ms: u64,
    /// When the file is fsync'ed.
    pub fsync: Fsync,
    /// Chunk compression.
    pub compression: Compression,
    /// zstd level; 0 is zstd's default (3), 1 is fastest.
    pub zstd_level: u32,
    /// Target uncompressed chunk size.
    pub chunk_bytes: u64,
    /// How long the queue between the bus threads and the writer holds when every
    /// configured bus carries the most a CAN bus can ([`QUEUE_FRAMES_PER_S`]), s: the
    /// longest the writer may be away (a slow disk, a busy CPU) without a frame
    /// dropped. Its bound in batches follows from it, within `queue_max_bytes`.
    pub queue_seconds: f64,
    /// The most memory the queued frames may take, bytes.
    pub queue_max_bytes: u64,
    /// The bound in batches of up to 256 frames, instead of one from `queue_seconds`.
    pub queue_batches: Option<usize>,
    /// After a write error (a full disk, say), try a new file this often, in seconds,
    /// counting every frame that arrives meanwhile as dropped. Unset: stop writing at
    /// the first error and keep counting.
    pub resume_after_error_s: Option<f64>,
    /// Raw frames in batches of up to 256 of one bus a message (`bellows.CanFrames`,
    /// the default: smaller files, quicker imports), or one message each
    /// (`bellows.CanFrame`, as in every file written before batches came, for a Foxglove panel that shows
    /// single raw frames). Decoded channels are one message per frame either way.
    pub batch_frames: bool,
}

impl Default for OutputConfig {
    fn default() -> Self {
        OutputConfig {
            dir: PathBuf::from("recordings"),
            prefix: "bellows".into(),
            rotate_bytes: None,
            rotate_seconds: None,
            max_total_bytes: None,
            min_free_bytes: None,
            delete_other_runs: false,
            flush_interval_ms: 1000,
            fsync: Fsync::Flush,
            compression: Compression::Zstd,
            zstd_level: 1,
            chunk_bytes: 4 << 20,
            resume_after_error_s: None,
            queue_seconds: 10.0,
            queue_max_bytes: 256 << 20,
            queue_batches: None,
            batch_frames: true,
        }
    }
}

/// Frames per second a bus is assumed to carry at the most when the queue is sized by
/// time: a classic 1 Mbit/s bus carries about 8 000 8-byte frames a second, a CAN FD
/// bus with short payloads about twice that.
pub const QUEUE_FRAMES_PER_S: f64 = 16_000.0;

impl OutputConfig {
    /// The writer queue's bound in batches for `buses` sources: `queue_batches` when
    /// given, else `queue_seconds` of every bus at [`QUEUE_FRAMES_PER_S`] in full
    /// batches (or one batch per bus every 50 ms, whichever is more), at most
    /// `queue_max_bytes` of frames, and at least 64.
    pub fn queue_capacity(&self, buses: usize) -> usize {
        if let Some(n) = self.queue_batches {
            return n.max(2);
        }
        let batch = crate::recorder::BATCH as f64;
        let per_bus = (QUEUE_FRAMES_PER_S / batch).max(1.0 / crate::recorder::BATCH_MAX_AGE.as_secs_f64());
        let by_time = (self.queue_seconds * per_bus * buses.max(1) as f64).ceil();
        let by_memory = self.queue_max_bytes as f64 / (batch * std::mem::size_of::<recording::Frame>() as f64);
        by_time.min(by_memory).max(64.0) as usize
    }

    /// `flush_interval_ms` as a duration (at least 10 ms).
    pub fn flush_interval(&self) -> Duration {
        Duration::from_millis(self.flush_interval_ms.max(10))
    }
    /// `rotate_seconds` as a duration (at least 1 s).
    pub fn rotate_duration(&self) -> Option<Duration> {
        self.rotate_seconds.map(|s| Duration::from_secs_f64(s.max(1.0)))
    }
    /// How long to wait before retrying after a write error (at least 0.1 s).
    pub fn resume_after_error(&self) -> Option<Duration> {
        self.resume_after_error_s.filter(|s| s.is_finite()).map(|s| Duration::from_secs_f64(s.max(0.1)))
    }
}

/// The test run, written as the `bellows.test_run` metadata record.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct MetadataConfig {
    /// The rig or vehicle.
    pub rig: Option<String>,
    /// The specimen under test.
    pub specimen: Option<String>,
    /// Who runs the test.
    pub operator: Option<String>,
    /// The test's name.
    pub test: Option<String>,
    /// Any other key = value pair.
    #[serde(flatten)]
    pub extra: BTreeMap<String, toml::Value>,
}

impl MetadataConfig {
    /// The `bellows.test_run` entries these give, every value as text.
    pub fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        use recording::layout::test_run::key;
        for (k, v) in [
            (key::rig.name, &self.rig),
            (key::specimen.name, &self.specimen),
            (key::operator.name, &self.operator),
            (key::test.name, &self.test),
        ] {
            if let Some(v) = v {
                m.insert(k.to_string(), v.clone());
            }
        }
        for (k, v) in &self.extra {
            let s = match v {
                toml::Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            m.insert(k.clone(), s);
        }
        m
    }
}

/// The control API.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControlConfig {
    /// Unix socket path; default `$XDG_RUNTIME_DIR/bellows/record.sock`, or
    /// `/tmp/bellows-<uid>/record.sock`.
    pub socket: Option<PathBuf>,
    /// Turn the control API off.
    #[serde(default)]
    pub disabled: bool,
}

/// One bus (or, for a log, the buses in it): a `[[bus]]` table, `kind = "socketcan"`,
/// `"socketcand"` or a log format (`"candump"`, `"asc"`, ... every one of
/// [`canlog::FORMATS`]).
#[derive(Debug, Clone)]
pub enum BusConfig {
    /// A SocketCAN interface.
    Socketcan(SocketCanConfig),
    /// A bus of a socketcand gateway.
    Socketcand(SocketcandConfig),
    /// A log, replayed.
    Log(LogConfig),
}

/// A log's `[[bus]]` table besides its `kind`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct LogFields {
    /// The log.
    path: PathBuf,
    /// Record every frame under this bus name instead of the log's own channels.
    #[serde(default)]
    bus: Option<String>,
    /// Pace the replay by the log's time stamps.
    #[serde(default)]
    realtime: bool,
    /// DBC to decode the frames with.
    #[serde(default)]
    dbc: Option<PathBuf>,
}

/// Every `kind` of a log bus, for messages.
pub fn log_kinds() -> String {
    LogFormat::all().iter().map(|f| f.name()).collect::<Vec<_>>().join(", ")
}

impl<'de> Deserialize<'de> for BusConfig {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        use serde::de::Error;
        let mut table = toml::Table::deserialize(d)?;
        let kind = match table.remove("kind") {
            Some(toml::Value::String(k)) => k,
            Some(other) => return Err(D::Error::custom(format!("`kind` must be a string, not {other}"))),
            None => {
                return Err(D::Error::custom(format!(
                    "a [[bus]] needs a `kind`: socketcan, socketcand, or a log ({})",
                    log_kinds()
                )));
            }
        };
        let body = toml::Value::Table(table);
        let fail = |e: toml::de::Error| D::Error::custom(format!("[[bus]] of kind `{kind}`: {}", e.message()));
        match kind.as_str() {
            "socketcan" => SocketCanConfig::deserialize(body).map(BusConfig::Socketcan).map_err(fail),
            "socketcand" => SocketcandConfig::deserialize(body).map(BusConfig::Socketcand).map_err(fail),
            other => {
                let format = LogFormat::named(other).ok_or_else(|| {
                    D::Error::custom(format!(
                        "unknown bus kind `{other}`; the kinds are socketcan, socketcand and the logs {}",
                        log_kinds()
                    ))
                })?;
                let f = LogFields::deserialize(body).map_err(fail)?;
                Ok(BusConfig::Log(LogConfig { format, path: f.path, bus: f.bus, realtime: f.realtime, dbc: f.dbc }))
            }
        }
    }
}

impl Serialize for BusConfig {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        use serde::ser::Error;
        let (kind, body) = match self {
            BusConfig::Socketcan(c) => ("socketcan", toml::Value::try_from(c)),
            BusConfig::Socketcand(c) => ("socketcand", toml::Value::try_from(c)),
            BusConfig::Log(c) => (
                c.format.name(),
                toml::Value::try_from(LogFields {
                    path: c.path.clone(),
                    bus: c.bus.clone(),
                    realtime: c.realtime,
                    dbc: c.dbc.clone(),
                }),
            ),
        };
        let mut table = match body.map_err(S::Error::custom)? {
            toml::Value::Table(t) => t,
            _ => return Err(S::Error::custom("a bus serializes to a table")),
        };
        table.insert("kind".into(), toml::Value::String(kind.into()));
        table.serialize(s)
    }
}

impl BusConfig {
    /// DBC file to decode with and attach to the recording, if any.
    pub fn dbc(&self) -> Option<&Path> {
        match self {
            BusConfig::Socketcan(c) => c.dbc.as_deref(),
            BusConfig::Socketcand(c) => c.dbc.as_deref(),
            BusConfig::Log(c) => c.dbc.as_deref(),
        }
    }

    /// The bus's DBC, to set or clear.
    pub fn dbc_mut(&mut self) -> &mut Option<PathBuf> {
        match self {
            BusConfig::Socketcan(c) => &mut c.dbc,
            BusConfig::Socketcand(c) => &mut c.dbc,
            BusConfig::Log(c) => &mut c.dbc,
        }
    }

    /// The name the bus is recorded under; `None` for a log without `bus`, whose buses
    /// are named from the file (and checked when it is read).
    pub fn bus_name(&self) -> Option<&str> {
        match self {
            BusConfig::Socketcan(c) => Some(c.name.as_deref().unwrap_or(&c.interface)),
            BusConfig::Socketcand(c) => Some(c.name.as_deref().unwrap_or(&c.channel)),
            BusConfig::Log(c) => c.bus.as_deref(),
        }
    }

    /// The bus's bitrate as configured (`bitrate`, for the record and the bus load).
    pub fn bitrate(&self) -> Option<u32> {
        match self {
            BusConfig::Socketcan(c) => c.bitrate,
            BusConfig::Socketcand(c) => c.bitrate,
            BusConfig::Log(_) => None,
        }
    }

    /// A log file (as opposed to a live bus).
    pub fn is_file(&self) -> bool {
        self.log_path().is_some()
    }

    /// A log replayed in real time (paced by its time stamps), standing in for a live
    /// bus.
    pub fn is_paced(&self) -> bool {
        matches!(self, BusConfig::Log(c) if c.realtime)
    }

    /// The log a file source replays.
    pub fn log_path(&self) -> Option<&Path> {
        match self {
            BusConfig::Log(c) => Some(&c.path),
            BusConfig::Socketcan(_) | BusConfig::Socketcand(_) => None,
        }
    }
}

/// The whole recorder configuration.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RecorderConfig {
    #[serde(default)]
    /// Where and how files are written.
    pub output: OutputConfig,
    #[serde(default)]
    /// The test-run metadata written into every file.
    pub metadata: MetadataConfig,
    #[serde(default)]
    /// The control socket.
    pub control: ControlConfig,
    #[serde(default, rename = "bus")]
    /// The buses to record, each a `[[bus]]` table.
    pub buses: Vec<BusConfig>,
    #[serde(default)]
    /// The live view (Foxglove WebSocket).
    pub live: crate::live::LiveConfig,
    #[serde(default, rename = "limit")]
    /// Limits on decoded signals, each a `[[limit]]` table.
    pub limits: Vec<crate::monitor::LimitConfig>,
    /// Triggered storage: files only around a signal's crossings of a level.
    pub trigger: Option<crate::monitor::TriggerConfig>,
    /// Where the config came from and its text, attached to every file.
    #[serde(skip)]
    pub origin: Option<(PathBuf, String)>,
}

impl RecorderConfig {
    /// Parse a config file's text; errors name the file, line and column.
    pub fn from_toml(path: &Path, text: &str) -> Result<RecorderConfig> {
        let mut c: RecorderConfig = toml::from_str(text).map_err(|e| {
            let where_ = e
                .span()
                .map(|s| {
                    let line = text[..s.start.min(text.len())].matches('\n').count() + 1;
                    format!("line {line}: ")
                })
                .unwrap_or_default();
            DaqError::Config { path: path.to_path_buf(), message: format!("{where_}{}", e.message()) }
        })?;
        c.origin = Some((path.to_path_buf(), text.to_string()));
        c.validate(path)?;
        Ok(c)
    }

    /// Read and check a config file; errors name the line.
    pub fn load(path: &Path) -> Result<RecorderConfig> {
        let text = std::fs::read_to_string(path).map_err(|e| DaqError::io(path, "cannot read config", e))?;
        Self::from_toml(path, &text)
    }

    /// Checks that do not fit serde: names usable in topics and file names, a bus to
    /// record from.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let err = |message: String| DaqError::Config { path: path.to_path_buf(), message };
        if !safe_name(&self.output.prefix) {
            return Err(err(format!(
                "output.prefix `{}` may only hold letters, digits, `_`, `-` and `.`, so files stay inside the output directory",
                self.output.prefix
            )));
        }
        if self.buses.is_empty() {
            return Err(err("no [[bus]] to record from: add one, or pass --source".into()));
        }
        let o = &self.output;
        if !(o.queue_seconds.is_finite() && o.queue_seconds > 0.0) {
            return Err(err(self.at_line(
                "queue_seconds",
                format!(
                    "[output] queue_seconds = {} must be a positive number of seconds (default 10)",
                    o.queue_seconds
                ),
            )));
        }
        self.live.address().map_err(|m| err(self.at_line("[live]", m)))?;
        for l in &self.limits {
            l.check().map_err(|m| err(self.at_line(&l.signal, m)))?;
        }
        if let Some(t) = &self.trigger {
            t.check().map_err(|m| err(self.at_line("[trigger]", m)))?;
        }
        let mut seen: Vec<&str> = Vec::new();
        for b in &self.buses {
            let Some(n) = b.bus_name() else { continue };
            if !safe_name(n) {
                return Err(err(format!("bus name `{n}` may only hold letters, digits, `_`, `-` and `.`")));
            }
            if seen.contains(&n) {
                return Err(err(format!(
                    "two buses are named `{n}`: their frames would mix in one channel; give each a distinct `name`"
                )));
            }
            seen.push(n);
        }
        Ok(())
    }
}

impl RecorderConfig {
    /// `message`, prefixed with the line of the config file where `needle` first
    /// appears (when the config came from a file and holds it).
    pub fn at_line(&self, needle: &str, message: String) -> String {
        let line = self.origin.as_ref().and_then(|(_, text)| text.lines().position(|l| l.contains(needle)));
        match line {
            Some(i) => format!("line {}: {message}", i + 1),
            None => message,
        }
    }
}

/// A `--meta KEY=VALUE` value: an integer or float when it reads as one, else text.
pub fn meta_value(v: &str) -> toml::Value {
    if let Ok(i) = v.parse::<i64>() {
        toml::Value::Integer(i)
    } else if let Ok(f) = v.parse::<f64>() {
        toml::Value::Float(f)
    } else {
        toml::Value::String(v.to_string())
    }
}

/// A name that is safe as a topic segment and a file name.
pub fn safe_name(s: &str) -> bool {
    !s.is_empty()
        && s.len() <= 64
        && s != "."
        && s != ".."
        && s.bytes().all(|c| c.is_ascii_alphanumeric() || matches!(c, b'_' | b'-' | b'.'))
}

/// Parse a `--source` shorthand.
pub fn parse_source_spec(spec: &str, realtime: bool) -> Result<BusConfig> {
    let bad = |message: &str| DaqError::SourceSpec { spec: spec.to_string(), message: message.to_string() };
    let (kind, rest) = spec.split_once(':').ok_or_else(|| bad("missing `kind:`"))?;
    match kind {
        "socketcan" => {
            if rest.is_empty() {
                return Err(bad("missing interface name"));
            }
            Ok(BusConfig::Socketcan(SocketCanConfig::new(rest)))
        }
        "socketcand" => {
            let (addr, bus) = rest.rsplit_once('/').ok_or_else(|| bad("missing `/BUS` after the address"))?;
            if bus.is_empty() || addr.is_empty() {
                return Err(bad("address and bus must not be empty"));
            }
            let address = if addr.rsplit_once(':').is_some_and(|(_, p)| p.parse::<u16>().is_ok()) {
                addr.to_string()
            } else {
                format!("{addr}:{DEFAULT_PORT}")
            };
            Ok(BusConfig::Socketcand(SocketcandConfig {
                name: None,
                address,
                channel: bus.to_string(),
                dbc: None,
                bitrate: None,
            }))
        }
        other => {
            let format = LogFormat::named(other).ok_or_else(|| bad(&format!("unknown kind `{other}`")))?;
            if rest.is_empty() {
                return Err(bad("missing file name"));
            }
            Ok(BusConfig::Log(LogConfig { realtime, ..LogConfig::new(format, rest) }))
        }
    }
}

/// `<prefix>-<YYYYMMDDTHHMMSSZ>-<index>.mcap` for a file opened at `time_ns`.
pub fn file_name(prefix: &str, time_ns: u64, index: u32) -> String {
    let (y, m, d, hh, mm, ss) = recording::time::utc(time_ns);
    format!("{prefix}-{y:04}{m:02}{d:02}T{hh:02}{mm:02}{ss:02}Z-{index:03}.mcap")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn file_names_use_utc_calendar_time() {
        // 2015-07-10 06:17:32 UTC, the timestamp of the candump example.
        assert_eq!(file_name("rig", 1_436_509_052_249_713_000, 1), "rig-20150710T061732Z-001.mcap");
        assert_eq!(file_name("x", 0, 12), "x-19700101T000000Z-012.mcap");
        // Leap day.
        assert_eq!(file_name("x", 951_782_400 * 1_000_000_000, 1), "x-20000229T000000Z-001.mcap");
    }

    #[test]
    fn full_config_parses() {
        let text = r#"
[output]
dir = "/data/rig"
prefix = "airspring"
rotate_seconds = 3600
flush_interval_ms = 500

[metadata]
rig = "MTS 831"
specimen = "diaphragm spring 2B"
operator = "L. Chen"
initial_pressure_pa = 500000

[[bus]]
kind = "socketcan"
interface = "can0"
name = "rig"
filters = ["123:7FF", "18FF0000:1FFF0000"]

[[bus]]
kind = "socketcand"
address = "127.0.0.1:29536"
channel = "can1"

[[bus]]
kind = "candump"
path = "old.log"
realtime = true

[[bus]]
path = "peak.trc.gz"
kind = "trc"
bus = "gateway"
"#;
        let c = RecorderConfig::from_toml(Path::new("rig.toml"), text).unwrap();
        assert_eq!(c.output.flush_interval_ms, 500);
        assert_eq!(c.buses.len(), 4);
        assert_eq!(c.metadata.to_map()["initial_pressure_pa"], "500000");
        assert_eq!(c.metadata.to_map()["operator"], "L. Chen");
        assert!(matches!(&c.buses[2], BusConfig::Log(d) if d.realtime && d.format.name() == "candump"));
        assert!(
            matches!(&c.buses[3], BusConfig::Log(d) if d.format.name() == "trc" && d.bus.as_deref() == Some("gateway"))
        );
        // Written back (the config attached to a recording made without a file), it
        // reads the same.
        let again = RecorderConfig::from_toml(Path::new("again.toml"), &toml::to_string(&c).unwrap()).unwrap();
        assert_eq!(format!("{:?}", again.buses), format!("{:?}", c.buses));
    }

    #[test]
    fn config_errors_name_file_line_and_problem() {
        let text = "[output]\ndir = \"x\"\n\n[[bus]]\nkind = \"serial\"\ninterface = \"ttyS0\"\n";
        let e = RecorderConfig::from_toml(Path::new("rig.toml"), text).unwrap_err().to_string();
        assert!(
            e.contains("rig.toml") && e.contains("line 4") && e.contains("serial") && e.contains("socketcan"),
            "{e}"
        );

        let e = RecorderConfig::from_toml(
            Path::new("r.toml"),
            "[[bus]]\nkind = \"socketcan\"\ninterface = \"can0\"\nfiltres = []\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("filtres") && e.contains("line 1"), "{e}");
        let e = RecorderConfig::from_toml(
            Path::new("r.toml"),
            "[[bus]]\nkind = \"asc\"\npath = \"a.asc\"\nrealtme = true\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("[[bus]] of kind `asc`: unknown field `realtme`"), "{e}");

        let e = RecorderConfig::from_toml(
            Path::new("r.toml"),
            "[output]\nprefix = \"../escape\"\n[[bus]]\nkind = \"socketcan\"\ninterface = \"can0\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("prefix"), "{e}");

        let e = RecorderConfig::from_toml(Path::new("r.toml"), "").unwrap_err().to_string();
        assert!(e.contains("no [[bus]]"), "{e}");

        let two = "[[bus]]\nkind = \"socketcand\"\naddress = \"a:1\"\nchannel = \"can0\"\n[[bus]]\nkind = \"socketcand\"\naddress = \"b:1\"\nchannel = \"can0\"\n";
        let e = RecorderConfig::from_toml(Path::new("r.toml"), two).unwrap_err().to_string();
        assert!(e.contains("two buses are named `can0`"), "{e}");
        let renamed = two.replacen("channel = \"can0\"\n", "channel = \"can0\"\nname = \"front\"\n", 1);
        assert!(RecorderConfig::from_toml(Path::new("r.toml"), &renamed).is_ok());
    }

    #[test]
    fn source_specs() {
        match parse_source_spec("socketcand:gw.local/can1", false).unwrap() {
            BusConfig::Socketcand(c) => {
                assert_eq!((c.address.as_str(), c.channel.as_str()), ("gw.local:29536", "can1"))
            }
            other => panic!("{other:?}"),
        }
        match parse_source_spec("socketcand:127.0.0.1:4000/vcan0", false).unwrap() {
            BusConfig::Socketcand(c) => assert_eq!(c.address, "127.0.0.1:4000"),
            other => panic!("{other:?}"),
        }
        assert!(matches!(parse_source_spec("candump:a.log", true).unwrap(), BusConfig::Log(c) if c.realtime));
        assert!(
            matches!(parse_source_spec("trc:a.trc", true).unwrap(), BusConfig::Log(c) if c.realtime && c.format.name() == "trc")
        );
        assert!(
            matches!(parse_source_spec("socketcan:vcan0", false).unwrap(), BusConfig::Socketcan(c) if c.interface == "vcan0")
        );
        for bad in ["serial:ttyS0", "socketcan:", "socketcand:host", "nothing"] {
            assert!(parse_source_spec(bad, false).is_err(), "{bad}");
        }
    }
}
