//! The input of every analysis: an MCAP recording (read through
//! [`recording::Recording`]) or a table (CSV or Parquet with a `time_s` column and one column
//! per signal, `name [unit]`: what `bellows export` writes, or a table from Adams,
//! Simulink or a spreadsheet). This is the one place that tells the two apart.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use recording::layout::TestRun;
use recording::read::Window;
use recording::scan::Stop;
use recording::series::Series;

use crate::table::{Table, TextOptions};
use crate::{ExportError, Result};

/// What a file is to an analysis, by its extension: the one switch that tells
/// recordings, tables and other tools' results apart.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// `.mcap`: a recording.
    Recording,
    /// `.csv`, `.parquet`, `.pq`: a table with a `time_s` column; `.dat`, `.txt` (and
    /// `.csv`): an MTS 793 MPT data file or a TestSuite export ([`crate::mts`]).
    Table,
    /// `.mat`: a MATLAB file (a simulation result, read by column mapping).
    Mat,
    /// `.rsp`, `.drv`, `.tim`, `.rpc`, `.rpc3`: an MTS RPC III time history, read as a
    /// table (`time_s` and one column per channel).
    Rpc3,
}

impl FileKind {
    /// The kind of `path`, or `None` for an extension no analysis reads.
    pub fn of(path: &Path) -> Option<FileKind> {
        match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
            Some("mcap") => Some(FileKind::Recording),
            Some("csv" | "parquet" | "pq" | "dat" | "txt") => Some(FileKind::Table),
            Some("mat") => Some(FileKind::Mat),
            Some("rsp" | "drv" | "tim" | "rpc" | "rpc3") => Some(FileKind::Rpc3),
            _ => None,
        }
    }
}

/// A recording or a table.
#[derive(Debug)]
pub enum Input {
    /// An MCAP recording.
    Recording(Box<recording::Recording>),
    /// A CSV or Parquet table, or one built in memory.
    Table(Arc<Table>),
}

/// Where an analysis reads: a file, or a table already in memory (the Python
/// package's arrays), whose `path` names it in messages.
#[derive(Debug, Clone)]
pub enum Source {
    /// A recording or table on disk.
    File(PathBuf),
    /// A table in memory.
    Memory(Arc<Table>),
}

impl Source {
    /// The file, or the name the table in memory goes by.
    pub fn path(&self) -> &Path {
        match self {
            Source::File(p) => p,
            Source::Memory(t) => &t.path,
        }
    }

    /// Open it: [`Input::open`] for a file; a table in memory as it is (it must have
    /// a `time_s` column).
    pub fn open(&self) -> Result<Input> {
        match self {
            Source::File(p) => Input::open(p),
            Source::Memory(t) => {
                require_time(t)?;
                Ok(Input::Table(t.clone()))
            }
        }
    }
}

impl From<PathBuf> for Source {
    fn from(p: PathBuf) -> Source {
        Source::File(p)
    }
}

impl From<&Path> for Source {
    fn from(p: &Path) -> Source {
        Source::File(p.to_path_buf())
    }
}

/// A table as an analysis input needs a `time_s` column.
fn require_time(t: &Table) -> Result<()> {
    if t.headers.iter().any(|h| h == "time_s") {
        return Ok(());
    }
    Err(ExportError::Selection(format!(
        "{}: no `time_s` column (seconds); it has: {}",
        t.path.display(),
        t.headers.join(", ")
    )))
}

/// Signals as read, with where the source's readable part ended early.
#[derive(Debug, Clone)]
pub struct Read {
    /// One per name asked for.
    pub series: Vec<Series>,
    /// For a damaged or truncated recording: where its readable part ends.
    pub stopped: Option<Stop>,
    /// The source's whole time span, s since its start (for messages about a window).
    pub span_s: (f64, f64),
}

impl Input {
    /// Open `path` by its extension: `.mcap`, `.csv`, `.parquet`/`.pq`, RPC III.
    pub fn open(path: &Path) -> Result<Input> {
        match FileKind::of(path) {
            Some(FileKind::Recording) => Ok(Input::Recording(Box::new(recording::Recording::open(path)?))),
            Some(FileKind::Table) => {
                let t = Table::read(path, &TextOptions::default())?;
                require_time(&t)?;
                Ok(Input::Table(Arc::new(t)))
            }
            Some(FileKind::Rpc3) => Ok(Input::Table(Arc::new(crate::rpc3::Rpc3File::open(path)?.table()?))),
            Some(FileKind::Mat) | None => Err(ExportError::Selection(format!(
                "{}: not a recording or a table; give an .mcap recording, a .csv or .parquet table, an MTS text \
                 export (.dat, .txt) or an RPC III time history (.rsp, .drv, .tim, .rpc)",
                path.display()
            ))),
        }
    }

