//! MTS RPC III time histories (`.rsp` responses, `.drv` drives, `.tim`, `.rpc`): the
//! files RPC Pro, TestSuite and the 793 software play and record.
//!
//! The format, as MTS defines it: a header of 512-byte blocks, each four 128-byte
//! parameters (a 32-byte keyword and a 96-byte value, padded with NUL or spaces); the
//! first three are `FORMAT`, `NUM_HEADER_BLOCKS` and `NUM_PARAMS`, in that order. The
//! data follow the header: `FRAMES` frames of `PTS_PER_FRAME` points, in groups of
//! `PTS_PER_GROUP` points, and within a group each channel's points together, channel
//! after channel. The last group is padded to its full size. Points are
//! `SHORT_INTEGER` (16-bit, times the channel's `SCALE.CHAN_n`) or `FLOATING_POINT`
//! (32-bit IEEE), little-endian unless `FORMAT` is `BINARY_IEEE_BIG_END`.
//!
//! A file holds `FRAMES × PTS_PER_FRAME` points per channel, so a recording whose
//! length is not a whole number of frames ends in padding. Bellows writes the true
//! count as `SAMPLES` (a key MTS software ignores and the `rpc3-file` package writes
//! and reads too) and reads no more than it says.
//!
//! Parsing is sans-io: [`Header::parse`] takes the header's bytes and
//! [`Header::decode_group`] one group's; [`Rpc3File`] reads a file group by group, so
//! memory is one group, whatever the file's length. Every count is the file's word,
//! checked against the bytes there are before anything is allocated.

use std::fs::File;
use std::io::Write;
use std::os::unix::fs::FileExt;
use std::path::{Path, PathBuf};

use crate::table::{Cells, Table};
use crate::{ExportError, Result};

/// Bytes of a header block.
pub const BLOCK_BYTES: usize = 512;
/// Bytes of one parameter (keyword and value).
pub const PARAM_BYTES: usize = 128;
const KEY_BYTES: usize = 32;
const VALUE_BYTES: usize = 96;
/// The short-integer full scale MTS software writes (2^15 − 16: headroom below the
/// 16-bit limit); `SCALE.CHAN_n` is engineering units per count.
pub const INT_FULL_SCALE: i32 = 32_752;
/// More header blocks than this is not a time history (1024 parameters).
const MAX_HEADER_BLOCKS: usize = 256;
/// More channels than this is not a time history MTS software writes.
const MAX_CHANNELS: usize = 1024;

/// How points are stored.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum DataType {
    /// 16-bit integers times each channel's scale.
    ShortInteger,
    /// 32-bit IEEE floats.
    FloatingPoint,
    /// 64-bit IEEE floats (not MTS's; some tools write it).
    DoublePrecision,
}

impl DataType {
    fn bytes(self) -> usize {
        match self {
            DataType::ShortInteger => 2,
            DataType::FloatingPoint => 4,
            DataType::DoublePrecision => 8,
        }
    }

    fn keyword(self) -> &'static str {
        match self {
            DataType::ShortInteger => "SHORT_INTEGER",
            DataType::FloatingPoint => "FLOATING_POINT",
            DataType::DoublePrecision => "DOUBLE_PRECISION",
        }
    }
}

/// One channel as the header describes it.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ChannelInfo {
    /// `DESC.CHAN_n`.
    pub desc: String,
    /// `UNITS.CHAN_n`.
    pub units: String,
    /// `SCALE.CHAN_n`: engineering units per count (short integers only).
    pub scale: f64,
    /// `LOWER_LIMIT.CHAN_n`, `UPPER_LIMIT.CHAN_n`, when given.
    pub limits: Option<(f64, f64)>,
}

/// An RPC III header, checked.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Header {
    /// Every parameter, in file order (keyword, value), as written.
    pub params: Vec<(String, String)>,
    /// Bytes of the header (`NUM_HEADER_BLOCKS × 512`); the data start here.
    pub header_bytes: u64,
    /// Time between points, s (`DELTA_T`).
    pub delta_t_s: f64,
    /// `PTS_PER_FRAME`.
    pub pts_per_frame: usize,
    /// `PTS_PER_GROUP`.
    pub pts_per_group: usize,
    /// `FRAMES`.
    pub frames: usize,
    /// Points per channel that are data: `SAMPLES` when given, else all of them.
    pub samples: usize,
    /// How points are stored.
    pub data_type: DataType,
    /// `FORMAT` is `BINARY_IEEE_BIG_END`.
    pub big_endian: bool,
    /// One per channel (`CHANNELS`).
    pub channels: Vec<ChannelInfo>,
}

/// The keyword and value of parameter `i` of `head`, trimmed of NUL and spaces.
fn param(head: &[u8], i: usize) -> (String, String) {
    let text = |b: &[u8]| -> String {
        // Latin-1: every byte is the character of that code.
        let s: String = b.iter().map(|&c| c as char).collect();
        s.trim_matches(|c: char| c == '\0' || c.is_whitespace()).to_string()
    };
    let at = i * PARAM_BYTES;
    (text(&head[at..at + KEY_BYTES]), text(&head[at + KEY_BYTES..at + PARAM_BYTES]))
}

