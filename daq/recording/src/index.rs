//! Recordings, read and written: the one API every reader of a Bellows file goes
//! through (validate, export, the CLI, the Python package) and the one writer behind
//! the recorder, `recover` and `decode`.
//!
//! [`Recording::open`] reads a complete file's summary section (schemas, channels,
//! statistics, chunk, metadata and attachment indexes: a few kilobytes, whatever the
//! file's size) and nothing else. A file without a usable summary (a crash left it, or
//! another writer wrote none) is walked once instead, with every length checked, to
//! build the same index. Reads then fetch only the chunks that hold the channels asked
//! for, with `pread`, decompressing and decoding them on worker threads
//! ([`read`](crate::read)); nothing is memory-mapped, so resident memory does not grow with the file.
//!
//! - [`scan`]: the validating linear walk (crash recovery, `info --verify`, the index of
//!   a file without summary);
//! - [`read`](crate::read): selective, parallel reading of signals, tables and raw frames;
//! - [`write`](mod@crate::write): the Bellows layout on top of [`crate::mcap_writer`];
//! - [`rewrite`](crate::rewrite): `recover` and `decode`, a scan copied through the writer.

use std::collections::BTreeMap;
use std::fs::File;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use mcap::MAGIC;
use mcap::records::{Record, op};
use serde::Serialize;

use crate::error::{RecordingError, Result};
use crate::layout::{self, TestRun, TimeMap, Topic};
use crate::scan::{self, Stop, Visit};

/// One channel of a recording.
#[derive(Debug, Clone, Serialize)]
pub struct Channel {
    /// MCAP channel id.
    pub id: u16,
    /// The topic as stored.
    pub topic: String,
    /// The topic in the Bellows layout, when it is one of its topics.
    #[serde(skip)]
    pub layout: Option<Topic>,
    /// Schema name ("" without a schema).
    pub schema: String,
    /// MCAP schema id (0: none).
    #[serde(skip)]
    pub schema_id: u16,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages in the file.
    pub messages: u64,
    /// For a raw-frame channel in batches (`bellows.CanFrames`): the frames its
    /// messages hold.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub frames: Option<u64>,
    /// Channel metadata.
    #[serde(skip)]
    pub metadata: BTreeMap<String, String>,
    /// For decoded channels: (field number, signal name) in schema order.
    #[serde(skip)]
    pub fields: Vec<(u32, String)>,
}

impl Channel {
    /// A raw-frame channel whose messages are batches of frames.
    pub fn is_batched(&self) -> bool {
        matches!(self.layout, Some(Topic::Frames { .. })) && self.schema == layout::FRAMES_SCHEMA
    }
}

/// An attachment, without its data.
#[derive(Debug, Clone, Serialize)]
pub struct AttachmentInfo {
    /// Its name (the config's or DBC's file name).
    pub name: String,
    /// Its media type.
    pub media_type: String,
    /// Size of the data.
    pub bytes: u64,
    /// Where the attachment record starts.
    #[serde(skip)]
    pub offset: u64,
    /// Length of the record.
    #[serde(skip)]
    pub length: u64,
}

/// Where a chunk is and what it holds.
#[derive(Debug, Clone)]
pub(crate) struct ChunkRef {
    pub offset: u64,
    pub length: u64,
    pub start_ns: u64,
    pub end_ns: u64,
    /// Channels with messages in the chunk, ascending.
    pub channels: Vec<u16>,
}

/// Where the index came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum IndexSource {
    /// The file's summary section.
    Summary,
    /// A walk over every record (the file has no usable summary).
    Scan,
}

/// An open recording.
#[derive(Debug)]
pub struct Recording {
    path: PathBuf,
    file: File,
    bytes: u64,
    complete: bool,
    stopped: Option<Stop>,
    index: IndexSource,
    channels: BTreeMap<u16, Channel>,
    pub(crate) chunks: Vec<ChunkRef>,
    /// Messages outside chunks were seen: reads walk the file linearly.
    pub(crate) loose_messages: bool,
    metadata: Vec<(String, BTreeMap<String, String>)>,
    attachments: Vec<AttachmentInfo>,
    messages: u64,
    time: Option<(u64, u64)>,
    test_run: TestRun,
    time_map: Option<TimeMap>,
}

/// What `bellows info` prints.
#[derive(Debug, Clone, Serialize)]
pub struct FileInfo {
    /// The file.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
    /// The file has its summary and closing magic (it was closed cleanly).
    pub complete: bool,
    /// For an incomplete or damaged file: where the readable part ends and why.
    pub stopped: Option<Stop>,
    /// Where the figures come from: the summary, or a walk over every record.
    pub index: IndexSource,
    /// Whether the CRCs were checked (`--verify`).
    pub verified: bool,
    /// With `--verify`: chunks that are whole but cannot be read (damaged data, a
    /// CRC that does not match), each passed over.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub damaged: Vec<Stop>,
    /// Messages in the file.
    pub messages: u64,
    /// Earliest message time, ns since the epoch.
    pub start_ns: Option<u64>,
    /// Latest message time, ns since the epoch.
    pub end_ns: Option<u64>,
    /// `end - start`, s.
    pub duration_s: f64,
    /// Chunks in the file.
    pub chunks: usize,
    /// Every channel.
    pub channels: Vec<Channel>,
    /// Every metadata record by name.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Every attachment.
    pub attachments: Vec<AttachmentInfo>,
    /// The clock map reads apply (`start_ns` and `end_ns` above are the stamps as
    /// stored).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub time_map: Option<TimeMap>,
}

