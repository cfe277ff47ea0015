//! Bellows' MCAP writer: records serialized here, each chunk built in memory and
//! compressed in one call.
//!
//! Why not `mcap::Writer`: it streams every field of every record into the zstd
//! encoder as it goes (opcode, length, header, payload: four or five calls per
//! message), and at two to three million frames/s those calls were a quarter of the
//! writer thread (`perf`: `ZSTD_compressStream2`, `zio::Writer::write`, `write_all`).
//! Here a chunk is a `Vec<u8>` of records, compressed whole when it is full or flushed.
//! Its header is written once, with the real sizes and CRC, instead of a placeholder
//! patched by seeking back, so the output needs only `Write` and a crash can never leave
//! a placeholder header on disk.
//!
//! The file follows the MCAP spec (<https://mcap.dev/spec>) the way `mcap::Writer` lays
//! it out: magic, header, data section (schemas and channels inside the chunk where they
//! are first used; metadata and attachments between chunks; a message index after each
//! chunk), data end with the data section's CRC, a summary (schemas, channels,
//! statistics, chunk, attachment and metadata indexes, summary offsets), footer, magic.
//!
//! Chunks are grouped by channel ([`McapOptions::group`]): a channel in a group of its
//! own has chunks that hold only its messages, so a reader that wants one decoded
//! message skips every other chunk, and like records next to each other compress
//! better. Each group has an open chunk; a chunk closes when it is full, when all the
//! open chunks together pass [`OPEN_BUDGET`] chunk sizes (the largest closes), and on
//! `flush`. A schema record goes into each group's chunk before the first channel
//! that uses it there (the spec allows identical duplicates), so a reader that reads
//! the data section front to back meets every schema and channel before its messages.
//! The mcap crate still does all the reading, and the tests read our files with it and
//! with the official Python reader.
//!
//! Errors are `mcap::McapError`, the same type the reader side uses, so the daq error
//! text does not depend on which half failed. After an I/O error every call fails with
//! `AttemptedWriteAfterFailure`: what is on disk up to the last flush stays recoverable.

use std::collections::BTreeMap;
use std::io::{self, Write};

pub use mcap::McapError;
use mcap::records::op;
use mcap::{MAGIC, McapResult};

/// How a file is written.
#[derive(Debug, Clone)]
pub struct McapOptions {
    /// The header's profile.
    pub profile: String,
    /// The header's library (the writer's name and version).
    pub library: String,
    /// zstd level for chunks, or `None` to store them uncompressed.
    pub zstd_level: Option<i32>,
    /// A chunk is closed once its uncompressed records reach this many bytes.
    pub chunk_bytes: u64,
    /// Which chunk group a topic's messages go to: `false` is the shared group,
    /// `true` a group of the channel's own. The default gives each decoded message
    /// (`/signals/...`) its own chunks and keeps raw frames of every bus and events
    /// together, in time order.
    pub group: fn(&str) -> bool,
    /// Compress chunks on threads of their own (one per core, up to two), so
    /// serializing the next chunk and compressing the last ones use every core. The
    /// file is the same either way.
    pub background: bool,
    /// Run those threads below the priority of the threads that feed them (nice
    /// [`COMPRESSOR_NICE`]): for a replay, whose source and writer are the serial
    /// stages zstd waits for. A live recording leaves them at its own priority, so
    /// another program's load on the rig PC cannot starve its compression.
    pub background_low_priority: bool,
    /// Shown every channel and message as it is written (the recorder's live view).
    pub tap: Option<TapRef>,
}

/// Something that sees every channel and message of a file as it is written, in file
/// order: the recorder's live view. Its calls happen on the writer's thread, so they
/// must be quick and never block.
pub trait Tap: Send + Sync {
    /// A new file begins: its channel ids start again at 1.
    fn file_started(&self);
    /// Channel `id` of the file: its topic, message encoding and schema (name,
    /// encoding, data), if it has one.
    fn channel(&self, id: u16, topic: &str, encoding: &str, schema: Option<(&str, &str, &[u8])>);
    /// A message on channel `id`.
    fn message(&self, id: u16, log_time: u64, data: &[u8]);
}

/// A shared [`Tap`] in [`McapOptions`].
#[derive(Clone)]
pub struct TapRef(pub std::sync::Arc<dyn Tap>);

impl std::fmt::Debug for TapRef {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("TapRef")
    }
}

/// The open chunks of all groups together stay under this many chunk sizes.
pub const OPEN_BUDGET: usize = 4;

impl Default for McapOptions {
    fn default() -> Self {
        McapOptions {
            profile: String::new(),
            library: String::new(),
            zstd_level: Some(1),
            chunk_bytes: 4 << 20,
            group: crate::layout::own_chunks,
            background: true,
            background_low_priority: false,
            tap: None,
        }
    }
}

/// One group's open chunk.
#[derive(Default)]
struct OpenChunk {
    /// Uncompressed records.
    records: Vec<u8>,
    bounds: Option<(u64, u64)>,
    /// The group's channel ids, ascending (their message index entries are in the
    /// writer's `index`, by channel id).
    channels: Vec<u16>,
    /// Schemas whose record this group has written.
    schemas: std::collections::BTreeSet<u16>,
}

/// The output stream with the byte count and the data section's running CRC.
struct Sink<W> {
    out: W,
    pos: u64,
    crc: crc32fast::Hasher,
}

impl<W: Write> Sink<W> {
    fn put(&mut self, bytes: &[u8]) -> io::Result<()> {
        self.out.write_all(bytes)?;
        self.crc.update(bytes);
        self.pos += bytes.len() as u64;
        Ok(())
    }
}

/// Little-endian record encoding into a byte buffer.
pub(crate) trait Put {
    fn u16(&mut self, v: u16);
    fn u32(&mut self, v: u32);
    fn u64(&mut self, v: u64);
    /// A string or byte array with a u32 length prefix.
    fn bytes32(&mut self, v: &[u8]);
    fn map(&mut self, m: &BTreeMap<String, String>);
    /// Opcode and a length placeholder; returns where the length goes.
    fn begin(&mut self, opcode: u8) -> usize;
    /// Fill in the length of the record begun at `at`.
    fn end(&mut self, at: usize);
}