    /// The test-run metadata (a table carries none).
    pub fn test_run(&self) -> Option<&TestRun> {
        match self {
            Input::Recording(r) => Some(r.test_run()),
            Input::Table(_) => None,
        }
    }

    /// The recording, if the input is one.
    pub fn recording(&self) -> Option<&recording::Recording> {
        match self {
            Input::Recording(r) => Some(r),
            Input::Table(_) => None,
        }
    }

    /// Names a user may give for the signals, for messages.
    pub fn signal_names(&self) -> Vec<String> {
        match self {
            Input::Recording(r) => r.signal_names(),
            Input::Table(t) => t.headers.iter().filter(|h| h.as_str() != "time_s").cloned().collect(),
        }
    }

    /// The signals `names`, in one pass, within `window`. For a recording a name is
    /// `signal`, `Message.signal` or `bus/Message.signal`; for a table it is the column
    /// header with or without its ` [unit]`. A multiplexed signal's absent samples are
    /// left out of a recording's series, but a table's empty cells are kept as NaN:
    /// they are gaps, and the analysis says so.
    pub fn read(&self, names: &[&str], window: &Window) -> Result<Read> {
        match self {
            Input::Recording(r) => {
                let s = r.read_signals(names, window)?;
                let span = r.time_range().map_or((0.0, 0.0), |(a, b)| (r.time_s(a), r.time_s(b)));
                Ok(Read { series: s.series, stopped: s.stopped, span_s: span })
            }
            Input::Table(t) => {
                let time = t.numbers(t.find("time_s")?)?;
                let keep: Vec<usize> = (0..time.len())
                    .filter(|&k| {
                        window.start_s.is_none_or(|a| time[k] >= a) && window.end_s.is_none_or(|b| time[k] <= b)
                    })
                    .collect();
                let mut series = Vec::new();
                for name in names {
                    let i = t.find(name).map_err(|_| {
                        ExportError::NotFound(format!(
                            "{}: no column `{name}`; it has: {}",
                            t.path.display(),
                            self.signal_names().join(", ")
                        ))
                    })?;
                    let values = t.numbers(i)?;
                    // The unit in brackets as written, or the one a name suffix
                    // (`seat_z_m_s2`, `load_kn`) stands for.
                    let h = crate::units::header(&t.headers[i]);
                    let unit = match (h.source, h.unit) {
                        (crate::units::Source::Suffix, Some(u)) => u.symbol.to_string(),
                        _ => h.written,
                    };
                    series.push(Series {
                        name: h.name,
                        unit,
                        start_ns: 0,
                        time_s: keep.iter().map(|&k| time[k]).collect(),
                        values: keep.iter().map(|&k| values[k]).collect(),
                    });
                }
                let span = (time.first().copied().unwrap_or(0.0), time.last().copied().unwrap_or(0.0));
                Ok(Read { series, stopped: None, span_s: span })
            }
        }
    }
}

/// What [`Input::stream`] read: each signal's name and unit, in the order asked for,
/// and where the source's readable part ended early.
#[derive(Debug, Clone)]
pub struct Streamed {
    /// `(name, unit)` per signal asked for (a recording's names are qualified,
    /// `bus/Message.signal`).
    pub signals: Vec<(String, String)>,
    /// For a damaged or truncated recording: where its readable part ends.
    pub stopped: Option<Stop>,
    /// The source's whole time span, s since its start (for messages about a window).
    pub span_s: (f64, f64),
}

/// What [`Input::stream`] hands samples to: `(signal index, time_s, values)`; an
/// error stops the read.
pub type StreamSink<'a, E> = dyn FnMut(usize, &[f64], &[f64]) -> std::result::Result<(), E> + 'a;

/// Samples handed over by a table stream at a time (a recording hands over what one
/// chunk holds).
const TABLE_BLOCK: usize = 1 << 16;

