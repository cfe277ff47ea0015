//! A metadata record added to a closed recording (`bellows align --write`): the data
//! section copied as it is (no chunk decompressed), the record and a new data end
//! after it, then the summary again with the record's index, into a new file beside
//! the old one that replaces it once it reads back. A failure at any point (a full
//! disk, a file that is not closed) leaves the recording as it was.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{Read, Write};
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use mcap::MAGIC;
use mcap::records::op;

use crate::Recording;
use crate::error::{RecordingError, Result};
use crate::mcap_writer::{close_summary, metadata_record};
use crate::records::{HEADER_BYTES, Records};

/// The footer record and the closing magic, bytes.
const FOOTER_BYTES: u64 = 1 + 8 + 20 + 8;
/// A data-end record (opcode, length, CRC), bytes.
const DATA_END_BYTES: u64 = HEADER_BYTES as u64 + 4;
/// Where the metadata count sits in a statistics record's body (after the message,
/// schema, channel and attachment counts).
const METADATA_COUNT_AT: usize = 8 + 2 + 4 + 4;
/// Largest summary section read (Bellows writes kilobytes).
const MAX_SUMMARY: u64 = 256 << 20;

/// Add the metadata record `name` to the closed recording `path`, in place.
pub fn add_metadata(path: &Path, name: &str, metadata: &BTreeMap<String, String>) -> Result<()> {
    let bad = |message: String| RecordingError::BadMcap { path: path.to_path_buf(), message };
    let file = File::open(path).map_err(|e| RecordingError::io(path, "cannot open", e))?;
    let bytes = file.metadata().map_err(|e| RecordingError::io(path, "cannot read the size of", e))?.len();
    let not_closed = || {
        bad(format!(
            "does not end with an MCAP footer: it is still being recorded, or was cut short (`bellows recover {} \
             OUT.mcap` closes it; add the metadata to OUT.mcap)",
            path.display()
        ))
    };
    if bytes < 8 + DATA_END_BYTES + FOOTER_BYTES {
        return Err(not_closed());
    }
    let footer_at = bytes - FOOTER_BYTES;
    let mut footer = [0u8; FOOTER_BYTES as usize];
    file.read_exact_at(&mut footer, footer_at).map_err(|e| RecordingError::io(path, "cannot read", e))?;
    let word = |at: usize| u64::from_le_bytes(footer[at..at + 8].try_into().expect("8 bytes"));
    if footer[0] != op::FOOTER || word(1) != 20 || footer[29..] != *MAGIC {
        return Err(not_closed());
    }
    let summary_start = word(9);
    if summary_start == 0 || summary_start > footer_at || footer_at - summary_start > MAX_SUMMARY {
        return Err(bad(format!(
            "has no usable summary (the footer says it starts at byte {summary_start}); `bellows recover {} OUT.mcap` \
             writes one",
            path.display()
        )));
    }
    let data_end_at = summary_start
        .checked_sub(DATA_END_BYTES)
        .ok_or_else(|| bad(format!("its summary starts at byte {summary_start}, before any data")))?;
    let mut data_end = [0u8; DATA_END_BYTES as usize];
    file.read_exact_at(&mut data_end, data_end_at).map_err(|e| RecordingError::io(path, "cannot read", e))?;
    if data_end[0] != op::DATA_END || data_end[1..9] != 4u64.to_le_bytes() {
        return Err(bad(format!(
            "no data-end record of 4 bytes at byte {data_end_at}, just before the summary: its writer ends the data \
             section in a way Bellows does not amend; `bellows recover {} OUT.mcap` rewrites it",
            path.display()
        )));
    }
    let data_crc = u32::from_le_bytes(data_end[9..].try_into().expect("4 bytes"));
    let mut summary = vec![0u8; (footer_at - summary_start) as usize];
    file.read_exact_at(&mut summary, summary_start).map_err(|e| RecordingError::io(path, "cannot read", e))?;

    // The new file: the data section as it is, then the record and a data end.
    let (record, index) = metadata_record(name, metadata, data_end_at);
    let data_crc = if data_crc == 0 {
        // The writer did not compute one; nor does this.
        0
    } else {
        let mut h = crc32fast::Hasher::new_with_initial(data_crc);
        h.update(&record);
        h.finalize()
    };
    let new_summary_start = data_end_at + record.len() as u64 + DATA_END_BYTES;
    let tail = summary_with(&summary, summary_start, new_summary_start, index).map_err(bad)?;

    let partial = partial_path(path);
    let written = write_amended(&file, &partial, data_end_at, &record, data_crc, &tail)
        .and_then(|()| check_amended(path, &partial, name));
    if let Err(e) = written {
        let _ = std::fs::remove_file(&partial);
        return Err(e);
    }
    std::fs::rename(&partial, path).map_err(|e| {
        let _ = std::fs::remove_file(&partial);
        RecordingError::io(path, "cannot replace", e)
    })?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        // The rename reaches the disk with the directory.
        let _ = File::open(dir).and_then(|d| d.sync_all());
    }
    Ok(())
}