impl Put for Vec<u8> {
    #[inline]
    fn u16(&mut self, v: u16) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    #[inline]
    fn u32(&mut self, v: u32) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    #[inline]
    fn u64(&mut self, v: u64) {
        self.extend_from_slice(&v.to_le_bytes());
    }
    fn bytes32(&mut self, v: &[u8]) {
        self.u32(v.len() as u32);
        self.extend_from_slice(v);
    }
    fn map(&mut self, m: &BTreeMap<String, String>) {
        let at = self.len();
        self.u32(0);
        for (k, v) in m {
            self.bytes32(k.as_bytes());
            self.bytes32(v.as_bytes());
        }
        let n = (self.len() - at - 4) as u32;
        self[at..at + 4].copy_from_slice(&n.to_le_bytes());
    }
    #[inline]
    fn begin(&mut self, opcode: u8) -> usize {
        self.push(opcode);
        let at = self.len();
        self.u64(0);
        at
    }
    #[inline]
    fn end(&mut self, at: usize) {
        let n = (self.len() - at - 8) as u64;
        self[at..at + 8].copy_from_slice(&n.to_le_bytes());
    }
}

/// End the summary section `s` (which starts at `summary_start` in the file and holds
/// `groups`, each (opcode, start, length)) with its summary offsets, the footer and
/// the closing magic.
pub(crate) fn close_summary(s: &mut Vec<u8>, summary_start: u64, groups: &[(u8, u64, u64)]) {
    let summary_offset_start = summary_start + s.len() as u64;
    for &(opcode, start, length) in groups {
        let at = s.begin(op::SUMMARY_OFFSET);
        s.push(opcode);
        s.u64(start);
        s.u64(length);
        s.end(at);
    }
    // The footer's CRC covers the summary and the footer up to the CRC itself.
    s.push(op::FOOTER);
    s.u64(20);
    s.u64(summary_start);
    s.u64(summary_offset_start);
    let crc = crc32fast::hash(s);
    s.u32(crc);
    s.extend_from_slice(MAGIC);
}

/// A metadata record to be written at `offset`, and its summary's metadata index.
pub(crate) fn metadata_record(name: &str, metadata: &BTreeMap<String, String>, offset: u64) -> (Vec<u8>, Vec<u8>) {
    let mut b = Vec::new();
    let at = b.begin(op::METADATA);
    b.bytes32(name.as_bytes());
    b.map(metadata);
    b.end(at);
    let mut i = Vec::new();
    let at = i.begin(op::METADATA_INDEX);
    i.u64(offset);
    i.u64(b.len() as u64);
    i.bytes32(name.as_bytes());
    i.end(at);
    (b, i)
}

#[derive(PartialEq)]
struct ChannelInfo {
    schema_id: u16,
    topic: String,
    encoding: String,
    metadata: BTreeMap<String, String>,
}

/// A closed chunk on its way to the file: what its header, message indexes and chunk
/// index need, and, once compressed, its data and the CRC of its records.
struct Closed {
    /// Its place in the order chunks were closed (the compressors may finish out of it).
    seq: u64,
    bounds: (u64, u64),
    uncompressed_len: usize,
    /// Its message index records, serialized.
    indexes: Vec<u8>,
    /// (channel id, offset of its message index in `indexes`).
    offsets: Vec<(u16, u64)>,
    done: Option<(Vec<u8>, u32)>,
}

/// The background compressors: chunks' records in, (records, compressed, CRC of the
/// records) out, tagged with the chunk's sequence number. One thread per core, up to
/// two: zstd is half of an import's CPU, so with one thread it alone bounds the wall
/// time at half of the CPU time, and with two the compression runs on whichever core
/// is free (a 10 M-frame import on two cores: 3.33 to 3.51 s in four runs, against
/// 3.25 to 3.98 s with one). At most two chunks wait for them, so memory stays bounded
/// by the chunk size.
struct Background {
    jobs: crossbeam_channel::Sender<(u64, Vec<u8>)>,
    done: crossbeam_channel::Receiver<(u64, io::Result<Compressed>)>,
    /// How many threads compress.
    threads: usize,
    /// The next chunk's sequence number.
    next: u64,
}

/// The compressor threads' nice value in a replay (Linux keeps one per thread;
/// [`McapOptions::background_low_priority`]). The source and the writer are serial
/// stages that feed them; at the same priority the scheduler gives each of the four
/// threads of a two-core import an equal share, so the writer, which zstd waits for,
/// got half a core at times and the cores idled 10 to 15 % of the run. Below the
/// writer, zstd takes what the serial stages leave: the import kept both cores 94 to
/// 96 % busy (four runs each, interleaved; 86 to 91 % before). Our own compression
/// cannot starve: the writer stops feeding it when too many chunks wait.
pub const COMPRESSOR_NICE: libc::c_int = 10;

/// A chunk back from the compressor: its records (for reuse), the compressed data and
/// the CRC of the records.
type Compressed = (Vec<u8>, Vec<u8>, u32);

impl Background {
    fn spawn(level: i32, low_priority: bool) -> io::Result<Background> {
        // Affinity and cgroup quotas count (`taskset -c 0` gives one thread).
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 2);
        let (jobs, rx) = crossbeam_channel::bounded::<(u64, Vec<u8>)>(2);
        let (tx, done) = crossbeam_channel::unbounded();
        for i in 0..threads {
            let mut z = zstd::bulk::Compressor::new(level)?;
            let (rx, tx) = (rx.clone(), tx.clone());
            std::thread::Builder::new().name(format!("mcap-zstd-{i}")).spawn(move || {
                // Below the threads that feed it (see COMPRESSOR_NICE). A refusal
                // leaves the thread at the process's priority, which only costs speed.
                if low_priority {
                    // SAFETY: setpriority on this thread's own id; no memory is passed.
                    unsafe { libc::setpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t, COMPRESSOR_NICE) };
                }
                // Ends when the writer drops its end of the channel.
                for (seq, records) in rx {
                    let mut out = Vec::with_capacity(zstd::zstd_safe::compress_bound(records.len()));
                    let crc = crc32fast::hash(&records);
                    let r = z.compress_to_buffer(&records[..], &mut out).map(|_| (records, out, crc));
                    if tx.send((seq, r)).is_err() {
                        break;
                    }
                }
            })?;
        }
        Ok(Background { jobs, done, threads, next: 0 })
    }
}