impl Input {
    /// The signals `names` within `window`, in one pass, handed to `sink` as
    /// `(signal index, time_s, values)` in time order per signal, without holding the
    /// record in memory (for a recording: one chunk per reading thread). `sink`'s
    /// error stops the read and is returned.
    pub fn stream<E: From<ExportError>>(
        &self,
        names: &[&str],
        window: &Window,
        sink: &mut StreamSink<'_, E>,
    ) -> std::result::Result<Streamed, E> {
        match self {
            Input::Recording(r) => {
                let refs: Vec<_> =
                    names.iter().map(|n| r.resolve(n)).collect::<recording::Result<_>>().map_err(ExportError::from)?;
                let mut failed = None;
                let stopped = r.stream_signals(&refs, window, &mut |i, t, v| {
                    sink(i, t, v).map_err(|e| {
                        failed = Some(e);
                        recording::RecordingError::Stopped
                    })
                });
                if let Some(e) = failed {
                    return Err(e);
                }
                let span = r.time_range().map_or((0.0, 0.0), |(a, b)| (r.time_s(a), r.time_s(b)));
                Ok(Streamed {
                    signals: refs.iter().map(|s| (s.qualified(), s.unit.clone())).collect(),
                    stopped: stopped.map_err(ExportError::from)?,
                    span_s: span,
                })
            }
            Input::Table(_) => {
                let read = self.read(names, window)?;
                for (i, s) in read.series.iter().enumerate() {
                    for (t, v) in s.time_s.chunks(TABLE_BLOCK).zip(s.values.chunks(TABLE_BLOCK)) {
                        sink(i, t, v)?;
                    }
                }
                Ok(Streamed {
                    signals: read.series.into_iter().map(|s| (s.name, s.unit)).collect(),
                    stopped: None,
                    span_s: read.span_s,
                })
            }
        }
    }
}

/// The test-run metadata of `path`: a recording's (read from its index), or `None`
/// for a table, which carries none (and is not read for it).
pub fn test_run(path: &Path) -> Result<Option<TestRun>> {
    match FileKind::of(path) {
        Some(FileKind::Recording) => Ok(Some(recording::Recording::open(path)?.test_run().clone())),
        _ => Ok(None),
    }
}

/// One signal of `path`, whole (see [`Input::read`]).
pub fn read_series(path: &Path, name: &str) -> Result<Series> {
    let mut r = Input::open(path)?.read(&[name], &Window::default())?;
    Ok(r.series.remove(0))
}

#[cfg(test)]
#[cfg(feature = "polars")]
mod tests {
    use super::*;
    use polars::prelude::*;
    use std::fs::File;

    #[test]
    fn reads_csv_and_parquet_columns_with_units() {
        let dir = tempfile::tempdir().unwrap();
        let mut df = df!(
            "time_s" => [0.0, 0.5, 1.0],
            "load [N]" => [Some(1.0), None, Some(3.0)],
            "plain" => [4i64, 5, 6],
        )
        .unwrap();
        let csv = dir.path().join("t.csv");
        CsvWriter::new(File::create(&csv).unwrap()).finish(&mut df).unwrap();
        let pq = dir.path().join("t.parquet");
        ParquetWriter::new(File::create(&pq).unwrap()).finish(&mut df).unwrap();
        for path in [&csv, &pq] {
            let s = read_series(path, "load").unwrap();
            assert_eq!(s.unit, "N");
            assert_eq!(s.time_s, vec![0.0, 0.5, 1.0]);
            assert_eq!(s.values[0], 1.0);
            assert!(s.values[1].is_nan(), "a null is a gap, not a zero");
            let p = read_series(path, "plain").unwrap();
            assert_eq!(p.values, vec![4.0, 5.0, 6.0]);
            let e = read_series(path, "pressure").unwrap_err().to_string();
            assert!(e.contains("no column `pressure`") && e.contains("load [N]"), "{e}");
            let w = Window { start_s: Some(0.4), end_s: None };
            let r = Input::open(path).unwrap().read(&["load", "plain"], &w).unwrap();
            assert_eq!((r.series[1].values.clone(), r.span_s), (vec![5.0, 6.0], (0.0, 1.0)));
        }
        // Integers in the first rows, a fraction far below: still one f64 column.
        let mixed = dir.path().join("mixed.csv");
        let mut text = String::from("time_s,v\n");
        for i in 0..5000 {
            text.push_str(&format!("{i},{}\n", if i < 4000 { "0".to_string() } else { format!("{}.5", i) }));
        }
        std::fs::write(&mixed, text).unwrap();
        assert_eq!(read_series(&mixed, "v").unwrap().values[4001], 4001.5);
        std::fs::write(dir.path().join("x.doc"), "a").unwrap();
        let e = read_series(&dir.path().join("x.doc"), "a").unwrap_err().to_string();
        assert!(e.contains("not a recording or a table"), "{e}");
        // A .txt is a table (an MTS export, say): one without time is said to be so.
        std::fs::write(dir.path().join("x.txt"), "a").unwrap();
        let e = read_series(&dir.path().join("x.txt"), "a").unwrap_err().to_string();
        assert!(e.contains("no `time_s` column"), "{e}");
    }
}