/// Bytes of the footer record and the closing magic.
const FOOTER_BYTES: u64 = 1 + 8 + 20 + 8;
/// Largest summary section or metadata record read (Bellows writes kilobytes).
const MAX_SUMMARY: u64 = 256 << 20;

impl Recording {
    /// Open a recording and read its index: the summary of a complete file, else one
    /// walk over the records.
    pub fn open(path: &Path) -> Result<Recording> {
        let file = File::open(path).map_err(|e| RecordingError::io(path, "cannot open", e))?;
        let bytes = file.metadata().map_err(|e| RecordingError::io(path, "cannot read the size of", e))?.len();
        let mut magic = [0u8; 8];
        if bytes < 8 || file.read_exact_at(&mut magic, 0).is_err() || magic != *MAGIC {
            return Err(RecordingError::BadMcap {
                path: path.to_path_buf(),
                message: "does not start with the MCAP magic bytes".into(),
            });
        }
        let mut rec = Recording::unindexed(path.to_path_buf(), file, bytes);
        match rec.read_summary() {
            Ok(true) => {}
            Ok(false) => rec.scan_index()?,
            Err(why) => {
                tracing::warn!("{}: summary unusable ({why}); reading every record instead", path.display());
                rec.scan_index()?;
            }
        }
        rec.finish_index()?;
        Ok(rec)
    }

    /// Read `len` bytes at `offset`.
    pub(crate) fn read_at(&self, offset: u64, len: u64) -> std::result::Result<Vec<u8>, String> {
        if offset.checked_add(len).is_none_or(|end| end > self.bytes) {
            return Err(format!("{len} bytes at {offset} run past the end of the file ({} bytes)", self.bytes));
        }
        let mut buf = vec![0u8; len as usize];
        self.file.read_exact_at(&mut buf, offset).map_err(|e| format!("cannot read {len} bytes at {offset}: {e}"))?;
        Ok(buf)
    }