/// An MCAP file being written. Push model: the caller hands over schemas, channels,
/// messages, metadata and attachments in file order; `flush` ends the open chunk and
/// flushes the stream, `finish` writes the summary and footer.
pub struct McapWriter<W: Write> {
    sink: Sink<W>,
    chunk_bytes: usize,
    /// The zstd level, `None` for uncompressed chunks.
    zstd_level: Option<i32>,
    /// Compresses inline, without a background thread.
    compressor: Option<zstd::bulk::Compressor<'static>>,
    /// The background compressor, with `McapOptions::background`.
    background: Option<Background>,
    /// Closed chunks not yet written, oldest first (the background threads may
    /// return them out of order; they are written in this one).
    pending: std::collections::VecDeque<Closed>,
    /// Uncompressed bytes of the pending chunks.
    pending_bytes: usize,
    /// Record buffers back from the compressor, for the next chunks.
    spare: Vec<Vec<u8>>,
    group: fn(&str) -> bool,
    /// Open chunks; group 0 is the shared one.
    open: Vec<OpenChunk>,
    /// Uncompressed bytes in all open chunks.
    open_bytes: usize,
    /// Per channel id (index 0 unused): its group.
    channel_group: Vec<usize>,
    /// Per channel id: the message index entries of its messages in its group's open
    /// chunk (log_time, offset), 16 bytes each, as the file has them.
    index: Vec<Vec<u8>>,
    scratch: Vec<u8>,
    /// (name, encoding, data); the id is the index plus one.
    schemas: Vec<(String, String, Vec<u8>)>,
    /// The id is the index plus one.
    channels: Vec<ChannelInfo>,
    /// Per channel id.
    message_counts: Vec<u64>,
    bounds: Option<(u64, u64)>,
    /// Serialized summary index records, and how many of each.
    chunk_indexes: Vec<u8>,
    chunk_count: u32,
    attachment_indexes: Vec<u8>,
    attachment_count: u32,
    metadata_indexes: Vec<u8>,
    metadata_count: u32,
    /// Compressed over uncompressed size of the last chunk.
    ratio: f64,
    failed: bool,
    finished: bool,
    tap: Option<TapRef>,
}

impl<W: Write> McapWriter<W> {
    /// Write the magic and the header record.
    pub fn new(out: W, options: &McapOptions) -> McapResult<Self> {
        let background = match (options.background, options.zstd_level) {
            (true, Some(level)) => Some(Background::spawn(level, options.background_low_priority)?),
            _ => None,
        };
        let compressor = match (options.zstd_level, &background) {
            (Some(level), None) => Some(zstd::bulk::Compressor::new(level)?),
            _ => None,
        };
        let mut w = McapWriter {
            sink: Sink { out, pos: 0, crc: crc32fast::Hasher::new() },
            chunk_bytes: options.chunk_bytes.clamp(1, 1 << 30) as usize,
            zstd_level: options.zstd_level,
            compressor,
            background,
            pending: std::collections::VecDeque::new(),
            pending_bytes: 0,
            spare: Vec::new(),
            group: options.group,
            open: vec![OpenChunk::default()],
            open_bytes: 0,
            channel_group: vec![0],
            index: vec![Vec::new()],
            scratch: Vec::new(),
            schemas: Vec::new(),
            channels: Vec::new(),
            message_counts: vec![0],
            bounds: None,
            chunk_indexes: Vec::new(),
            chunk_count: 0,
            attachment_indexes: Vec::new(),
            attachment_count: 0,
            metadata_indexes: Vec::new(),
            metadata_count: 0,
            ratio: 1.0,
            failed: false,
            finished: false,
            tap: options.tap.clone(),
        };
        if let Some(t) = &w.tap {
            t.0.file_started();
        }
        let mut h = MAGIC.to_vec();
        let at = h.begin(op::HEADER);
        h.bytes32(options.profile.as_bytes());
        h.bytes32(options.library.as_bytes());
        h.end(at);
        w.put(&h)?;
        Ok(w)
    }

    fn check(&self) -> McapResult<()> {
        if self.failed || self.finished { Err(McapError::AttemptedWriteAfterFailure) } else { Ok(()) }
    }

    /// Write to the stream; an error leaves the writer failed.
    fn put(&mut self, bytes: &[u8]) -> McapResult<()> {
        self.sink.put(bytes).map_err(|e| self.broken(e))
    }

    /// An I/O error: the writer is failed from now on.
    fn broken(&mut self, e: io::Error) -> McapError {
        self.failed = true;
        McapError::Io(e)
    }

    /// Bytes handed to the stream so far.
    pub fn bytes_written(&self) -> u64 {
        self.sink.pos
    }

    /// What the file would be if the open chunk were written now: its records count
    /// at the previous chunk's compression ratio. Rotation by size uses this, so a file
    /// ends near its limit however large the chunks are.
    pub fn bytes_estimate(&self) -> u64 {
        self.sink.pos + ((self.open_bytes + self.pending_bytes) as f64 * self.ratio) as u64
    }

    /// Add a schema, or return the id of one with the same content.
    pub fn add_schema(&mut self, name: &str, encoding: &str, data: &[u8]) -> McapResult<u16> {
        self.check()?;
        if let Some(i) = self.schemas.iter().position(|(n, e, d)| n == name && e == encoding && d == data) {
            return Ok(i as u16 + 1);
        }
        if self.schemas.len() >= u16::MAX as usize {
            return Err(McapError::TooManySchemas);
        }
        self.schemas.push((name.into(), encoding.into(), data.into()));
        Ok(self.schemas.len() as u16)
    }

