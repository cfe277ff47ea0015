//! Vector ASC logs (CANoe/CANalyzer, and python-can's `ASCWriter`).
//!
//! Header lines give the number base (`base hex|dec`) and the start of the measurement
//! (`Begin Triggerblock <weekday> <month> <day> <hh:mm:ss.fff> [am|pm] <year>`); event
//! lines are `SECONDS EVENT`, seconds relative to that start. Events read:
//! - `CH  ID[x]  Rx|Tx  d DLC B0 B1 ...` (classic; trailing fields after the data ignored),
//! - `CH  ID[x]  Rx|Tx  r DLC` (remote request),
//! - `CANFD CH Rx|Tx ID[x] [NAME] BRS ESI DLC LEN B0 ...` (FD),
//! - `CH  ErrorFrame` (error frame; ASC does not keep its error class).
//!
//! Other events (statistics, comments, J1939 and so on) are skipped. The start time is
//! read as UTC: ASC stores local time without a zone, so a log written in another zone
//! is shifted by its UTC offset. Channel `N` becomes bus `canN-1`, as python-can does.

use std::path::PathBuf;

use super::{BusMap, End, Flow, Output, Source, hex_val, read_text_log, utf8_line};
use crate::error::Result;
use crate::frame::{Frame, fd_dlc_to_len, flags, len_to_fd_dlc};
use crate::shutdown::Shutdown;

#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
/// A Vector ASC log source.
pub struct AscConfig {
    /// The log.
    pub path: PathBuf,
    /// Record every frame under this bus name instead of `can<N-1>`.
    #[serde(default)]
    pub bus: Option<String>,
    #[serde(default)]
    /// DBC for its buses.
    pub dbc: Option<PathBuf>,
}

/// State carried from the header into the events.
#[derive(Debug, Clone, PartialEq)]
pub struct AscState {
    /// Whether ids and data are hex (`base hex`), from the header.
    pub hex: bool,
    /// Measurement start, ns since the epoch.
    pub start_ns: Option<u64>,
}

impl Default for AscState {
    fn default() -> Self {
        AscState { hex: true, start_ns: None }
    }
}

/// One line's meaning.
#[derive(Debug, PartialEq)]
pub enum AscLine {
    /// A frame on channel `channel` (1-based as in the file).
    Frame {
        /// The channel.
        channel: u32,
        /// The frame.
        frame: Frame,
    },
    /// A line that carries no frame (a comment, a header, an event).
    Skip,
}

const MONTHS: [&str; 12] = ["jan", "feb", "mar", "apr", "may", "jun", "jul", "aug", "sep", "oct", "nov", "dec"];

/// `Mon Dec 14 09:30:05.123 2026` or `Mon Dec 14 09:30:05.123 am 2026`, as UTC.
pub fn parse_date(s: &str) -> Option<u64> {
    let t: Vec<&str> = s.split_whitespace().collect();
    let (month, day, time, rest) = match t.as_slice() {
        [_, month, day, time, rest @ ..] => (month, day, time, rest),
        _ => return None,
    };
    let (ampm, year) = match rest {
        [y] => (None, y),
        [p, y] => (Some(p.to_ascii_lowercase()), y),
        _ => return None,
    };
    let m = MONTHS.iter().position(|n| month.to_ascii_lowercase().starts_with(n))? as u32 + 1;
    let d: u32 = day.parse().ok()?;
    let y: i64 = year.parse().ok()?;
    let mut hms = time.split(':');
    let mut h: u64 = hms.next()?.parse().ok()?;
    let mi: u64 = hms.next()?.parse().ok()?;
    let sec_ns = super::parse_decimal_ns(hms.next()?.as_bytes())?;
    match ampm.as_deref() {
        Some("pm") if h < 12 => h += 12,
        Some("am") if h == 12 => h = 0,
        Some("am") | Some("pm") | None => {}
        Some(_) => return None,
    }
    // Out-of-range fields are not a date (and would overflow the arithmetic below:
    // the ASC fuzz target found a 20-digit hour).
    if !(1970..=9999).contains(&y) || !(1..=31).contains(&d) || h > 23 || mi > 59 || sec_ns >= 61_000_000_000 {
        return None;
    }
    let days = crate::config::days_from_civil(y, m, d);
    let secs = days * 86_400 + (h * 3600 + mi * 60) as i64;
    u64::try_from(secs).ok()?.checked_mul(1_000_000_000)?.checked_add(sec_ns)
}

fn num(s: &str, hex: bool) -> Option<u32> {
    if hex { u32::from_str_radix(s, 16).ok() } else { s.parse().ok() }
}