impl Header {
    /// Header blocks the file says it has, from its first block (512 bytes or more).
    pub fn blocks(first: &[u8]) -> std::result::Result<usize, String> {
        if first.len() < BLOCK_BYTES {
            return Err(format!("{} bytes, less than one 512-byte header block", first.len()));
        }
        let (k0, v0) = param(first, 0);
        if k0 != "FORMAT" {
            return Err(format!("the first keyword (byte 0) is `{k0}`, not FORMAT: not an RPC III file"));
        }
        let _ = v0;
        let (k1, v1) = param(first, 1);
        if k1 != "NUM_HEADER_BLOCKS" {
            return Err(format!("the second keyword (byte 128) is `{k1}`, not NUM_HEADER_BLOCKS"));
        }
        let n: usize = v1.parse().map_err(|_| format!("NUM_HEADER_BLOCKS (byte 128) is `{v1}`, not a count"))?;
        if n == 0 || n > MAX_HEADER_BLOCKS {
            return Err(format!("NUM_HEADER_BLOCKS (byte 128) is {n}, not 1 to {MAX_HEADER_BLOCKS}"));
        }
        Ok(n)
    }

    /// Parse a header: `head` holds at least its `NUM_HEADER_BLOCKS` blocks.
    pub fn parse(head: &[u8]) -> std::result::Result<Header, String> {
        let blocks = Header::blocks(head)?;
        let header_bytes = blocks * BLOCK_BYTES;
        if head.len() < header_bytes {
            return Err(format!(
                "NUM_HEADER_BLOCKS says {blocks} blocks ({header_bytes} bytes), and the file has {}",
                head.len()
            ));
        }
        let (k2, v2) = param(head, 2);
        if k2 != "NUM_PARAMS" {
            return Err(format!("the third keyword (byte 256) is `{k2}`, not NUM_PARAMS"));
        }
        let n: usize = v2.parse().map_err(|_| format!("NUM_PARAMS (byte 256) is `{v2}`, not a count"))?;
        if n < 3 || n > blocks * 4 {
            return Err(format!(
                "NUM_PARAMS (byte 256) is {n}, but {blocks} header blocks hold 3 to {} parameters",
                blocks * 4
            ));
        }
        let params: Vec<(String, String)> = (0..n).map(|i| param(head, i)).filter(|(k, _)| !k.is_empty()).collect();
        let get = |key: &str| params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str());
        let at = |key: &str| {
            params.iter().position(|(k, _)| k == key).map_or(String::new(), |i| format!(" (byte {})", i * PARAM_BYTES))
        };
        let need = |key: &str| get(key).ok_or_else(|| format!("no {key} in the header"));
        fn number<T: std::str::FromStr>(key: &str, v: &str, at: String) -> std::result::Result<T, String> {
            v.trim().parse().map_err(|_| format!("{key}{at} is `{v}`, not a number"))
        }
        let count = |key: &str| -> std::result::Result<usize, String> { number(key, need(key)?, at(key)) };

