//! The one reader of tables: CSV and other delimited or whitespace-separated text
//! (through the `csv` crate, or split on whitespace for Adams-style `.tab` files), and
//! Parquet (through polars), and MTS 793 and TestSuite text exports ([`crate::mts`]).
//! Every table input of Bellows goes through here: analysis
//! inputs, load tables, Adams/Simulink results, road profiles and the seed tables.
//!
//! A column holds numbers when every non-empty cell is one (an empty cell is a gap,
//! NaN); otherwise it holds text, and asking for it as numbers is an error that names
//! the line and column of the first cell that is not a number.

use std::path::{Path, PathBuf};

#[cfg(feature = "polars")]
use polars::prelude::*;

use crate::{ExportError, Result};

/// How a text table's cells are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Delimiter {
    /// By the file's extension: `.csv` comma, `.tsv` tab, anything else whitespace.
    #[default]
    Auto,
    /// One character (quotes are honoured).
    Char(u8),
    /// Runs of spaces and tabs.
    Whitespace,
}

/// How to read a text table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TextOptions {
    /// How cells are separated.
    pub delimiter: Delimiter,
    /// The line holding the column names (1-based; earlier lines are skipped); 0 when
    /// the table has no header and columns are named by number ("1", "2", ...).
    pub header_line: usize,
    /// Lines between the header and the data (a units row, say).
    pub skip_after_header: usize,
}

impl Default for TextOptions {
    fn default() -> Self {
        TextOptions { delimiter: Delimiter::Auto, header_line: 1, skip_after_header: 0 }
    }
}

/// A column's cells.
#[derive(Debug, Clone, PartialEq)]
pub enum Cells {
    /// Every non-empty cell is a number; empty cells are NaN.
    Numbers(Vec<f64>),
    /// Some cell is not a number: every cell as written.
    Text(Vec<String>),
}

/// A table as read.
#[derive(Debug, Clone)]
pub struct Table {
    /// The file.
    pub path: PathBuf,
    /// Column names as written (with any ` [unit]`).
    pub headers: Vec<String>,
    /// One per header.
    pub columns: Vec<Cells>,
    /// The 1-based file line of each row (Parquet: the row number).
    pub lines: Vec<usize>,
}

/// Split `name [unit]` into its parts.
pub fn split_header(h: &str) -> (&str, &str) {
    match h.trim_end().strip_suffix(']').and_then(|s| s.rsplit_once(" [")) {
        Some((n, u)) => (n.trim(), u.trim()),
        None => (h.trim(), ""),
    }
}

impl Table {
    /// Read a `.parquet`/`.pq` file, or any other as text with `options`.
    pub fn read(path: &Path, options: &TextOptions) -> Result<Table> {
        match extension(path).as_str() {
            "parquet" | "pq" => read_parquet(path),
            _ => {
                let text = std::fs::read_to_string(path).map_err(|source| ExportError::Io {
                    path: path.to_path_buf(),
                    action: "cannot read",
                    source,
                })?;
                // An MTS 793 or TestSuite export (its own header block and units row).
                if *options == TextOptions::default() && crate::mts::sniff(&text) {
                    return Ok(crate::mts::parse(path, &text)?.0);
                }
                Table::parse(path, &text, options)
            }
        }
    }