    /// The summary section through the footer. `Ok(false)`: the file has none (not
    /// closed, or written without one); `Err`: it has one that cannot be used.
    fn read_summary(&mut self) -> std::result::Result<bool, String> {
        if self.bytes < 8 + FOOTER_BYTES {
            return Ok(false);
        }
        let tail = self.read_at(self.bytes - FOOTER_BYTES, FOOTER_BYTES)?;
        if tail[..9] != [op::FOOTER, 20, 0, 0, 0, 0, 0, 0, 0] || tail[29..] != *MAGIC {
            return Ok(false);
        }
        let footer_at = self.bytes - FOOTER_BYTES;
        let summary_start = u64::from_le_bytes(tail[9..17].try_into().expect("8 bytes"));
        let summary_crc = u32::from_le_bytes(tail[25..29].try_into().expect("4 bytes"));
        // A closed file without a summary: complete, but the index needs a walk.
        self.complete = true;
        if summary_start == 0 {
            return Ok(false);
        }
        if summary_start < 8 || summary_start > footer_at || footer_at - summary_start > MAX_SUMMARY {
            return Err(format!("the footer points the summary at byte {summary_start}"));
        }
        // The CRC covers the summary and the footer up to the CRC itself.
        let summary = self.read_at(summary_start, footer_at + 25 - summary_start)?;
        if summary_crc != 0 && crc32fast::hash(&summary) != summary_crc {
            return Err("its CRC does not match".into());
        }
        let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
        let mut chunk_count = None;
        let mut counts = BTreeMap::new();
        crate::records::for_each(&summary[..(footer_at - summary_start) as usize], |opcode, body| {
            match crate::records::parse(opcode, body)? {
                Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, data.into_owned()));
                }
                Record::Channel(c) => self.add_channel(c, &schemas),
                Record::Statistics(s) => {
                    self.messages = s.message_count;
                    if s.message_count > 0 {
                        self.time = Some((s.message_start_time, s.message_end_time));
                    }
                    chunk_count = Some(s.chunk_count as usize);
                    counts = s.channel_message_counts;
                }
                Record::ChunkIndex(c) => self.chunks.push(ChunkRef {
                    offset: c.chunk_start_offset,
                    length: c.chunk_length,
                    start_ns: c.message_start_time,
                    end_ns: c.message_end_time,
                    channels: c.message_index_offsets.keys().copied().collect(),
                }),
                Record::AttachmentIndex(a) => self.attachments.push(AttachmentInfo {
                    name: a.name,
                    media_type: a.media_type,
                    bytes: a.data_size,
                    offset: a.offset,
                    length: a.length,
                }),
                Record::MetadataIndex(m) => {
                    if m.length > MAX_SUMMARY {
                        return Err(format!("metadata record `{}` claims {} bytes", m.name, m.length));
                    }
                    let raw = self.read_at(m.offset, m.length)?;
                    let len = raw.get(1..9).map(|b| u64::from_le_bytes(b.try_into().expect("8 bytes")));
                    if raw.first() != Some(&op::METADATA) || len != Some(m.length.saturating_sub(9)) {
                        return Err(format!("metadata index `{}` does not point at a metadata record", m.name));
                    }
                    if let Record::Metadata(md) = crate::records::parse(op::METADATA, &raw[9..])? {
                        self.metadata.push((md.name, md.metadata));
                    }
                }
                _ => {}
            }
            Ok(())
        })?;
        let chunks_known = chunk_count.is_some_and(|n| n == self.chunks.len());
        if !chunks_known || (self.messages > 0 && self.chunks.is_empty()) {
            // No chunk indexes (or not all): the summary cannot say where messages are.
            let file = self.file.try_clone().map_err(|e| format!("cannot reopen: {e}"))?;
            let complete = self.complete;
            *self = Recording::unindexed(self.path.clone(), file, self.bytes);
            self.complete = complete;
            return Ok(false);
        }
        self.chunks.sort_by_key(|c| c.offset);
        // A writer may leave channels (and schemas) out of the summary (the Python
        // writer's `repeat_channels=False`, @mcap/core's `repeatChannels: false`): they
        // are in the data section, before their first message, so the chunks are read
        // in order until every channel the statistics count is known.
        let mut missing: Vec<u16> = counts.keys().copied().filter(|id| !self.channels.contains_key(id)).collect();
        // And a channel whose schema the summary lacks (`repeat_schemas=False`) is read
        // again from there, with its schema.
        let schemaless: Vec<u16> = self
            .channels
            .values()
            .filter(|c| c.schema_id != 0 && !schemas.contains_key(&c.schema_id))
            .map(|c| c.id)
            .collect();
        for id in schemaless {
            self.channels.remove(&id);
            missing.push(id);
        }
        if !missing.is_empty() {
            self.channels_from_chunks(&mut schemas, &mut missing)?;
        }
        for (id, n) in counts {
            if let Some(c) = self.channels.get_mut(&id) {
                c.messages = n;
            }
        }
        // Batched frames are counted in the `bellows.frames` record the writer leaves
        // as it finishes a file; a file without it (finished by another writer) is
        // walked, as the summary counts batches, not frames.
        let counts = self.metadata.iter().find(|(name, _)| name == layout::FRAME_COUNTS_METADATA).map(|m| &m.1);
        let mut seen = Vec::new();
        for c in self.channels.values_mut().filter(|c| c.is_batched()) {
            let n = counts.and_then(|m| m.get(&c.topic)).and_then(|n| n.parse::<u64>().ok());
            let Some(n) = n else {
                let file = self.file.try_clone().map_err(|e| format!("cannot reopen: {e}"))?;
                let complete = self.complete;
                *self = Recording::unindexed(self.path.clone(), file, self.bytes);
                self.complete = complete;
                return Ok(false);
            };
            // The record counts per topic: a second channel of one topic adds none.
            c.frames = Some(if seen.contains(&c.topic) { 0 } else { n });
            seen.push(c.topic.clone());
        }
        self.index = IndexSource::Summary;
        Ok(true)
    }

    /// Read the chunks in file order for the channel (and schema) records of
    /// `missing`, until none is missing or the chunks end.
    fn channels_from_chunks(
        &mut self,
        schemas: &mut BTreeMap<u16, (String, Vec<u8>)>,
        missing: &mut Vec<u16>,
    ) -> std::result::Result<(), String> {
        let chunks: Vec<(u64, u64)> = self.chunks.iter().map(|c| (c.offset, c.length)).collect();
        for (offset, length) in chunks {
            let raw = self.read_at(offset, length)?;
            let Some(Ok(r)) = crate::records::Records::new(&raw, offset).next() else { continue };
            let Ok(Record::Chunk { header, data }) = crate::records::parse(r.op, r.body) else { continue };
            let content = crate::records::chunk_content(&header, &data)
                .map_err(|e| format!("the chunk at byte {offset} cannot be read: {e}"))?;
            crate::records::for_each(&content, |opcode, body| {
                match opcode {
                    op::SCHEMA | op::CHANNEL => match crate::records::parse(opcode, body)? {
                        Record::Schema { header, data } => {
                            schemas.entry(header.id).or_insert((header.name, data.into_owned()));
                        }
                        Record::Channel(c) => {
                            missing.retain(|id| *id != c.id);
                            self.add_channel(c, schemas);
                        }
                        _ => {}
                    },
                    _ => {}
                }
                Ok(())
            })?;
            if missing.is_empty() {
                break;
            }
        }
        Ok(())
    }

    /// An open file with an empty index.
    fn unindexed(path: PathBuf, file: File, bytes: u64) -> Recording {
        Recording {
            path,
            file,
            bytes,
            complete: false,
            stopped: None,
            index: IndexSource::Summary,
            channels: BTreeMap::new(),
            chunks: Vec::new(),
            loose_messages: false,
            metadata: Vec::new(),
            attachments: Vec::new(),
            messages: 0,
            time: None,
            test_run: TestRun::default(),
            time_map: None,
        }
    }

    fn add_channel(&mut self, c: mcap::records::Channel, schemas: &BTreeMap<u16, (String, Vec<u8>)>) {
        let (schema, data) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
        let layout = Topic::parse(&c.topic);
        let fields = match (&layout, layout::signals::is_signals_schema(&schema)) {
            (Some(Topic::Signals { .. }), true) => layout::signals::schema_fields(&data).unwrap_or_default(),
            _ => Vec::new(),
        };
        self.channels.entry(c.id).or_insert(Channel {
            id: c.id,
            schema_id: c.schema_id,
            topic: c.topic,
            layout,
            schema,
            message_encoding: c.message_encoding,
            messages: 0,
            frames: None,
            metadata: c.metadata,
            fields,
        });
    }

    /// Build the index by walking every record (files without a usable summary).
    fn scan_index(&mut self) -> Result<()> {
        self.index = IndexSource::Scan;
        let mut map = scan::Map::open(&self.path)?;
        let mut schemas: BTreeMap<u16, (String, Vec<u8>)> = BTreeMap::new();
        let (mut messages, mut time): (u64, Option<(u64, u64)>) = (0, None);
        let mut counts: BTreeMap<u16, u64> = BTreeMap::new();
        let mut note = |header: &mcap::records::MessageHeader| {
            messages += 1;
            *counts.entry(header.channel_id).or_default() += 1;
            let t = header.log_time;
            time = Some(time.map_or((t, t), |(a, b)| (a.min(t), b.max(t))));
        };
        let mut chunk_channels: Vec<u16> = Vec::new();
        let mut top_at = (0u64, 0u64);
        let s = map
            .walk(&mut |v| {
                let (top, r) = match v {
                    Visit::Chunk { offset, length, header } => {
                        if let Some(last) = self.chunks.last_mut() {
                            last.channels = std::mem::take(&mut chunk_channels);
                        }
                        self.chunks.push(ChunkRef {
                            offset,
                            length,
                            start_ns: header.message_start_time,
                            end_ns: header.message_end_time,
                            channels: Vec::new(),
                        });
                        return Ok(());
                    }
                    Visit::Inner(r) => (false, r),
                    Visit::Top { offset, length, record } => {
                        top_at = (offset, length);
                        (true, record)
                    }
                };
                match r {
                    Record::Schema { header, data } => {
                        schemas.entry(header.id).or_insert((header.name, data.into_owned()));
                    }
                    Record::Channel(c) => self.add_channel(c, &schemas),
                    Record::Message { header, data } => {
                        note(&header);
                        if let Some(c) = self.channels.get_mut(&header.channel_id)
                            && c.is_batched()
                        {
                            // What a reader finds: none in a batch that does not decode.
                            *c.frames.get_or_insert(0) += layout::batch_len(&data).unwrap_or(0);
                        }
                        if top {
                            self.loose_messages = true;
                        } else if let Err(i) = chunk_channels.binary_search(&header.channel_id) {
                            chunk_channels.insert(i, header.channel_id);
                        }
                    }
                    Record::Metadata(m) if top => self.metadata.push((m.name, m.metadata)),
                    Record::Attachment { header, data, .. } if top => self.attachments.push(AttachmentInfo {
                        name: header.name,
                        media_type: header.media_type,
                        bytes: data.len() as u64,
                        offset: top_at.0,
                        length: top_at.1,
                    }),
                    _ => {}
                }
                Ok(())
            })
            .map_err(|e| e.into_daq(&self.path))?;
        if let Some(last) = self.chunks.last_mut() {
            last.channels = chunk_channels;
        }
        for (id, n) in counts {
            if let Some(c) = self.channels.get_mut(&id) {
                c.messages = n;
            }
        }
        self.messages = messages;
        self.time = time;
        self.complete = s.complete;
        self.stopped = s.stopped;
        Ok(())
    }

    fn finish_index(&mut self) -> Result<()> {
        let run = self.metadata.iter().find(|(n, _)| n == layout::TEST_RUN_METADATA);
        self.test_run = run.map(|(_, m)| TestRun::from_map(m)).unwrap_or_default();
        // A map that cannot be read would leave every time on the wrong clock without
        // a word: the file is refused, with what to do.
        let map = self.metadata.iter().rfind(|(n, _)| n == layout::TIME_MAP_METADATA);
        self.time_map = map.map(|(_, m)| TimeMap::from_map(m)).transpose().map_err(|why| RecordingError::BadMcap {
            path: self.path.clone(),
            message: format!(
                "its `{}` metadata (the clock map `bellows align --write` stores) cannot be read: {why}; \
                     run `bellows align REFERENCE {} --signal ... --write` again",
                layout::TIME_MAP_METADATA,
                self.path.display()
            ),
        })?;
        Ok(())
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Size of the file, bytes.
    pub fn bytes(&self) -> u64 {
        self.bytes
    }

    /// The file was closed cleanly (footer and closing magic).
    pub fn complete(&self) -> bool {
        self.complete
    }

    /// Where the readable part of an incomplete or damaged file ends, and why.
    pub fn stopped(&self) -> Option<&Stop> {
        self.stopped.as_ref()
    }

    /// The test-run metadata (empty for a file without it).
    pub fn test_run(&self) -> &TestRun {
        &self.test_run
    }

    /// Every metadata record, as (name, map), in file order.
    pub fn metadata(&self) -> &[(String, BTreeMap<String, String>)] {
        &self.metadata
    }

    /// Every channel, by id.
    pub fn channels(&self) -> impl Iterator<Item = &Channel> {
        self.channels.values()
    }

    /// One channel by id.
    pub fn channel(&self, id: u16) -> Option<&Channel> {
        self.channels.get(&id)
    }

    /// Every attachment.
    pub fn attachments(&self) -> &[AttachmentInfo] {
        &self.attachments
    }

    /// Messages in the file.
    pub fn messages(&self) -> u64 {
        self.messages
    }

    /// Earliest and latest message time, ns since the epoch, as reads give them (on
    /// the reference's clock when the file has a [`TimeMap`]).
    pub fn time_range(&self) -> Option<(u64, u64)> {
        self.time.map(|(a, b)| (self.stamp(a), self.stamp(b)))
    }

    /// The earliest message, ns since the epoch (on the reference's clock when the
    /// file has a [`TimeMap`]).
    pub fn start_ns(&self) -> u64 {
        self.time.map_or(0, |t| self.stamp(t.0))
    }

    /// The time `time_s = 0` of every series read from this file: its earliest
    /// message, or with a [`TimeMap`] the reference's time zero, so that its `time_s`
    /// is the reference's (and negative for what it recorded before the reference
    /// started).
    pub fn origin_ns(&self) -> u64 {
        self.time_map.as_ref().map_or_else(|| self.start_ns(), |m| m.reference_start_ns)
    }

    /// A time as reads give it, in s since [`Recording::origin_ns`].
    #[inline]
    pub fn time_s(&self, read_ns: u64) -> f64 {
        crate::time::seconds_since(read_ns, self.origin_ns())
    }

    /// The clock map `bellows align --write` stored, which every read applies.
    pub fn time_map(&self) -> Option<&TimeMap> {
        self.time_map.as_ref()
    }

    /// A stamp in the file as reads give it: on the reference's clock when the file
    /// has a [`TimeMap`], else as stored.
    #[inline]
    pub fn stamp(&self, stored_ns: u64) -> u64 {
        self.time_map.as_ref().map_or(stored_ns, |m| m.to_reference_ns(stored_ns))
    }

    /// The stored stamp a read's time stands for (the inverse of [`Recording::stamp`]).
    pub(crate) fn stored(&self, read_ns: u64) -> u64 {
        self.time_map.as_ref().map_or(read_ns, |m| m.to_stamp_ns(read_ns))
    }

    /// The raw-frame channels' buses, in channel order.
    pub fn buses(&self) -> Vec<&str> {
        let mut out = Vec::new();
        for c in self.channels.values() {
            if let Some(Topic::Frames { bus }) = &c.layout
                && !out.contains(&bus.as_str())
            {
                out.push(bus.as_str());
            }
        }
        out
    }

    /// Raw frames in the file (on every `/can/<bus>/frames` channel: its messages, or
    /// the frames its batches hold).
    pub fn frame_count(&self) -> u64 {
        self.channels
            .values()
            .filter(|c| matches!(c.layout, Some(Topic::Frames { .. })))
            .map(|c| c.frames.unwrap_or(c.messages))
            .sum()
    }

    /// What `bellows info` prints, from the index.
    pub fn info(&self) -> FileInfo {
        let (start_ns, end_ns) = (self.time.map(|t| t.0), self.time.map(|t| t.1));
        FileInfo {
            path: self.path.clone(),
            bytes: self.bytes,
            complete: self.complete,
            stopped: self.stopped.clone(),
            index: self.index,
            verified: false,
            damaged: Vec::new(),
            messages: self.messages,
            start_ns,
            end_ns,
            duration_s: self.time.map_or(0.0, |(a, b)| (b - a) as f64 / 1e9),
            chunks: self.chunks.len(),
            channels: self.channels.values().cloned().collect(),
            metadata: self.metadata.iter().cloned().collect(),
            attachments: self.attachments.clone(),
            time_map: self.time_map.clone(),
        }
    }

    /// The attachment's data.
    pub fn attachment(&self, name: &str) -> Result<Option<Vec<u8>>> {
        let bad = |message: String| RecordingError::BadMcap { path: self.path.clone(), message };
        let Some(a) = self.attachments.iter().find(|a| a.name == name) else { return Ok(None) };
        let raw = self.read_at(a.offset, a.length).map_err(bad)?;
        match raw.first().map(|op| crate::records::parse(*op, &raw[9..])) {
            Some(Ok(Record::Attachment { data, .. })) => Ok(Some(data.into_owned())),
            _ => Err(bad(format!("attachment index `{name}` does not point at an attachment"))),
        }
    }
}