fn byte(s: &str, hex: bool) -> Option<u8> {
    if hex {
        match s.as_bytes() {
            [a] => hex_val(*a),
            [a, b] => Some(hex_val(*a)? << 4 | hex_val(*b)?),
            _ => None,
        }
    } else {
        s.parse().ok()
    }
}

fn parse_id(s: &str, hex: bool) -> std::result::Result<(u32, bool), String> {
    let (digits, extended) = match s.strip_suffix(['x', 'X']) {
        Some(d) => (d, true),
        None => (s, false),
    };
    let id = num(digits, hex).ok_or_else(|| format!("`{s}` is not a CAN id"))?;
    if id > crate::frame::max_id(extended) {
        return Err(format!("id `{s}` out of range"));
    }
    Ok((id, extended))
}

/// Parse one line, updating `state` from header lines.
pub fn parse_line(line: &str, state: &mut AscState) -> std::result::Result<AscLine, String> {
    let line = line.trim();
    let lower = line.to_ascii_lowercase();
    if line.is_empty() || line.starts_with("//") {
        return Ok(AscLine::Skip);
    }
    if let Some(rest) = lower.strip_prefix("base ") {
        state.hex = rest.starts_with("hex");
        return Ok(AscLine::Skip);
    }
    if lower.starts_with("begin triggerblock") {
        let date = line["begin triggerblock".len()..].trim();
        if !date.is_empty() {
            state.start_ns = Some(parse_date(date).ok_or_else(|| format!("cannot read the date `{date}`"))?);
        }
        return Ok(AscLine::Skip);
    }
    if lower.starts_with("date ") {
        if state.start_ns.is_none() {
            state.start_ns = parse_date(line[5..].trim());
        }
        return Ok(AscLine::Skip);
    }
    let mut tok = line.split_whitespace();
    let Some(t) = tok.next() else { return Ok(AscLine::Skip) };
    let Some(rel_ns) = super::parse_decimal_ns(t.as_bytes()) else {
        // Header lines we do not need (internal events logged, End TriggerBlock, ...).
        return Ok(AscLine::Skip);
    };
    let start = state.start_ns.ok_or("event before any `Begin Triggerblock` date: the log cannot be placed in time")?;
    let time_ns =
        start.checked_add(rel_ns).ok_or_else(|| format!("time {t} s after the log's start is past the year 2554"))?;
    let t: Vec<&str> = tok.collect();
    let hex = state.hex;
    match t.as_slice() {
        [ch, e] if e.eq_ignore_ascii_case("errorframe") => {
            let channel = ch.parse().map_err(|_| format!("`{ch}` is not a channel number"))?;
            Ok(AscLine::Frame { channel, frame: Frame { time_ns, flags: flags::ERROR, ..Frame::default() } })
        }
        [fd, ch, dir, id, rest @ ..] if fd.eq_ignore_ascii_case("canfd") && matches!(*dir, "Rx" | "Tx") => {
            let channel = ch.parse().map_err(|_| format!("`{ch}` is not a channel number"))?;
            let (id, extended) = parse_id(id, hex)?;
            // An optional symbolic name sits between the id and the BRS flag.
            let rest = match rest.first() {
                Some(&"0") | Some(&"1") => rest,
                Some(_) => &rest[1..],
                None => rest,
            };
            let [brs, esi, dlc, len, data @ ..] = rest else { return Err("CAN FD line too short".into()) };
            let dlc =
                u8::from_str_radix(dlc, 16).ok().filter(|d| *d <= 15).ok_or_else(|| format!("`{dlc}` is not a DLC"))?;
            let len: usize = len.parse().map_err(|_| format!("`{len}` is not a data length"))?;
            if len != fd_dlc_to_len(dlc) || data.len() < len {
                return Err(format!("DLC {dlc:X} and length {len} disagree, or fewer than {len} data bytes"));
            }
            let mut f = Frame { time_ns, id, flags: flags::FD, dlc, len: len as u8, ..Frame::default() };
            if extended {
                f.flags |= flags::EXTENDED;
            }
            if *brs == "1" {
                f.flags |= flags::BRS;
            }
            if *esi == "1" {
                f.flags |= flags::ESI;
            }
            for (i, b) in data[..len].iter().enumerate() {
                f.data[i] = byte(b, hex).ok_or_else(|| format!("`{b}` is not a data byte"))?;
            }
            debug_assert_eq!(len_to_fd_dlc(len), Some(dlc));
            Ok(AscLine::Frame { channel, frame: f })
        }
        [ch, id, dir, kind, dlc, data @ ..]
            if ch.parse::<u32>().is_ok() && matches!(*dir, "Rx" | "Tx") && matches!(*kind, "d" | "r") =>
        {
            let channel = ch.parse().unwrap_or(1);
            let (id, extended) = parse_id(id, hex)?;
            let dlc =
                u8::from_str_radix(dlc, 16).ok().filter(|d| *d <= 15).ok_or_else(|| format!("`{dlc}` is not a DLC"))?;
            let mut f = Frame { time_ns, id, dlc, ..Frame::default() };
            if extended {
                f.flags |= flags::EXTENDED;
            }
            if *kind == "r" {
                f.flags |= flags::RTR;
            } else {
                let len = dlc.min(8) as usize;
                if data.len() < len {
                    return Err(format!("DLC {dlc} but {} data bytes", data.len()));
                }
                for (i, b) in data[..len].iter().enumerate() {
                    f.data[i] = byte(b, hex).ok_or_else(|| format!("`{b}` is not a data byte"))?;
                }
                f.len = len as u8;
            }
            Ok(AscLine::Frame { channel, frame: f })
        }
        _ => Ok(AscLine::Skip),
    }
}