    /// Parse text (a file's, or one compiled in); `path` names it in errors.
    pub fn parse(path: &Path, text: &str, options: &TextOptions) -> Result<Table> {
        let bad = |message: String| ExportError::Table { path: path.to_path_buf(), message };
        let delimiter = match options.delimiter {
            Delimiter::Auto => match extension(path).as_str() {
                "csv" => Delimiter::Char(b','),
                "tsv" => Delimiter::Char(b'\t'),
                _ => Delimiter::Whitespace,
            },
            d => d,
        };
        // (line, cells) of every non-empty line.
        let mut rows: Vec<(usize, Vec<String>)> = Vec::new();
        match delimiter {
            Delimiter::Char(c) => {
                let mut reader = csv::ReaderBuilder::new()
                    .has_headers(false)
                    .flexible(true)
                    .delimiter(c)
                    .trim(csv::Trim::All)
                    .from_reader(text.as_bytes());
                let (mut counted_at, mut counted_line) = (0usize, 1usize);
                for record in reader.records() {
                    let record = record.map_err(|e| {
                        let line = e.position().map_or(0, |p| p.line());
                        bad(format!("line {line}: {e}"))
                    })?;
                    // The byte offset, not the reader's line count: that skips empty lines.
                    let mut at = record.position().map_or(0, |p| p.byte() as usize).min(text.len());
                    // A record after empty lines starts where they do.
                    while at < text.len() && matches!(text.as_bytes()[at], b'\n' | b'\r') {
                        at += 1;
                    }
                    // Counted on from the previous record: a table has millions of lines.
                    counted_line += text.as_bytes()[counted_at..at].iter().filter(|&&b| b == b'\n').count();
                    counted_at = at;
                    let line = counted_line;
                    if record.iter().all(str::is_empty) {
                        continue;
                    }
                    rows.push((line, record.iter().map(str::to_string).collect()));
                }
            }
            _ => {
                for (i, l) in text.lines().enumerate() {
                    if !l.trim().is_empty() {
                        rows.push((i + 1, l.split_whitespace().map(|c| c.trim_matches('"').to_string()).collect()));
                    }
                }
            }
        }
        let headers: Vec<String> = match options.header_line {
            0 => Vec::new(),
            n => {
                let total = text.lines().count();
                rows.iter()
                    .find(|(line, _)| *line == n)
                    .map(|(_, cells)| cells.clone())
                    .ok_or_else(|| bad(format!("header_line {n}, but line {n} of {total} is empty or missing")))?
            }
        };
        let first_data = options.header_line + options.skip_after_header;
        let data: Vec<&(usize, Vec<String>)> = rows.iter().filter(|(line, _)| *line > first_data).collect();
        let width =
            if headers.is_empty() { data.iter().map(|(_, c)| c.len()).max().unwrap_or(0) } else { headers.len() };
        let headers = if headers.is_empty() { (1..=width).map(|i| i.to_string()).collect() } else { headers };
        let mut columns = Vec::with_capacity(width);
        for k in 0..width {
            let cells: Vec<&str> = data.iter().map(|(_, c)| c.get(k).map_or("", String::as_str)).collect();
            let numbers: Option<Vec<f64>> =
                cells.iter().map(|c| if c.is_empty() { Some(f64::NAN) } else { c.parse::<f64>().ok() }).collect();
            columns.push(match numbers {
                Some(v) => Cells::Numbers(v),
                None => Cells::Text(cells.iter().map(|c| c.to_string()).collect()),
            });
        }
        Ok(Table { path: path.to_path_buf(), headers, columns, lines: data.iter().map(|(l, _)| *l).collect() })
    }

    /// Rows of data.
    pub fn rows(&self) -> usize {
        self.lines.len()
    }

    /// The column `key` names: its header, its name without ` [unit]`, or its 1-based
    /// number.
    pub fn find(&self, key: &str) -> Result<usize> {
        if let Some(i) = self.headers.iter().position(|h| h == key || split_header(h).0 == key) {
            return Ok(i);
        }
        if let Ok(n) = key.parse::<usize>()
            && n >= 1
            && n <= self.headers.len()
        {
            return Ok(n - 1);
        }
        Err(ExportError::Table {
            path: self.path.clone(),
            message: format!("no column `{key}`; it has: {}", self.headers.join(", ")),
        })
    }

    /// Column `i` as numbers (gaps NaN); an error naming the line and column of the
    /// first cell that is not a number.
    pub fn numbers(&self, i: usize) -> Result<&[f64]> {
        match &self.columns[i] {
            Cells::Numbers(v) => Ok(v),
            Cells::Text(cells) => {
                let (row, cell) = cells
                    .iter()
                    .enumerate()
                    .find(|(_, c)| !c.is_empty() && c.parse::<f64>().is_err())
                    .expect("a text column has a cell that is not a number");
                Err(ExportError::Table {
                    path: self.path.clone(),
                    message: format!(
                        "line {}, column {} (`{}`): `{cell}` is not a number",
                        self.lines[row],
                        i + 1,
                        self.headers[i]
                    ),
                })
            }
        }
    }