/// `.NAME.amend` beside the recording.
fn partial_path(path: &Path) -> PathBuf {
    let name = path.file_name().map_or_else(|| "recording".into(), |n| n.to_string_lossy().into_owned());
    path.with_file_name(format!(".{name}.amend"))
}

/// The summary section again, moved to `new_start`, with the metadata `index` added
/// and the statistics counting it; its summary offsets, footer and magic after it.
fn summary_with(old: &[u8], old_start: u64, new_start: u64, index: Vec<u8>) -> std::result::Result<Vec<u8>, String> {
    // Records grouped by opcode, in the order the groups come; the summary offsets
    // are written again.
    let mut groups: Vec<(u8, Vec<u8>)> = Vec::new();
    let mut statistics = false;
    for r in Records::new(old, old_start) {
        let r = r.map_err(|cut| format!("its summary cannot be read at byte {}: {}", cut.offset, cut.reason))?;
        if r.op == op::SUMMARY_OFFSET {
            continue;
        }
        let mut raw = old[(r.offset - old_start) as usize..][..r.length() as usize].to_vec();
        if r.op == op::STATISTICS {
            let at = HEADER_BYTES + METADATA_COUNT_AT;
            let count = raw
                .get(at..at + 4)
                .map(|b| u32::from_le_bytes(b.try_into().expect("4 bytes")))
                .ok_or_else(|| format!("its statistics record at byte {} is too short", r.offset))?;
            raw[at..at + 4].copy_from_slice(&count.saturating_add(1).to_le_bytes());
            statistics = true;
        }
        match groups.iter_mut().find(|(o, _)| *o == r.op) {
            Some((_, g)) => g.extend_from_slice(&raw),
            None => groups.push((r.op, raw)),
        }
    }
    if !statistics {
        return Err("its summary has no statistics record".into());
    }
    match groups.iter_mut().find(|(o, _)| *o == op::METADATA_INDEX) {
        Some((_, g)) => g.extend_from_slice(&index),
        None => groups.push((op::METADATA_INDEX, index)),
    }
    let mut s = Vec::new();
    let mut offsets = Vec::new();
    for (opcode, records) in &groups {
        offsets.push((*opcode, new_start + s.len() as u64, records.len() as u64));
        s.extend_from_slice(records);
    }
    close_summary(&mut s, new_start, &offsets);
    Ok(s)
}

fn write_amended(
    file: &File,
    partial: &Path,
    data_bytes: u64,
    record: &[u8],
    data_crc: u32,
    tail: &[u8],
) -> Result<()> {
    let io = |action: &'static str| move |e: std::io::Error| RecordingError::io(partial, action, e);
    let _ = std::fs::remove_file(partial);
    let mut out = File::create_new(partial).map_err(io("cannot create"))?;
    // File to file: the kernel copies (copy_file_range), the bytes never pass through here.
    let copied = std::io::copy(&mut file.take(data_bytes), &mut out).map_err(io("cannot write"))?;
    if copied != data_bytes {
        return Err(RecordingError::io(partial, "cannot copy", std::io::ErrorKind::UnexpectedEof.into()));
    }
    let mut end = Vec::with_capacity(record.len() + DATA_END_BYTES as usize + tail.len());
    end.extend_from_slice(record);
    end.push(op::DATA_END);
    end.extend_from_slice(&4u64.to_le_bytes());
    end.extend_from_slice(&data_crc.to_le_bytes());
    end.extend_from_slice(tail);
    out.write_all(&end).map_err(io("cannot write"))?;
    out.sync_all().map_err(io("cannot sync"))?;
    if let Ok(m) = file.metadata() {
        let _ = out.set_permissions(m.permissions());
    }
    Ok(())
}