        let format = get("FORMAT").unwrap_or_default();
        let big_endian = match format {
            "BINARY_IEEE_LITTLE_END" | "BINARY" => false,
            "BINARY_IEEE_BIG_END" => true,
            other => {
                return Err(format!(
                    "FORMAT is `{other}`; Bellows reads BINARY_IEEE_LITTLE_END, BINARY and BINARY_IEEE_BIG_END"
                ));
            }
        };
        if let Some(t) = get("FILE_TYPE")
            && t != "TIME_HISTORY"
        {
            return Err(format!("FILE_TYPE{} is `{t}`: only TIME_HISTORY files hold time histories", at("FILE_TYPE")));
        }
        let data_type = match get("DATA_TYPE").unwrap_or("SHORT_INTEGER") {
            "SHORT_INTEGER" => DataType::ShortInteger,
            "FLOATING_POINT" => DataType::FloatingPoint,
            "DOUBLE_PRECISION" => DataType::DoublePrecision,
            other => {
                return Err(format!("DATA_TYPE{} is `{other}`, not SHORT_INTEGER or FLOATING_POINT", at("DATA_TYPE")));
            }
        };
        let channels = count("CHANNELS")?;
        if channels == 0 || channels > MAX_CHANNELS {
            return Err(format!("CHANNELS{} is {channels}, not 1 to {MAX_CHANNELS}", at("CHANNELS")));
        }
        let delta_t_s: f64 = number("DELTA_T", need("DELTA_T")?, at("DELTA_T"))?;
        if !(delta_t_s.is_finite() && delta_t_s > 0.0) {
            return Err(format!("DELTA_T{} is {delta_t_s}, not a positive time step", at("DELTA_T")));
        }
        let pts_per_frame = count("PTS_PER_FRAME")?;
        let pts_per_group = count("PTS_PER_GROUP")?;
        if pts_per_frame == 0 || pts_per_group == 0 || pts_per_group % pts_per_frame != 0 {
            return Err(format!(
                "PTS_PER_GROUP ({pts_per_group}) is not a whole number of frames of PTS_PER_FRAME ({pts_per_frame})"
            ));
        }
        let frames = count("FRAMES")?;
        if let Some(h) = get("HALF_FRAMES")
            && h.trim() != "0"
        {
            return Err(format!(
                "HALF_FRAMES{} is {h}: files with half frames are not read yet (say which software wrote it)",
                at("HALF_FRAMES")
            ));
        }
        if let Some(p) = get("PARTITIONS")
            && p.trim() != "1"
        {
            return Err(format!(
                "PARTITIONS{} is {p}: only files of one partition are read (say which software wrote it)",
                at("PARTITIONS")
            ));
        }
        let points = frames
            .checked_mul(pts_per_frame)
            .ok_or_else(|| format!("FRAMES ({frames}) × PTS_PER_FRAME ({pts_per_frame}) overflows"))?;
        let samples = match get("SAMPLES") {
            Some(v) => {
                let s: usize = number("SAMPLES", v, at("SAMPLES"))?;
                if s > points {
                    return Err(format!(
                        "SAMPLES{} is {s}, more than the {points} points of {frames} frames of {pts_per_frame}",
                        at("SAMPLES")
                    ));
                }
                s
            }
            None => points,
        };
        // Every size below is the file's word: none may overflow (the file is then
        // checked to hold them).
        let frames_per_group = pts_per_group / pts_per_frame;
        (channels as u64)
            .checked_mul(pts_per_group as u64)
            .and_then(|b| b.checked_mul(data_type.bytes() as u64))
            .and_then(|group| group.checked_mul(frames.div_ceil(frames_per_group) as u64))
            .and_then(|data| data.checked_add(header_bytes as u64))
            .ok_or_else(|| {
                format!(
                    "CHANNELS ({channels}) × PTS_PER_GROUP ({pts_per_group}) × FRAMES ({frames}) is more data than a \
                     file can hold"
                )
            })?;
        let mut infos = Vec::with_capacity(channels);
        for c in 1..=channels {
            let key = |what: &str| format!("{what}.CHAN_{c}");
            let scale = match get(&key("SCALE")) {
                Some(v) => number(&key("SCALE"), v, at(&key("SCALE")))?,
                None if data_type == DataType::ShortInteger => {
                    return Err(format!(
                        "no {} in the header: the short integers of channel {c} have no scale",
                        key("SCALE")
                    ));
                }
                None => 1.0,
            };
            let limit = |what: &str| get(&key(what)).and_then(|v| v.trim().parse::<f64>().ok());
            infos.push(ChannelInfo {
                desc: get(&key("DESC")).unwrap_or_default().to_string(),
                units: get(&key("UNITS")).unwrap_or_default().to_string(),
                scale,
                limits: limit("LOWER_LIMIT").zip(limit("UPPER_LIMIT")),
            });
        }
        Ok(Header {
            params,
            header_bytes: header_bytes as u64,
            delta_t_s,
            pts_per_frame,
            pts_per_group,
            frames,
            samples,
            data_type,
            big_endian,
            channels: infos,
        })
    }

    /// Groups of data (the last one padded).
    pub fn groups(&self) -> usize {
        let frames_per_group = self.pts_per_group / self.pts_per_frame;
        self.frames.div_ceil(frames_per_group)
    }

    /// Bytes of one group: every channel's `PTS_PER_GROUP` points.
    pub fn group_bytes(&self) -> u64 {
        (self.channels.len() * self.pts_per_group * self.data_type.bytes()) as u64
    }

    /// Bytes the header and data take.
    pub fn file_bytes(&self) -> u64 {
        self.header_bytes + self.groups() as u64 * self.group_bytes()
    }

    /// The value of one parameter.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.params.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }

    /// Decode group `g` (its [`Header::group_bytes`] bytes) onto `out`: each channel's
    /// data points of the group (none past [`Header::samples`]) appended to its vector.
    pub fn decode_group(&self, g: usize, bytes: &[u8], out: &mut [Vec<f64>]) {
        let first = g * self.pts_per_group;
        let n = self.samples.saturating_sub(first).min(self.pts_per_group);
        let size = self.data_type.bytes();
        for (c, (info, dst)) in self.channels.iter().zip(out.iter_mut()).enumerate() {
            let block = &bytes[c * self.pts_per_group * size..][..n * size];
            dst.reserve(n);
            for p in block.chunks_exact(size) {
                let v = match (self.data_type, self.big_endian) {
                    (DataType::ShortInteger, false) => f64::from(i16::from_le_bytes([p[0], p[1]])) * info.scale,
                    (DataType::ShortInteger, true) => f64::from(i16::from_be_bytes([p[0], p[1]])) * info.scale,
                    (DataType::FloatingPoint, false) => f64::from(f32::from_le_bytes([p[0], p[1], p[2], p[3]])),
                    (DataType::FloatingPoint, true) => f64::from(f32::from_be_bytes([p[0], p[1], p[2], p[3]])),
                    (DataType::DoublePrecision, false) => f64::from_le_bytes(p.try_into().expect("8 bytes")),
                    (DataType::DoublePrecision, true) => f64::from_be_bytes(p.try_into().expect("8 bytes")),
                };
                dst.push(v);
            }
        }
    }

    /// Every channel's data from the bytes of a whole file (header included): the
    /// sans-io reader the fuzz target drives.
    pub fn read_all(bytes: &[u8]) -> std::result::Result<(Header, Vec<Vec<f64>>), String> {
        let h = Header::parse(bytes)?;
        h.check_size(bytes.len() as u64)?;
        let mut out = vec![Vec::new(); h.channels.len()];
        for g in 0..h.groups() {
            let at = (h.header_bytes + g as u64 * h.group_bytes()) as usize;
            h.decode_group(g, &bytes[at..at + h.group_bytes() as usize], &mut out);
        }
        Ok((h, out))
    }

    /// The file is long enough for its header's frames.
    fn check_size(&self, file_bytes: u64) -> std::result::Result<(), String> {
        let need = self.file_bytes();
        if file_bytes < need {
            let g = self.groups();
            return Err(format!(
                "truncated: {} frames of {} points in {g} groups of {} bytes need {need} bytes up to the end of the \
                 data, the file has {file_bytes} (the data stop in group {} at byte {file_bytes})",
                self.frames,
                self.pts_per_frame,
                self.group_bytes(),
                (file_bytes.saturating_sub(self.header_bytes) / self.group_bytes().max(1)) + 1
            ));
        }
        Ok(())
    }

    /// Channel names as analyses give them: `DESC.CHAN_n` with every character that is
    /// not a letter, digit or `_` made `_` (`chan_n` when empty), unique.
    pub fn names(&self) -> Vec<String> {
        let mut names: Vec<String> = Vec::new();
        for (i, c) in self.channels.iter().enumerate() {
            let mut n: String =
                c.desc.chars().map(|ch| if ch.is_ascii_alphanumeric() || ch == '_' { ch } else { '_' }).collect();
            if n.trim_matches('_').is_empty() {
                n = format!("chan_{}", i + 1);
            }
            let base = n.clone();
            let mut k = 2;
            while names.contains(&n) || n == "time_s" {
                n = format!("{base}_{k}");
                k += 1;
            }
            names.push(n);
        }
        names
    }
}

