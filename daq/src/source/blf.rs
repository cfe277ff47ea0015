//! Vector BLF (binary logging format) files, as CANoe/CANalyzer and python-can write
//! them.
//!
//! Layout: a `LOGG` file header (its size in its second field; the measurement start as
//! a Windows SYSTEMTIME, read as UTC), then `LOBJ` objects, each padded to 4 bytes. CAN
//! objects normally sit inside `LOG_CONTAINER` objects (type 10), zlib-compressed or
//! stored; the containers' contents form one stream in which an object may continue
//! from one container into the next. Objects read: `CAN_MESSAGE` (1) and `CAN_MESSAGE2`
//! (86), `CAN_FD_MESSAGE` (100), `CAN_FD_MESSAGE_64` (101), `CAN_ERROR_EXT` (73); others
//! are skipped. Object times are 10 µs or 1 ns units after the start.
//!
//! Every size read from the file is checked against what is there and against fixed
//! bounds, so a damaged file cannot make us allocate without limit. A truncated file
//! gives every whole object before the cut (a cut zlib container is decompressed as far
//! as it goes) and then an error with the byte offset.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::PathBuf;

use super::{BusMap, End, Output, Source};
use crate::error::{DaqError, Result};
use crate::frame::{Frame, flags, len_to_fd_dlc};
use crate::shutdown::Shutdown;

#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
/// A Vector BLF log source.
pub struct BlfConfig {
    /// The log.
    pub path: PathBuf,
    /// Record every frame under this bus name instead of `can<N-1>`.
    #[serde(default)]
    pub bus: Option<String>,
    #[serde(default)]
    /// DBC for its buses.
    pub dbc: Option<PathBuf>,
}

/// Largest object or container we accept (real containers are about 128 KiB).
const MAX_OBJECT: u32 = 64 << 20;
const LOG_CONTAINER: u32 = 10;

fn u16_at(b: &[u8], i: usize) -> u16 {
    u16::from_le_bytes([b[i], b[i + 1]])
}
fn u32_at(b: &[u8], i: usize) -> u32 {
    u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"))
}
fn u64_at(b: &[u8], i: usize) -> u64 {
    u64::from_le_bytes(b[i..i + 8].try_into().expect("8 bytes"))
}

/// The measurement start from the header's SYSTEMTIME (year, month, weekday, day,
/// hour, minute, second, millisecond), as UTC.
fn systemtime_ns(b: &[u8]) -> Option<u64> {
    let f = |i: usize| u16_at(b, 2 * i) as u64;
    let (y, mo, d, h, mi, s, ms) = (f(0), f(1), f(3), f(4), f(5), f(6), f(7));
    // Years past 2554 overflow u64 nanoseconds (the BLF fuzz target found year 65535).
    if !(1970..=2500).contains(&y)
        || !(1..=12).contains(&mo)
        || !(1..=31).contains(&d)
        || h > 23
        || mi > 59
        || s > 60
        || ms > 999
    {
        return None;
    }
    let days = crate::config::days_from_civil(y as i64, mo as u32, d as u32);
    let secs = u64::try_from(days * 86_400).ok()? + h * 3600 + mi * 60 + s;
    secs.checked_mul(1_000_000_000)?.checked_add(ms * 1_000_000)
}

