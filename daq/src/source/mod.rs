//! Frame sources. Each source is one self-contained module with its config, its
//! construction and its tests; they share only the push interface below.
//!
//! # Push model
//! A source owns its reading loop. [`Source::run`] reads until the input is exhausted,
//! shutdown is requested, or the input fails, and pushes every frame into an
//! [`Output`] as soon as it has it. The source never waits for the writer: the output
//! decides what back-pressure means (file sources wait, live sources count drops), so
//! a source stays a plain loop over its input with no knowledge of threads or files.
//!
//! A source that fails returns an error saying why (interface down, connection refused,
//! parse error at line N). Whether and when to retry is the recorder's decision, not the
//! source's: `run` is simply called again, and reopens its input.

pub mod asc;
pub mod blf;
pub mod candump;
pub mod csvlog;
pub mod mdf;
pub mod socketcan;
pub mod socketcand;

use crate::error::Result;
use crate::frame::Frame;
use crate::shutdown::Shutdown;

/// Index of a bus inside one recording; handed out by [`Output::open_bus`].
pub type BusId = u16;

/// Why a source's `run` returned without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum End {
    /// The input has no more frames (end of a log file).
    Exhausted,
    /// Shutdown was requested.
    Shutdown,
}

/// What a source pushes into.
pub trait Output {
    /// Register a bus by name and get its id; the same name gives the same id.
    fn open_bus(&mut self, name: &str) -> BusId;
    /// One received frame.
    fn frame(&mut self, bus: BusId, frame: &Frame);
    /// `count` more frames were lost before they reached us (the kernel's socket
    /// receive-queue overflow counter).
    fn lost_upstream(&mut self, bus: BusId, count: u64);
    /// A recorder event.
    fn event(&mut self, kind: crate::layout::EventKind, bus: Option<BusId>, text: &str, count: u64);
    /// Hand over anything buffered; sources call this when their input is idle.
    fn flush(&mut self);
}

/// A CAN input.
pub trait Source: Send {
    /// How the source is named in logs, events and status (`candump:rig.log`).
    fn describe(&self) -> String;
    /// Live sources lose frames when not read in time; file sources do not.
    fn is_live(&self) -> bool;
    /// Read and push frames until the input ends, fails or shutdown is requested.
    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End>;
}

/// Bus ids of a log whose lines name their bus (candump's interface, ASC and BLF
/// channels), or one fixed bus for all when the config gives one.
pub(crate) struct BusMap<K> {
    fixed: Option<BusId>,
    known: Vec<(K, BusId)>,
}

impl<K: PartialEq> BusMap<K> {
    pub(crate) fn new(fixed: Option<&str>, out: &mut dyn Output) -> Self {
        BusMap { fixed: fixed.map(|b| out.open_bus(b)), known: Vec::new() }
    }

    /// The bus for `key`, opening it under `name(&key)` the first time.
    pub(crate) fn bus<Q: ?Sized>(
        &mut self,
        key: &Q,
        out: &mut dyn Output,
        name: impl FnOnce(&Q) -> (K, String),
    ) -> BusId
    where
        K: PartialEq<Q>,
    {
        if let Some(b) = self.fixed {
            return b;
        }
        if let Some(&(_, b)) = self.known.iter().find(|(k, _)| k == key) {
            return b;
        }
        let (k, n) = name(key);
        let b = out.open_bus(&n);
        self.known.push((k, b));
        b
    }
}

/// What a text log's line handler wants next.
pub(crate) enum Flow {
    Next,
    /// Shutdown was requested while the handler waited (realtime pacing).
    Stop,
}

/// Longest line a text log may have. The longest real one, a CAN FD frame in ASC with
/// every field, is under 400 bytes; this bounds memory on a file that is not a log.
pub(crate) const MAX_LINE_BYTES: usize = 64 * 1024;

/// How much of a text log is read at a time. Lines are handed out in place from this
/// block (no copy per line); a line cut by the block's end moves to its front first.
const TEXT_BLOCK_BYTES: usize = 1 << 20;
const _: () = assert!(TEXT_BLOCK_BYTES > 2 * (MAX_LINE_BYTES + 1));