    fn schema_record(b: &mut Vec<u8>, id: u16, (name, encoding, data): &(String, String, Vec<u8>)) {
        let at = b.begin(op::SCHEMA);
        b.u16(id);
        b.bytes32(name.as_bytes());
        b.bytes32(encoding.as_bytes());
        b.bytes32(data);
        b.end(at);
    }

    /// Add a channel, or return the id of one with the same content. `schema_id` is 0
    /// (no schema) or an id from [`McapWriter::add_schema`].
    pub fn add_channel(
        &mut self,
        schema_id: u16,
        topic: &str,
        encoding: &str,
        metadata: &BTreeMap<String, String>,
    ) -> McapResult<u16> {
        self.check()?;
        if schema_id as usize > self.schemas.len() {
            return Err(McapError::UnknownSchema(topic.into(), schema_id));
        }
        let info =
            ChannelInfo { schema_id, topic: topic.into(), encoding: encoding.into(), metadata: metadata.clone() };
        if let Some(i) = self.channels.iter().position(|c| *c == info) {
            return Ok(i as u16 + 1);
        }
        if self.channels.len() >= u16::MAX as usize {
            return Err(McapError::TooManyChannels);
        }
        let id = self.channels.len() as u16 + 1;
        let g = if (self.group)(topic) {
            self.open.push(OpenChunk::default());
            self.open.len() - 1
        } else {
            0
        };
        let before = self.open[g].records.len();
        let chunk = &mut self.open[g];
        if schema_id != 0 && chunk.schemas.insert(schema_id) {
            Self::schema_record(&mut chunk.records, schema_id, &self.schemas[schema_id as usize - 1]);
        }
        Self::channel_record(&mut chunk.records, id, &info);
        chunk.channels.push(id);
        self.open_bytes += chunk.records.len() - before;
        if let Some(t) = &self.tap {
            let schema = (schema_id != 0).then(|| {
                let (n, e, d) = &self.schemas[schema_id as usize - 1];
                (n.as_str(), e.as_str(), d.as_slice())
            });
            t.0.channel(id, topic, encoding, schema);
        }
        self.channels.push(info);
        self.channel_group.push(g);
        self.index.push(Vec::new());
        self.message_counts.push(0);
        Ok(id)
    }

    fn channel_record(b: &mut Vec<u8>, id: u16, c: &ChannelInfo) {
        let at = b.begin(op::CHANNEL);
        b.u16(id);
        b.u16(c.schema_id);
        b.bytes32(c.topic.as_bytes());
        b.bytes32(c.encoding.as_bytes());
        b.map(&c.metadata);
        b.end(at);
    }

    /// Write a message whose payload `encode` appends to the buffer it is given, so it
    /// is serialized straight into the chunk.
    #[inline]
    pub fn write_message_with(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        encode: impl FnOnce(&mut Vec<u8>),
    ) -> McapResult<()> {
        self.check()?;
        let c = channel as usize;
        if c == 0 || c >= self.channel_group.len() {
            return Err(McapError::UnknownChannel(sequence, channel));
        }
        let g = self.channel_group[c];
        let chunk = &mut self.open[g];
        let offset = chunk.records.len() as u64;
        let b = &mut chunk.records;
        // The record's head in one copy (opcode, length to fill in, channel, sequence,
        // both times): this runs twice per frame of a decoded import.
        let mut head = [0u8; 31];
        head[0] = op::MESSAGE;
        head[9..11].copy_from_slice(&channel.to_le_bytes());
        head[11..15].copy_from_slice(&sequence.to_le_bytes());
        head[15..23].copy_from_slice(&log_time.to_le_bytes());
        head[23..31].copy_from_slice(&publish_time.to_le_bytes());
        let at = b.len() + 1;
        b.extend_from_slice(&head);
        let payload = b.len();
        encode(b);
        b.end(at);
        if let Some(t) = &self.tap {
            t.0.message(channel, log_time, &b[payload..]);
        }
        self.open_bytes += b.len() - offset as usize;
        let mut entry = [0u8; 16];
        entry[..8].copy_from_slice(&log_time.to_le_bytes());
        entry[8..].copy_from_slice(&offset.to_le_bytes());
        self.index[c].extend_from_slice(&entry);
        self.message_counts[c] += 1;
        chunk.bounds = Some(match chunk.bounds {
            Some((s, e)) => (s.min(log_time), e.max(log_time)),
            None => (log_time, log_time),
        });
        if chunk.records.len() >= self.chunk_bytes {
            self.finish_chunk(g)?;
        } else if self.open_bytes >= OPEN_BUDGET * self.chunk_bytes {
            let largest = (0..self.open.len()).max_by_key(|&i| self.open[i].records.len()).unwrap_or(0);
            self.finish_chunk(largest)?;
        }
        Ok(())
    }

    /// Write a message with its payload.
    pub fn write_message(
        &mut self,
        channel: u16,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: &[u8],
    ) -> McapResult<()> {
        self.write_message_with(channel, sequence, log_time, publish_time, |b| b.extend_from_slice(data))
    }

    /// Close every open chunk, earliest first, so a reader that reads the file front
    /// to back meets the groups' messages roughly in time order.
    fn finish_chunks(&mut self) -> McapResult<()> {
        let mut order: Vec<usize> = (0..self.open.len()).filter(|&g| !self.open[g].records.is_empty()).collect();
        order.sort_by_key(|&g| self.open[g].bounds.map_or(0, |b| b.0));
        for g in order {
            self.finish_chunk(g)?;
        }
        self.collect(true)
    }