/// The new file reads, with the record and every message of the old one.
fn check_amended(path: &Path, partial: &Path, name: &str) -> Result<()> {
    let bad = |message: String| RecordingError::BadMcap { path: partial.to_path_buf(), message };
    let before = Recording::open(path)?;
    let after = Recording::open(partial)?;
    if after.messages() != before.messages() || !after.metadata().iter().any(|(n, _)| n == name) {
        return Err(bad(format!(
            "the amended copy does not read back as the original plus `{name}` ({} messages, {} before); the \
             original is left as it was",
            after.messages(),
            before.messages()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::layout::TimeMap;

    #[test]
    fn a_record_added_is_read_and_every_message_kept() {
        let dir = tempfile::tempdir().unwrap();
        let path = crate::index::tests::recording(dir.path(), 2000);
        let before = Recording::open(&path).unwrap();
        let map = TimeMap {
            reference: "a.mcap".into(),
            reference_start_ns: before.start_ns() - 1_000_000_000,
            offset_s: 1.0,
            drift_ppm: 200.0,
            measured_with: "x".into(),
        };
        add_metadata(&path, crate::layout::TIME_MAP_METADATA, &map.to_map()).unwrap();
        let after = Recording::open(&path).unwrap();
        assert_eq!(after.messages(), before.messages());
        assert_eq!(after.time_map(), Some(&map));
        // The first stamp is 1 s after the reference's start by this clock, which is
        // 1 s ahead: the reference's start on its own. Frames 1 ms apart by this
        // clock are 1/1.0002 ms apart on the reference's.
        assert_eq!(after.start_ns(), map.reference_start_ns);
        let load = after.read_signal("load_n").unwrap();
        assert_eq!(load.start_ns, map.reference_start_ns);
        assert!((load.time_s[1000] - 1.0 / 1.0002).abs() < 1e-9, "{}", load.time_s[1000]);
        let raw = before.read_signal("load_n").unwrap();
        assert_eq!(raw.values, load.values);
        assert!((raw.time_s[1000] - 1.0).abs() < 1e-9);
        // A window on the reference's time reads the samples in it.
        let w = crate::read::Window { start_s: Some(0.5), end_s: Some(0.6) };
        let part = after.read_signals(&["load_n"], &w).unwrap().series.remove(0);
        assert!(part.time_s.iter().all(|t| (0.5..=0.6).contains(t)), "{:?}", part.time_s.first());
        assert_eq!(part.time_s.len(), 100, "0.1 s at 1.0002 kHz, ends included");
        // Every CRC still holds, and the walk agrees with the summary.
        let info = crate::info(&path, true).unwrap();
        assert!(info.damaged.is_empty() && info.complete, "{info:?}");
        // A second record: the last one counts.
        let later = TimeMap { offset_s: 0.5, ..map };
        add_metadata(&path, crate::layout::TIME_MAP_METADATA, &later.to_map()).unwrap();
        assert_eq!(Recording::open(&path).unwrap().time_map(), Some(&later));
        assert!(!partial_path(&path).exists());
    }

    #[test]
    fn a_file_not_closed_is_refused_and_left_as_it_was() {
        let dir = tempfile::tempdir().unwrap();
        let path = crate::index::tests::recording(dir.path(), 200);
        let whole = std::fs::read(&path).unwrap();
        std::fs::write(&path, &whole[..whole.len() - 100]).unwrap();
        let e = add_metadata(&path, "x", &BTreeMap::new()).unwrap_err().to_string();
        assert!(e.contains("t.mcap") && e.contains("bellows recover"), "{e}");
        assert_eq!(std::fs::read(&path).unwrap(), whole[..whole.len() - 100]);
    }
}
