//! MTS text exports, read into the one table reader's [`Table`]: the 793 software's
//! MPT data file (`Specimen.dat`) and TestSuite's data-file exports.
//!
//! - An MPT data file opens with a format line, as the 793 manual documents it:
//!   `MTS793|progName|sLanguage|version|iDelim|sDecimal|sDate|sTime|iCountry|iDate|iTime|sCode`,
//!   such as `MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A`: `iDelim` 0 for space (plain), 1 for
//!   comma (Lotus, text in quotes), 2 for tab (Excel); `sDecimal` the decimal sign.
//!   The line is written again before each buffer unless "Write First Data Header
//!   Only" is set.
//! - A TestSuite export has no format line: a block of `Key: value` lines, then the
//!   columns as in an MPT file. Its delimiter is the one of tab, comma and semicolon
//!   that splits the names line most.
//!
//! After the format line, both hold a header block (`Key: value` lines, kept as
//! metadata), a names line, a units line (`sec`, `kN`, `mm`), and rows of numbers; a
//! buffer's header again (the same names) continues the table. The time column is the
//! first whose name holds "time" and whose unit is a time; it becomes `time_s` (in
//! seconds), and every other column `name [unit]`, so the analyses take the unit from
//! the header as for any table.

use std::path::Path;

use crate::table::{Cells, Table};
use crate::units::{self, Quantity};
use crate::{ExportError, Result};

/// How the cells of an MTS export are separated and written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Format {
    /// The delimiter: `b' '` (runs of spaces), `b','`, `b'\t'` or `b';'`.
    pub delimiter: u8,
    /// The decimal sign.
    pub decimal: char,
}

/// The format line of an MPT data file, or `None` when `line` is not one.
pub fn format_line(line: &str) -> Option<std::result::Result<Format, String>> {
    let fields: Vec<&str> = line.trim_end_matches(['\r', '\n']).split('|').collect();
    if fields.first() != Some(&"MTS793") {
        return None;
    }
    if fields.len() < 6 {
        return Some(Err(format!(
            "line 1: the MTS793 format line has {} fields, the 793 manual's has 12 \
             (MTS793|progName|sLanguage|version|iDelim|sDecimal|...)",
            fields.len()
        )));
    }
    let delimiter = match fields[4].trim() {
        "0" => b' ',
        "1" => b',',
        "2" => b'\t',
        other => {
            return Some(Err(format!(
                "line 1: iDelim (field 5 of the MTS793 line) is `{other}`; the 793 manual knows 0 (space), 1 (comma) \
                 and 2 (tab)"
            )));
        }
    };
    let mut decimal = fields[5].chars();
    let decimal = match (decimal.next(), decimal.next()) {
        (Some(c), None) if c == '.' || c == ',' => c,
        _ => {
            return Some(Err(format!(
                "line 1: sDecimal (field 6 of the MTS793 line) is `{}`; a decimal sign is `.` or `,`",
                fields[5]
            )));
        }
    };
    if delimiter == b',' && decimal == ',' {
        return Some(Err("line 1: the MTS793 line says both the delimiter and the decimal sign are commas".into()));
    }
    Some(Ok(Format { delimiter, decimal }))
}

/// The cells of `line`: split on the delimiter (quotes removed), or on runs of
/// spaces for a plain file.
fn cells(line: &str, delimiter: u8) -> Vec<String> {
    let trimmed = line.trim_end_matches(['\r', '\n']);
    let raw: Vec<&str> = if delimiter == b' ' {
        trimmed.split_whitespace().collect()
    } else {
        trimmed.split(delimiter as char).collect()
    };
    raw.iter().map(|c| c.trim().trim_matches('"').trim().to_string()).collect()
}

/// A cell as a number with `decimal` as the decimal sign.
fn number(cell: &str, decimal: char) -> Option<f64> {
    if decimal == ',' { cell.replace(',', ".").parse().ok() } else { cell.parse().ok() }
}

/// Whether `cells` are a row of data: a number in at least one, and every other empty
/// (a value not written, read as NaN).
fn numeric(cells: &[String], decimal: char) -> bool {
    cells.iter().any(|c| number(c, decimal).is_some())
        && cells.iter().all(|c| c.is_empty() || number(c, decimal).is_some())
}

/// `cells` cut to `n` when what is beyond is empty (a delimiter at the end of the
/// line, as spreadsheet exports write one).
fn fit(mut cells: Vec<String>, n: usize) -> Vec<String> {
    while cells.len() > n && cells.last().is_some_and(String::is_empty) {
        cells.pop();
    }
    cells
}