    /// Close group `g`'s open chunk: compress it (on the background thread if there is
    /// one), and write it and its message indexes once compressed, in the order
    /// closed.
    fn finish_chunk(&mut self, g: usize) -> McapResult<()> {
        let mut chunk = std::mem::take(&mut self.open[g]);
        // The group's schemas stay written, its channels stay its own.
        self.open[g].schemas = std::mem::take(&mut chunk.schemas);
        self.open[g].channels = chunk.channels.clone();
        if chunk.records.is_empty() {
            self.open[g].records = chunk.records;
            return Ok(());
        }
        self.open_bytes -= chunk.records.len();
        // A chunk of schema and channel records only has no time range.
        let bounds = chunk.bounds.take();
        if let Some((s, e)) = bounds {
            self.bounds = Some(match self.bounds {
                Some((fs, fe)) => (fs.min(s), fe.max(e)),
                None => (s, e),
            });
        }
        // Message indexes, in channel id order, at offsets from their start (each
        // record's head is 15 bytes).
        let mut indexes = Vec::with_capacity(chunk.channels.iter().map(|&id| self.index[id as usize].len() + 15).sum());
        let mut offsets: Vec<(u16, u64)> = Vec::new();
        for &id in &chunk.channels {
            let entries = &mut self.index[id as usize];
            if entries.is_empty() {
                continue;
            }
            offsets.push((id, indexes.len() as u64));
            let at = indexes.begin(op::MESSAGE_INDEX);
            indexes.u16(id);
            indexes.u32(entries.len() as u32);
            indexes.extend_from_slice(entries);
            entries.clear();
            indexes.end(at);
        }
        let closed = Closed {
            seq: 0,
            bounds: bounds.unwrap_or((0, 0)),
            uncompressed_len: chunk.records.len(),
            indexes,
            offsets,
            done: None,
        };
        let mut records = chunk.records;
        self.open[g].records = self.spare.pop().unwrap_or_default();
        match &mut self.background {
            Some(bg) => {
                let seq = bg.next;
                bg.next += 1;
                self.pending_bytes += closed.uncompressed_len;
                self.pending.push_back(Closed { seq, ..closed });
                if bg.jobs.send((seq, records)).is_err() {
                    return Err(self.broken(io::Error::other("the chunk compressor thread has stopped")));
                }
                self.collect(false)
            }
            None => {
                let crc = crc32fast::hash(&records);
                let data = match &mut self.compressor {
                    Some(z) => {
                        let mut out = Vec::with_capacity(zstd::zstd_safe::compress_bound(records.len()));
                        if let Err(e) = z.compress_to_buffer(&records[..], &mut out) {
                            return Err(self.broken(e));
                        }
                        out
                    }
                    None => std::mem::take(&mut records),
                };
                self.pending.push_back(Closed { done: Some((data, crc)), ..closed });
                if records.capacity() > 0 {
                    records.clear();
                    self.spare.push(records);
                }
                self.write_done()
            }
        }
    }

    /// Take what the background compressors have finished (all of it, waiting, with
    /// `wait`), and write every chunk that is ready, in order.
    fn collect(&mut self, wait: bool) -> McapResult<()> {
        loop {
            let waiting = self.pending.iter().filter(|c| c.done.is_none()).count();
            if waiting == 0 {
                break;
            }
            let Some(bg) = &self.background else { break };
            let block = wait || waiting > bg.threads + 1;
            let got = if block { bg.done.recv().ok() } else { bg.done.try_recv().ok() };
            let Some((seq, result)) = got else {
                if block {
                    return Err(self.broken(io::Error::other("the chunk compressor thread has stopped")));
                }
                break;
            };
            let (mut records, compressed, crc) = match result {
                Ok(r) => r,
                Err(e) => return Err(self.broken(e)),
            };
            if let Some(c) = self.pending.iter_mut().find(|c| c.seq == seq) {
                c.done = Some((compressed, crc));
            }
            records.clear();
            self.spare.push(records);
        }
        self.write_done()
    }

    /// Write the closed chunks at the front of the queue that are compressed.
    fn write_done(&mut self) -> McapResult<()> {
        let compression = if self.zstd_level.is_some() { "zstd" } else { "" };
        while self.pending.front().is_some_and(|c| c.done.is_some()) {
            let Some(Closed {
                bounds: (start, end), uncompressed_len, indexes, offsets, done: Some((data, crc)), ..
            }) = self.pending.pop_front()
            else {
                break;
            };
            if self.background.is_some() {
                self.pending_bytes -= uncompressed_len;
            }
            let chunk_start = self.sink.pos;
            let mut h = std::mem::take(&mut self.scratch);
            h.clear();
            let at = h.begin(op::CHUNK);
            h.u64(start);
            h.u64(end);
            h.u64(uncompressed_len as u64);
            h.u32(crc);
            h.bytes32(compression.as_bytes());
            h.u64(data.len() as u64);
            // The length covers the records that follow the header.
            let n = (h.len() - at - 8 + data.len()) as u64;
            h[at..at + 8].copy_from_slice(&n.to_le_bytes());
            let written = self.sink.put(&h).and_then(|_| self.sink.put(&data));
            let chunk_length = self.sink.pos - chunk_start;
            let index_start = self.sink.pos;
            let written = written.and_then(|_| self.sink.put(&indexes));
            let i = &mut self.chunk_indexes;
            let at = i.begin(op::CHUNK_INDEX);
            i.u64(start);
            i.u64(end);
            i.u64(chunk_start);
            i.u64(chunk_length);
            i.u32((offsets.len() * 10) as u32);
            for (id, o) in offsets {
                i.u16(id);
                i.u64(index_start + o);
            }
            i.u64(indexes.len() as u64);
            i.bytes32(compression.as_bytes());
            i.u64(data.len() as u64);
            i.u64(uncompressed_len as u64);
            i.end(at);
            self.chunk_count += 1;
            self.ratio = data.len() as f64 / uncompressed_len as f64;
            self.scratch = h;
            written.map_err(|e| self.broken(e))?;
        }
        Ok(())
    }

    /// Write a metadata record (between chunks).
    pub fn write_metadata(&mut self, name: &str, metadata: &BTreeMap<String, String>) -> McapResult<()> {
        self.check()?;
        self.finish_chunks()?;
        let offset = self.sink.pos;
        let (b, i) = metadata_record(name, metadata, offset);
        self.put(&b)?;
        self.metadata_indexes.extend_from_slice(&i);
        self.metadata_count += 1;
        Ok(())
    }

