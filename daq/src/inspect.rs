//! Reading recordings back: `bellows info` (what a file holds, whether it is complete)
//! and `bellows recover` (rebuild a file a crash left truncated).
//!
//! A crash leaves the file without its summary and with the open chunk cut short (its
//! length is still the writer's placeholder). [`scan`] walks the records from the
//! start, checks every length against the bytes that are really there, and stops at
//! the first record that is not whole, so everything before it is used and nothing is
//! read past the end of the file.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::Record;
use serde::Serialize;

use crate::error::{DaqError, Result};
use crate::mcap_writer::{McapOptions, McapWriter};

use mcap::MAGIC;

/// Where and why a scan stopped before the end of a file.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Stop {
    /// Byte offset of the first record that could not be used.
    pub offset: u64,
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

/// Memory-map a file for reading.
pub fn map(path: &Path) -> Result<memmap2::Mmap> {
    let file = File::open(path).map_err(|e| DaqError::io(path, "cannot open", e))?;
    // SAFETY: the map is read-only and private to this process. If another process
    // truncates the file while we read it, access past the new end faults; recorders
    // only ever append, and `recover` writes to a different file.
    unsafe { memmap2::Mmap::map(&file) }.map_err(|e| DaqError::io(path, "cannot map", e))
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
    fn into_daq(self, path: &Path) -> DaqError {
        match self {
            ScanError::NotMcap(message) => DaqError::BadMcap { path: path.to_path_buf(), message },
            ScanError::Visit(e) => e,
        }
    }
}

/// Largest chunk we decompress (Bellows writes 4 MiB; other writers stay far below).
const MAX_CHUNK: u64 = 1 << 30;

/// A chunk's records as stored: decompressed to at most its declared size (checked
/// against [`MAX_CHUNK`] first), memory growing with the real output, and its CRC
/// checked when it has one. The mcap
/// crate's own `ChunkReader` trusts the record lengths inside a chunk and allocates
/// what they claim (the MCAP fuzz target aborted it with a length near 2^64), so
/// Bellows reads chunks itself.
fn chunk_content<'a>(header: &mcap::records::ChunkHeader, data: &'a [u8]) -> Result<Cow<'a, [u8]>, String> {
    if header.uncompressed_size > MAX_CHUNK {
        return Err(format!(
            "it claims {} bytes uncompressed, more than the {MAX_CHUNK} accepted",
            header.uncompressed_size
        ));
    }
    let size = header.uncompressed_size as usize;
    let content: Cow<'a, [u8]> = match header.compression.as_str() {
        "" => Cow::Borrowed(data),
        // Streamed, so memory grows with what the data really holds, never with what
        // the header claims; one byte past the claim is enough to see it is wrong.
        "zstd" => {
            let mut out = Vec::new();
            let decoder = zstd::stream::read::Decoder::new(data).map_err(|e| format!("zstd: {e}"))?;
            std::io::Read::read_to_end(&mut std::io::Read::take(decoder, size as u64 + 1), &mut out)
                .map_err(|e| format!("zstd: {e}"))?;
            Cow::Owned(out)
        }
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

/// The records in a chunk's content, each length checked against what is left.
fn chunk_records(content: &[u8]) -> Result<Vec<Record<'_>>, String> {
    let mut out = Vec::new();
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
        let body = &content[pos + 9..pos + 9 + len as usize];
        out.push(parse_record(op, body).map_err(|e| format!("at offset {pos}: {e}"))?);
        pos += 9 + len as usize;
    }
    Ok(out)
}

/// Walk every record of `buf` from the start, descending into chunks, calling `visit`
/// for each. Stops at the footer or at the first record that is not whole.
pub fn scan(buf: &[u8], visit: &mut dyn FnMut(Record<'_>) -> Result<()>) -> Result<Scan, ScanError> {
    if buf.len() < MAGIC.len() || &buf[..MAGIC.len()] != MAGIC {
        return Err(ScanError::NotMcap("does not start with the MCAP magic bytes".into()));
    }
    let mut pos = MAGIC.len();
    let stop = |offset: usize, reason: String, good: usize| {
        Ok(Scan { complete: false, stopped: Some(Stop { offset: offset as u64, reason }), good_bytes: good as u64 })
    };
    while pos < buf.len() {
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
                for r in inner {
                    visit(r).map_err(ScanError::Visit)?;
                }
            }
            other => visit(other).map_err(ScanError::Visit)?,
        }
        pos = next;
    }
    stop(pos, "file ends without a footer".into(), pos)
}