/// The names of a names line (a delimiter at its end dropped), when it is one: two or
/// more cells, none empty and none a number.
fn names_of(line: &str, f: Format) -> Option<Vec<String>> {
    let names = fit(cells(line, f.delimiter), 0);
    (names.len() >= 2 && names.iter().all(|c| !c.is_empty() && number(c, f.decimal).is_none())).then_some(names)
}

/// The units line under `n` names: as many cells (a unit may be empty), none a number.
fn units_of(line: &str, n: usize, f: Format) -> Option<Vec<String>> {
    let mut units = fit(cells(line, f.delimiter), n);
    if units.len() < n && line.trim().is_empty() {
        return None;
    }
    units.resize(n, String::new());
    (units.len() == n && units.iter().all(|c| number(c, f.decimal).is_none())).then_some(units)
}

/// Whether `text` is an MTS export this module reads: an MPT format line first, or
/// (TestSuite) a names line, a units line and a row of numbers within its first 60
/// lines, and no `time_s` column on its first line (a Bellows table).
pub fn sniff(text: &str) -> bool {
    let first = text.lines().next().unwrap_or("");
    if first.starts_with("MTS793|") {
        return true;
    }
    if first.split([',', '\t', ';']).any(|c| c.trim().trim_matches('"') == "time_s") {
        return false;
    }
    let lines: Vec<&str> = text.lines().take(60).collect();
    let delimiter = testsuite_delimiter(&lines);
    find_columns(&lines, Format { delimiter, decimal: '.' }).is_some()
}

/// The delimiter of a TestSuite export: of tab, comma and semicolon, the one that
/// splits its lines into the most cells.
fn testsuite_delimiter(lines: &[&str]) -> u8 {
    [b'\t', b',', b';']
        .into_iter()
        .max_by_key(|d| lines.iter().map(|l| l.matches(*d as char).count()).max().unwrap_or(0))
        .unwrap_or(b',')
}

/// The index of the names line in `lines` and its names and units: the first line of
/// two or more cells, none a number, followed by a units line of as many cells (none
/// a number) and a row of as many cells of data.
fn find_columns(lines: &[&str], f: Format) -> Option<(usize, Vec<String>, Vec<String>)> {
    (0..lines.len().saturating_sub(2)).find_map(|i| {
        let names = names_of(lines[i], f)?;
        let n = names.len();
        let units = units_of(lines[i + 1], n, f)?;
        let row = fit(cells(lines[i + 2], f.delimiter), n);
        (row.len() == n && numeric(&row, f.decimal)).then_some((i, names, units))
    })
}

/// What an MTS export held besides its columns.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Export {
    /// `Key: value` lines of its header block, in order.
    pub metadata: Vec<(String, String)>,
    /// Buffers read (header blocks that began one).
    pub buffers: usize,
}