    /// Write an attachment (between chunks), with its CRC.
    pub fn attach(
        &mut self,
        log_time: u64,
        create_time: u64,
        name: &str,
        media_type: &str,
        data: &[u8],
    ) -> McapResult<()> {
        self.check()?;
        self.finish_chunks()?;
        let mut h = Vec::new();
        h.u64(log_time);
        h.u64(create_time);
        h.bytes32(name.as_bytes());
        h.bytes32(media_type.as_bytes());
        h.u64(data.len() as u64);
        let mut crc = crc32fast::Hasher::new();
        crc.update(&h);
        crc.update(data);
        let length = (h.len() + data.len() + 4) as u64;
        let mut head = vec![op::ATTACHMENT];
        head.u64(length);
        let offset = self.sink.pos;
        self.put(&head)?;
        self.put(&h)?;
        self.put(data)?;
        self.put(&crc.finalize().to_le_bytes())?;
        let i = &mut self.attachment_indexes;
        let at = i.begin(op::ATTACHMENT_INDEX);
        i.u64(offset);
        i.u64(9 + length);
        i.u64(log_time);
        i.u64(create_time);
        i.u64(data.len() as u64);
        i.bytes32(name.as_bytes());
        i.bytes32(media_type.as_bytes());
        i.end(at);
        self.attachment_count += 1;
        Ok(())
    }

    /// End the open chunk and flush the stream, so everything so far is readable after
    /// a crash.
    pub fn flush(&mut self) -> McapResult<()> {
        self.check()?;
        self.finish_chunks()?;
        self.sink.out.flush().map_err(|e| self.broken(e))
    }

    /// Write the data end, the summary and the footer, and flush. Nothing can be written
    /// afterwards.
    pub fn finish(&mut self) -> McapResult<()> {
        self.check()?;
        self.finish_chunks()?;
        let mut d = Vec::new();
        let at = d.begin(op::DATA_END);
        d.u32(self.sink.crc.clone().finalize());
        d.end(at);
        self.put(&d)?;

        let summary_start = self.sink.pos;
        let mut s = Vec::new();
        let mut groups: Vec<(u8, u64, u64)> = Vec::new();
        let mut group = |s: &mut Vec<u8>, opcode: u8, from: usize| {
            if s.len() > from {
                groups.push((opcode, summary_start + from as u64, (s.len() - from) as u64));
            }
        };
        let from = s.len();
        for (i, (name, encoding, data)) in self.schemas.iter().enumerate() {
            let at = s.begin(op::SCHEMA);
            s.u16(i as u16 + 1);
            s.bytes32(name.as_bytes());
            s.bytes32(encoding.as_bytes());
            s.bytes32(data);
            s.end(at);
        }
        group(&mut s, op::SCHEMA, from);
        let from = s.len();
        for (i, c) in self.channels.iter().enumerate() {
            Self::channel_record(&mut s, i as u16 + 1, c);
        }
        group(&mut s, op::CHANNEL, from);
        let from = s.len();
        let (start, end) = self.bounds.unwrap_or((0, 0));
        let at = s.begin(op::STATISTICS);
        s.u64(self.message_counts.iter().sum());
        s.u16(self.schemas.len() as u16);
        s.u32(self.channels.len() as u32);
        s.u32(self.attachment_count);
        s.u32(self.metadata_count);
        s.u32(self.chunk_count);
        s.u64(start);
        s.u64(end);
        let counts: Vec<(u16, u64)> =
            self.message_counts.iter().enumerate().filter(|(_, n)| **n > 0).map(|(c, n)| (c as u16, *n)).collect();
        s.u32((counts.len() * 10) as u32);
        for (c, n) in counts {
            s.u16(c);
            s.u64(n);
        }
        s.end(at);
        group(&mut s, op::STATISTICS, from);
        for (opcode, records) in [
            (op::CHUNK_INDEX, &self.chunk_indexes),
            (op::ATTACHMENT_INDEX, &self.attachment_indexes),
            (op::METADATA_INDEX, &self.metadata_indexes),
        ] {
            let from = s.len();
            s.extend_from_slice(records);
            group(&mut s, opcode, from);
        }
        close_summary(&mut s, summary_start, &groups);
        self.put(&s)?;
        self.sink.out.flush().map_err(|e| self.broken(e))?;
        self.finished = true;
        Ok(())
    }