/// What [`Rpc3File::stream`] hands each group to: `(first sample, channels)`.
pub type GroupSink<'a> = dyn FnMut(usize, &[Vec<f64>]) -> Result<()> + 'a;

/// An RPC III file open for reading.
#[derive(Debug)]
pub struct Rpc3File {
    path: PathBuf,
    file: File,
    /// Its header.
    pub header: Header,
}

impl Rpc3File {
    /// Open and check a file: its header, and that it holds the data the header says.
    pub fn open(path: &Path) -> Result<Rpc3File> {
        let io = |action: &'static str| {
            move |source: std::io::Error| ExportError::Io { path: path.to_path_buf(), action, source }
        };
        let bad = |message: String| ExportError::Table { path: path.to_path_buf(), message };
        let file = File::open(path).map_err(io("cannot open"))?;
        let bytes = file.metadata().map_err(io("cannot read the size of"))?.len();
        let mut first = vec![0u8; BLOCK_BYTES.min(bytes as usize)];
        file.read_exact_at(&mut first, 0).map_err(io("cannot read"))?;
        let blocks = Header::blocks(&first).map_err(bad)?;
        let mut head = vec![0u8; (blocks * BLOCK_BYTES).min(bytes as usize)];
        file.read_exact_at(&mut head, 0).map_err(io("cannot read"))?;
        let header = Header::parse(&head).map_err(bad)?;
        header.check_size(bytes).map_err(bad)?;
        Ok(Rpc3File { path: path.to_path_buf(), file, header })
    }

    /// Every channel's data, group by group: `sink(first_sample, channels)` gets each
    /// group's points (memory: one group).
    pub fn stream(&self, sink: &mut GroupSink<'_>) -> Result<()> {
        let h = &self.header;
        let mut buf = vec![0u8; h.group_bytes() as usize];
        let mut out = vec![Vec::new(); h.channels.len()];
        for g in 0..h.groups() {
            if g * h.pts_per_group >= h.samples {
                break;
            }
            self.file
                .read_exact_at(&mut buf, h.header_bytes + g as u64 * h.group_bytes())
                .map_err(|source| ExportError::Io { path: self.path.clone(), action: "cannot read", source })?;
            out.iter_mut().for_each(Vec::clear);
            h.decode_group(g, &buf, &mut out);
            sink(g * h.pts_per_group, &out)?;
        }
        Ok(())
    }

    /// The file as a table: `time_s` (from 0 in steps of `DELTA_T`) and one column per
    /// channel, `name [unit]` ([`Header::names`], `UNITS.CHAN_n`).
    pub fn table(&self) -> Result<Table> {
        let h = &self.header;
        let mut columns: Vec<Vec<f64>> = vec![Vec::with_capacity(h.samples); h.channels.len()];
        self.stream(&mut |_, group| {
            for (dst, src) in columns.iter_mut().zip(group) {
                dst.extend_from_slice(src);
            }
            Ok(())
        })?;
        let mut headers = vec!["time_s".to_string()];
        for (name, c) in h.names().into_iter().zip(&h.channels) {
            headers.push(if c.units.is_empty() { name } else { format!("{name} [{}]", c.units) });
        }
        let time: Vec<f64> = (0..h.samples).map(|k| k as f64 * h.delta_t_s).collect();
        let mut cells = vec![Cells::Numbers(time)];
        cells.extend(columns.into_iter().map(Cells::Numbers));
        Ok(Table { path: self.path.clone(), headers, columns: cells, lines: (1..=h.samples).collect() })
    }
}

