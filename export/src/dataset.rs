//! Parquet for campaigns: a recording's decoded messages as partitions of a
//! Hive-style dataset (`bus=B/message=M/recording=R/data.parquet`), and a plain table
//! of typed columns (a campaign's metrics).
//!
//! Both are written under a temporary name and renamed into place, so a reader (or a
//! campaign resumed after a kill) never sees half a file.

use std::fs::File;
use std::path::{Path, PathBuf};

use polars::prelude::*;

use crate::{ExportError, Result};

/// The cells of one column of [`write_table`].
#[derive(Debug, Clone, PartialEq)]
pub enum Values {
    /// Numbers; `None` is null.
    Numbers(Vec<Option<f64>>),
    /// Whole numbers (counts, nanosecond times); `None` is null.
    Integers(Vec<Option<i64>>),
    /// Text; `None` is null.
    Text(Vec<Option<String>>),
}

fn io<'a>(path: &'a Path, action: &'static str) -> impl FnOnce(std::io::Error) -> ExportError + 'a {
    move |source| ExportError::Io { path: path.to_path_buf(), action, source }
}

/// `path` with `.tmp-<pid>` added, beside it (the same file system, so the rename is
/// atomic).
fn temporary(path: &Path) -> PathBuf {
    let mut name = path.file_name().map(|n| n.to_os_string()).unwrap_or_default();
    name.push(format!(".tmp-{}", std::process::id()));
    path.with_file_name(name)
}

/// Whether a file name is one of [`write_bytes`]'s or the Parquet writers' temporaries
/// (what a killed process leaves).
pub fn is_temporary(name: &str) -> bool {
    name.contains(".tmp-")
}

/// Write `bytes` to `path` through a temporary file renamed into place: a reader, or
/// a run after a kill, sees the old file or the new one, never half of one.
pub fn write_bytes(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = temporary(path);
    let res = std::fs::write(&tmp, bytes)
        .map_err(io(&tmp, "cannot write"))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(io(path, "cannot rename into")));
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Write `df` to `path` as Parquet with key-value metadata, through a temporary file
/// renamed into place.
fn write_parquet(path: &Path, df: &mut DataFrame, meta: Vec<(String, String)>) -> Result<()> {
    let tmp = temporary(path);
    let res = (|| {
        let mut file = File::create(&tmp).map_err(io(&tmp, "cannot create"))?;
        let kv = KeyValueMetadata::from_static(meta);
        // Not polars' own thread pool: a campaign writes recordings on all cores
        // already, and a pool per writer only contends with them.
        ParquetWriter::new(&mut file)
            .set_parallel(false)
            .with_key_value_metadata(Some(kv))
            .finish(df)
            .map_err(|source| ExportError::Polars { path: path.to_path_buf(), source })?;
        file.sync_all().map_err(io(&tmp, "cannot write"))?;
        std::fs::rename(&tmp, path).map_err(io(path, "cannot rename into"))
    })();
    if res.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    res
}

/// Write a table of named columns (all of one length) to `path` as Parquet, with
/// `meta` as the file's key-value metadata.
pub fn write_table(path: &Path, columns: Vec<(String, Values)>, meta: Vec<(String, String)>) -> Result<()> {
    let cols: Vec<Column> = columns
        .into_iter()
        .map(|(name, cells)| match cells {
            Values::Numbers(v) => Column::new(name.into(), v),
            Values::Integers(v) => Column::new(name.into(), v),
            Values::Text(v) => Column::new(name.into(), v),
        })
        .collect();
    let mut df =
        DataFrame::new_infer_height(cols).map_err(|source| ExportError::Polars { path: path.to_path_buf(), source })?;
    write_parquet(path, &mut df, meta)
}

/// One partition written by [`write_partitions`].
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Partition {
    /// The file, under the dataset's root.
    pub file: PathBuf,
    /// The bus.
    pub bus: String,
    /// The DBC message.
    pub message: String,
    /// Rows (samples).
    pub rows: usize,
}

/// Whether `value` can stand as a Hive partition value as it is (no escaping needed).
pub fn plain_partition_value(value: &str) -> bool {
    !value.is_empty() && value.bytes().all(|b| b.is_ascii_alphanumeric() || b"._-".contains(&b))
}