/// A CAN object decoded: (1-based channel, frame).
pub fn decode_object(obj_type: u32, body: &[u8], time_ns: u64) -> Option<(u16, Frame)> {
    let mut f = Frame { time_ns, ..Frame::default() };
    let id_flags = |f: &mut Frame, raw: u32| {
        f.id = raw & 0x1FFF_FFFF;
        if raw & 0x8000_0000 != 0 {
            f.flags |= flags::EXTENDED;
        }
    };
    match obj_type {
        1 | 86 if body.len() >= 16 => {
            let (ch, fl, dlc) = (u16_at(body, 0), body[2], body[3]);
            id_flags(&mut f, u32_at(body, 4));
            f.dlc = dlc.min(15);
            if fl & 0x80 != 0 {
                f.flags |= flags::RTR;
            } else {
                f.len = dlc.min(8);
                f.data[..f.len as usize].copy_from_slice(&body[8..8 + f.len as usize]);
            }
            Some((ch, f))
        }
        100 if body.len() >= 84 => {
            let (ch, fl, dlc) = (u16_at(body, 0), body[2], body[3]);
            id_flags(&mut f, u32_at(body, 4));
            let (fd_flags, valid) = (body[13], body[14] as usize);
            if fd_flags & 1 != 0 {
                f.flags |= flags::FD;
                f.flags |=
                    if fd_flags & 2 != 0 { flags::BRS } else { 0 } | if fd_flags & 4 != 0 { flags::ESI } else { 0 };
                let len = valid.min(64);
                f.dlc = len_to_fd_dlc(len).unwrap_or(dlc.min(15));
                f.len = len as u8;
            } else if fl & 0x80 != 0 {
                f.flags |= flags::RTR;
                f.dlc = dlc.min(15);
            } else {
                f.dlc = dlc.min(15);
                f.len = valid.min(8) as u8;
            }
            f.data[..f.len as usize].copy_from_slice(&body[20..20 + f.len as usize]);
            Some((ch, f))
        }
        101 if body.len() >= 40 => {
            let (ch, dlc, valid) = (body[0] as u16, body[1], body[2] as usize);
            id_flags(&mut f, u32_at(body, 4));
            let fl = u32_at(body, 12);
            if fl & 0x1000 != 0 {
                f.flags |= flags::FD;
                f.flags |=
                    if fl & 0x2000 != 0 { flags::BRS } else { 0 } | if fl & 0x4000 != 0 { flags::ESI } else { 0 };
                f.dlc = dlc.min(15);
                f.len = valid.min(64) as u8;
            } else if fl & 0x10 != 0 {
                f.flags |= flags::RTR;
                f.dlc = dlc.min(15);
            } else {
                f.dlc = dlc.min(15);
                f.len = valid.min(8) as u8;
            }
            // Data follows the fixed part; bytes the object does not hold are zero, as
            // CANoe and python-can pad them. (An extension block, when present, follows
            // the data; a writer that claims more valid bytes than it stored before the
            // extension would have extension bytes read as data here.)
            let avail = body.len().saturating_sub(40).min(f.len as usize);
            f.data[..avail].copy_from_slice(&body[40..40 + avail]);
            Some((ch, f))
        }
        73 if body.len() >= 32 => {
            let (ch, dlc) = (u16_at(body, 0), body[10]);
            f.flags = flags::ERROR;
            f.id = u32_at(body, 16) & 0x1FFF_FFFF;
            f.dlc = dlc.min(8);
            f.len = f.dlc;
            f.data[..f.len as usize].copy_from_slice(&body[24..24 + f.len as usize]);
            Some((ch, f))
        }
        _ => None,
    }
}

/// The inner object stream, parsed as container payloads arrive.
#[derive(Default)]
struct Inner {
    buf: Vec<u8>,
}

impl Inner {
    /// Parse every whole object in the buffer; keep the rest for the next container.
    fn drain(&mut self, start_ns: u64, mut emit: impl FnMut(u16, Frame)) -> std::result::Result<(), String> {
        let mut pos = 0;
        loop {
            // Objects are padded: find the next signature within 8 bytes.
            let window = &self.buf[pos..self.buf.len().min(pos + 8 + 4)];
            let Some(skip) = window.windows(4).position(|w| w == b"LOBJ") else {
                if self.buf.len() - pos >= 12 {
                    return Err("inside a container: no object where one should start".into());
                }
                break;
            };
            let at = pos + skip;
            if self.buf.len() - at < 16 {
                pos = at;
                break;
            }
            let (hsize, hver, osize, otype) = (
                u16_at(&self.buf, at + 4) as usize,
                u16_at(&self.buf, at + 6),
                u32_at(&self.buf, at + 8),
                u32_at(&self.buf, at + 12),
            );
            if osize > MAX_OBJECT || (osize as usize) < hsize || hsize < 16 {
                return Err(format!("object of {osize} bytes with a {hsize}-byte header"));
            }
            if self.buf.len() - at < osize as usize {
                pos = at;
                break;
            }
            let obj = &self.buf[at..at + osize as usize];
            let (flags_, ts) = match hver {
                1 if obj.len() >= 32 => (u32_at(obj, 16), u64_at(obj, 24)),
                2 if obj.len() >= 40 => (u32_at(obj, 16), u64_at(obj, 24)),
                _ => (0, 0),
            };
            if matches!(hver, 1 | 2) {
                let rel = if flags_ == 1 { ts.saturating_mul(10_000) } else { ts };
                if let Some((ch, f)) = decode_object(otype, &obj[hsize.min(obj.len())..], start_ns.saturating_add(rel))
                {
                    emit(ch, f);
                }
            }
            pos = at + osize as usize;
        }
        self.buf.drain(..pos);
        Ok(())
    }
}