/// Read a text log line by line, handing each line (bytes, newline included; the last
/// line may have none) to `each`. An error from `each` stops the source with the file,
/// line number, format and the line's text; everything pushed before it stays recorded.
pub(crate) fn read_text_log(
    path: &std::path::Path,
    format: &'static str,
    out: &mut dyn Output,
    shutdown: &Shutdown,
    mut each: impl FnMut(&[u8], u64, &mut dyn Output) -> std::result::Result<Flow, String>,
) -> Result<End> {
    use std::io::Read;
    let mut file = std::fs::File::open(path).map_err(|e| crate::error::DaqError::io(path, "cannot open log", e))?;
    // Bytes, not a String: no UTF-8 check of whole lines (the parsers check the fields
    // they keep), and bounded lines, so a file without newlines cannot grow memory.
    let mut buf = vec![0u8; TEXT_BLOCK_BYTES];
    let (mut start, mut end, mut eof) = (0, 0, false);
    let mut n = 0u64;
    loop {
        let rest = &buf[start..end];
        let len = match memchr::memchr(b'\n', rest) {
            Some(p) => p + 1,
            // A line longer than the limit: its first MAX_LINE_BYTES + 1 bytes, which
            // the check below refuses.
            None if rest.len() > MAX_LINE_BYTES => MAX_LINE_BYTES + 1,
            None if eof && rest.is_empty() => {
                out.flush();
                return Ok(End::Exhausted);
            }
            None if eof => rest.len(),
            None => {
                // Move the partial line to the front and read more after it.
                buf.copy_within(start..end, 0);
                (start, end) = (0, end - start);
                match file.read(&mut buf[end..]) {
                    Ok(0) => eof = true,
                    Ok(got) => end += got,
                    Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(crate::error::DaqError::io(path, "cannot read log", e)),
                }
                continue;
            }
        };
        let line = &buf[start..start + len];
        start += len;
        n += 1;
        if n.is_multiple_of(4096) && shutdown.requested() {
            out.flush();
            return Ok(End::Shutdown);
        }
        let result = if line.len() > MAX_LINE_BYTES {
            Err(format!("line longer than {MAX_LINE_BYTES} bytes (is this a {format} log?)"))
        } else {
            each(line, n, out)
        };
        match result {
            Ok(Flow::Next) => {}
            Ok(Flow::Stop) => {
                out.flush();
                return Ok(End::Shutdown);
            }
            Err(message) => {
                out.flush();
                return Err(crate::error::DaqError::LogLine {
                    path: path.to_path_buf(),
                    line: n,
                    format,
                    message,
                    text: String::from_utf8_lossy(&line[..line.len().min(480)]).trim_end().chars().take(120).collect(),
                });
            }
        }
    }
}

/// A text line as UTF-8, for the parsers that work on `str`.
pub(crate) fn utf8_line(line: &[u8]) -> std::result::Result<&str, String> {
    std::str::from_utf8(line).map_err(|e| format!("not UTF-8 text (byte {} of the line)", e.valid_up_to() + 1))
}

/// Hex digit values, 0xFF for anything that is not one.
pub(crate) static HEX: [u8; 256] = {
    let mut t = [0xFF; 256];
    let mut c = 0;
    while c < 256 {
        t[c] = match c as u8 {
            d @ b'0'..=b'9' => d - b'0',
            d @ b'a'..=b'f' => d - b'a' + 10,
            d @ b'A'..=b'F' => d - b'A' + 10,
            _ => 0xFF,
        };
        c += 1;
    }
    t
};

/// The value of a hex digit; `None` for anything else.
#[inline]
pub(crate) fn hex_val(c: u8) -> Option<u8> {
    let v = HEX[c as usize];
    (v != 0xFF).then_some(v)
}

/// Plain hex pairs (`0A1B...`, even length, at most `out.len()` bytes) into `out`: a
/// table lookup per digit, for the formats that carry data bytes run together. `None`
/// for anything else, which the caller's checking path then words as an error.
#[inline]
pub(crate) fn hex_pairs(s: &[u8], out: &mut [u8]) -> Option<usize> {
    if !s.len().is_multiple_of(2) || s.len() / 2 > out.len() {
        return None;
    }
    let mut bad = 0u8;
    for (o, pair) in out.iter_mut().zip(s.chunks_exact(2)) {
        let (hi, lo) = (HEX[pair[0] as usize], HEX[pair[1] as usize]);
        bad |= hi | lo;
        *o = (hi << 4) | (lo & 0x0F);
    }
    (bad & 0xF0 == 0).then_some(s.len() / 2)
}

/// The next whitespace-separated field of `s`, advancing `s` past it.
#[inline]
pub(crate) fn next_field<'a>(s: &mut &'a [u8]) -> Option<&'a [u8]> {
    let start = s.iter().position(|c| !c.is_ascii_whitespace())?;
    let field = &s[start..];
    let end = field.iter().position(u8::is_ascii_whitespace).unwrap_or(field.len());
    *s = &field[end..];
    Some(&field[..end])
}

/// Parse a hex number of at most 8 digits.
pub(crate) fn parse_hex_u32(s: &[u8]) -> Option<u32> {
    if s.is_empty() || s.len() > 8 {
        return None;
    }
    let mut v = 0u32;
    for &c in s {
        v = (v << 4) | hex_val(c)? as u32;
    }
    Some(v)
}