    /// Column `i` as text.
    pub fn text(&self, i: usize) -> Vec<String> {
        match &self.columns[i] {
            Cells::Text(v) => v.clone(),
            Cells::Numbers(v) => v.iter().map(|x| if x.is_nan() { String::new() } else { x.to_string() }).collect(),
        }
    }
}

fn extension(path: &Path) -> String {
    path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).unwrap_or_default()
}

/// Without polars (the fuzz targets' build) there is no Parquet reader.
#[cfg(not(feature = "polars"))]
fn read_parquet(path: &Path) -> Result<Table> {
    Err(ExportError::Table {
        path: path.to_path_buf(),
        message: "this build reads no Parquet (the export crate's `polars` feature is off)".into(),
    })
}

#[cfg(feature = "polars")]
fn read_parquet(path: &Path) -> Result<Table> {
    let polars = |source: PolarsError| ExportError::PolarsRead { path: path.to_path_buf(), source };
    let f = std::fs::File::open(path).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        action: "cannot open",
        source,
    })?;
    let df = ParquetReader::new(f).finish().map_err(polars)?;
    let mut headers = Vec::new();
    let mut columns = Vec::new();
    for c in df.columns() {
        headers.push(c.name().to_string());
        columns.push(match c.cast(&DataType::Float64) {
            Ok(n) if c.dtype().is_primitive_numeric() || c.dtype().is_bool() || c.dtype().is_null() => {
                Cells::Numbers(n.f64().map_err(polars)?.iter().map(|v| v.unwrap_or(f64::NAN)).collect())
            }
            _ => {
                let s = c.cast(&DataType::String).map_err(polars)?;
                Cells::Text(s.str().map_err(polars)?.iter().map(|v| v.unwrap_or("").to_string()).collect())
            }
        });
    }
    Ok(Table { path: path.to_path_buf(), headers, columns, lines: (1..=df.height()).collect() })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_with_quotes_gaps_text_and_units() {
        let p = Path::new("t.csv");
        let t = Table::parse(
            p,
            "\"time_s\",load [N],seat\n0,1.5,front\n0.5,,rear\n\n1.0,x,middle\n",
            &TextOptions::default(),
        )
        .unwrap();
        assert_eq!(t.headers, ["time_s", "load [N]", "seat"]);
        assert_eq!(t.numbers(0).unwrap(), [0.0, 0.5, 1.0]);
        assert_eq!(t.find("load").unwrap(), 1);
        let e = t.numbers(1).unwrap_err().to_string();
        assert!(e.contains("t.csv") && e.contains("line 5, column 2") && e.contains("`x`"), "{e}");
        assert_eq!(t.text(2), ["front", "rear", "middle"]);
        assert_eq!(split_header("load [kN]"), ("load", "kN"));
        assert!(t.find("pressure").unwrap_err().to_string().contains("it has: time_s, load [N], seat"));
    }

    #[test]
    fn whitespace_tables_with_title_lines_and_no_header() {
        let text = "Adams/View model bus\n TIME  ACC_Z\n 0.0  1000.0\n 0.5  -2500.0\n";
        let o = TextOptions { header_line: 2, ..TextOptions::default() };
        let t = Table::parse(Path::new("bump.tab"), text, &o).unwrap();
        assert_eq!(t.numbers(t.find("ACC_Z").unwrap()).unwrap(), [1000.0, -2500.0]);
        assert_eq!(t.lines, [3, 4]);
        let none = TextOptions { header_line: 0, ..TextOptions::default() };
        let t = Table::parse(Path::new("bump.tab"), text, &none).unwrap();
        assert!(t.numbers(t.find("1").unwrap()).unwrap_err().to_string().contains("line 1, column 1"));
        let semi = TextOptions { delimiter: Delimiter::Char(b';'), ..TextOptions::default() };
        let t = Table::parse(Path::new("x.txt"), "t;v\n0;1\n1;2\n", &semi).unwrap();
        assert_eq!(t.numbers(1).unwrap(), [1.0, 2.0]);
    }
}
