//! The validating linear scan: every record from the start, every length checked
//! against the bytes that are really there, stopping at the first record that is not
//! whole. A crash leaves a file without its summary and with the open chunk cut short;
//! the scan uses everything before it and never reads past the end of the file.
//!
//! Chunks are read here rather than by the mcap crate: its chunk reader trusts the
//! record lengths inside a chunk and allocates what they claim, and its attachment
//! parser slices before checking (both found by the MCAP fuzz target).

use std::borrow::Cow;

use mcap::MAGIC;
use mcap::records::{ChunkHeader, Record};
use serde::Serialize;

use crate::error::{DaqError, Result};

/// Where and why reading stopped before the end of a file.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stop {
    /// Byte offset of the first record that could not be used.
    pub offset: u64,
    /// What was wrong with it.
    pub reason: String,
}

/// The outcome of a linear scan.
#[derive(Debug, Clone, Serialize)]
pub struct Scan {
    /// The footer and closing magic were found.
    pub complete: bool,
    /// Set when the scan stopped at damage or truncation.
    pub stopped: Option<Stop>,
    /// Bytes from the start that were usable.
    pub good_bytes: u64,
}

/// Why a scan could not run at all.
#[derive(Debug)]
pub enum ScanError {
    /// The bytes are not MCAP.
    NotMcap(String),
    /// The visitor failed (a write error while recovering, say).
    Visit(DaqError),
}

impl ScanError {
    /// The daq error for `path`.
    pub fn into_daq(self, path: &std::path::Path) -> DaqError {
        match self {
            ScanError::NotMcap(message) => DaqError::BadMcap { path: path.to_path_buf(), message },
            ScanError::Visit(e) => e,
        }
    }
}

/// Largest chunk we decompress (Bellows writes 4 MiB; other writers stay far below).
pub const MAX_CHUNK: u64 = 1 << 30;

/// A chunk's records as stored: decompressed to at most its declared size (checked
/// against [`MAX_CHUNK`] first), memory growing with the real output, and its CRC
/// checked when it has one.
pub fn chunk_content<'a>(header: &ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, String> {
    if header.uncompressed_size > MAX_CHUNK {
        return Err(format!(
            "it claims {} bytes uncompressed, more than the {MAX_CHUNK} accepted",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let content: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        "zstd" => Cow::Owned(unzstd(data, size)?),
        other => {
            return Err(format!("compression `{other}` is not supported (Bellows reads zstd and uncompressed chunks)"));
        }
    };
    if content.len() != size {
        return Err(format!("it holds {} bytes, its header says {size}", content.len()));
    }
    if header.uncompressed_crc != 0 {
        let crc = crc32fast::hash(&content);
        if crc != header.uncompressed_crc {
            return Err(format!("CRC {crc:#010x}, its header says {:#010x}", header.uncompressed_crc));
        }
    }
    Ok(content)
}

/// zstd data that should hold `size` bytes. A frame that states its content size (ours
/// do) is decompressed in one call into a buffer of exactly that size; otherwise it is
/// streamed, so memory grows with what the data really holds, never with what a header
/// claims, and one byte past the claim is enough to see it is wrong.
fn unzstd(data: &[u8], size: usize) -> Result<Vec<u8>, String> {
    if let Ok(Some(n)) = zstd::zstd_safe::get_frame_content_size(data)
        && n == size as u64
    {
        return zstd::bulk::decompress(data, size).map_err(|e| format!("zstd: {e}"));
    }
    let mut out = Vec::new();
    let decoder = zstd::stream::read::Decoder::new(data).map_err(|e| format!("zstd: {e}"))?;
    std::io::Read::read_to_end(&mut std::io::Read::take(decoder, size as u64 + 1), &mut out)
        .map_err(|e| format!("zstd: {e}"))?;
    Ok(out)
}

/// `mcap::parse_record`, after the checks it lacks: mcap 0.26 slices an attachment's
/// body before checking that its header fits (`&body[header_len..body.len() - 4]`),
/// and panics on one whose name and media type run past the end (found by the MCAP
/// fuzz target).
pub fn parse_record(op: u8, body: &[u8]) -> Result<Record<'_>, String> {
    if op == mcap::records::op::ATTACHMENT {
        // log_time, create_time, then name and media type, each a u32 length and bytes,
        // then the data's u64 length; a u32 CRC ends the record.
        let string_end = |at: usize| -> Option<usize> {
            let len = u32::from_le_bytes(body.get(at..at + 4)?.try_into().ok()?) as usize;
            at.checked_add(4)?.checked_add(len)
        };
        let fits =
            string_end(16).and_then(string_end).and_then(|h| h.checked_add(8 + 4)).is_some_and(|end| end <= body.len());
        if !fits {
            return Err("attachment record whose header runs past its end".into());
        }
    }
    mcap::parse_record(op, body).map_err(|e| format!("record with opcode {op:#04x} is damaged: {e}"))
}