/// Parse `SECONDS[.FRACTION]` (fraction up to 9 digits) into nanoseconds, exactly.
pub(crate) fn parse_decimal_ns(s: &[u8]) -> Option<u64> {
    // One pass over the digits (this runs once per frame of a replayed log).
    const SCALE: [u64; 10] = [1_000_000_000, 100_000_000, 10_000_000, 1_000_000, 100_000, 10_000, 1_000, 100, 10, 1];
    let mut i = 0;
    let mut secs = 0u64;
    while let Some(&c) = s.get(i).filter(|c| c.is_ascii_digit()) {
        if i == 11 {
            return None;
        }
        secs = secs * 10 + (c - b'0') as u64;
        i += 1;
    }
    if i == 0 {
        return None;
    }
    let mut ns = 0u64;
    let mut digits = 0;
    if i < s.len() {
        if s[i] != b'.' {
            return None;
        }
        for &c in &s[i + 1..] {
            if !c.is_ascii_digit() || digits == 9 {
                return None;
            }
            ns = ns * 10 + (c - b'0') as u64;
            digits += 1;
        }
    }
    // 11 digits of seconds can exceed u64 nanoseconds (past the year 2554): refuse
    // rather than wrap into a wrong time.
    secs.checked_mul(1_000_000_000)?.checked_add(ns * SCALE[digits])
}

/// Wall-clock now, nanoseconds since the Unix epoch.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as u64).unwrap_or(0)
}

/// An [`Output`] that keeps everything, for source unit tests.
/// Picks from lists of test pieces: a seeded xorshift, so a failing case repeats.
#[cfg(test)]
pub(crate) struct Pick(pub u64);

#[cfg(test)]
impl Pick {
    /// The next pick below `n`.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        let x = &mut self.0;
        *x ^= *x << 13;
        *x ^= *x >> 7;
        *x ^= *x << 17;
        (*x % n as u64) as usize
    }
}

#[cfg(test)]
#[derive(Debug, Default)]
pub(crate) struct Collect {
    pub buses: Vec<String>,
    pub frames: Vec<(BusId, Frame)>,
    pub lost: u64,
    pub events: Vec<(String, String)>,
}

#[cfg(test)]
impl Output for Collect {
    fn open_bus(&mut self, name: &str) -> BusId {
        match self.buses.iter().position(|b| b == name) {
            Some(i) => i as BusId,
            None => {
                self.buses.push(name.into());
                (self.buses.len() - 1) as BusId
            }
        }
    }
    fn frame(&mut self, bus: BusId, frame: &Frame) {
        self.frames.push((bus, *frame));
    }
    fn lost_upstream(&mut self, _bus: BusId, count: u64) {
        self.lost += count;
    }
    fn event(&mut self, kind: crate::layout::EventKind, _bus: Option<BusId>, text: &str, _count: u64) {
        self.events.push((kind.as_str().into(), text.into()));
    }
    fn flush(&mut self) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn decimal_timestamps_are_exact() {
        assert_eq!(parse_decimal_ns(b"1436509052.249713"), Some(1_436_509_052_249_713_000));
        assert_eq!(parse_decimal_ns(b"0.000000001"), Some(1));
        assert_eq!(parse_decimal_ns(b"12"), Some(12_000_000_000));
        assert_eq!(parse_decimal_ns(b"1.0000000001"), None);
        assert_eq!(parse_decimal_ns(b"1.2x"), None);
        assert_eq!(parse_decimal_ns(b".5"), None);
        assert_eq!(parse_decimal_ns(b"123456789012"), None, "more than 11 integer digits overflows the year 5000");
        // Found by the candump fuzz target: 11 digits that overflow u64 nanoseconds.
        assert_eq!(parse_decimal_ns(b"99999999999.5"), None);
        assert_eq!(parse_decimal_ns(b"18446744073.709551615"), Some(u64::MAX));
        assert_eq!(parse_decimal_ns(b"12."), Some(12_000_000_000), "an empty fraction is zero");
        assert_eq!(parse_decimal_ns(b"1.2.3"), None);
        assert_eq!(parse_decimal_ns(b"7.25"), Some(7_250_000_000));
    }

    /// A text log is read as bytes with bounded lines: a line beyond the limit is an
    /// error naming its line, what came before stays delivered, and bytes that are not
    /// UTF-8 reach the parser (which decides) instead of failing the read.
    #[test]
    fn text_logs_have_bounded_lines() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("x.log");
        let mut text = b"first\n\xFF\xFEsecond\n".to_vec();
        text.extend(std::iter::repeat_n(b'a', MAX_LINE_BYTES + 10));
        text.extend(b"\nnot reached\n");
        std::fs::write(&path, &text).unwrap();
        let mut seen = Vec::new();
        let mut out = Collect::default();
        let err = read_text_log(&path, "test", &mut out, &Shutdown::new(), |line, n, _| {
            seen.push((n, line.to_vec()));
            Ok(Flow::Next)
        })
        .unwrap_err()
        .to_string();
        assert_eq!(seen, [(1, b"first\n".to_vec()), (2, b"\xFF\xFEsecond\n".to_vec())]);
        assert!(err.contains("x.log:3") && err.contains("line longer than 65536 bytes"), "{err}");
        assert_eq!(utf8_line(b"ok\n"), Ok("ok\n"));
        assert!(utf8_line(b"o\xFFk").unwrap_err().contains("byte 2"));
    }

    #[test]
    fn hex_ids() {
        assert_eq!(parse_hex_u32(b"1fFfFfFf"), Some(0x1FFF_FFFF));
        assert_eq!(parse_hex_u32(b"123456789"), None);
        assert_eq!(parse_hex_u32(b"12G"), None);
    }
}