#[derive(Debug)]
/// Replays an ASC log.
pub struct AscSource {
    config: AscConfig,
}

impl AscSource {
    /// The source for `config`.
    pub fn new(config: AscConfig) -> Self {
        AscSource { config }
    }
}

impl Source for AscSource {
    fn describe(&self) -> String {
        format!("asc:{}", self.config.path.display())
    }
    fn is_live(&self) -> bool {
        false
    }
    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let mut state = AscState::default();
        let mut buses: BusMap<u32> = BusMap::new(self.config.bus.as_deref(), out);
        read_text_log(&self.config.path, "ASC", out, shutdown, |line, _, out| {
            if let AscLine::Frame { channel, frame } = parse_line(utf8_line(line)?, &mut state)? {
                let bus = buses.bus(&channel, out, |c| (*c, format!("can{}", c.saturating_sub(1))));
                out.frame(bus, &frame);
            }
            Ok(Flow::Next)
        })
    }
}

const WEEKDAYS: [&str; 7] = ["Sun", "Mon", "Tue", "Wed", "Thu", "Fri", "Sat"];
const MONTH_NAMES: [&str; 12] = ["Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec"];

/// `Wed Dec 16 20:46:49.123 2026` (UTC, 24-hour), as CANoe and python-can write it.
pub fn format_date(time_ns: u64) -> String {
    let [y, m, d, hh, mm, ss, ms, wd] = crate::config::utc_fields(time_ns);
    format!("{} {} {d:02} {hh:02}:{mm:02}:{ss:02}.{ms:03} {y}", WEEKDAYS[wd as usize], MONTH_NAMES[m as usize - 1])
}

/// Writes frames as a Vector ASC log (hex base, times absolute from the header's
/// date), which CANoe, python-can and `bellows import` read. The format holds
/// microseconds: frame times are rounded down to them, from a start time of whole
/// milliseconds. Error frames are written as `ErrorFrame`, which has no id or data.
pub struct AscWriter<W: std::io::Write> {
    out: W,
    start_ns: u64,
    line: String,
}

impl<W: std::io::Write> AscWriter<W> {
    /// A log whose measurement starts at `start_ns` (cut to whole milliseconds);
    /// writes the header.
    pub fn new(mut out: W, start_ns: u64) -> std::io::Result<Self> {
        let start_ns = start_ns - start_ns % 1_000_000;
        let date = format_date(start_ns);
        write!(
            out,
            "date {date}\nbase hex  timestamps absolute\ninternal events logged\n// version 9.0.0\n\
             Begin Triggerblock {date}\n   0.000000 Start of measurement\n"
        )?;
        Ok(AscWriter { out, start_ns, line: String::new() })
    }

