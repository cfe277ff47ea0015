//! `bellows export`: the decoded messages of a recording as tables (CSV, Parquet, MAT,
//! MDF 4), written as the recording is read. Behind the `polars` feature, with
//! everything that writes through polars.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;
use recording::series::Table;

use crate::{ExportError, Result, mat, mf4};

/// Table formats of `bellows export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Format {
    /// Comma-separated text with a header line.
    Csv,
    /// Apache Parquet, with the recording's start in the key-value metadata.
    Parquet,
    /// One MATLAB MAT-file (v5) for every message: a struct per message with
    /// `time_s`, one field per signal, `units` and `names`, and a `recording` struct
    /// with the metadata. `-o` is the file when it ends in `.mat`, else the folder of
    /// `recording.mat`.
    Mat,
    /// One ASAM MDF 4.1 file: a channel group per message (a `time` master channel and
    /// the signals as 64-bit floats with their units), plus every raw frame of the
    /// window in ASAM's CAN bus-logging layout, so that asammdf or CANape decode them
    /// with a DBC themselves; the recording's metadata in the header comment and its
    /// DBCs attached. `-o` is the file when it ends in `.mf4`, else the folder of
    /// `recording.mf4`.
    Mf4,
    /// One MTS RPC III time history of the chosen signals (16-bit integers with a
    /// scale per channel, as MTS software writes them): the signals of one message,
    /// or of several with `--resample-hz`. `-o` is the file when it ends in `.rsp`,
    /// `.drv`, `.tim` or `.rpc`, else the folder of `recording.rsp`.
    Rpc3,
    /// The same with 32-bit floats (no quantisation; twice the size).
    Rpc3Float,
}

impl Format {
    fn ext(self) -> &'static str {
        match self {
            Format::Csv => "csv",
            Format::Parquet => "parquet",
            Format::Mat => "mat",
            Format::Mf4 => "mf4",
            Format::Rpc3 | Format::Rpc3Float => "rsp",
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
    /// Up to this time, s since the start.
    pub end_s: Option<f64>,
    /// Rebuild `time_s` from each message's sample counter at this nominal rate.
    pub counter_rate_hz: Option<f64>,
    /// RPC III: put the chosen signals on one grid at this rate (linear
    /// interpolation); without it they must be one message's.
    pub resample_hz: Option<f64>,
}

impl Selection {
    /// Whether `time_s` (s since the start) is inside the window.
    pub(crate) fn in_window(&self, time_s: f64) -> bool {
        self.start_s.is_none_or(|s| time_s >= s) && self.end_s.is_none_or(|e| time_s <= e)
    }

    /// The selection for `t`: messages without a counter keep their receive times
    /// under `counter_rate_hz`.
    fn for_table(&self, t: &Table) -> Selection {
        Selection { counter_rate_hz: self.counter_rate_hz.filter(|_| t.counter.is_some()), ..self.clone() }
    }