/// [`info`] without `--verify`.
pub fn info_of(path: &Path) -> Result<FileInfo> {
    info(path, false)
}

/// Describe a recording: from its summary when it has one, else from a walk. With
/// `verify`, every record is read and every CRC checked (chunks, attachments, the data
/// section and the summary), whatever the summary says.
pub fn info(path: &Path, verify: bool) -> Result<FileInfo> {
    let rec = Recording::open(path)?;
    if !verify {
        return Ok(rec.info());
    }
    let mut info = rec.info();
    let mut map = scan::Map::open(path)?;
    let mut crc = crc32fast::Hasher::new();
    let mut hashed = 0u64;
    let mut data_end: Option<(u64, u32)> = None;
    let s = map
        .walk(&mut |v| {
            if let Visit::Top { offset, record: Record::DataEnd(d), .. } = v {
                data_end.get_or_insert((offset, d.data_section_crc));
            }
            Ok(())
        })
        .map_err(|e| e.into_daq(path))?;
    if let Some((offset, want)) = data_end
        && want != 0
    {
        // The data section's CRC covers every byte before the Data End record.
        while hashed < offset {
            let end = (hashed + (64 << 20)).min(offset);
            crc.update(&map.bytes()[hashed as usize..end as usize]);
            map.release_range(hashed, end);
            hashed = end;
        }
        let got = crc.finalize();
        if got != want && info.stopped.is_none() {
            info.stopped = Some(Stop {
                offset,
                reason: format!("the data section's CRC is {got:#010x}, its Data End record says {want:#010x}"),
            });
        }
    }
    if s.stopped.is_some() {
        info.stopped = s.stopped;
        info.complete = s.complete;
    }
    info.damaged = s.damaged;
    info.verified = true;
    Ok(info)
}

