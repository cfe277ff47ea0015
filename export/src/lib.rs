//! Bellows export: the decoded channels of a recording as tables, through polars.
//!
//! One table per decoded message: a `time_s` column (seconds since the recording's
//! start) and one column per signal, named `signal [unit]`. A multiplexed signal that a
//! frame did not carry is null (an empty CSV cell), never 0. The absolute start goes
//! into `recording.json` beside the tables and, for Parquet, into each file's key-value
//! metadata (`bellows.start_ns`, `bellows.source`). This is the only crate that
//! depends on polars.

use std::fs::File;
use std::path::{Path, PathBuf};

pub mod input;

use daq::series::{Table, read_tables};
use polars::prelude::*;

/// Export errors: what, and which file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    #[error(transparent)]
    Read(#[from] daq::DaqError),
    #[error("{path}: {action}: {source}")]
    Io { path: PathBuf, action: &'static str, source: std::io::Error },
    #[error("{path}: cannot write the table: {source}")]
    Polars { path: PathBuf, source: PolarsError },
    #[error("{path}: cannot read the table: {source}")]
    PolarsRead { path: PathBuf, source: PolarsError },
    #[error("{0}")]
    Selection(String),
}

pub type Result<T, E = ExportError> = std::result::Result<T, E>;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Format {
    Csv,
    Parquet,
}

impl Format {
    fn ext(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Parquet => "parquet",
        }
    }
}

/// What to export.
#[derive(Debug, Clone, Default)]
pub struct Selection {
    /// Only these signals (names, `Message.signal` or `bus/Message.signal`); all if empty.
    pub signals: Vec<String>,
    /// Time window in seconds since the recording's start.
    pub start_s: Option<f64>,
    pub end_s: Option<f64>,
    /// Rebuild `time_s` from each message's sample counter at this nominal rate.
    pub counter_rate_hz: Option<f64>,
}

impl Selection {
    fn wants(&self, t: &Table, signal: &str) -> bool {
        self.signals.is_empty() || self.signals.iter().any(|want| is_named(want, t, signal))
    }
}

/// Whether `want` (name, Message.signal or bus/Message.signal) names `signal` of `t`.
fn is_named(want: &str, t: &Table, signal: &str) -> bool {
    want == signal || want == format!("{}.{signal}", t.message) || want == format!("{}/{}.{signal}", t.bus, t.message)
}

/// A decoded message as a DataFrame: `time_s` then `signal [unit]` columns.
pub fn to_dataframe(t: &Table, start_ns: u64, sel: &Selection) -> Result<DataFrame> {
    let (times, _) = t.times_s(start_ns, sel.counter_rate_hz).map_err(ExportError::Selection)?;
    let rows: Vec<usize> = (0..t.time_ns.len())
        .filter(|&k| sel.start_s.is_none_or(|s| times[k] >= s) && sel.end_s.is_none_or(|e| times[k] <= e))
        .collect();
    let time: Vec<f64> = rows.iter().map(|&k| times[k]).collect();
    let mut columns = vec![Column::new("time_s".into(), time)];
    for (i, name) in t.signals.iter().enumerate() {
        if !sel.wants(t, name) {
            continue;
        }
        let header = if t.units[i].is_empty() { name.clone() } else { format!("{name} [{}]", t.units[i]) };
        let values: Vec<Option<f64>> = rows.iter().map(|&k| t.columns[i][k]).collect();
        columns.push(Column::new(header.into(), values));
    }
    DataFrame::new_infer_height(columns)
        .map_err(|source| ExportError::Polars { path: PathBuf::from(format!("{}/{}", t.bus, t.message)), source })
}

/// One message of a recording as a DataFrame (`Message` or `bus/Message`).
pub fn dataframe(path: &Path, message: &str) -> Result<DataFrame> {
    let (tables, start) = read_tables(path)?;
    let t = tables.iter().find(|t| t.message == message || format!("{}/{}", t.bus, t.message) == message).ok_or_else(
        || {
            ExportError::Selection(format!(
                "{}: no decoded message `{message}`; it has: {}",
                path.display(),
                names(&tables)
            ))
        },
    )?;
    to_dataframe(t, start, &Selection::default())
}