/// What [`write`] writes: the channels and how.
#[derive(Debug, Clone)]
pub struct WriteSpec {
    /// Name and unit of each channel.
    pub channels: Vec<(String, String)>,
    /// Time between points, s.
    pub delta_t_s: f64,
    /// Points per channel.
    pub samples: usize,
    /// Each channel's smallest and largest value (for the short-integer scale and the
    /// limits).
    pub ranges: Vec<(f64, f64)>,
    /// Short integers (the default of MTS software) or floats.
    pub data_type: DataType,
    /// `PTS_PER_FRAME` (and `PTS_PER_GROUP`): 1024 by default.
    pub pts_per_frame: usize,
    /// `TIME_TYPE`: `RESPONSE` or `DRIVE`.
    pub time_type: String,
    /// `DATE`, as text.
    pub date: String,
    /// More parameters (`OPERATION`, a source), written after the standard ones.
    pub extra: Vec<(String, String)>,
}

/// A float as header text: 17 significant digits, so the reader's number is the one
/// written, with a decimal point every reader takes for a float.
fn float_text(v: f64) -> String {
    format!("{v:.16E}")
}

impl WriteSpec {
    /// The scale of channel `c`: engineering units per count.
    fn scale(&self, c: usize) -> f64 {
        if self.data_type != DataType::ShortInteger {
            return 1.0;
        }
        let (lo, hi) = self.ranges[c];
        let peak = lo.abs().max(hi.abs());
        if peak > 0.0 && peak.is_finite() { peak / f64::from(INT_FULL_SCALE) } else { 1.0 }
    }

    /// The header's parameters, in the order MTS software writes them.
    fn params(&self) -> Vec<(String, String)> {
        let n = self.channels.len();
        let frames = self.samples.div_ceil(self.pts_per_frame);
        let mut p: Vec<(String, String)> = vec![
            ("FORMAT".into(), "BINARY_IEEE_LITTLE_END".into()),
            ("NUM_HEADER_BLOCKS".into(), String::new()),
            ("NUM_PARAMS".into(), String::new()),
            ("FILE_TYPE".into(), "TIME_HISTORY".into()),
            ("TIME_TYPE".into(), self.time_type.clone()),
            ("DELTA_T".into(), float_text(self.delta_t_s)),
            ("CHANNELS".into(), n.to_string()),
            ("DATE".into(), self.date.clone()),
            ("REPEATS".into(), "1".into()),
            ("DATA_TYPE".into(), self.data_type.keyword().into()),
            ("PTS_PER_FRAME".into(), self.pts_per_frame.to_string()),
            ("PTS_PER_GROUP".into(), self.pts_per_frame.to_string()),
            ("FRAMES".into(), frames.to_string()),
            ("SAMPLES".into(), self.samples.to_string()),
            ("INT_FULL_SCALE".into(), INT_FULL_SCALE.to_string()),
            ("HALF_FRAMES".into(), "0".into()),
            ("BYPASS_FILTER".into(), "0".into()),
            ("PARTITIONS".into(), "1".into()),
            ("PART.CHAN_1".into(), "1".into()),
            ("PART.NCHAN_1".into(), n.to_string()),
        ];
        for (c, (name, unit)) in self.channels.iter().enumerate() {
            let k = c + 1;
            let (lo, hi) = self.ranges[c];
            p.push((format!("DESC.CHAN_{k}"), name.clone()));
            p.push((format!("UNITS.CHAN_{k}"), unit.clone()));
            p.push((format!("SCALE.CHAN_{k}"), float_text(self.scale(c))));
            p.push((format!("LOWER_LIMIT.CHAN_{k}"), float_text(lo)));
            p.push((format!("UPPER_LIMIT.CHAN_{k}"), float_text(hi)));
            p.push((format!("MAP.CHAN_{k}"), k.to_string()));
        }
        p.extend(self.extra.iter().cloned());
        let count = p.len();
        p[1].1 = count.div_ceil(4).to_string();
        p[2].1 = count.to_string();
        p
    }
}

/// Writes an RPC III file point by point ([`Rpc3Writer::push`] one row of every
/// channel), one group in memory.
pub struct Rpc3Writer {
    path: PathBuf,
    out: std::io::BufWriter<File>,
    spec: WriteSpec,
    scales: Vec<f64>,
    /// One group, channel after channel.
    group: Vec<f64>,
    in_group: usize,
    written: usize,
    last: Vec<f64>,
}

