//! `bellows import`: a CAN log (candump, Vector ASC or BLF, python-can CSV, ASAM MDF 4
//! bus logging) into an MCAP recording, through the recorder itself, so an imported
//! file is exactly what a recording of the same traffic would be. With a DBC it gets
//! decoded channels too.
//!
//! The recorder writes into a staging folder beside the output; the finished file is
//! then moved to the output's name, which must not exist (an import never replaces a
//! file). A log that cannot be opened stops the import before any file is made.

use std::path::{Path, PathBuf};

use crate::config::{BusConfig, RecorderConfig, meta_value};
use crate::error::{DaqError, Result};
use crate::layout::test_run::key;
use crate::recorder::RunSummary;
use crate::shutdown::Shutdown;
use crate::source::asc::AscConfig;
use crate::source::blf::BlfConfig;
use crate::source::candump::CandumpConfig;
use crate::source::csvlog::CsvLogConfig;
use crate::source::mdf::MdfConfig;

/// The log formats an import reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum LogFormat {
    /// can-utils' candump log, `(time) bus id#data`.
    #[cfg_attr(feature = "clap", value(alias = "candump"))]
    Log,
    /// Vector ASCII log.
    Asc,
    /// Vector binary log.
    Blf,
    /// python-can's CSV log.
    Csv,
    /// ASAM MDF 4 with CAN bus logging (`CAN_DataFrame`).
    #[cfg_attr(feature = "clap", value(alias = "mdf"))]
    Mf4,
}

impl LogFormat {
    /// The format a file's extension says.
    pub fn from_path(path: &Path) -> Option<LogFormat> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("log" | "candump") => Some(LogFormat::Log),
            Some("asc") => Some(LogFormat::Asc),
            Some("blf") => Some(LogFormat::Blf),
            Some("csv") => Some(LogFormat::Csv),
            Some("mf4" | "mdf") => Some(LogFormat::Mf4),
            _ => None,
        }
    }
}

/// What to import.
#[derive(Debug, Clone)]
pub struct ImportConfig {
    /// The log.
    pub log: PathBuf,
    /// The recording to write (must not exist).
    pub output: PathBuf,
    /// Decode with this DBC too (it is attached to the file).
    pub dbc: Option<PathBuf>,
    /// The format, when the extension does not say.
    pub format: Option<LogFormat>,
    /// Raw frames one per message (`bellows.CanFrame`) instead of in batches.
    pub one_frame_per_message: bool,
}

/// The recorder's summary of the import and the file written.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ImportReport {
    /// The recording written.
    pub output: PathBuf,
    /// Frames written, over every bus.
    pub frames: u64,
    /// The recorder's run summary (per bus, and any error that stopped the log early).
    #[serde(flatten)]
    pub summary: RunSummary,
}

/// Import a log. A malformed line stops the import there: what came before is kept,
/// and `summary.source_errors` names the line.
pub fn run(config: &ImportConfig, shutdown: Shutdown) -> Result<ImportReport> {
    let log = &config.log;
    let format = config.format.or_else(|| LogFormat::from_path(log)).ok_or_else(|| DaqError::SourceSpec {
        spec: log.display().to_string(),
        message: format!(
            "cannot tell the log format from {:?}; pass --format log|asc|blf|csv|mf4",
            log.extension().and_then(|e| e.to_str()).unwrap_or("no extension")
        ),
    })?;
    let output = &config.output;
    if output.exists() {
        let e = std::io::Error::new(std::io::ErrorKind::AlreadyExists, "importing never overwrites");
        return Err(DaqError::io(output, "already exists", e));
    }
    if format == LogFormat::Mf4 {
        // A file that holds no frames to import is refused before a file is made.
        crate::source::mdf::probe(log)?;
    }
    let (path, dbc) = (log.clone(), config.dbc.clone());
    let bus = match format {
        LogFormat::Log => BusConfig::Candump(CandumpConfig { path, bus: None, realtime: false, dbc }),
        LogFormat::Asc => BusConfig::Asc(AscConfig { path, bus: None, dbc }),
        LogFormat::Blf => BusConfig::Blf(BlfConfig { path, bus: None, dbc }),
        LogFormat::Csv => BusConfig::Csv(CsvLogConfig { path, bus: None, dbc }),
        LogFormat::Mf4 => BusConfig::Mdf(MdfConfig { path, bus: None, dbc }),
    };
    let staging = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."))
        .join(format!(".bellows-import-{}", std::process::id()));
    let mut rc = RecorderConfig::default();
    rc.output.dir = staging.clone();
    rc.output.prefix = "import".into();
    rc.output.batch_frames = !config.one_frame_per_message;
    rc.control.disabled = true;
    rc.metadata.extra.insert(key::imported_from.name.into(), meta_value(&log.display().to_string()));
    rc.buses.push(bus);
    let summary = crate::recorder::run(rc, shutdown);
    let moved = summary.as_ref().ok().and_then(|s| s.files.first()).map(|f| std::fs::rename(f, output));
    let _ = std::fs::remove_dir_all(&staging);
    let summary = summary?;
    match moved {
        None => return Err(DaqError::io(output, "the import wrote no file", std::io::Error::other("no file"))),
        Some(Err(e)) => return Err(DaqError::io(output, "cannot move the import to", e)),
        Some(Ok(())) => {}
    }
    let frames = summary.buses.iter().map(|b| b.written).sum();
    Ok(ImportReport { output: output.clone(), frames, summary })
}