fn names(tables: &[Table]) -> String {
    tables.iter().map(|t| format!("{}/{}", t.bus, t.message)).collect::<Vec<_>>().join(", ")
}

/// What `bellows export` wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportReport {
    pub source: PathBuf,
    pub start_ns: u64,
    pub tables: Vec<TableReport>,
}

#[derive(Debug, Clone, serde::Serialize)]
pub struct TableReport {
    pub file: PathBuf,
    pub bus: String,
    pub message: String,
    pub rows: usize,
    pub columns: Vec<String>,
}

/// Write every decoded message of `input` (as selected) into `dir`, one table each,
/// plus `recording.json`.
pub fn export(input: &Path, format: Format, dir: &Path, sel: &Selection) -> Result<ExportReport> {
    if let (Some(s), Some(e)) = (sel.start_s, sel.end_s)
        && s > e
    {
        return Err(ExportError::Selection(format!("--start {s} is after --end {e}")));
    }
    let (tables, start_ns) = read_tables(input)?;
    if tables.is_empty() {
        return Err(ExportError::Selection(format!(
            "{}: no decoded channels to export; decode it first with `bellows decode {} --dbc X.dbc -o OUT.mcap`",
            input.display(),
            input.display()
        )));
    }
    // Every name asked for must match: a typo would otherwise quietly drop a column.
    let unmatched: Vec<&String> = sel
        .signals
        .iter()
        .filter(|want| !tables.iter().any(|t| t.signals.iter().any(|s| is_named(want, t, s))))
        .collect();
    if !unmatched.is_empty() {
        let all = daq::series::qualified_names(&tables);
        return Err(ExportError::Selection(format!(
            "{}: no signal {}; it has: {}",
            input.display(),
            unmatched.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
            all.join(", ")
        )));
    }
    let chosen: Vec<&Table> = tables.iter().filter(|t| t.signals.iter().any(|s| sel.wants(t, s))).collect();
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.to_path_buf(),
        action: "cannot create",
        source,
    })?;
    let mut report = ExportReport { source: input.to_path_buf(), start_ns, tables: Vec::new() };
    for t in chosen {
        // Two buses may carry messages of the same name.
        let clash = tables.iter().filter(|o| o.message == t.message).count() > 1;
        let stem = if clash { format!("{}_{}", t.bus, t.message) } else { t.message.clone() };
        let path = dir.join(format!("{stem}.{}", format.ext()));
        // Messages without a counter keep their receive times under --counter-rate-hz.
        let own = Selection { counter_rate_hz: sel.counter_rate_hz.filter(|_| t.counter.is_some()), ..sel.clone() };
        let mut df = to_dataframe(t, start_ns, &own)?;
        let mut file = File::create(&path).map_err(|source| ExportError::Io {
            path: path.clone(),
            action: "cannot create",
            source,
        })?;
        let res = match format {
            Format::Csv => CsvWriter::new(&mut file).include_header(true).finish(&mut df),
            Format::Parquet => {
                let meta = KeyValueMetadata::from_static(vec![
                    ("bellows.start_ns".into(), start_ns.to_string()),
                    ("bellows.source".into(), input.display().to_string()),
                    ("bellows.bus".into(), t.bus.clone()),
                    ("bellows.message".into(), t.message.clone()),
                ]);
                ParquetWriter::new(&mut file).with_key_value_metadata(Some(meta)).finish(&mut df).map(|_| ())
            }
        };
        res.map_err(|source| ExportError::Polars { path: path.clone(), source })?;
        let columns = df.get_column_names().iter().map(|c| c.to_string()).collect();
        report.tables.push(TableReport {
            file: path,
            bus: t.bus.clone(),
            message: t.message.clone(),
            rows: df.height(),
            columns,
        });
    }
    let sidecar = dir.join("recording.json");
    let json = serde_json::to_string_pretty(&report).expect("plain data serializes");
    std::fs::write(&sidecar, json).map_err(|source| ExportError::Io {
        path: sidecar,
        action: "cannot write",
        source,
    })?;
    Ok(report)
}