#[derive(Debug)]
/// Replays a BLF log.
pub struct BlfSource {
    config: BlfConfig,
}

impl BlfSource {
    /// The source for `config`.
    pub fn new(config: BlfConfig) -> Self {
        BlfSource { config }
    }
}

impl Source for BlfSource {
    fn describe(&self) -> String {
        format!("blf:{}", self.config.path.display())
    }
    fn is_live(&self) -> bool {
        false
    }
    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let path = &self.config.path;
        let file = File::open(path).map_err(|e| DaqError::io(path, "cannot open BLF log", e))?;
        read(&self.config, BufReader::with_capacity(1 << 20, file), out, shutdown)
    }
}

/// Read a BLF stream (named by `config.path` in errors) and push its frames: the
/// parser apart from the file, so the fuzz target drives it from memory.
pub fn read(config: &BlfConfig, mut r: impl Read, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
    let path = config.path.clone();
    let bad = |offset: u64, message: String| DaqError::BadLog { path: path.clone(), format: "BLF", offset, message };
    let mut head = [0u8; 144];
    r.read_exact(&mut head).map_err(|_| bad(0, "shorter than a BLF file header".into()))?;
    if &head[..4] != b"LOGG" {
        return Err(bad(0, "does not start with `LOGG`: not a BLF file".into()));
    }
    let hsize = u32_at(&head, 4) as usize;
    if !(144..=4096).contains(&hsize) {
        return Err(bad(4, format!("file header of {hsize} bytes")));
    }
    let start_ns =
        systemtime_ns(&head[40..56]).ok_or_else(|| bad(40, "measurement start is not a valid date".into()))?;
    std::io::copy(&mut (&mut r).take((hsize - 144) as u64), &mut std::io::sink())
        .map_err(|e| DaqError::io(&path, "cannot read BLF log", e))?;
    let mut offset = hsize as u64;
    let mut buses: BusMap<u16> = BusMap::new(config.bus.as_deref(), out);
    let mut inner = Inner::default();
    let mut objects = 0u64;
    let mut emit = |ch: u16, f: Frame, out: &mut dyn Output| {
        let bus = buses.bus(&ch, out, |c| (*c, format!("can{}", c.saturating_sub(1))));
        out.frame(bus, &f);
    };
    loop {
        objects += 1;
        if objects.is_multiple_of(256) && shutdown.requested() {
            out.flush();
            return Ok(End::Shutdown);
        }
        let mut h = [0u8; 16];
        match r.read(&mut h[..1]).map_err(|e| DaqError::io(&path, "cannot read BLF log", e))? {
            0 => {
                out.flush();
                return Ok(End::Exhausted);
            }
            _ => r.read_exact(&mut h[1..]).map_err(|_| bad(offset, "file ends inside an object header".into()))?,
        }
        if &h[..4] != b"LOBJ" {
            return Err(bad(offset, "no object signature `LOBJ` here".into()));
        }
        let (hs, osize, otype) = (u16_at(&h, 4) as u32, u32_at(&h, 8), u32_at(&h, 12));
        if !(16..=MAX_OBJECT).contains(&osize) || osize < hs {
            return Err(bad(offset, format!("object claims {osize} bytes")));
        }
        let mut body = vec![0u8; osize as usize - 16];
        let got = read_up_to(&mut r, &mut body).map_err(|e| DaqError::io(&path, "cannot read BLF log", e))?;
        let truncated = got < body.len();
        body.truncate(got);
        if otype == LOG_CONTAINER && body.len() >= 16 {
            let (method, size) = (u16_at(&body, 0), u32_at(&body, 8));
            let payload = &body[16..];
            match method {
                0 => inner.buf.extend_from_slice(payload),
                2 => {
                    if size > MAX_OBJECT {
                        return Err(bad(offset, format!("container inflates to {size} bytes")));
                    }
                    let before = inner.buf.len();
                    let mut z = flate2::read::ZlibDecoder::new(payload).take(size as u64);
                    let res = z.read_to_end(&mut inner.buf);
                    if res.is_err() && !truncated {
                        inner.buf.truncate(before);
                        return Err(bad(offset, "container does not inflate (damaged zlib data)".into()));
                    }
                }
                m => tracing::warn!(
                    "{}: container at byte {offset} has unknown compression {m}; skipped",
                    path.display()
                ),
            }
            inner.drain(start_ns, |ch, f| emit(ch, f, out)).map_err(|m| bad(offset, m))?;
        } else if !truncated {
            // A CAN object outside any container (allowed, though rare).
            let hv = u16_at(&h, 6);
            let ts = if body.len() >= 16 { u64_at(&body, 8) } else { 0 };
            let fl = if body.len() >= 4 { u32_at(&body, 0) } else { 0 };
            let rel = if fl == 1 { ts.saturating_mul(10_000) } else { ts };
            if matches!(hv, 1 | 2)
                && (hs as usize) >= 16
                && body.len() + 16 >= hs as usize
                && let Some((ch, f)) = decode_object(otype, &body[hs as usize - 16..], start_ns.saturating_add(rel))
            {
                emit(ch, f, out);
            }
        }
        if truncated {
            out.flush();
            return Err(bad(
                offset,
                format!("file ends inside a {}-byte object (frames before it were imported)", osize),
            ));
        }
        // Skip padding to 4 bytes.
        let pad = (osize % 4) as usize;
        let mut p = [0u8; 4];
        let _ = read_up_to(&mut r, &mut p[..pad]);
        offset += osize as u64 + pad as u64;
    }
}