    /// Write one frame received on `channel` (1-based). A frame before the start is
    /// written at the start.
    pub fn frame(&mut self, channel: u16, f: &Frame) -> std::io::Result<()> {
        use std::fmt::Write;
        let rel = f.time_ns.saturating_sub(self.start_ns);
        let l = &mut self.line;
        l.clear();
        let _ = write!(l, "{:>4}.{:06} ", rel / 1_000_000_000, rel % 1_000_000_000 / 1000);
        let id = if f.is_extended() { format!("{:X}x", f.id) } else { format!("{:X}", f.id) };
        if f.is_error() {
            let _ = write!(l, "{channel} ErrorFrame");
        } else if f.is_fd() {
            let _ = write!(
                l,
                "CANFD {channel:>3} Rx {id:>9} {} {} {:x} {:>2}",
                f.is_brs() as u8,
                f.is_esi() as u8,
                f.dlc,
                f.len
            );
            for b in f.payload() {
                let _ = write!(l, " {b:02X}");
            }
            // Duration, frame length, flags (EDL, BRS, ESI) and the bit timings: not known.
            let fdf = 0x1000 | if f.is_brs() { 0x2000 } else { 0 } | if f.is_esi() { 0x4000 } else { 0 };
            let _ = write!(l, " 0 0 {fdf:x} 0 0 0 0 0");
        } else if f.is_rtr() {
            let _ = write!(l, "{channel} {id:<15} Rx   r {:x}", f.dlc);
        } else {
            let _ = write!(l, "{channel} {id:<15} Rx   d {:x}", f.dlc);
            for b in f.payload() {
                let _ = write!(l, " {b:02X}");
            }
        }
        l.push('\n');
        self.out.write_all(l.as_bytes())
    }