/// Call `f(opcode, body)` for each record of a chunk's content, each length checked
/// against what is left. Bodies are not parsed here, so a reader can skip the records
/// it does not want for the price of their header.
#[inline]
pub fn for_each_raw<'a>(
    content: &'a [u8],
    mut f: impl FnMut(u8, &'a [u8]) -> Result<(), String>,
) -> Result<(), String> {
    let mut pos = 0usize;
    while pos < content.len() {
        let left = content.len() - pos;
        if left < 9 {
            return Err(format!("{left} bytes left at offset {pos}, less than a record header"));
        }
        let op = content[pos];
        let len = u64::from_le_bytes(content[pos + 1..pos + 9].try_into().expect("8 bytes"));
        if len > (left - 9) as u64 {
            return Err(format!("a record at offset {pos} claims {len} bytes, {} are left", left - 9));
        }
        f(op, &content[pos + 9..pos + 9 + len as usize]).map_err(|e| format!("at offset {pos}: {e}"))?;
        pos += 9 + len as usize;
    }
    Ok(())
}

/// The records in a chunk's content, each parsed.
pub fn chunk_records(content: &[u8]) -> Result<Vec<Record<'_>>, String> {
    let mut out = Vec::new();
    for_each_raw(content, |op, body| {
        out.push(parse_record(op, body)?);
        Ok(())
    })?;
    Ok(out)
}

/// What [`walk`] hands its visitor.
pub enum Visit<'a> {
    /// A record outside chunks, starting at byte `offset`.
    Top {
        /// Where the record starts.
        offset: u64,
        /// Its length in bytes, opcode and length field included.
        length: u64,
        /// The record.
        record: Record<'a>,
    },
    /// A chunk, whose records follow as [`Visit::Inner`].
    Chunk {
        /// Where the chunk record starts.
        offset: u64,
        /// Its length in bytes, opcode and length field included.
        length: u64,
        /// Its header.
        header: ChunkHeader,
    },
    /// A record inside the chunk last announced.
    Inner(Record<'a>),
}

/// Walk every record of `buf` from the start, descending into chunks. Stops at the
/// footer or at the first record that is not whole. A damaged chunk contributes
/// nothing rather than a part. `passed(offset)` is told how far the walk has got, so a
/// caller reading a memory map can release what lies behind.
pub fn walk(
    buf: &[u8],
    visit: &mut dyn FnMut(Visit<'_>) -> Result<()>,
    passed: &mut dyn FnMut(u64),
) -> Result<Scan, ScanError> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(ScanError::NotMcap("does not start with the MCAP magic bytes".into()));
    }
    let mut pos = MAGIC.len();
    let stop = |offset: usize, reason: String, good: usize| {
        Ok(Scan { complete: false, stopped: Some(Stop { offset: offset as u64, reason }), good_bytes: good as u64 })
    };
    while pos < buf.len() {
        passed(pos as u64);
        let left = buf.len() - pos;
        if left < 9 {
            return stop(pos, format!("file ends {left} bytes into a record header"), pos);
        }
        let op = buf[pos];
        let len = u64::from_le_bytes(buf[pos + 1..pos + 9].try_into().expect("8 bytes"));
        if len > (left - 9) as u64 {
            let what = if len == u64::MAX {
                "a chunk that was still open when writing stopped".to_string()
            } else {
                format!("a record of {len} bytes with only {} left", left - 9)
            };
            return stop(pos, format!("file ends inside {what}"), pos);
        }
        let body = &buf[pos + 9..pos + 9 + len as usize];
        let record = match parse_record(op, body) {
            Ok(r) => r,
            Err(e) => return stop(pos, e, pos),
        };
        let next = pos + 9 + len as usize;
        match record {
            Record::Footer(_) => {
                let complete = &buf[next..] == MAGIC;
                return Ok(Scan {
                    complete,
                    stopped: (!complete)
                        .then(|| Stop { offset: next as u64, reason: "no closing magic after the footer".into() }),
                    good_bytes: buf.len() as u64,
                });
            }
            Record::Chunk { header, data } => {
                // Decode the whole chunk before handing anything on, so a damaged chunk
                // contributes nothing rather than a part.
                let content = match chunk_content(&header, &data) {
                    Ok(c) => c,
                    Err(why) => return stop(pos, format!("chunk cannot be read: {why}"), pos),
                };
                let inner = match chunk_records(&content) {
                    Ok(r) => r,
                    Err(why) => return stop(pos, format!("chunk is damaged: {why}"), pos),
                };
                visit(Visit::Chunk { offset: pos as u64, length: (next - pos) as u64, header })
                    .map_err(ScanError::Visit)?;
                for r in inner {
                    visit(Visit::Inner(r)).map_err(ScanError::Visit)?;
                }
            }
            other => visit(Visit::Top { offset: pos as u64, length: (next - pos) as u64, record: other })
                .map_err(ScanError::Visit)?,
        }
        pos = next;
    }
    stop(pos, "file ends without a footer".into(), pos)
}