fn read_up_to(r: &mut impl Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut n = 0;
    while n < buf.len() {
        match r.read(&mut buf[n..])? {
            0 => break,
            k => n += k,
        }
    }
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn systemtime_is_utc() {
        let mut b = [0u8; 16];
        for (i, v) in [2026u16, 12, 1, 14, 0, 0, 1, 500].iter().enumerate() {
            b[2 * i..2 * i + 2].copy_from_slice(&v.to_le_bytes());
        }
        assert_eq!(systemtime_ns(&b), Some(1_797_206_401_500_000_000));
        b[2] = 13;
        assert_eq!(systemtime_ns(&b), None);
        // Found by the BLF fuzz target: year 65535 overflowed the nanoseconds.
        b[2] = 12;
        b[0..2].copy_from_slice(&65535u16.to_le_bytes());
        assert_eq!(systemtime_ns(&b), None);
    }

    #[test]
    fn can_objects_decode() {
        // CAN_MESSAGE: channel 2, remote flag clear, dlc 3, extended id, data.
        let mut m = vec![0u8; 16];
        m[0] = 2;
        m[3] = 3;
        m[4..8].copy_from_slice(&(0x1234_5678u32 | 0x8000_0000).to_le_bytes());
        m[8..11].copy_from_slice(&[1, 2, 3]);
        let (ch, f) = decode_object(1, &m, 7).unwrap();
        assert_eq!(
            (ch, f.id, f.flags, f.dlc, f.payload(), f.time_ns),
            (2, 0x1234_5678, flags::EXTENDED, 3, &[1u8, 2, 3][..], 7)
        );
        m[2] = 0x80;
        assert_eq!(decode_object(1, &m, 0).unwrap().1.flags, flags::EXTENDED | flags::RTR);
        // CAN_FD_MESSAGE_64 with BRS, 12 bytes.
        let mut fd = vec![0u8; 40 + 12];
        fd[0] = 1;
        fd[1] = 9;
        fd[2] = 12;
        fd[4..8].copy_from_slice(&0x123u32.to_le_bytes());
        fd[12..16].copy_from_slice(&0x3000u32.to_le_bytes());
        fd[40..52].copy_from_slice(&[0xA5; 12]);
        let (_, f) = decode_object(101, &fd, 0).unwrap();
        assert_eq!((f.flags, f.dlc, f.len, f.payload()), (flags::FD | flags::BRS, 9, 12, &[0xA5u8; 12][..]));
        assert!(decode_object(1, &m[..10], 0).is_none(), "too short is skipped, not read past");
        assert!(decode_object(999, &m, 0).is_none());
    }
}