/// Every decoded message of the recording `input` as a partition of the dataset at
/// `root`: `bus=B/message=M/recording=R/data.parquet`, with `time_ns` (since the epoch),
/// `time_s` (since the recording's start) and one column per signal, named as in the
/// DBC; the units are in the file's key-value metadata (`bellows.units`, JSON). One
/// message is read at a time, so memory follows the largest message, not the file.
/// Partitions of `recording` left by an interrupted run are replaced. `source` names
/// the recording in each file's metadata (`bellows.source`): its path, or the URI of
/// the object `input` is a copy of.
pub fn write_partitions(input: &Path, source: &str, root: &Path, recording: &str) -> Result<Vec<Partition>> {
    if !plain_partition_value(recording) {
        return Err(ExportError::Selection(format!(
            "recording key `{recording}`: use letters, digits, `.`, `_` and `-` only"
        )));
    }
    let rec = recording::Recording::open(input)?;
    let start_ns = rec.origin_ns();
    let mut messages: Vec<(String, String)> = rec.signal_refs().into_iter().map(|r| (r.bus, r.message)).collect();
    messages.sort();
    messages.dedup();
    let mut out = Vec::new();
    for (bus, message) in messages {
        for (what, v) in [("bus", &bus), ("message", &message)] {
            if !plain_partition_value(v) {
                return Err(ExportError::Selection(format!(
                    "{}: {what} name `{v}` cannot be a partition value (letters, digits, `.`, `_`, `-`)",
                    input.display()
                )));
            }
        }
        let (tables, stopped) = rec.read_tables(&|b, m| b == bus && m == message)?;
        if let Some(st) = stopped {
            tracing::warn!(
                "{}: readable up to byte {} ({}); the partition of {bus}/{message} holds what came before",
                input.display(),
                st.offset,
                st.reason
            );
        }
        let Some(t) = tables.into_iter().next() else { continue };
        let dir =
            root.join(format!("bus={bus}")).join(format!("message={message}")).join(format!("recording={recording}"));
        std::fs::create_dir_all(&dir).map_err(io(&dir, "cannot create"))?;
        let times: Vec<Option<i64>> = t.time_ns.iter().map(|&n| i64::try_from(n).ok()).collect();
        let secs: Vec<f64> = t.time_ns.iter().map(|&n| recording::time::seconds_since(n, start_ns)).collect();
        let mut cols = vec![Column::new("time_ns".into(), times), Column::new("time_s".into(), secs)];
        let mut units = serde_json::Map::new();
        for (i, name) in t.signals.iter().enumerate() {
            cols.push(Column::new(name.as_str().into(), t.columns[i].clone()));
            units.insert(name.clone(), serde_json::Value::String(t.units[i].clone()));
        }
        let file = dir.join("data.parquet");
        let mut df =
            DataFrame::new_infer_height(cols).map_err(|source| ExportError::Polars { path: file.clone(), source })?;
        let meta = vec![
            ("bellows.start_ns".into(), start_ns.to_string()),
            ("bellows.source".into(), source.to_string()),
            ("bellows.units".into(), serde_json::Value::Object(units).to_string()),
        ];
        write_parquet(&file, &mut df, meta)?;
        out.push(Partition { file, bus, message, rows: t.time_ns.len() });
    }
    Ok(out)
}

/// Remove every partition of `recording` under `root` (`bus=*/message=*/recording=R`),
/// for example before it is written again.
pub fn remove_partitions(root: &Path, recording: &str) -> Result<()> {
    let leaf = format!("recording={recording}");
    let Ok(buses) = std::fs::read_dir(root) else { return Ok(()) };
    for bus in buses.flatten() {
        let Ok(messages) = std::fs::read_dir(bus.path()) else { continue };
        for m in messages.flatten() {
            let dir = m.path().join(&leaf);
            if dir.is_dir() {
                std::fs::remove_dir_all(&dir).map_err(io(&dir, "cannot remove"))?;
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_table_reads_back_with_its_types_and_nulls() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("m.parquet");
        write_table(
            &path,
            vec![
                ("x".into(), Values::Numbers(vec![Some(1.5), None])),
                ("n".into(), Values::Integers(vec![None, Some(-3)])),
                ("s".into(), Values::Text(vec![Some("a".into()), None])),
            ],
            vec![("k".into(), "v".into())],
        )
        .unwrap();
        let t = crate::table::Table::read(&path, &crate::table::TextOptions::default()).unwrap();
        let x = t.numbers(t.find("x").unwrap()).unwrap();
        assert_eq!(x[0], 1.5);
        assert!(x[1].is_nan());
        assert_eq!(t.text(t.find("s").unwrap())[0], "a");
        assert!(std::fs::read_dir(dir.path()).unwrap().count() == 1, "no temporary file is left");
        assert!(!plain_partition_value("a/b") && !plain_partition_value("") && plain_partition_value("ride_B-50.x"));
    }
}