    fn wants(&self, t: &Table, signal: &str) -> bool {
        self.signals.is_empty() || self.signals.iter().any(|want| is_named(want, t, signal))
    }
}

/// Whether `want` names `signal` of `t` (the grammar of [`recording::read::SignalRef`]).
fn is_named(want: &str, t: &Table, signal: &str) -> bool {
    let r = recording::read::SignalRef {
        channel: 0,
        field: 0,
        bus: t.bus.clone(),
        message: t.message.clone(),
        signal: signal.to_string(),
        unit: String::new(),
        alias: None,
    };
    r.is_named(want)
}

/// The rows of `t` inside the selection's window, and the times of every row (s since
/// `start_ns`).
fn window_rows(t: &Table, start_ns: u64, sel: &Selection) -> Result<(Vec<f64>, Vec<usize>)> {
    let (times, _) = t.times_s(start_ns, sel.counter_rate_hz).map_err(ExportError::Selection)?;
    let rows: Vec<usize> = (0..t.time_ns.len()).filter(|&k| sel.in_window(times[k])).collect();
    Ok((times, rows))
}

/// A decoded message as a DataFrame: `time_s` then `signal [unit]` columns.
pub fn to_dataframe(t: &Table, start_ns: u64, sel: &Selection) -> Result<DataFrame> {
    let (times, rows) = window_rows(t, start_ns, sel)?;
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
    let rec = recording::Recording::open(path)?;
    let (tables, _) = rec.read_tables(&|bus, m| m == message || format!("{bus}/{m}") == message)?;
    let start = rec.origin_ns();
    let t = tables.iter().find(|t| t.message == message || format!("{}/{}", t.bus, t.message) == message).ok_or_else(
        || {
            ExportError::NotFound(format!(
                "{}: no decoded message `{message}`; it has: {}",
                path.display(),
                messages(&rec)
            ))
        },
    )?;
    to_dataframe(t, start, &Selection::default())
}

/// The decoded messages of a recording, `bus/Message`, sorted.
fn messages(rec: &recording::Recording) -> String {
    let mut names: Vec<String> = rec
        .channels()
        .filter_map(|c| match &c.layout {
            Some(recording::layout::Topic::Signals { bus, message }) => Some(format!("{bus}/{message}")),
            _ => None,
        })
        .collect();
    names.sort();
    names.dedup();
    names.join(", ")
}

/// What `bellows export` wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportReport {
    /// The recording.
    pub source: PathBuf,
    /// Its start (`time_s = 0`), ns since the epoch.
    pub start_ns: u64,
    /// One per table written.
    pub tables: Vec<TableReport>,
    /// The raw frames written (MDF), by kind.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<canlog::mdf::write::FrameCounts>,
    /// Where a damaged or truncated recording stopped being readable: the tables hold
    /// what came before.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped: Option<String>,
    /// How the values were put on their time base (RPC III: the time step, any
    /// resampling).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

impl ExportReport {
    /// Nothing written yet.
    pub(crate) fn new(source: &Path, start_ns: u64, stopped: Option<String>) -> ExportReport {
        ExportReport {
            source: source.to_path_buf(),
            start_ns,
            tables: Vec::new(),
            frames: None,
            stopped,
            notes: Vec::new(),
        }
    }
}

/// One table written.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TableReport {
    /// The file.
    pub file: PathBuf,
    /// The bus.
    pub bus: String,
    /// The DBC message.
    pub message: String,
    /// Rows written.
    pub rows: usize,
    /// Column headers.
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
    let rec = recording::Recording::open(input)?;
    // time_s counts from the origin (the clock map's reference zero, when there is one).
    let start_ns = rec.origin_ns();
    // Names are checked against the index first, so a typo costs no read.
    let known = rec.signal_refs();
    // MDF carries the raw frames too, so a recording without decoded channels still has
    // something to give.
    if known.is_empty() && !(format == Format::Mf4 && sel.signals.is_empty()) {
        return Err(ExportError::Selection(format!(
            "{}: no decoded channels to export; decode it first with `bellows decode {} --dbc X.dbc -o OUT.mcap`",
            input.display(),
            input.display()
        )));
    }
    // Every name asked for must match: a typo would otherwise quietly drop a column.
    let unmatched: Vec<&String> = sel.signals.iter().filter(|want| !known.iter().any(|r| r.is_named(want))).collect();
    if !unmatched.is_empty() {
        let all = rec.signal_names();
        return Err(ExportError::NotFound(format!(
            "{}: no signal {}; it has: {}",
            input.display(),
            unmatched.iter().map(|s| format!("`{s}`")).collect::<Vec<_>>().join(", "),
            all.join(", ")
        )));
    }
    // Only the messages that hold a chosen signal are read.
    let wanted_messages: Vec<(String, String)> = known
        .iter()
        .filter(|r| sel.signals.is_empty() || sel.signals.iter().any(|w| r.is_named(w)))
        .map(|r| (r.bus.clone(), r.message.clone()))
        .collect();
    let include = |bus: &str, m: &str| wanted_messages.iter().any(|(b, mm)| b == bus && mm == m);
    if format == Format::Mf4 {
        // Frames and tables in one pass: MDF carries both.
        return mf4::export(&rec, input, dir, &include, &known, sel);
    }
    let schemas = rec.table_schemas(&include);
    let chosen = chosen_tables(&schemas, sel, &known);
    if format == Format::Mat {
        return export_mat(&rec, input, dir, &include, &schemas, &chosen);
    }
    if matches!(format, Format::Rpc3 | Format::Rpc3Float) {
        return crate::rpc3_export::export_rpc3(&rec, input, dir, &include, &schemas, &chosen, format, sel.resample_hz);
    }
    if sel.resample_hz.is_some() {
        return Err(ExportError::Selection(
            "--resample-hz is for --format rpc3 (tables keep each message's times)".into(),
        ));
    }
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.to_path_buf(),
        action: "cannot create",
        source,
    })?;
    let mut outs: Vec<TableOut> = chosen
        .iter()
        .map(|c| TableOut::create(c, &schemas[c.table], dir, format, input, start_ns))
        .collect::<Result<_>>()?;
    let stopped =
        stream_rows(&rec, &include, &schemas, &chosen, start_ns, None, &mut |k, time, cols| outs[k].rows(time, cols))?;
    let stopped = stopped_text(input, stopped);
    let mut report = ExportReport::new(input, start_ns, stopped);
    for (c, out) in chosen.iter().zip(outs) {
        let t = &schemas[c.table];
        let (file, rows, columns) = out.finish()?;
        report.tables.push(TableReport { file, bus: t.bus.clone(), message: t.message.clone(), rows, columns });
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

/// A table chosen for export: its index among the schemas, the selection for it, the
/// signals picked (indices into its columns), and the name its file or variable gets.
pub(crate) struct Chosen {
    pub(crate) table: usize,
    pub(crate) own: Selection,
    pub(crate) picked: Vec<usize>,
    pub(crate) stem: String,
}

/// The tables that hold a chosen signal.
pub(crate) fn chosen_tables(schemas: &[Table], sel: &Selection, known: &[recording::read::SignalRef]) -> Vec<Chosen> {
    schemas
        .iter()
        .enumerate()
        .filter_map(|(table, t)| {
            let own = sel.for_table(t);
            let picked: Vec<usize> = (0..t.signals.len()).filter(|&i| own.wants(t, &t.signals[i])).collect();
            (!picked.is_empty()).then(|| Chosen { table, own, picked, stem: table_stem(t, known) })
        })
        .collect()
}

/// Rows handed on by [`stream_rows`]: `(chosen, time_s, picked columns)`.
pub(crate) type RowSink<'a> = dyn FnMut(usize, &[f64], &[Vec<Option<f64>>]) -> Result<()> + 'a;

/// Stream the rows of the `chosen` tables inside the window, in file order:
/// `sink(k, time_s, columns)` for the k-th chosen table, with its picked columns only.
/// Memory is a few chunks' rows, except for a table whose time base is rebuilt from
/// its counter (`counter_rate_hz`): that needs each run's median offset, so such a
/// table is held whole and handed on at the end.
pub(crate) fn stream_rows(
    rec: &recording::Recording,
    include: &dyn Fn(&str, &str) -> bool,
    schemas: &[Table],
    chosen: &[Chosen],
    start_ns: u64,
    frames: Option<&mut recording::read::FrameSink<'_>>,
    sink: &mut RowSink<'_>,
) -> Result<Option<recording::scan::Stop>> {
    let mut of_table: Vec<Option<usize>> = vec![None; schemas.len()];
    for (k, c) in chosen.iter().enumerate() {
        of_table[c.table] = Some(k);
    }
    let mut held: Vec<Option<Table>> =
        chosen.iter().map(|c| c.own.counter_rate_hz.is_some().then(|| schemas[c.table].clone())).collect();
    // The sink's error, kept while the reader is told to stop.
    let mut failed: Option<ExportError> = None;
    let mut emit = |k: usize, times: &[f64], cols: &[&[Option<f64>]], failed: &mut Option<ExportError>| {
        let c = &chosen[k];
        let rows: Vec<usize> = (0..times.len()).filter(|&r| c.own.in_window(times[r])).collect();
        if rows.is_empty() {
            return Ok(());
        }
        let time: Vec<f64> = rows.iter().map(|&r| times[r]).collect();
        let picked: Vec<Vec<Option<f64>>> =
            c.picked.iter().map(|&i| rows.iter().map(|&r| cols[i][r]).collect()).collect();
        sink(k, &time, &picked).map_err(|e| {
            *failed = Some(e);
            recording::RecordingError::Stopped
        })
    };
    let read = rec.stream_tables(include, frames, &mut |i, time_ns, cols| {
        let Some(k) = of_table[i] else { return Ok(()) };
        if let Some(t) = &mut held[k] {
            t.time_ns.extend_from_slice(time_ns);
            for (dst, src) in t.columns.iter_mut().zip(cols) {
                dst.extend_from_slice(src);
            }
            return Ok(());
        }
        let times: Vec<f64> = time_ns.iter().map(|t| recording::time::seconds_since(*t, start_ns)).collect();
        let cols: Vec<&[Option<f64>]> = cols.iter().map(Vec::as_slice).collect();
        emit(k, &times, &cols, &mut failed)
    });
    if let Some(e) = failed.take() {
        return Err(e);
    }
    let stopped = read?;
    for (k, t) in held.into_iter().enumerate() {
        let Some(t) = t else { continue };
        let (times, _) = t.times_s(start_ns, chosen[k].own.counter_rate_hz).map_err(ExportError::Selection)?;
        let cols: Vec<&[Option<f64>]> = t.columns.iter().map(Vec::as_slice).collect();
        let r = emit(k, &times, &cols, &mut failed);
        if let Some(e) = failed.take() {
            return Err(e);
        }
        r?;
    }
    Ok(stopped)
}

/// Rows buffered per table before they go to polars as one batch: a Parquet row
/// group, a CSV block. Counted in cells, so that a wide table flushes sooner and the
/// buffers together stay within tens of MB whatever the recording's length.
const BATCH_CELLS: usize = 1 << 20;

/// One table's file as its rows arrive (CSV or Parquet, through polars' batched
/// writers).
struct TableOut {
    path: PathBuf,
    headers: Vec<String>,
    writer: Batched,
    time: Vec<f64>,
    cols: Vec<Vec<Option<f64>>>,
    rows: usize,
}

enum Batched {
    Csv(polars::io::csv::write::BatchedWriter<File>),
    // Boxed: the Parquet writer is six times the CSV one.
    Parquet(Box<polars::io::parquet::write::BatchedWriter<File>>),
}

impl TableOut {
    fn create(c: &Chosen, t: &Table, dir: &Path, format: Format, input: &Path, start_ns: u64) -> Result<TableOut> {
        let path = dir.join(format!("{}.{}", c.stem, format.ext()));
        let mut headers = vec!["time_s".to_string()];
        headers.extend(c.picked.iter().map(|&i| {
            let name = &t.signals[i];
            if t.units[i].is_empty() { name.clone() } else { format!("{name} [{}]", t.units[i]) }
        }));
        let schema: Schema = headers.iter().map(|h| Field::new(h.as_str().into(), DataType::Float64)).collect();
        let file = File::create(&path).map_err(|source| ExportError::Io {
            path: path.clone(),
            action: "cannot create",
            source,
        })?;
        // No BufWriter: its flush on drop would hide a write error (a full disk); polars
        // writes each batch in large blocks itself.
        let out = file;
        let polars = |source| ExportError::Polars { path: path.clone(), source };
        let writer = match format {
            Format::Parquet => {
                let meta = KeyValueMetadata::from_static(vec![
                    ("bellows.start_ns".into(), start_ns.to_string()),
                    ("bellows.source".into(), input.display().to_string()),
                    ("bellows.bus".into(), t.bus.clone()),
                    ("bellows.message".into(), t.message.clone()),
                ]);
                Batched::Parquet(Box::new(
                    ParquetWriter::new(out).with_key_value_metadata(Some(meta)).batched(&schema).map_err(polars)?,
                ))
            }
            // (MAT, MDF and RPC III write one file for every message: not here.)
            Format::Csv | Format::Mat | Format::Mf4 | Format::Rpc3 | Format::Rpc3Float => {
                Batched::Csv(CsvWriter::new(out).include_header(true).batched(&schema).map_err(polars)?)
            }
        };
        let width = c.picked.len();
        Ok(TableOut { path, headers, writer, time: Vec::new(), cols: vec![Vec::new(); width], rows: 0 })
    }

    fn rows(&mut self, time: &[f64], cols: &[Vec<Option<f64>>]) -> Result<()> {
        self.time.extend_from_slice(time);
        for (dst, src) in self.cols.iter_mut().zip(cols) {
            dst.extend_from_slice(src);
        }
        if self.time.len() * (self.cols.len() + 1) >= BATCH_CELLS {
            self.flush()?;
        }
        Ok(())
    }

    fn flush(&mut self) -> Result<()> {
        if self.time.is_empty() {
            return Ok(());
        }
        self.rows += self.time.len();
        let mut columns = vec![Column::new(self.headers[0].as_str().into(), std::mem::take(&mut self.time))];
        for (h, c) in self.headers[1..].iter().zip(&mut self.cols) {
            columns.push(Column::new(h.as_str().into(), std::mem::take(c)));
        }
        let polars = |source| ExportError::Polars { path: self.path.clone(), source };
        let df = DataFrame::new_infer_height(columns).map_err(polars)?;
        match &mut self.writer {
            Batched::Csv(w) => w.write_batch(&df),
            Batched::Parquet(w) => w.write_batch(&df),
        }
        .map_err(polars)
    }

    /// Flush, close: the file, its rows and its column headers.
    fn finish(mut self) -> Result<(PathBuf, usize, Vec<String>)> {
        self.flush()?;
        let polars = |source| ExportError::Polars { path: self.path.clone(), source };
        match &mut self.writer {
            Batched::Csv(w) => w.finish().map_err(polars)?,
            Batched::Parquet(w) => w.finish().map(|_| ()).map_err(polars)?,
        }
        Ok((self.path, self.rows, self.headers))
    }
}

/// Where a damaged or truncated recording stopped being readable, as the report and a
/// warning say it.
pub(crate) fn stopped_text(input: &Path, stopped: Option<recording::scan::Stop>) -> Option<String> {
    stopped.map(|st| {
        let text = format!(
            "{}: readable up to byte {} ({}); the tables hold what came before; `bellows recover {} OUT.mcap` rebuilds the rest",
            input.display(),
            st.offset,
            st.reason,
            input.display()
        );
        tracing::warn!("{text}");
        text
    })
}

/// The file of a one-file format: `dir` itself when it has the format's extension,
/// else `dir/recording.<ext>` (the folder is made).
pub(crate) fn one_file(dir: &Path, format: Format) -> Result<PathBuf> {
    let rpc3 = matches!(format, Format::Rpc3 | Format::Rpc3Float)
        && crate::input::FileKind::of(dir) == Some(crate::input::FileKind::Rpc3);
    if rpc3 || dir.extension().is_some_and(|e| e.eq_ignore_ascii_case(format.ext())) {
        return Ok(dir.to_path_buf());
    }
    std::fs::create_dir_all(dir).map_err(|source| ExportError::Io {
        path: dir.to_path_buf(),
        action: "cannot create",
        source,
    })?;
    Ok(dir.join(format!("recording.{}", format.ext())))
}

/// The name a message's table gets: the message, or `bus_Message` when two buses carry
/// messages of that name.
fn table_stem(t: &Table, known: &[recording::read::SignalRef]) -> String {
    let clash = known.iter().any(|o| o.message == t.message && o.bus != t.bus);
    if clash { format!("{}_{}", t.bus, t.message) } else { t.message.clone() }
}

/// The chosen messages into one MAT-file: `dir` itself when it ends in `.mat`, else
/// `dir/recording.mat`. MAT v5 states each array's length before its values, so the
/// rows are counted in a first pass and the values written in a second, into the room
/// the first left: memory does not grow with the recording, and the file is read twice.
fn export_mat(
    rec: &recording::Recording,
    input: &Path,
    dir: &Path,
    include: &dyn Fn(&str, &str) -> bool,
    schemas: &[Table],
    chosen: &[Chosen],
) -> Result<ExportReport> {
    use mat::{Value, matlab_name};
    let path = one_file(dir, Format::Mat)?;
    let start_ns = rec.origin_ns();
    let mut counts = vec![0u64; chosen.len()];
    let stopped = stream_rows(rec, include, schemas, chosen, start_ns, None, &mut |k, time, _| {
        counts[k] += time.len() as u64;
        Ok(())
    })?;
    let stopped = stopped_text(input, stopped);
    let mut taken = std::collections::HashSet::from(["recording".to_string()]);
    let mut report = ExportReport::new(input, start_ns, stopped);
    let mut vars = Vec::new();
    for (c, &n) in chosen.iter().zip(&counts) {
        let t = &schemas[c.table];
        let var = matlab_name(&c.stem, &mut taken);
        let mut fields_taken =
            std::collections::HashSet::from(["time_s", "units", "names", "bus", "message"].map(String::from));
        let mut fields = vec![("time_s".to_string(), Value::Later(n))];
        let (mut units, mut names) = (Vec::new(), Vec::new());
        let mut columns = vec!["time_s".to_string()];
        for &i in &c.picked {
            let signal = &t.signals[i];
            let field = matlab_name(signal, &mut fields_taken);
            fields.push((field.clone(), Value::Later(n)));
            units.push((field.clone(), Value::Text(t.units[i].clone())));
            names.push((field.clone(), Value::Text(signal.clone())));
            columns.push(field);
        }
        fields.push(("units".into(), Value::Struct(units)));
        fields.push(("names".into(), Value::Struct(names)));
        fields.push(("bus".into(), Value::Text(t.bus.clone())));
        fields.push(("message".into(), Value::Text(t.message.clone())));
        report.tables.push(TableReport {
            file: path.clone(),
            bus: t.bus.clone(),
            message: t.message.clone(),
            rows: n as usize,
            columns,
        });
        vars.push((var, Value::Struct(fields)));
    }
    // The recording: where it came from, its start to the nanosecond (as text: a
    // double holds 1.8e18 ns only to 256 ns), and its metadata records.
    let mut meta = vec![
        ("source".to_string(), Value::Text(input.display().to_string())),
        ("start_ns".to_string(), Value::Text(start_ns.to_string())),
        ("start_utc".to_string(), Value::Text(recording::time::utc_text(start_ns))),
    ];
    let mut meta_taken = std::collections::HashSet::from(["source", "start_ns", "start_utc"].map(String::from));
    for (name, map) in rec.metadata() {
        let mut keys = std::collections::HashSet::new();
        let entries = map.iter().map(|(k, v)| (matlab_name(k, &mut keys), Value::Text(v.clone()))).collect();
        meta.push((matlab_name(name, &mut meta_taken), Value::Struct(entries)));
    }
    vars.push(("recording".into(), Value::Struct(meta)));
    let mut out = mat::create(&path, &vars, &format!("written by Bellows from {}", input.display()))?;
    // The columns in the order the variables hold them: per table, time then signals.
    let first: Vec<usize> =
        chosen.iter().scan(0, |at, c| Some(std::mem::replace(at, *at + 1 + c.picked.len()))).collect();
    stream_rows(rec, include, schemas, chosen, start_ns, None, &mut |k, time, cols| {
        out.push(first[k], time)?;
        for (j, col) in cols.iter().enumerate() {
            // A sample the message did not carry (a multiplexed signal) is NaN.
            let v: Vec<f64> = col.iter().map(|x| x.unwrap_or(f64::NAN)).collect();
            out.push(first[k] + 1 + j, &v)?;
        }
        Ok(())
    })?;
    out.finish()?;
    Ok(report)
}