    /// Close the trigger block and hand back the writer.
    pub fn finish(mut self) -> std::io::Result<W> {
        self.out.write_all(b"End TriggerBlock\n")?;
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_as_written_by_python_can_and_canoe() {
        assert_eq!(parse_date("Mon Dec 14 00:00:00.0 2026"), Some(1_797_206_400_000_000_000));
        assert_eq!(
            parse_date("Mon Dec 14 01:02:03.456 pm 2026"),
            Some(1_797_206_400_000_000_000 + (13 * 3600 + 2 * 60 + 3) * 1_000_000_000 + 456_000_000)
        );
        assert_eq!(parse_date("Mon Dec 14 12:00:00.000 am 2026"), Some(1_797_206_400_000_000_000));
        assert_eq!(parse_date("Mon Foo 14 00:00:00.0 2026"), None);
        // Found by the ASC fuzz target: fields that overflowed the arithmetic.
        assert_eq!(parse_date("Mon Dec 14 99999999999999999999:00:00.0 2026"), None);
        assert_eq!(parse_date("Mon Dec 14 10:9999999999999999:00.0 2026"), None);
        assert_eq!(parse_date("Mon Dec 14 10:00:00.0 99999999999999"), None);
    }

    /// Data-driven: lines from python-can's writer and CANoe, with what they must give.
    #[test]
    fn parses_events() {
        let mut st = AscState { hex: true, start_ns: Some(1_000_000_000) };
        let frame = |line: &str, st: &mut AscState| match parse_line(line, st).unwrap() {
            AscLine::Frame { channel, frame } => (channel, frame),
            AscLine::Skip => panic!("skipped {line}"),
        };
        let (ch, f) = frame(" 0.000001 2  1F334455x       Rx   d 3 11 22 33", &mut st);
        assert_eq!(
            (ch, f.id, f.flags, f.dlc, f.payload(), f.time_ns),
            (2, 0x1F334455, flags::EXTENDED, 3, &[0x11u8, 0x22, 0x33][..], 1_000_001_000)
        );
        let (_, f) = frame(" 0.5 1  123             Rx   r 4 ", &mut st);
        assert_eq!((f.flags, f.dlc, f.len), (flags::RTR, 4, 0));
        let (_, f) = frame("   1.000 1  7FF  Tx   d 2 0A 0B  Length = 0 BitCount = 0 ID = 2047", &mut st);
        assert_eq!(f.payload(), &[0x0A, 0x0B]);
        let (_, f) = frame(
            " 0.000005 CANFD   1 Rx   18FF0001x                                   1 1 9 12 A5 A5 A5 A5 A5 A5 A5 A5 A5 A5 A5 A5        0    0     7000        0        0        0        0        0",
            &mut st,
        );
        assert_eq!((f.flags, f.dlc, f.len), (flags::FD | flags::BRS | flags::ESI | flags::EXTENDED, 9, 12));
        let (_, f) = frame(" 0.1 CANFD   1 Rx   123  EngineData  0 0 3  3 11 22 33  0 0 1000 0 0 0 0 0", &mut st);
        assert_eq!((f.flags, f.payload()), (flags::FD, &[0x11u8, 0x22, 0x33][..]));
        let (ch, f) = frame(" 0.000006 1  ErrorFrame", &mut st);
        assert_eq!((ch, f.flags), (1, flags::ERROR));
        for skip in [
            " 0.000000 Start of measurement",
            "internal events logged",
            "End TriggerBlock",
            " 2.0 1  Statistic: D 0 R 0",
        ] {
            assert_eq!(parse_line(skip, &mut st), Ok(AscLine::Skip), "{skip}");
        }
        let mut dec = AscState { hex: false, start_ns: Some(0) };
        let (_, f) = frame(" 0.1 1  291  Rx  d 2 10 255", &mut dec);
        assert_eq!((f.id, f.payload()), (291, &[10u8, 255][..]));
    }

    #[test]
    fn header_sets_base_and_start_and_errors_say_why() {
        let mut st = AscState::default();
        parse_line("base dec  timestamps absolute", &mut st).unwrap();
        parse_line("Begin Triggerblock Mon Dec 14 00:00:00.0 2026", &mut st).unwrap();
        assert_eq!(st, AscState { hex: false, start_ns: Some(1_797_206_400_000_000_000) });
        let mut none = AscState::default();
        assert!(parse_line(" 0.1 1  123 Rx d 1 00", &mut none).unwrap_err().contains("Begin Triggerblock"));
        let mut st = AscState { hex: true, start_ns: Some(0) };
        assert!(parse_line(" 0.1 1  123 Rx d 4 00 11", &mut st).unwrap_err().contains("DLC 4 but 2"));
        assert!(parse_line(" 0.1 1  800 Rx d 1 00", &mut st).unwrap_err().contains("out of range"));
        // Found by the ASC fuzz target: an offset that overflows u64 nanoseconds.
        let mut late = AscState { hex: false, start_ns: Some(1_797_206_400_000_000_000) };
        assert!(parse_line(" 16666666666 1  123 Rx d 1 00", &mut late).unwrap_err().contains("year 2554"));
        assert!(parse_line(" 0.1 CANFD 1 Rx 123 1 0 9 11 00", &mut st).unwrap_err().contains("disagree"));
    }

    /// What the writer writes, the parser reads back: classic, extended, remote, FD
    /// with BRS and ESI, error frames, on two channels; times to the microsecond.
    #[test]
    fn writer_round_trips_through_the_parser() {
        let start = 1_781_600_000_123_456_789u64;
        let mut frames = Vec::new();
        let mut f = Frame { time_ns: start + 1_500_000, id: 0x123, dlc: 8, len: 8, ..Frame::default() };
        f.data[..8].copy_from_slice(&[1, 2, 3, 4, 5, 6, 7, 0xFF]);
        frames.push((1, f));
        let mut x = Frame {
            time_ns: start + 2_000_000_999,
            id: 0x1ABC_DEF0,
            flags: flags::EXTENDED,
            dlc: 3,
            len: 3,
            ..Frame::default()
        };
        x.data[..3].copy_from_slice(&[9, 8, 7]);
        frames.push((2, x));
        frames.push((
            1,
            Frame { time_ns: start + 3_000_000_000, id: 0x7FF, flags: flags::RTR, dlc: 4, ..Frame::default() },
        ));
        let mut fd = Frame {
            time_ns: start + 4_000_000_000,
            id: 0x456,
            flags: flags::FD | flags::BRS | flags::ESI,
            dlc: 13,
            len: 32,
            ..Frame::default()
        };
        for i in 0..32 {
            fd.data[i] = i as u8 * 7;
        }
        frames.push((2, fd));
        frames.push((1, Frame { time_ns: start + 5_000_000_000, flags: flags::ERROR, ..Frame::default() }));
        let mut w = AscWriter::new(Vec::new(), start).unwrap();
        for (ch, f) in &frames {
            w.frame(*ch, f).unwrap();
        }
        let text = String::from_utf8(w.finish().unwrap()).unwrap();
        let mut state = AscState::default();
        let mut back = Vec::new();
        for line in text.lines() {
            if let AscLine::Frame { channel, frame } = parse_line(line, &mut state).unwrap() {
                back.push((channel, frame));
            }
        }
        assert_eq!(back.len(), frames.len(), "{text}");
        for ((ch, want), (gch, got)) in frames.iter().zip(&back) {
            assert_eq!(*ch as u32, *gch, "{text}");
            assert_eq!(got.time_ns, want.time_ns - want.time_ns % 1000, "{text}");
            assert_eq!(
                (got.id, got.flags, got.dlc, got.payload()),
                (want.id, want.flags, want.dlc, want.payload()),
                "{text}"
            );
        }
        assert!(text.starts_with("date Tue Jun 16 08:53:20.123 2026\n"), "{text}");
    }
}