impl Rpc3Writer {
    /// Create the file and write its header. A parameter that does not fit its 32 or
    /// 96 bytes is an error naming it.
    pub fn create(path: &Path, spec: WriteSpec) -> Result<Rpc3Writer> {
        let bad = |message: String| ExportError::Selection(format!("{}: {message}", path.display()));
        if spec.channels.is_empty() {
            return Err(bad("no channels to write".into()));
        }
        if !(spec.delta_t_s.is_finite() && spec.delta_t_s > 0.0) {
            return Err(bad(format!("the time step {} s is not a positive time", spec.delta_t_s)));
        }
        let mut head = Vec::new();
        let params = spec.params();
        for (k, v) in &params {
            for (text, room, what) in [(k, KEY_BYTES, "keyword"), (v, VALUE_BYTES, "value")] {
                if text.len() > room || !text.is_ascii() {
                    return Err(bad(format!(
                        "the {what} `{text}` of {k} is not {room} ASCII characters or fewer, as RPC III keeps them"
                    )));
                }
                head.extend_from_slice(text.as_bytes());
                head.resize(head.len() + room - text.len(), 0);
            }
        }
        head.resize(params.len().div_ceil(4) * BLOCK_BYTES, 0);
        let file = File::create(path).map_err(|source| ExportError::Io {
            path: path.to_path_buf(),
            action: "cannot create",
            source,
        })?;
        let mut out = std::io::BufWriter::with_capacity(1 << 20, file);
        out.write_all(&head).map_err(|source| ExportError::Io {
            path: path.to_path_buf(),
            action: "cannot write",
            source,
        })?;
        let n = spec.channels.len();
        let scales = (0..n).map(|c| spec.scale(c)).collect();
        Ok(Rpc3Writer {
            path: path.to_path_buf(),
            out,
            group: vec![0.0; n * spec.pts_per_frame],
            spec,
            scales,
            in_group: 0,
            written: 0,
            last: vec![0.0; n],
        })
    }

    /// One point of every channel.
    pub fn push(&mut self, row: &[f64]) -> Result<()> {
        let ppg = self.spec.pts_per_frame;
        for (c, v) in row.iter().enumerate().take(self.last.len()) {
            self.group[c * ppg + self.in_group] = *v;
            self.last[c] = *v;
        }
        self.in_group += 1;
        self.written += 1;
        if self.in_group == ppg {
            self.flush_group()?;
        }
        Ok(())
    }

    fn flush_group(&mut self) -> Result<()> {
        let mut bytes = Vec::with_capacity(self.group.len() * self.spec.data_type.bytes());
        let ppg = self.spec.pts_per_frame;
        for (i, v) in self.group.iter().enumerate() {
            match self.spec.data_type {
                DataType::ShortInteger => {
                    let full = f64::from(INT_FULL_SCALE);
                    let q = (v / self.scales[i / ppg]).round().clamp(-full, full);
                    // NaN has no count: 0.
                    let q = if q.is_nan() { 0 } else { q as i16 };
                    bytes.extend_from_slice(&q.to_le_bytes());
                }
                DataType::FloatingPoint => bytes.extend_from_slice(&(*v as f32).to_le_bytes()),
                DataType::DoublePrecision => bytes.extend_from_slice(&v.to_le_bytes()),
            }
        }
        self.out.write_all(&bytes).map_err(|source| ExportError::Io {
            path: self.path.clone(),
            action: "cannot write",
            source,
        })?;
        self.in_group = 0;
        Ok(())
    }

    /// Pad the last group with each channel's last value (a drive that holds still,
    /// not a step to zero), check the count, and flush.
    pub fn finish(mut self) -> Result<PathBuf> {
        if self.written != self.spec.samples {
            return Err(ExportError::Selection(format!(
                "{}: {} points written, the header says {}",
                self.path.display(),
                self.written,
                self.spec.samples
            )));
        }
        if self.in_group > 0 {
            let ppg = self.spec.pts_per_frame;
            for c in 0..self.last.len() {
                for i in self.in_group..ppg {
                    self.group[c * ppg + i] = self.last[c];
                }
            }
            self.flush_group()?;
        }
        let io = |source| ExportError::Io { path: self.path.clone(), action: "cannot write", source };
        self.out.flush().map_err(io)?;
        self.out.get_ref().sync_all().map_err(io)?;
        Ok(self.path)
    }
}

/// What `bellows import FILE.rsp` did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ImportReport {
    /// The RPC III file read.
    pub input: PathBuf,
    /// The recording written.
    pub output: PathBuf,
    /// Its decoded channel's signals, as analyses name them.
    pub signals: Vec<String>,
    /// Points per channel.
    pub samples: usize,
    /// Sample rate, Hz (`1 / DELTA_T`).
    pub rate_hz: f64,
    /// The first point's time, ns since the epoch.
    pub start_ns: u64,
    /// Where that came from: the header's `DATE`, or the file's modification time less
    /// the record's length.
    pub time_source: String,
}