#[derive(Debug, Clone, Serialize)]
pub struct ChannelInfo {
    pub id: u16,
    pub topic: String,
    pub schema: String,
    pub message_encoding: String,
    pub messages: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct AttachmentInfo {
    pub name: String,
    pub media_type: String,
    pub bytes: u64,
}

/// What `bellows info` prints.
#[derive(Debug, Clone, Serialize)]
pub struct FileInfo {
    pub path: PathBuf,
    pub bytes: u64,
    /// The file has its summary and closing magic (it was closed cleanly).
    pub complete: bool,
    /// For an incomplete file: where the readable part ends and why.
    pub stopped: Option<Stop>,
    pub messages: u64,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
    pub duration_s: f64,
    pub channels: Vec<ChannelInfo>,
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    pub attachments: Vec<AttachmentInfo>,
}

#[derive(Default)]
struct Collect {
    schemas: BTreeMap<u16, String>,
    channels: BTreeMap<u16, ChannelInfo>,
    metadata: BTreeMap<String, BTreeMap<String, String>>,
    attachments: Vec<AttachmentInfo>,
    messages: u64,
    start: Option<u64>,
    end: Option<u64>,
}

impl Collect {
    fn visit(&mut self, r: &Record<'_>) {
        match r {
            Record::Schema { header, .. } => {
                self.schemas.insert(header.id, header.name.clone());
            }
            Record::Channel(c) => {
                let schema = self.schemas.get(&c.schema_id).cloned().unwrap_or_default();
                self.channels.entry(c.id).or_insert(ChannelInfo {
                    id: c.id,
                    topic: c.topic.clone(),
                    schema,
                    message_encoding: c.message_encoding.clone(),
                    messages: 0,
                });
            }
            Record::Message { header, .. } => {
                self.messages += 1;
                if let Some(c) = self.channels.get_mut(&header.channel_id) {
                    c.messages += 1;
                }
                self.start = Some(self.start.map_or(header.log_time, |s| s.min(header.log_time)));
                self.end = Some(self.end.map_or(header.log_time, |e| e.max(header.log_time)));
            }
            Record::Metadata(m) => {
                self.metadata.insert(m.name.clone(), m.metadata.clone());
            }
            Record::Attachment { header, data, .. } => self.attachments.push(AttachmentInfo {
                name: header.name.clone(),
                media_type: header.media_type.clone(),
                bytes: data.len() as u64,
            }),
            _ => {}
        }
    }
}

/// Describe a recording. Complete or not, every count comes from the records
/// themselves, so a truncated file reports what it really holds.
pub fn info(path: &Path) -> Result<FileInfo> {
    let buf = map(path)?;
    let mut c = Collect::default();
    let s = scan(&buf, &mut |r| {
        c.visit(&r);
        Ok(())
    })
    .map_err(|e| e.into_daq(path))?;
    let duration_s = match (c.start, c.end) {
        (Some(a), Some(b)) => (b - a) as f64 / 1e9,
        _ => 0.0,
    };
    Ok(FileInfo {
        path: path.to_path_buf(),
        bytes: buf.len() as u64,
        complete: s.complete,
        stopped: s.stopped,
        messages: c.messages,
        start_ns: c.start,
        end_ns: c.end,
        duration_s,
        channels: c.channels.into_values().collect(),
        metadata: c.metadata,
        attachments: c.attachments,
    })
}

/// Write the raw frames of a recording as candump log lines, in file order.
pub fn dump_candump(path: &Path, only_bus: Option<&str>, out: &mut dyn std::io::Write) -> Result<()> {
    use prost::Message as _;
    let buf = map(path)?;
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut buses = std::collections::BTreeSet::new();
    let mut line = String::new();
    let s = scan(&buf, &mut |r| {
        match r {
            Record::Channel(c) if c.message_encoding == crate::layout::ENCODING => {
                if let Some(bus) = c.topic.strip_prefix("/can/").and_then(|t| t.strip_suffix("/frames")) {
                    buses.insert(bus.to_string());
                    if only_bus.is_none_or(|b| b == bus) {
                        topics.insert(c.id, bus.to_string());
                    }
                }
            }
            Record::Message { header, data } => {
                if let Some(bus) = topics.get(&header.channel_id) {
                    let msg = crate::layout::CanFrameMsg::decode(&data[..]).map_err(|e| DaqError::BadMcap {
                        path: path.to_path_buf(),
                        message: format!("frame message {} does not decode: {e}", header.sequence),
                    })?;
                    let frame = msg.to_frame(header.log_time).ok_or_else(|| DaqError::BadMcap {
                        path: path.to_path_buf(),
                        message: format!("frame message {} is out of range", header.sequence),
                    })?;
                    line.clear();
                    crate::source::candump::format_line(&frame, bus, &mut line);
                    out.write_all(line.as_bytes()).map_err(|e| DaqError::io("stdout", "cannot write", e))?;
                }
            }
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| e.into_daq(path))?;
    if let Some(stop) = &s.stopped {
        tracing::warn!("{}: stopped at byte {}: {}", path.display(), stop.offset, stop.reason);
    }
    if let Some(bus) = only_bus
        && topics.is_empty()
    {
        let has = if buses.is_empty() {
            "no raw CAN channels".to_string()
        } else {
            format!("the buses {}", buses.into_iter().collect::<Vec<_>>().join(", "))
        };
        return Err(DaqError::NotInFile {
            path: path.to_path_buf(),
            message: format!("no bus `{bus}`; the file has {has}"),
        });
    }
    Ok(())
}

/// What `bellows recover` did.
#[derive(Debug, Clone, Serialize)]
pub struct RecoverReport {
    pub input: PathBuf,
    pub output: PathBuf,
    pub input_complete: bool,
    pub messages: u64,
    pub per_topic: BTreeMap<String, u64>,
    /// With a DBC: messages written to decoded channels, and raw frames whose id the
    /// DBC does not define.
    pub decoded: u64,
    pub unknown_ids: u64,
    /// Decoded values outside their signal's DBC [min, max].
    pub out_of_range: u64,
    /// Sample-counter gaps, resets and repeats found while decoding.
    pub counters: crate::signals::CounterTotals,
    /// Bytes at the end of the input that could not be used.
    pub bytes_lost: u64,
    pub stopped: Option<Stop>,
    pub start_ns: Option<u64>,
    pub end_ns: Option<u64>,
}

/// Copy everything readable from `input` into a new, complete and indexed `output`.
pub fn recover(input: &Path, output: &Path) -> Result<RecoverReport> {
    rewrite(input, output, None)
}

/// What `bellows decode` adds: decoded channels from this DBC, for one bus or all.
pub struct Decode {
    pub db: std::sync::Arc<crate::dbc::Database>,
    pub bus: Option<String>,
}

impl Decode {
    fn applies_to(&self, bus: &str) -> bool {
        self.bus.as_deref().is_none_or(|b| b == bus)
    }
}

/// Decode the raw frames of a recording with a DBC into a new file holding everything
/// the input had plus `/signals/<bus>/<Message>` channels (replacing decoded channels
/// of the same buses that the input already had).
pub fn decode(input: &Path, output: &Path, decode: Decode) -> Result<RecoverReport> {
    rewrite(input, output, Some(decode))
}

fn bus_of_frames_topic(topic: &str) -> Option<&str> {
    topic.strip_prefix("/can/").and_then(|t| t.strip_suffix("/frames"))
}

fn rewrite(input: &Path, output: &Path, decode: Option<Decode>) -> Result<RecoverReport> {
    use prost::Message as _;
    if input.canonicalize().ok() == output.canonicalize().ok() && output.exists() {
        let same = std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            "it is the input file; give a new file for the output",
        );
        return Err(DaqError::io(output, "cannot create (it must not exist yet)", same));
    }
    let buf = map(input)?;
    let out = File::options()
        .write(true)
        .create_new(true)
        .open(output)
        .map_err(|e| DaqError::io(output, "cannot create (it must not exist yet)", e))?;
    let mcap_err = |action: &'static str| move |source| DaqError::Mcap { path: output.to_path_buf(), action, source };
    let options = McapOptions {
        library: if decode.is_some() {
            concat!("bellows ", env!("CARGO_PKG_VERSION"), " decode")
        } else {
            concat!("bellows ", env!("CARGO_PKG_VERSION"), " recover")
        }
        .into(),
        ..McapOptions::default()
    };
    let mut w = McapWriter::new(BufWriter::new(out), &options).map_err(mcap_err("create"))?;
    let mut schemas: BTreeMap<u16, u16> = BTreeMap::new();
    let mut channels: BTreeMap<u16, (u16, String)> = BTreeMap::new();
    let mut per_topic: BTreeMap<String, u64> = BTreeMap::new();
    let mut decoders: BTreeMap<u16, crate::signals::SignalChannels> = BTreeMap::new();
    let mut decoded = 0u64;
    let mut c = Collect::default();
    let s = scan(&buf, &mut |r| {
        c.visit(&r);
        match r {
            Record::Schema { header, data } => {
                if let std::collections::btree_map::Entry::Vacant(e) = schemas.entry(header.id) {
                    e.insert(w.add_schema(&header.name, &header.encoding, &data).map_err(mcap_err("add schema"))?);
                }
            }
            Record::Channel(ch) => {
                if let Some(d) = &decode {
                    let replaced = ch
                        .topic
                        .strip_prefix("/signals/")
                        .and_then(|t| t.split('/').next())
                        .is_some_and(|b| d.applies_to(b));
                    if replaced {
                        return Ok(());
                    }
                    if let Some(bus) = bus_of_frames_topic(&ch.topic).filter(|b| d.applies_to(b)) {
                        decoders.entry(ch.id).or_insert_with(|| {
                            // Offline, only the totals are reported: no per-anomaly details.
                            let mut s = crate::signals::SignalChannels::new(d.db.clone(), bus);
                            s.anomaly_room = 0;
                            s
                        });
                    }
                }
                if let std::collections::btree_map::Entry::Vacant(e) = channels.entry(ch.id) {
                    let schema = if ch.schema_id == 0 { 0 } else { *schemas.get(&ch.schema_id).unwrap_or(&0) };
                    let id = w
                        .add_channel(schema, &ch.topic, &ch.message_encoding, &ch.metadata)
                        .map_err(mcap_err("add channel"))?;
                    e.insert((id, ch.topic.clone()));
                }
            }
            Record::Message { header, data } => {
                // A message whose channel never appeared cannot be decoded by anyone:
                // it counts as lost rather than being written under a made-up channel.
                if let Some((id, topic)) = channels.get(&header.channel_id) {
                    w.write_message(*id, header.sequence, header.log_time, header.publish_time, &data)
                        .map_err(mcap_err("write"))?;
                    *per_topic.entry(topic.clone()).or_default() += 1;
                }
                if let Some(sig) = decoders.get_mut(&header.channel_id) {
                    let frame =
                        crate::layout::CanFrameMsg::decode(&data[..]).ok().and_then(|m| m.to_frame(header.log_time));
                    if let Some(frame) = frame
                        && sig.write(&mut w, &frame, header.sequence).map_err(mcap_err("write decoded"))?
                    {
                        decoded += 1;
                    }
                }
            }
            Record::Metadata(m) => w.write_metadata(&m.name, &m.metadata).map_err(mcap_err("write metadata"))?,
            Record::Attachment { header, data, .. } => w
                .attach(header.log_time, header.create_time, &header.name, &header.media_type, &data)
                .map_err(mcap_err("attach"))?,
            _ => {}
        }
        Ok(())
    })
    .map_err(|e| e.into_daq(input))?;
    if let Some(d) = &decode {
        let data = std::fs::read(&d.db.path).map_err(|e| DaqError::io(&d.db.path, "cannot read DBC", e))?;
        let t = crate::source::now_ns();
        let name =
            d.db.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "decode.dbc".into());
        w.attach(t, t, &name, "text/x-dbc", &data).map_err(mcap_err("attach"))?;
    }
    let unknown_ids = decoders.values().map(|d| d.unknown).sum();
    let out_of_range = decoders.values().flat_map(|d| d.out_of_range.values()).sum();
    let mut counters = crate::signals::CounterTotals::default();
    for d in decoders.values() {
        let t = &d.counter_totals;
        (counters.gaps, counters.missing, counters.resets, counters.repeats) = (
            counters.gaps + t.gaps,
            counters.missing + t.missing,
            counters.resets + t.resets,
            counters.repeats + t.repeats,
        );
    }
    w.finish().map_err(mcap_err("finish"))?;
    let inner = w.into_inner();
    let file = inner.into_inner().map_err(|e| DaqError::io(output, "cannot flush", e.into_error()))?;
    file.sync_all().map_err(|e| DaqError::io(output, "cannot fsync", e))?;
    Ok(RecoverReport {
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        input_complete: s.complete,
        messages: per_topic.values().sum(),
        decoded,
        unknown_ids,
        out_of_range,
        counters,
        per_topic,
        bytes_lost: buf.len() as u64 - s.good_bytes,
        stopped: s.stopped,
        start_ns: c.start,
        end_ns: c.end,
    })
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
        // A zstd chunk holding more than it claims: read only to one byte past the claim.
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
}