    /// The stream. Unless [`McapWriter::finish`] was called it holds no summary (a
    /// truncated file, recoverable up to the last flush).
    pub fn into_inner(self) -> W {
        self.sink.out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A file with everything the recorder writes, several chunks and two channels.
    fn sample(zstd_level: Option<i32>, chunk_bytes: u64) -> Vec<u8> {
        sample_with(zstd_level, chunk_bytes, false)
    }

    fn sample_with(zstd_level: Option<i32>, chunk_bytes: u64, background: bool) -> Vec<u8> {
        let options = McapOptions {
            profile: "p".into(),
            library: "test".into(),
            zstd_level,
            chunk_bytes,
            group: |_| false,
            background,
            background_low_priority: background,
            tap: None,
        };
        let mut w = McapWriter::new(Vec::new(), &options).unwrap();
        w.write_metadata("run", &BTreeMap::from([("rig".to_string(), "MTS".to_string())])).unwrap();
        w.attach(5, 6, "rig.dbc", "text/x-dbc", b"VERSION \"\"").unwrap();
        let s = w.add_schema("s", "protobuf", b"schema bytes").unwrap();
        assert_eq!(w.add_schema("s", "protobuf", b"schema bytes").unwrap(), s, "same content, same id");
        let a = w.add_channel(s, "/a", "protobuf", &BTreeMap::new()).unwrap();
        let b = w.add_channel(0, "/b", "json", &BTreeMap::from([("k".into(), "v".into())])).unwrap();
        assert_eq!((a, b), (1, 2));
        for i in 0..1000u64 {
            let ch = if i % 3 == 0 { b } else { a };
            w.write_message(ch, i as u32, 1_000_000 + i * 10, 1_000_000 + i * 10, &i.to_le_bytes()).unwrap();
            if i == 500 {
                w.flush().unwrap();
            }
        }
        w.finish().unwrap();
        w.into_inner()
    }

    #[test]
    fn the_mcap_crate_reads_what_we_write() {
        for (level, chunk) in [(Some(1), 4 << 20), (Some(3), 1000), (None, 700)] {
            let file = sample(level, chunk);
            // The summary, through the footer and summary offsets.
            let summary = mcap::Summary::read(&file).unwrap().expect("a summary");
            let stats = summary.stats.as_ref().unwrap();
            assert_eq!(stats.message_count, 1000);
            assert_eq!(stats.channel_message_counts, BTreeMap::from([(1, 666), (2, 334)]));
            assert_eq!((stats.message_start_time, stats.message_end_time), (1_000_000, 1_009_990));
            assert_eq!((stats.attachment_count, stats.metadata_count, stats.schema_count), (1, 1, 1));
            assert_eq!(stats.chunk_count as usize, summary.chunk_indexes.len());
            if chunk < 1000 {
                assert!(stats.chunk_count > 10, "{level:?}: {} chunks", stats.chunk_count);
            }
            assert_eq!(summary.channels[&2].metadata["k"], "v");
            // Every message through the chunk indexes and message indexes, in order.
            let mut n = 0u64;
            for ci in &summary.chunk_indexes {
                let idx = summary.read_message_indexes(&file, ci).unwrap();
                let mut in_chunk: Vec<_> = idx.values().flatten().collect();
                in_chunk.sort_by_key(|e| e.offset);
                for e in in_chunk {
                    let m = summary.seek_message(&file, ci, e).unwrap();
                    assert_eq!(m.log_time, e.log_time);
                    assert_eq!(m.data.as_ref(), &u64::from(m.sequence).to_le_bytes());
                    n += 1;
                }
            }
            assert_eq!(n, 1000);
            // The linear reader (CRCs of chunks and attachments checked), in order.
            let msgs: Vec<_> = mcap::MessageStream::new(&file).unwrap().map(|m| m.unwrap()).collect();
            assert_eq!(msgs.len(), 1000);
            assert!(msgs.iter().enumerate().all(|(i, m)| m.sequence == i as u32));
            let att = mcap::read::attachment(&file, &summary.attachment_indexes[0]).unwrap();
            assert_eq!((att.name.as_str(), att.data.as_ref()), ("rig.dbc", &b"VERSION \"\""[..]));
            let meta = mcap::read::metadata(&file, &summary.metadata_indexes[0]).unwrap();
            assert_eq!(meta.metadata["rig"], "MTS");
        }
    }

    /// Channels in groups of their own get chunks of their own; a schema shared by two
    /// groups is written in each before its channel, so the linear reader (which needs
    /// every schema and channel before its messages) reads every message, and the
    /// indexed reader finds each in its chunk. The open chunks stay within the budget.
    #[test]
    fn grouped_channels_have_chunks_of_their_own() {
        let options = McapOptions { chunk_bytes: 2000, group: |t| t != "/shared", ..McapOptions::default() };
        let mut w = McapWriter::new(Vec::new(), &options).unwrap();
        let s = w.add_schema("s", "protobuf", b"schema bytes").unwrap();
        let ids = [
            w.add_channel(s, "/a", "protobuf", &BTreeMap::new()).unwrap(),
            w.add_channel(s, "/b", "protobuf", &BTreeMap::new()).unwrap(),
            w.add_channel(s, "/shared", "protobuf", &BTreeMap::new()).unwrap(),
        ];
        for i in 0..3000u64 {
            let ch = ids[(i % 3) as usize];
            w.write_message(ch, i as u32, 1_000 + i, 1_000 + i, &i.to_le_bytes()).unwrap();
            assert!(w.open_bytes <= OPEN_BUDGET * 2000 + 100, "{} bytes open", w.open_bytes);
        }
        w.finish().unwrap();
        let file = w.into_inner();
        let summary = mcap::Summary::read(&file).unwrap().expect("a summary");
        assert!(summary.chunk_indexes.len() > 30);
        for ci in &summary.chunk_indexes {
            let idx = summary.read_message_indexes(&file, ci).unwrap();
            assert_eq!(idx.len(), 1, "one channel per chunk");
            for e in idx.values().flatten() {
                let m = summary.seek_message(&file, ci, e).unwrap();
                assert_eq!(m.data.as_ref(), &u64::from(m.sequence).to_le_bytes());
            }
        }
        // The linear reader fails on a channel whose schema it has not met.
        let mut seq: Vec<u32> = mcap::MessageStream::new(&file).unwrap().map(|m| m.unwrap().sequence).collect();
        seq.sort();
        assert_eq!(seq, (0..3000).collect::<Vec<u32>>());
    }

    /// Compressing on the background thread gives the same file, byte for byte, with
    /// one chunk, many, flushes and metadata between them.
    #[test]
    fn the_background_compressor_writes_the_same_bytes() {
        for (level, chunk) in [(Some(1), 4 << 20), (Some(3), 1000), (Some(1), 300), (None, 700)] {
            assert!(sample_with(level, chunk, true) == sample_with(level, chunk, false), "{level:?} {chunk}");
        }
    }

    /// Chunks of very different cost (incompressible 1 MB ones at level 19, tens of
    /// milliseconds each, between cheap ones),
    /// so that with two compressor threads a cheap chunk finishes before the one sent
    /// ahead of it: the file must still be the one the inline compressor writes.
    #[test]
    fn compressors_finishing_out_of_order_write_the_same_bytes() {
        let write = |background: bool| {
            let options = McapOptions {
                profile: "p".into(),
                library: "test".into(),
                zstd_level: Some(19),
                chunk_bytes: 64 << 10,
                group: |_| false,
                background,
                background_low_priority: background,
                tap: None,
            };
            let mut w = McapWriter::new(Vec::new(), &options).unwrap();
            let a = w.add_channel(0, "/a", "raw", &BTreeMap::new()).unwrap();
            let mut state = 0x9E37_79B9_7F4A_7C15u64;
            let mut noise = vec![0u8; 1 << 20];
            for i in 0..100u64 {
                if i % 20 == 0 {
                    for b in noise.iter_mut() {
                        state ^= state << 13;
                        state ^= state >> 7;
                        state ^= state << 17;
                        *b = state as u8;
                    }
                    w.write_message(a, i as u32, i, i, &noise).unwrap();
                } else {
                    w.write_message(a, i as u32, i, i, &[7u8; 4000]).unwrap();
                }
            }
            w.finish().unwrap();
            w.into_inner()
        };
        assert!(write(true) == write(false));
    }

    #[test]
    fn crcs_match_the_bytes() {
        let file = sample(Some(1), 2000);
        // Footer CRC: from the summary start to just before the CRC field.
        let footer = &file[file.len() - 8 - 29..file.len() - 8];
        assert_eq!(footer[0], op::FOOTER);
        let summary_start = u64::from_le_bytes(footer[9..17].try_into().unwrap()) as usize;
        let crc = u32::from_le_bytes(footer[25..29].try_into().unwrap());
        assert_eq!(crc, crc32fast::hash(&file[summary_start..file.len() - 12]));
        // Data end CRC: everything before the data end record.
        let data_end = summary_start - 13;
        assert_eq!(file[data_end], op::DATA_END);
        let crc = u32::from_le_bytes(file[data_end + 9..data_end + 13].try_into().unwrap());
        assert_eq!(crc, crc32fast::hash(&file[..data_end]));
    }

    #[test]
    fn an_unfinished_file_is_readable_up_to_the_last_flush() {
        let mut w = McapWriter::new(Vec::new(), &McapOptions::default()).unwrap();
        let s = w.add_schema("s", "protobuf", b"x").unwrap();
        let c = w.add_channel(s, "/a", "protobuf", &BTreeMap::new()).unwrap();
        for i in 0..10u32 {
            w.write_message(c, i, u64::from(i) + 1, 0, b"m").unwrap();
        }
        let before = w.bytes_written();
        assert!(w.bytes_estimate() > before + 10 * 31, "the open chunk counts (10 messages of 31 bytes or more)");
        w.flush().unwrap();
        assert!(w.bytes_written() > before);
        assert_eq!(w.bytes_estimate(), w.bytes_written(), "nothing pending after a flush");
        w.write_message(c, 10, 11, 0, b"not flushed").unwrap();
        let file = w.into_inner();
        let msgs: Vec<_> = mcap::MessageStream::new(&file).unwrap().take_while(|m| m.is_ok()).collect();
        assert_eq!(msgs.len(), 10);
        assert!(mcap::Summary::read(&file).is_err() || mcap::Summary::read(&file).unwrap().is_none());
    }

    #[test]
    fn unknown_ids_and_write_errors_are_errors() {
        let mut w = McapWriter::new(Vec::new(), &McapOptions::default()).unwrap();
        assert!(matches!(w.write_message(1, 0, 0, 0, b""), Err(McapError::UnknownChannel(0, 1))));
        assert!(matches!(w.add_channel(3, "/x", "json", &BTreeMap::new()), Err(McapError::UnknownSchema(..))));

        /// A stream that accepts `room` bytes, then fails like a full disk.
        struct Full {
            room: usize,
        }
        impl Write for Full {
            fn write(&mut self, b: &[u8]) -> io::Result<usize> {
                if self.room == 0 {
                    return Err(io::Error::from_raw_os_error(libc::ENOSPC));
                }
                let n = b.len().min(self.room);
                self.room -= n;
                Ok(n)
            }
            fn flush(&mut self) -> io::Result<()> {
                Ok(())
            }
        }
        let mut w = McapWriter::new(Full { room: 100 }, &McapOptions::default()).unwrap();
        let c = w.add_channel(0, "/a", "json", &BTreeMap::new()).unwrap();
        w.write_message(c, 0, 1, 1, &[7; 200]).unwrap();
        match w.flush() {
            Err(McapError::Io(e)) => assert_eq!(e.raw_os_error(), Some(libc::ENOSPC)),
            other => panic!("expected the disk-full error, got {other:?}"),
        }
        assert!(matches!(w.write_message(c, 1, 2, 2, b""), Err(McapError::AttemptedWriteAfterFailure)));
        assert!(matches!(w.finish(), Err(McapError::AttemptedWriteAfterFailure)));
    }

    /// The nice value of each thread of this process whose name starts with `prefix`.
    fn nice_of_threads(prefix: &str) -> Vec<i64> {
        let mut out = Vec::new();
        for task in std::fs::read_dir("/proc/self/task").unwrap().flatten() {
            let comm = std::fs::read_to_string(task.path().join("comm")).unwrap_or_default();
            if !comm.starts_with(prefix) {
                continue;
            }
            // `stat`: the fields after the parenthesised name; nice is field 19.
            let stat = std::fs::read_to_string(task.path().join("stat")).unwrap();
            let after = &stat[stat.rfind(')').unwrap() + 2..];
            out.push(after.split(' ').nth(16).unwrap().parse().unwrap());
        }
        out
    }

    /// With `background_low_priority`, the compressor threads run below the thread
    /// that feeds them, and only they do.
    #[test]
    fn compressor_threads_run_below_the_writer() {
        let options = McapOptions { background: true, background_low_priority: true, ..McapOptions::default() };
        let w = McapWriter::new(Vec::new(), &options).unwrap();
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).clamp(1, 2);
        // SAFETY: getpriority of this thread; no memory is passed.
        let here = i64::from(unsafe { libc::getpriority(libc::PRIO_PROCESS, libc::gettid() as libc::id_t) });
        // Raising a nice value needs no privilege; at the ceiling (19) it stays there.
        let want = (here + i64::from(COMPRESSOR_NICE)).min(19);
        // A new thread names itself and sets its priority when it starts: wait for
        // that. Other tests' writers may have compressor threads too, at either
        // priority, so this counts the ones at `want`.
        let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
        let low = |all: &[i64]| all.iter().filter(|&&n| n == want).count();
        let ours = loop {
            let ours = nice_of_threads("mcap-zstd-");
            if low(&ours) >= threads || std::time::Instant::now() > deadline {
                break ours;
            }
            std::thread::sleep(std::time::Duration::from_millis(10));
        };
        assert!(low(&ours) >= threads, "{ours:?}: want {threads} at {want} (ours {here})");
        assert!(want > here || here == 19, "the writer's thread keeps its priority");
        drop(w);
    }
}
