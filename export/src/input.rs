//! Reading a signal back for analysis, from any of the three inputs Bellows accepts:
//! an MCAP recording with decoded channels, or a CSV or Parquet table with a `time_s`
//! column and one column per signal (what `bellows export` writes, or a table from
//! Adams, Simulink or a spreadsheet). Columns named `name [unit]` give their unit.

use std::fs::File;
use std::path::Path;

use daq::series::Series;
use polars::prelude::*;

use crate::{ExportError, Result};

/// The kinds of input file, by extension.
fn kind(path: &Path) -> Option<&'static str> {
    match path.extension().and_then(|e| e.to_str()).map(|e| e.to_ascii_lowercase()).as_deref() {
        Some("mcap") => Some("mcap"),
        Some("csv") => Some("csv"),
        Some("parquet" | "pq") => Some("parquet"),
        _ => None,
    }
}

/// Read a whole table (CSV or Parquet).
pub fn read_frame(path: &Path) -> Result<DataFrame> {
    let polars = |source: PolarsError| ExportError::PolarsRead { path: path.to_path_buf(), source };
    match kind(path) {
        // Types from the whole file: a column whose first rows happen to be integers
        // ("0") must not be read as i64 and then fail on "0.5".
        Some("csv") => CsvReadOptions::default()
            .with_has_header(true)
            .with_infer_schema_length(None)
            .try_into_reader_with_file_path(Some(path.to_path_buf()))
            .map_err(polars)?
            .finish()
            .map_err(polars),
        Some("parquet") => {
            let f = File::open(path).map_err(|source| ExportError::Io {
                path: path.to_path_buf(),
                action: "cannot open",
                source,
            })?;
            ParquetReader::new(f).finish().map_err(polars)
        }
        _ => Err(ExportError::Selection(format!(
            "{}: not a table; give a .csv or .parquet file (or an .mcap recording)",
            path.display()
        ))),
    }
}

/// Split `name [unit]` into its parts.
fn split_header(h: &str) -> (&str, &str) {
    match h.trim_end().strip_suffix(']').and_then(|s| s.rsplit_once(" [")) {
        Some((n, u)) => (n, u),
        None => (h, ""),
    }
}

/// A column as `f64`s, nulls as NaN (so gaps are seen, never silently dropped).
fn column_f64(df: &DataFrame, header: &str, path: &Path) -> Result<Vec<f64>> {
    let polars = |source: PolarsError| ExportError::PolarsRead { path: path.to_path_buf(), source };
    let c = df.column(header).map_err(polars)?.cast(&DataType::Float64).map_err(polars)?;
    Ok(c.f64().map_err(polars)?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
}

/// A column of an already read table as `f64`s (nulls as NaN).
pub fn read_series_from_frame(df: &DataFrame, header: &str) -> Result<Vec<f64>> {
    column_f64(df, header, Path::new("table"))
}

/// The names of a table's signal columns (everything but `time_s`), with units.
pub fn table_signals(path: &Path) -> Result<Vec<String>> {
    let df = read_frame(path)?;
    Ok(df.get_column_names().iter().map(|c| c.to_string()).filter(|c| c != "time_s").collect())
}

/// One signal by name. For MCAP the name is `signal`, `Message.signal` or
/// `bus/Message.signal`; for tables it is the column header with or without its
/// ` [unit]`. Rows whose value is null or NaN are dropped from MCAP (a multiplexed
/// signal's absent rows) but kept as NaN from tables, where they are gaps.
pub fn read_series(path: &Path, name: &str) -> Result<Series> {
    if kind(path) == Some("mcap") {
        return Ok(daq::series::read_signal(path, name)?);
    }
    let df = read_frame(path)?;
    let headers: Vec<String> = df.get_column_names().iter().map(|c| c.to_string()).collect();
    if !headers.iter().any(|h| h == "time_s") {
        return Err(ExportError::Selection(format!(
            "{}: no `time_s` column (seconds); it has: {}",
            path.display(),
            headers.join(", ")
        )));
    }
    let hit = headers.iter().find(|h| h.as_str() == name || split_header(h).0 == name).ok_or_else(|| {
        ExportError::Selection(format!(
            "{}: no column `{name}`; it has: {}",
            path.display(),
            headers.iter().filter(|h| h.as_str() != "time_s").cloned().collect::<Vec<_>>().join(", ")
        ))
    })?;
    let (n, unit) = split_header(hit);
    Ok(Series {
        name: n.to_string(),
        unit: unit.to_string(),
        start_ns: 0,
        time_s: column_f64(&df, "time_s", path)?,
        values: column_f64(&df, hit, path)?,
    })
}

/// Names a user may give for the signals of `path`, for error messages and `--list`.
pub fn signal_names(path: &Path) -> Result<Vec<String>> {
    if kind(path) == Some("mcap") {
        let (tables, _) = daq::series::read_tables(path)?;
        return Ok(tables
            .iter()
            .flat_map(|t| t.signals.iter().map(move |s| format!("{}/{}.{s}", t.bus, t.message)))
            .collect());
    }
    table_signals(path)
}

#[cfg(test)]
mod tests {
    use super::*;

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
        }
        // Integers in the first rows, a fraction far below: still one f64 column.
        let mixed = dir.path().join("mixed.csv");
        let mut text = String::from("time_s,v\n");
        for i in 0..5000 {
            text.push_str(&format!("{i},{}\n", if i < 4000 { "0".to_string() } else { format!("{}.5", i) }));
        }
        std::fs::write(&mixed, text).unwrap();
        assert_eq!(read_series(&mixed, "v").unwrap().values[4001], 4001.5);
        std::fs::write(dir.path().join("x.txt"), "a").unwrap();
        assert!(read_series(&dir.path().join("x.txt"), "a").unwrap_err().to_string().contains("not a table"));
    }
}