/// `YYYY-MM-DD[T ]HH:MM:SS` or `DD-Mon-YYYY HH:MM:SS` (UTC) as ns since the epoch.
fn parse_date(text: &str) -> Option<u64> {
    let t = text.trim();
    let (date, time) = t.split_once(['T', ' '])?;
    let hms: Vec<i64> = time.trim().split(':').map(|p| p.trim().parse().ok()).collect::<Option<_>>()?;
    let [h, mi, se] = hms[..] else { return None };
    let d: Vec<&str> = date.split('-').collect();
    let (y, m, day) = match d[..] {
        [y, m, day] if y.len() == 4 => (y.parse().ok()?, m.parse().ok()?, day.parse().ok()?),
        [day, mon, y] => {
            const MONTHS: [&str; 12] =
                ["jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec"];
            let m = MONTHS.iter().position(|x| mon.to_ascii_lowercase().starts_with(x))? as u32 + 1;
            (y.parse().ok()?, m, day.parse().ok()?)
        }
        _ => return None,
    };
    if !(1..=12).contains(&m)
        || !(1..=31).contains(&day)
        || !(0..24).contains(&h)
        || !(0..60).contains(&mi)
        || !(0..61).contains(&se)
    {
        return None;
    }
    let days = recording::time::days_from_civil(y, m, day);
    let secs = days * 86_400 + h * 3600 + mi * 60 + se;
    u64::try_from(secs).ok()?.checked_mul(1_000_000_000)
}