/// Parse `text` (an MPT data file or a TestSuite export) into a table with `time_s`.
pub fn parse(path: &Path, text: &str) -> Result<(Table, Export)> {
    let bad = |message: String| ExportError::Table { path: path.to_path_buf(), message };
    let lines: Vec<&str> = text.lines().collect();
    let format = match lines.first().and_then(|l| format_line(l)) {
        Some(f) => f.map_err(bad)?,
        None => Format { delimiter: testsuite_delimiter(&lines[..lines.len().min(60)]), decimal: '.' },
    };
    let mut export = Export::default();
    let mut names: Option<Vec<String>> = None;
    let mut units_row: Vec<String> = Vec::new();
    let mut columns: Vec<Vec<f64>> = Vec::new();
    let mut rows_at: Vec<usize> = Vec::new();
    let mut i = 0;
    while i < lines.len() {
        let line = lines[i];
        if line.trim().is_empty() || line.starts_with("MTS793|") {
            if line.starts_with("MTS793|") && format_line(line).and_then(|f| f.ok()) != Some(format) {
                return Err(bad(format!("line {}: a buffer's MTS793 line differs from the first", i + 1)));
            }
            i += 1;
            continue;
        }
        let c = fit(cells(line, format.delimiter), names.as_ref().map_or(0, Vec::len));
        let is_row = numeric(&c, format.decimal);
        match &names {
            Some(n) if is_row => {
                if c.len() != n.len() {
                    return Err(bad(format!(
                        "line {}: {} cells where the columns ({}) are {}",
                        i + 1,
                        c.len(),
                        n.join(", "),
                        n.len()
                    )));
                }
                for (col, x) in columns.iter_mut().zip(&c) {
                    col.push(number(x, format.decimal).unwrap_or(f64::NAN));
                }
                rows_at.push(i + 1);
                i += 1;
                continue;
            }
            _ => {}
        }
        // A header line: a names line (with its units line), or a `Key: value` line.
        if let Some((0, found, units)) = find_columns(&lines[i..(i + 3).min(lines.len())], format) {
            match &names {
                None => {
                    columns = vec![Vec::new(); found.len()];
                    names = Some(found);
                    units_row = units;
                }
                Some(n) if *n == found && units == units_row => {}
                Some(n) => {
                    return Err(bad(format!(
                        "line {}: the columns change from ({}) to ({}): the file holds more than one acquisition; \
                         export each to its own file",
                        i + 1,
                        n.join(", "),
                        found.join(", ")
                    )));
                }
            }
            export.buffers += 1;
            i += 2;
            continue;
        }
        if names.is_some() && !is_row && export.buffers > 0 && !line.contains(':') {
            return Err(bad(format!("line {}: `{}` is neither a row of numbers nor a header", i + 1, line.trim())));
        }
        let (key, value) = line.split_once(':').unwrap_or((line, ""));
        let clean = |s: &str| {
            s.trim()
                .trim_matches(|ch: char| ch == '"' || ch.is_whitespace() || ch == format.delimiter as char)
                .to_string()
        };
        export.metadata.push((clean(key), clean(value)));
        i += 1;
    }
    let names = names.ok_or_else(|| {
        bad("no columns found: an MTS export has a names line, a units line and rows of numbers after its header \
             block"
            .into())
    })?;
    let time = names
        .iter()
        .zip(&units_row)
        .position(|(n, u)| {
            n.to_ascii_lowercase().contains("time") && units::parse(u).is_some_and(|u| u.quantity == Quantity::Time)
        })
        .ok_or_else(|| {
            bad(format!(
                "no time column (a name with \"time\" and a unit of sec, s, ms or min); its columns are: {}",
                names.iter().zip(&units_row).map(|(n, u)| format!("{n} [{u}]")).collect::<Vec<_>>().join(", ")
            ))
        })?;
    let factor = units::parse(&units_row[time]).map_or(1.0, |u| u.factor());
    let mut headers = Vec::with_capacity(names.len());
    let mut out = Vec::with_capacity(names.len());
    for (k, (n, col)) in names.iter().zip(columns).enumerate() {
        if k == time {
            headers.insert(0, "time_s".to_string());
            out.insert(0, Cells::Numbers(col.iter().map(|t| t * factor).collect()));
        } else {
            let u = &units_row[k];
            headers.push(if u.is_empty() { n.clone() } else { format!("{n} [{u}]") });
            out.push(Cells::Numbers(col));
        }
    }
    Ok((Table { path: path.to_path_buf(), headers, columns: out, lines: rows_at }, export))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> Result<(Table, Export)> {
        parse(Path::new("Specimen.dat"), text)
    }

    fn numbers(t: &Table, k: usize) -> Vec<f64> {
        match &t.columns[k] {
            Cells::Numbers(v) => v.clone(),
            Cells::Text(_) => panic!("text"),
        }
    }

    /// One file per delimiter code of the 793 manual (0 space, 1 comma with quoted
    /// text, 2 tab), a decimal comma where the delimiter allows it, two buffers each
    /// with its header again: the same table every time.
    #[test]
    fn each_delimiter_code_reads_the_same_table() {
        let body = |d: &str, dec: &str, q: &str| {
            let cell = |s: &str| format!("{q}{s}{q}");
            let row = |v: [&str; 3]| v.iter().map(|x| x.replace('.', dec)).collect::<Vec<_>>().join(d);
            let head = format!(
                "MTS793|MPT|ENU|1|{}|{dec}|/|:|1|0|0|A\n{}\n{}\n{}\n",
                match d {
                    " " => 0,
                    "," => 1,
                    _ => 2,
                },
                [cell("Time"), cell("Axial_Force"), cell("Axial_Displacement")].join(d),
                [cell("Sec"), cell("kN"), cell("mm")].join(d),
                row(["0.000", "1.5", "-0.25"]),
            );
            format!(
                "{head}{}\n\nMTS793|MPT|ENU|1|{}|{dec}|/|:|1|0|0|A\n{}\n{}\n{}\n",
                row(["0.010", "1.75", "-0.125"]),
                match d {
                    " " => 0,
                    "," => 1,
                    _ => 2,
                },
                [cell("Time"), cell("Axial_Force"), cell("Axial_Displacement")].join(d),
                [cell("Sec"), cell("kN"), cell("mm")].join(d),
                row(["0.020", "2.0", "0.0"]),
            )
        };
        for (d, dec, q) in [(" ", ".", ""), (",", ".", "\""), ("\t", ".", ""), ("\t", ",", ""), (" ", ",", "")] {
            let text = body(d, dec, q);
            let (t, e) = table(&text).unwrap_or_else(|e| panic!("{d:?} {dec}: {e}\n{text}"));
            assert_eq!(t.headers, ["time_s", "Axial_Force [kN]", "Axial_Displacement [mm]"], "{text}");
            assert_eq!(numbers(&t, 0), [0.0, 0.01, 0.02]);
            assert_eq!(numbers(&t, 1), [1.5, 1.75, 2.0]);
            assert_eq!(numbers(&t, 2), [-0.25, -0.125, 0.0]);
            assert_eq!(e.buffers, 2);
            assert_eq!(t.lines, [4, 5, 10]);
        }
    }

    /// TestSuite: a header block of `Key: value` lines (kept), quoted cells, names with
    /// spaces, time in minutes (converted to seconds).
    #[test]
    fn a_testsuite_export_with_its_header_block() {
        let text = "\"Test Run Name:\",\"Run 3\"\n\"Specimen:\",\"SRI1R230a #2\"\n\n\"Running Time\",\"Axial Force\",\"Axial Displacement\"\n\"min\",\"N\",\"mm\"\n\"0.5\",\"100\",\"1\"\n\"1\",\"200\",\"2\"\n";
        assert!(sniff(text));
        let (t, e) = table(text).unwrap();
        assert_eq!(t.headers, ["time_s", "Axial Force [N]", "Axial Displacement [mm]"]);
        assert_eq!(numbers(&t, 0), [30.0, 60.0]);
        assert_eq!(e.metadata, [("Test Run Name".into(), "Run 3".into()), ("Specimen".into(), "SRI1R230a #2".into())]);
        assert!(!sniff("time_s,load_n\n0,1\n1,2\n"), "a Bellows table is not sniffed");
    }

    /// A spreadsheet's delimiter at the end of every line, a column without a unit
    /// and a value not written (NaN) read as they are meant.
    #[test]
    fn trailing_delimiters_empty_units_and_gaps() {
        let text = "MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A\nTime\tCount\tForce\t\nSec\t\tkN\t\n0\t1\t2\t\n1\t\t3\t\n";
        let (t, _) = table(text).unwrap();
        assert_eq!(t.headers, ["time_s", "Count", "Force [kN]"]);
        assert_eq!(numbers(&t, 2), [2.0, 3.0]);
        assert!(numbers(&t, 1)[1].is_nan() && numbers(&t, 1)[0] == 1.0);
    }

    /// What is wrong, and on which line.
    #[test]
    fn bad_exports_name_the_line() {
        let e = table("MTS793|MPT|ENU|1|7|.|/|:|1|0|0|A\nTime\tF\nSec\tN\n0\t1\n").unwrap_err().to_string();
        assert!(e.contains("iDelim") && e.contains("`7`") && e.contains("Specimen.dat"), "{e}");
        let e = table("MTS793|MPT|ENU|1|1|,|/|:|1|0|0|A\n").unwrap_err().to_string();
        assert!(e.contains("both"), "{e}");
        let e = table("MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A\nTime\tF\nSec\tN\n0\t1\n1\t2\t3\n").unwrap_err().to_string();
        assert!(e.contains("line 5") && e.contains("3 cells"), "{e}");
        let e = table("MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A\nCount\tF\ncycles\tN\n0\t1\n").unwrap_err().to_string();
        assert!(e.contains("no time column") && e.contains("Count [cycles]"), "{e}");
        let e = table("MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A\njust text\n").unwrap_err().to_string();
        assert!(e.contains("no columns found"), "{e}");
        let e = table("MTS793|MPT|ENU|1|2|.|/|:|1|0|0|A\nTime\tF\nSec\tN\n0\t1\nTime\tG\nSec\tN\n1\t2\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 5") && e.contains("more than one acquisition"), "{e}");
    }
}