impl FileInfo {
    /// Everything checked holds: the file is complete, nothing stopped a walk, no chunk
    /// is damaged.
    pub fn is_sound(&self) -> bool {
        self.complete && self.stopped.is_none() && self.damaged.is_empty()
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::mcap_writer::{McapOptions, McapWriter};
    use crate::read::Window;
    use crate::write::{FileHeader, RecordingWriter};
    use std::sync::Arc;

    const DBC: &str = "VERSION \"\"\nBO_ 256 Motion: 8 Rig\n SG_ load_n : 0|32@1- (0.5,0) [0|0] \"N\" Rig\n SG_ sample_counter : 32|16@1+ (1,0) [0|65535] \"\" Rig\nBO_ 512 Seat: 8 Car\n SG_ seat_z_m_s2 : 0|16@1- (0.001,0) [0|0] \"m/s^2\" Car\n";

    /// A recording of two buses, each with a DBC, over many small chunks: frame `k` of
    /// the rig carries load `k/2` N, frame `k` of the car seat acceleration `-k` mm/s².
    pub(crate) fn recording(dir: &Path, frames: u64) -> PathBuf {
        let db = Arc::new(crate::dbc::Database::parse(Path::new("t.dbc"), DBC).unwrap());
        let path = dir.join("t.mcap");
        let file = std::io::BufWriter::new(File::create(&path).unwrap());
        let options = McapOptions { chunk_bytes: 4096, ..McapOptions::default() };
        let test_run = TestRun { speed_kmh: Some(50.0), test: Some("t".into()), ..TestRun::default() };
        let mut w =
            RecordingWriter::create(file, &options, &FileHeader { test_run, attachments: vec![], batch_frames: false })
                .unwrap();
        w.add_bus(0, "rig", Some("candump:x.log"), Some(layout::signals::Clock::Log), Some(db.clone())).unwrap();
        w.add_bus(1, "car", None, None, Some(db)).unwrap();
        for k in 0..frames {
            let t = 1_700_000_000_000_000_000 + k * 1_000_000;
            let mut rig = [0u8; 8];
            rig[..4].copy_from_slice(&(k as i32).to_le_bytes());
            rig[4..6].copy_from_slice(&(k as u16).to_le_bytes());
            w.write_frames(0, &[crate::Frame::data_frame(t, 256, false, &rig).unwrap()]).unwrap();
            let seat = (-(k as i16)).to_le_bytes();
            w.write_frames(1, &[crate::Frame::data_frame(t + 500, 512, false, &seat).unwrap()]).unwrap();
        }
        w.write_event(1_700_000_000_000_000_000, layout::EventKind::Stop, "", "end", 0).unwrap();
        w.finish().unwrap();
        std::io::Write::flush(&mut w.into_inner()).unwrap();
        path
    }

    /// The summary alone gives the index; the signals read are the values written.
    #[test]
    fn a_complete_file_is_read_through_its_summary() {
        let dir = tempfile::tempdir().unwrap();
        let path = recording(dir.path(), 2000);
        let rec = Recording::open(&path).unwrap();
        assert_eq!((rec.info().index, rec.complete()), (IndexSource::Summary, true));
        assert!(rec.chunks.len() > 20, "{} chunks", rec.chunks.len());
        assert_eq!(rec.frame_count(), 4000);
        assert_eq!(rec.test_run().speed_kmh, Some(50.0));
        assert_eq!(rec.buses(), ["rig", "car"]);
        let s = rec.read_signals(&["load_n", "car/Seat.seat_z_m_s2"], &Window::default()).unwrap();
        assert_eq!(s.stopped, None);
        let (load, seat) = (&s.series[0], &s.series[1]);
        assert_eq!((load.name.as_str(), load.unit.as_str()), ("rig/Motion.load_n", "N"));
        assert_eq!(load.values.len(), 2000);
        assert!(load.values.iter().enumerate().all(|(k, v)| *v == k as f64 * 0.5));
        assert!(seat.values.iter().enumerate().all(|(k, v)| (*v + k as f64 * 0.001).abs() < 1e-12));
        assert_eq!((load.time_s[0], load.time_s[10]), (0.0, 0.01));
        // A window reads only what lies in it, both ends included.
        let w = Window { start_s: Some(0.5), end_s: Some(0.7) };
        let s = rec.read_signals(&["load_n"], &w).unwrap();
        assert_eq!(s.series[0].values.len(), 201);
        assert_eq!(s.series[0].values[0], 250.0);
        // One name in its three forms, and a name the file lacks listed against it.
        assert_eq!(rec.resolve("Motion.load_n").unwrap(), rec.resolve("rig/Motion.load_n").unwrap());
        let e = rec.resolve("pressure").unwrap_err().to_string();
        assert!(e.contains("no signal `pressure`; the file has: car/Seat.seat_z_m_s2, rig/Motion.load_n"), "{e}");
        let (tables, _) = rec.read_tables(&|bus, _| bus == "car").unwrap();
        assert_eq!((tables.len(), tables[0].time_ns.len()), (1, 2000));
    }

    /// Raw frames in batches: one bus's frames are split at 256 a batch, at 100 ms
    /// after a batch's first frame and where time goes back; they read back frame for
    /// frame, decoded as well; the summary's count comes from the `bellows.frames`
    /// record, a file cut short counts what its batches hold, and a complete file
    /// without the record (another writer's) is walked to count them.
    #[test]
    fn batched_frames_are_split_counted_and_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let db = Arc::new(crate::dbc::Database::parse(Path::new("t.dbc"), DBC).unwrap());
        let path = dir.path().join("b.mcap");
        let file = std::io::BufWriter::new(File::create(&path).unwrap());
        let options = McapOptions { chunk_bytes: 4096, ..McapOptions::default() };
        let header = FileHeader { batch_frames: true, ..FileHeader::default() };
        let mut w = RecordingWriter::create(file, &options, &header).unwrap();
        w.add_bus(0, "rig", None, None, Some(db)).unwrap();
        w.add_bus(1, "car", None, None, None).unwrap();
        let t0 = 1_700_000_000_000_000_000u64;
        let rig = |k: u64, t: u64| {
            let mut d = [0u8; 8];
            d[..4].copy_from_slice(&(k as i32).to_le_bytes());
            crate::Frame::data_frame(t, 256, false, &d).unwrap()
        };
        // 600 frames 10 us apart (by count: 256, 256, 88), 300 frames 1 ms apart (by
        // span: 101, 101, 98), 10 frames with time going back at the sixth (5, 5).
        let mut sent = Vec::new();
        sent.extend((0..600).map(|k| rig(k, t0 + k * 10_000)));
        let t1 = t0 + 1_000_000_000;
        sent.extend((0..300).map(|k| rig(600 + k, t1 + k * 1_000_000)));
        let t2 = t0 + 2_000_000_000;
        sent.extend((0..10).map(|k| rig(900 + k, t2 + if k < 5 { 10_000 + k * 1_000 } else { (k - 5) * 1_000 })));
        for part in [&sent[..600], &sent[600..900], &sent[900..]] {
            w.write_frames(0, part).unwrap();
        }
        let car: Vec<_> =
            (0..50).map(|k| crate::Frame::data_frame(t0 + k * 7_000_000, 512, false, &[k as u8]).unwrap()).collect();
        for f in &car {
            w.write_frames(1, std::slice::from_ref(f)).unwrap();
        }
        w.finish().unwrap();
        std::io::Write::flush(&mut w.into_inner()).unwrap();

        let rec = Recording::open(&path).unwrap();
        assert_eq!(rec.info().index, IndexSource::Summary);
        let raw = |topic: &str| rec.channels().find(|c| c.topic == topic).unwrap().clone();
        let (r, c) = (raw("/can/rig/frames"), raw("/can/car/frames"));
        assert_eq!((r.schema.as_str(), r.messages, r.frames), (layout::FRAMES_SCHEMA, 3 + 3 + 2, Some(910)));
        assert_eq!((c.messages, c.frames), (50, Some(50)));
        assert_eq!(rec.frame_count(), 960);
        let mut got: BTreeMap<String, Vec<crate::Frame>> = BTreeMap::new();
        rec.for_each_frame(None, &mut |bus, f| {
            got.entry(bus.to_string()).or_default().push(*f);
            Ok(())
        })
        .unwrap();
        assert!(got["rig"] == sent && got["car"] == car, "every frame back, at its own time");
        let s = rec.read_signals(&["load_n"], &Window::default()).unwrap();
        let want: Vec<f64> = (0..910).map(|k| k as f64 * 0.5).collect();
        assert_eq!(s.series[0].values, want);

        // Cut short: the walk counts the frames in the batches it can read.
        let whole = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &whole[..whole.len() * 2 / 3]).unwrap();
        let rec = Recording::open(&cut).unwrap();
        assert_eq!(rec.info().index, IndexSource::Scan);
        let mut n = 0u64;
        rec.for_each_frame(None, &mut |_, _| {
            n += 1;
            Ok(())
        })
        .unwrap();
        assert!(n > 0 && n < 960 && rec.frame_count() == n, "{n} read, {} counted", rec.frame_count());
        // Recovered, the file counts them in its own record again.
        let fixed = dir.path().join("fixed.mcap");
        crate::rewrite::recover(&cut, &fixed).unwrap();
        let rec = Recording::open(&fixed).unwrap();
        assert_eq!((rec.info().index, rec.frame_count()), (IndexSource::Summary, n));