/// Import an RPC III file as a recording: one decoded channel `/signals/rpc3/<file>`
/// whose signals are the file's channels ([`Header::names`], units from the header),
/// a sample every `DELTA_T` from the header's `DATE` (else the file's modification
/// time less its length), and every header parameter in the `bellows.rpc3_header`
/// metadata record. Memory is one group.
pub fn import(input: &Path, output: &Path) -> Result<ImportReport> {
    use recording::layout;
    let f = Rpc3File::open(input)?;
    let h = &f.header;
    let length_ns = (h.samples as f64 * h.delta_t_s * 1e9) as u64;
    let (start_ns, time_source) = match h.get("DATE").and_then(parse_date) {
        Some(t) => (t, format!("DATE {}", h.get("DATE").unwrap_or_default())),
        None => {
            let modified = std::fs::metadata(input)
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                .map_or(0, |d| d.as_nanos() as u64);
            (
                modified.saturating_sub(length_ns),
                "the file's modification time less its length (no DATE it reads)".into(),
            )
        }
    };
    let names = h.names();
    let stem = input.file_stem().map_or_else(|| "rpc3".into(), |s| s.to_string_lossy().into_owned());
    let message: String = stem.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    let signals: Vec<(String, String)> =
        names.iter().cloned().zip(h.channels.iter().map(|c| c.units.clone())).collect();
    let m = layout::signals::values_message(&message, &signals);
    let mut run = layout::TestRun {
        imported_from: Some(input.display().to_string()),
        time_source: Some(time_source.clone()),
        test: Some(stem.clone()),
        ..Default::default()
    };
    if let Some(t) = h.get("TIME_TYPE") {
        run.extra.insert("rpc3_time_type".into(), t.to_string());
    }
    let io = |action: &'static str| {
        move |source: std::io::Error| ExportError::Io { path: output.to_path_buf(), action, source }
    };
    let mcap = |e: recording::mcap_writer::McapError| {
        ExportError::Selection(format!("{}: cannot write: {e}", output.display()))
    };
    let file = std::fs::File::create_new(output).map_err(io("cannot create (it must not exist)"))?;
    let header = recording::write::FileHeader { test_run: run, attachments: vec![], batch_frames: true };
    let mut w = recording::write::RecordingWriter::create(
        std::io::BufWriter::with_capacity(1 << 20, file),
        &recording::mcap_writer::McapOptions::default(),
        &header,
    )
    .map_err(mcap)?;
    w.write_metadata(layout::RPC3_HEADER_METADATA, &h.params.iter().cloned().collect()).map_err(mcap)?;
    let channel = w.add_values_channel(layout::RPC3_BUS, &m, &input.display().to_string()).map_err(mcap)?;
    let mut row = vec![0.0; names.len()];
    f.stream(&mut |first, group| {
        for k in 0..group[0].len() {
            for (dst, col) in row.iter_mut().zip(group) {
                *dst = col[k];
            }
            let t = start_ns + ((first + k) as f64 * h.delta_t_s * 1e9).round() as u64;
            w.write_values(channel, t, &row).map_err(mcap)?;
        }
        Ok(())
    })?;
    w.finish().map_err(mcap)?;
    let out = w.into_inner();
    out.into_inner().map_err(|e| io("cannot write")(e.into_error()))?.sync_all().map_err(io("cannot sync"))?;
    Ok(ImportReport {
        input: input.to_path_buf(),
        output: output.to_path_buf(),
        signals: names,
        samples: h.samples,
        rate_hz: 1.0 / h.delta_t_s,
        start_ns,
        time_source,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(samples: usize, data_type: DataType) -> WriteSpec {
        WriteSpec {
            channels: vec![("load_n".into(), "N".into()), ("disp".into(), "mm".into())],
            delta_t_s: 1.0 / 512.0,
            samples,
            ranges: vec![(-2000.0, 3000.0), (-40.0, 25.0)],
            data_type,
            pts_per_frame: 256,
            time_type: "RESPONSE".into(),
            date: "2026-12-25T03:00:00".into(),
            extra: vec![("OPERATION".into(), "bellows test".into())],
        }
    }

    fn value(c: usize, k: usize) -> f64 {
        let t = k as f64 / 512.0;
        match c {
            0 => 500.0 + 2500.0 * (2.0 * std::f64::consts::PI * 3.0 * t).sin(),
            _ => -7.5 + 32.5 * (2.0 * std::f64::consts::PI * 0.7 * t).cos(),
        }
    }

    fn written(dir: &Path, samples: usize, data_type: DataType) -> PathBuf {
        let path = dir.join("t.rsp");
        let mut w = Rpc3Writer::create(&path, spec(samples, data_type)).unwrap();
        for k in 0..samples {
            w.push(&[value(0, k), value(1, k)]).unwrap();
        }
        w.finish().unwrap()
    }

    #[test]
    fn what_is_written_reads_back_within_half_a_count_and_no_padding() {
        let dir = tempfile::tempdir().unwrap();
        // 1000 points: 3 frames of 256 and 232 of a fourth, padded.
        for (data_type, tol) in [
            (DataType::ShortInteger, [3000.0 / 32752.0 / 2.0, 40.0 / 32752.0 / 2.0]),
            (DataType::FloatingPoint, [3000.0 * 6e-8, 40.0 * 6e-8]),
        ] {
            let path = written(dir.path(), 1000, data_type);
            let f = Rpc3File::open(&path).unwrap();
            assert_eq!((f.header.frames, f.header.samples, f.header.groups()), (4, 1000, 4));
            assert_eq!(
                std::fs::metadata(&path).unwrap().len(),
                f.header.header_bytes + 4 * 2 * 256 * data_type.bytes() as u64
            );
            let t = f.table().unwrap();
            assert_eq!(t.headers, ["time_s", "load_n [N]", "disp [mm]"]);
            assert_eq!(t.rows(), 1000);
            for (c, tol) in tol.iter().enumerate() {
                let got = t.numbers(c + 1).unwrap();
                for (k, g) in got.iter().enumerate() {
                    assert!((g - value(c, k)).abs() <= tol * 1.000_001, "{data_type:?} channel {c} point {k}: {g}");
                }
            }
            assert_eq!(t.numbers(0).unwrap()[999], 999.0 / 512.0);
            assert_eq!(f.header.get("OPERATION"), Some("bellows test"));
            assert_eq!(f.header.channels[1].limits, Some((-40.0, 25.0)));
        }
    }

    #[test]
    fn bad_headers_name_the_keyword_or_the_offset() {
        let dir = tempfile::tempdir().unwrap();
        let path = written(dir.path(), 1000, DataType::ShortInteger);
        let good = std::fs::read(&path).unwrap();
        let set = |bytes: &mut Vec<u8>, key: &str, value: &str| {
            let h = Header::parse(bytes).unwrap();
            let i = h.params.iter().position(|(k, _)| k == key).unwrap();
            let at = i * PARAM_BYTES + KEY_BYTES;
            bytes[at..at + VALUE_BYTES].fill(0);
            bytes[at..at + value.len()].copy_from_slice(value.as_bytes());
        };
        let err = |bytes: &[u8]| Header::read_all(bytes).unwrap_err();
        assert!(err(&good[..good.len() - 10]).starts_with("truncated"), "{}", err(&good[..good.len() - 10]));
        assert!(err(&good[..300]).contains("less than one"));
        let mut b = good.clone();
        set(&mut b, "FRAMES", "40");
        assert!(err(&b).contains("truncated: 40 frames"), "{}", err(&b));
        let mut b = good.clone();
        set(&mut b, "DATA_TYPE", "ASCII");
        assert!(err(&b).contains("DATA_TYPE (byte 1152) is `ASCII`"), "{}", err(&b));
        let mut b = good.clone();
        set(&mut b, "NUM_HEADER_BLOCKS", "900");
        assert!(err(&b).contains("NUM_HEADER_BLOCKS (byte 128) is 900"), "{}", err(&b));
        let mut b = good.clone();
        set(&mut b, "SAMPLES", "5000");
        assert!(err(&b).contains("SAMPLES (byte 1664) is 5000, more than the 1024 points"), "{}", err(&b));
        let mut b = good.clone();
        b[..6].copy_from_slice(b"FORMAX");
        assert!(err(&b).contains("not FORMAT"));
        // Without SAMPLES, every point of every frame is data.
        let mut b = good.clone();
        set(&mut b, "SAMPLES", "1024");
        assert_eq!(Header::read_all(&b).unwrap().1[0].len(), 1024);
    }
}