/// Walk every record of `buf`, chunks' records in place of the chunks, calling `visit`
/// for each (see [`walk`]).
pub fn scan(buf: &[u8], visit: &mut dyn FnMut(Record<'_>) -> Result<()>) -> Result<Scan, ScanError> {
    walk(
        buf,
        &mut |v| match v {
            Visit::Top { record, .. } | Visit::Inner(record) => visit(record),
            Visit::Chunk { .. } => Ok(()),
        },
        &mut |_| {},
    )
}

/// A read-only map of a whole file for a linear walk, released behind the walk so the
/// process's resident memory stays bounded however long the file is.
pub struct Map {
    map: memmap2::Mmap,
    released: u64,
}

/// Bytes walked past between two releases.
const RELEASE_EVERY: u64 = 64 << 20;

impl Map {
    /// Map `path`.
    pub fn open(path: &std::path::Path) -> Result<Map> {
        let file = std::fs::File::open(path).map_err(|e| DaqError::io(path, "cannot open", e))?;
        // SAFETY: the map is read-only and private to this process. If another process
        // truncates the file while we read it, access past the new end faults; recorders
        // only ever append, and `recover` writes to a different file.
        let map = unsafe { memmap2::Mmap::map(&file) }.map_err(|e| DaqError::io(path, "cannot map", e))?;
        Ok(Map { map, released: 0 })
    }

    /// The bytes.
    pub fn bytes(&self) -> &[u8] {
        &self.map
    }

    /// Tell the kernel that `start..end` will not be read again (a pass after the walk,
    /// such as `info --verify`'s CRC of the data section, releases as it goes).
    pub fn release_range(&self, start: u64, end: u64) {
        let end = end.min(self.map.len() as u64);
        if end > start {
            // SAFETY: a private read-only file mapping: dropped pages are read again
            // from the file if touched, so every reference stays valid.
            let _ = unsafe {
                self.map.unchecked_advise_range(
                    memmap2::UncheckedAdvice::DontNeed,
                    start as usize,
                    (end - start) as usize,
                )
            };
        }
    }

    /// [`walk`] over the whole map, releasing pages behind it.
    pub fn walk(&mut self, visit: &mut dyn FnMut(Visit<'_>) -> Result<()>) -> Result<Scan, ScanError> {
        let map = &self.map;
        let mut released = self.released;
        let result = walk(map, visit, &mut |offset| {
            if offset >= released + RELEASE_EVERY {
                // SAFETY: as in `release_before`.
                let _ = unsafe { map.unchecked_advise_range(memmap2::UncheckedAdvice::DontNeed, 0, offset as usize) };
                released = offset;
            }
        });
        self.released = released;
        result
    }

    /// [`scan`] over the whole map, releasing pages behind it.
    pub fn scan(&mut self, visit: &mut dyn FnMut(Record<'_>) -> Result<()>) -> Result<Scan, ScanError> {
        self.walk(&mut |v| match v {
            Visit::Top { record, .. } | Visit::Inner(record) => visit(record),
            Visit::Chunk { .. } => Ok(()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(op: u8, body: &[u8]) -> Vec<u8> {
        let mut v = vec![op];
        v.extend_from_slice(&(body.len() as u64).to_le_bytes());
        v.extend_from_slice(body);
        v
    }

    fn chunk(content: &[u8], declared: u64) -> Vec<u8> {
        let mut b = Vec::new();
        b.extend_from_slice(&0u64.to_le_bytes()); // message start
        b.extend_from_slice(&0u64.to_le_bytes()); // message end
        b.extend_from_slice(&declared.to_le_bytes()); // uncompressed size
        b.extend_from_slice(&0u32.to_le_bytes()); // no CRC
        b.extend_from_slice(&0u32.to_le_bytes()); // compression ""
        b.extend_from_slice(&(content.len() as u64).to_le_bytes());
        b.extend_from_slice(content);
        record(mcap::records::op::CHUNK, &b)
    }

    fn scan_bytes(records: &[Vec<u8>]) -> Scan {
        let mut file = MAGIC.to_vec();
        for r in records {
            file.extend_from_slice(r);
        }
        scan(&file, &mut |_| Ok(())).unwrap_or_else(|_| panic!("starts with the magic"))
    }

    /// Damage that the fuzz targets found the mcap crate panicking or allocating on:
    /// here each stops the scan with a reason.
    #[test]
    fn damaged_records_stop_the_scan_with_a_reason() {
        // A record inside a chunk that claims almost 2^64 bytes.
        let mut inner = vec![mcap::records::op::MESSAGE];
        inner.extend_from_slice(&(u64::MAX - 3).to_le_bytes());
        let s = scan_bytes(&[chunk(&inner, inner.len() as u64)]);
        let why = s.stopped.unwrap().reason;
        assert!(why.contains("chunk is damaged") && why.contains("claims"), "{why}");
        // A chunk that claims more than it holds, or more than we accept.
        let s = scan_bytes(&[chunk(&[], 10)]);
        assert!(s.stopped.unwrap().reason.contains("header says 10"));
        let s = scan_bytes(&[chunk(&[], MAX_CHUNK + 1)]);
        assert!(s.stopped.unwrap().reason.contains("more than"));
        // A zstd chunk holding more than it claims: read only to one byte past the claim
        // (the frame states 4096 bytes, the chunk 100, so it is streamed).
        let packed = zstd::bulk::compress(&[0u8; 4096], 3).unwrap();
        let mut b = Vec::new();
        b.extend_from_slice(&0u64.to_le_bytes());
        b.extend_from_slice(&0u64.to_le_bytes());
        b.extend_from_slice(&100u64.to_le_bytes());
        b.extend_from_slice(&0u32.to_le_bytes());
        b.extend_from_slice(&4u32.to_le_bytes());
        b.extend_from_slice(b"zstd");
        b.extend_from_slice(&(packed.len() as u64).to_le_bytes());
        b.extend_from_slice(&packed);
        let s = scan_bytes(&[record(mcap::records::op::CHUNK, &b)]);
        let why = s.stopped.unwrap().reason;
        assert!(why.contains("holds 101 bytes, its header says 100"), "{why}");
        // An attachment whose name runs past the record's end.
        let mut att = vec![0u8; 16];
        att.extend_from_slice(&1000u32.to_le_bytes());
        att.extend_from_slice(b"x");
        let s = scan_bytes(&[record(mcap::records::op::ATTACHMENT, &att)]);
        assert!(s.stopped.unwrap().reason.contains("attachment"), "no panic, a reason");
    }

    /// A frame that states its size is decompressed in one call; a lying one is refused.
    #[test]
    fn zstd_frames_with_and_without_their_size() {
        let data: Vec<u8> = (0..10_000u32).flat_map(|i| (i % 251).to_le_bytes()).collect();
        let packed = zstd::bulk::compress(&data, 1).unwrap();
        assert_eq!(unzstd(&packed, data.len()).unwrap(), data);
        let e = unzstd(&packed, data.len() - 1).unwrap();
        assert_eq!(e.len(), data.len(), "streamed to one byte past the claim, then refused by the caller");
    }
}