        // Complete, but without the record: walked, and counted all the same.
        let bare = dir.path().join("bare.mcap");
        let mut m = McapWriter::new(std::io::BufWriter::new(File::create(&bare).unwrap()), &options).unwrap();
        let schema = m.add_schema(layout::FRAMES_SCHEMA, layout::ENCODING, &layout::frames_schema()).unwrap();
        let ch = m.add_channel(schema, "/can/rig/frames", layout::ENCODING, &BTreeMap::new()).unwrap();
        for (k, batch) in sent.chunks(100).enumerate() {
            // Another writer's batches: 100 frames, from the earliest frame's time.
            let t = batch.iter().map(|f| f.time_ns).min().unwrap();
            let mut data = Vec::new();
            for f in batch {
                layout::encode_batched_frame(f, t, &mut data);
            }
            m.write_message(ch, k as u32, t, t, &data).unwrap();
        }
        m.finish().unwrap();
        drop(m);
        let rec = Recording::open(&bare).unwrap();
        assert_eq!((rec.info().index, rec.complete(), rec.frame_count()), (IndexSource::Scan, true, 910));
        let mut back = Vec::new();
        rec.for_each_frame(None, &mut |_, f| {
            back.push(*f);
            Ok(())
        })
        .unwrap();
        assert!(back == sent, "another writer's batches read back frame for frame");
    }

    /// A file cut short (a crash) is walked once; what is readable is read, and where
    /// it ends is said. A damaged chunk in a complete file ends a read at its offset.
    #[test]
    fn truncated_and_damaged_files_read_up_to_the_damage() {
        let dir = tempfile::tempdir().unwrap();
        let path = recording(dir.path(), 2000);
        let whole = std::fs::read(&path).unwrap();
        let cut = dir.path().join("cut.mcap");
        std::fs::write(&cut, &whole[..whole.len() / 2]).unwrap();
        let rec = Recording::open(&cut).unwrap();
        assert_eq!((rec.info().index, rec.complete()), (IndexSource::Scan, false));
        let s = rec.read_signals(&["load_n"], &Window::default()).unwrap();
        let n = s.series[0].values.len();
        assert!(n > 500 && n < 1500, "{n} of 2000 samples before the cut");
        assert!(s.series[0].values.iter().enumerate().all(|(k, v)| *v == k as f64 * 0.5), "a prefix, in order");
        assert!(s.stopped.is_some_and(|st| st.offset as usize <= whole.len() / 2));
        // Flip a byte inside the compressed data of the tenth chunk that holds the
        // signal: its CRC no longer holds. (Damage to other channels' chunks is not
        // met by this read at all: each decoded message has chunks of its own.)
        let good = Recording::open(&path).unwrap();
        let load = good.resolve("load_n").unwrap().channel;
        let c = good.chunks.iter().filter(|c| c.channels.contains(&load)).nth(10).unwrap().clone();
        assert!(good.chunks.iter().all(|c| !c.channels.contains(&load) || c.channels.len() == 1));
        let mut bad = whole.clone();
        bad[(c.offset + c.length - 10) as usize] ^= 0xFF;
        let damaged = dir.path().join("damaged.mcap");
        std::fs::write(&damaged, &bad).unwrap();
        let rec = Recording::open(&damaged).unwrap();
        let s = rec.read_signals(&["load_n"], &Window::default()).unwrap();
        let st = s.stopped.expect("the damage is reported");
        assert_eq!(st.offset, c.offset, "{}", st.reason);
        assert!(st.reason.contains("chunk cannot be read"), "{}", st.reason);
        let n = s.series[0].values.len();
        assert!(n > 0 && n < 2000 && s.series[0].values[n - 1] == (n - 1) as f64 * 0.5);
        // --verify reads every record and finds it too.
        let v = info(&damaged, true).unwrap();
        assert!(v.verified && v.stopped.is_some());
    }
}
