//! PEAK-System TRC trace files (PCAN-View, PCAN-Explorer, PCAN-Basic's tracer, and
//! python-can's `TRCWriter`), versions 1.0 to 2.1, read by the columns of PEAK's TRC
//! format description.
//!
//! Header lines start with `;`: `$FILEVERSION=x.y` (none in version 1.0), `$STARTTIME`
//! (days since 1899-12-30 as a decimal, the start of the trace, read as UTC: PEAK
//! writes local time without a zone) and, from 2.0, `$COLUMNS` naming the columns of
//! every line. Times are offsets from the start in milliseconds; a 1.0 file has no
//! start, so its times are from the start of the trace (as python-can reads them).
//!
//! | version | line |
//! |---|---|
//! | 1.0 | `N) OFFSET ID DLC DATA...`, `RTR` or `ERROR ...` for the data |
//! | 1.1 | `N) OFFSET TYPE ID DLC DATA...`, TYPE `Rx`, `Tx`, `Warng` |
//! | 1.2 | `N) OFFSET BUS TYPE ID DLC DATA...` |
//! | 1.3 | `N) OFFSET BUS TYPE ID RESERVED DLC DATA...` |
//! | 2.0, 2.1 | the `$COLUMNS`: N number, O offset, T type, B bus, I id, d direction, R reserved, L DLC, l length, D data |
//!
//! Types of 2.x: `DT` a CAN frame, `FD` a CAN FD frame, `FB` with bit-rate switch, `FE`
//! with the error-state indicator, `BI` with both, `RR` a remote request, `ER` an error
//! frame (TRC keeps no SocketCAN error class), `ST` the controller's state, `EC` an
//! error-counter change, `EV` a user's event; an id of more than 4 hex digits is a
//! 29-bit one (PEAK writes 8, python-can 7). Bus N becomes `canN-1`, as ASC channel N
//! does. State, error-counter and warning lines (`Warng`, id `FFFFFFFF`) are bus-status
//! events; a line of another type is skipped with an event, and the reader goes on.

use crate::{BusMap, End, Format, Input, Result, Sink, Skipped, parse_decimal_ns, read_text_log, utf8_line};
use recording::frame::{Frame, MAX_DATA_LEN, fd_dlc_to_len, flags, len_to_fd_dlc, max_id};
use recording::layout::EventKind;
use recording::shutdown::Shutdown;

/// PEAK TRC.
pub static FORMAT: Format = Format {
    name: "trc",
    aliases: &["peak"],
    extensions: &["trc"],
    about: "PEAK-System trace (PCAN-View, PCAN-Explorer, python-can), versions 1.0 to 2.1",
    read,
    probe: None,
    gzip: true,
};

/// What the header says.
#[derive(Debug, Clone, PartialEq)]
pub struct TrcState {
    /// `$FILEVERSION` times ten (10 for 1.0, 21 for 2.1).
    pub version: u32,
    /// `$STARTTIME`, ns since the epoch; 0 for a 1.0 file (times from the start).
    pub start_ns: u64,
    /// The column letters of a 2.x line, in order.
    pub columns: Vec<char>,
    /// A data line has been read (the header is over).
    pub body: bool,
}

impl Default for TrcState {
    fn default() -> Self {
        TrcState { version: 10, start_ns: 0, columns: DEFAULT_COLUMNS.chars().collect(), body: false }
    }
}

/// The columns of a 2.x file that names none (PEAK's own default).
const DEFAULT_COLUMNS: &str = "NOTBIdRLD";

/// One line's meaning.
#[derive(Debug, PartialEq)]
pub enum TrcLine {
    /// A frame on bus `bus` (1-based as in the file).
    Frame {
        /// The bus.
        bus: u32,
        /// The frame.
        frame: Frame,
    },
    /// The controller's state, an error-counter change, a warning or a user's event.
    Status {
        /// The bus.
        bus: u32,
        /// The line's fields after the time.
        text: String,
    },
    /// A line of a type this reader does not read: the type, for the skipped event.
    Unknown(String),
    /// A comment or header line.
    Skip,
}

/// `$STARTTIME`: days since 1899-12-30 (the OLE date), exactly, to the microsecond as
/// python-can reads it.
pub fn parse_start(s: &str) -> Option<u64> {
    let (int, frac) = s.trim().split_once('.').unwrap_or((s.trim(), ""));
    let days: u64 = int.parse().ok()?;
    if frac.len() > 18 || !frac.bytes().all(|c| c.is_ascii_digit()) {
        return None;
    }
    // 1970-01-01 is day 25569 of the OLE calendar.
    let days_since_epoch = days.checked_sub(25_569)?;
    let day_us: u128 = 86_400_000_000;
    let frac_us = if frac.is_empty() {
        0
    } else {
        let num: u128 = frac.parse().ok()?;
        let den = 10u128.pow(frac.len() as u32);
        (num * day_us * 2 + den) / (2 * den)
    };
    let us = u128::from(days_since_epoch) * day_us + frac_us;
    u64::try_from(us.checked_mul(1000)?).ok()
}

/// A time offset in milliseconds (up to 6 decimals) as ns.
fn offset_ns(s: &str) -> std::result::Result<u64, String> {
    let bad = || format!("`{s}` is not a time offset in milliseconds");
    let (int, frac) = s.split_once('.').unwrap_or((s, ""));
    if frac.len() > 6 || int.is_empty() {
        return Err(bad());
    }
    let v = parse_decimal_ns(format!("{int}.{frac}").as_bytes()).ok_or_else(bad)?;
    Ok(v / 1000)
}

fn hex_id(s: &str) -> std::result::Result<(u32, bool), String> {
    let id = u32::from_str_radix(s, 16).map_err(|_| format!("`{s}` is not a CAN id"))?;
    let extended = s.len() > 4;
    if id > max_id(extended) {
        return Err(format!("id `{s}` does not fit {} bits", if extended { 29 } else { 11 }));
    }
    Ok((id, extended))
}

fn data_into(f: &mut Frame, bytes: &[&str], len: usize) -> std::result::Result<(), String> {
    if bytes.len() < len {
        return Err(format!("{len} data bytes expected, {} found", bytes.len()));
    }
    for (i, b) in bytes[..len].iter().enumerate() {
        f.data[i] = match b.len() {
            1 | 2 => u8::from_str_radix(b, 16).map_err(|_| format!("`{b}` is not a data byte"))?,
            _ => return Err(format!("`{b}` is not a data byte")),
        };
    }
    f.len = len as u8;
    Ok(())
}

/// A 1.x line after the time: `[BUS] [TYPE] ID [RESERVED] DLC DATA...`.
fn v1_line(version: u32, fields: &[&str], time_ns: u64) -> std::result::Result<TrcLine, String> {
    let (bus, rest) = match version {
        12 | 13 => {
            let [b, rest @ ..] = fields else { return Err("line too short".into()) };
            (b.parse::<u32>().map_err(|_| format!("`{b}` is not a bus number"))?, rest)
        }
        _ => (1, fields),
    };
    let (kind, rest) = match version {
        10 => ("Rx", rest),
        _ => {
            let [k, rest @ ..] = rest else { return Err("line too short".into()) };
            (*k, rest)
        }
    };
    let [id, rest @ ..] = rest else { return Err("line too short".into()) };
    let rest = if version == 13 { rest.get(1..).unwrap_or(&[]) } else { rest };
    let [dlc, data @ ..] = rest else { return Err("no DLC".into()) };
    if id.eq_ignore_ascii_case("FFFFFFFF") || kind.eq_ignore_ascii_case("warng") {
        return Ok(TrcLine::Status { bus, text: fields.join(" ") });
    }
    if !matches!(kind, "Rx" | "Tx") {
        return Ok(TrcLine::Unknown(kind.to_string()));
    }
    let dlc: u8 = dlc.parse().ok().filter(|d| *d <= 15).ok_or_else(|| format!("`{dlc}` is not a DLC"))?;
    let mut f = Frame { time_ns, dlc, ..Frame::default() };
    match data.first() {
        Some(&"RTR") => {
            let (id, extended) = hex_id(id)?;
            f.id = id;
            f.flags = flags::RTR | if extended { flags::EXTENDED } else { 0 };
        }
        // An error frame (1.0): its id and bytes are PEAK's error details, which
        // SocketCAN's error classes do not name.
        Some(&"ERROR") => {
            f = Frame { time_ns, flags: flags::ERROR, ..Frame::default() };
        }
        _ => {
            let (id, extended) = hex_id(id)?;
            f.id = id;
            if extended {
                f.flags |= flags::EXTENDED;
            }
            data_into(&mut f, data, usize::from(dlc.min(8)))?;
        }
    }
    Ok(TrcLine::Frame { bus, frame: f })
}

/// A 2.x line by its columns.
fn v2_line(columns: &[char], fields: &[&str], time_ns: u64) -> std::result::Result<TrcLine, String> {
    let col = |c: char| columns.iter().position(|&k| k == c).and_then(|i| fields.get(i).copied());
    let kind = col('T').ok_or("no type column (T)")?;
    let bus = match col('B') {
        Some(b) => b.parse::<u32>().map_err(|_| format!("`{b}` is not a bus number"))?,
        None => 1,
    };
    // Everything from the data column on is data.
    let data: Vec<&str> = match columns.iter().position(|&k| k == 'D') {
        Some(i) => fields.get(i..).map(<[&str]>::to_vec).unwrap_or_default(),
        None => Vec::new(),
    };
    let (fd, brs, esi) = match kind {
        "DT" | "RR" | "ER" => (false, false, false),
        "FD" => (true, false, false),
        "FB" => (true, true, false),
        "FE" => (true, false, true),
        "BI" => (true, true, true),
        "ST" | "EC" | "EV" => {
            let after_time = columns.iter().position(|&k| k == 'T').unwrap_or(0);
            return Ok(TrcLine::Status { bus, text: fields[after_time.min(fields.len())..].join(" ") });
        }
        other => return Ok(TrcLine::Unknown(other.to_string())),
    };
    if kind == "ER" {
        return Ok(TrcLine::Frame { bus, frame: Frame { time_ns, flags: flags::ERROR, ..Frame::default() } });
    }
    let id = col('I').ok_or("no id column (I)")?;
    let (id, extended) = hex_id(id)?;
    let mut f = Frame { time_ns, id, ..Frame::default() };
    if extended {
        f.flags |= flags::EXTENDED;
    }
    // The DLC (L, 0 to 15) or the data length (l, bytes); one of them is given.
    let (dlc, len) = match (col('L'), col('l')) {
        (Some(l), _) => {
            let d: u8 = l.parse().ok().filter(|d| *d <= 15).ok_or_else(|| format!("`{l}` is not a DLC"))?;
            (d, if fd { fd_dlc_to_len(d) } else { usize::from(d.min(8)) })
        }
        (None, Some(l)) => {
            let n: usize =
                l.parse().ok().filter(|n| *n <= MAX_DATA_LEN).ok_or_else(|| format!("`{l}` is not a length"))?;
            let d = if fd {
                len_to_fd_dlc(n).ok_or_else(|| format!("{n} bytes is not a CAN FD length"))?
            } else if n <= 8 {
                n as u8
            } else {
                return Err(format!("{n} bytes in a classic frame"));
            };
            (d, n)
        }
        (None, None) => return Err("no DLC or length column (L or l)".into()),
    };
    f.dlc = dlc;
    if kind == "RR" {
        f.flags |= flags::RTR;
        return Ok(TrcLine::Frame { bus, frame: f });
    }
    if fd {
        f.flags |= flags::FD | if brs { flags::BRS } else { 0 } | if esi { flags::ESI } else { 0 };
    }
    data_into(&mut f, &data, len)?;
    Ok(TrcLine::Frame { bus, frame: f })
}

/// Parse one line, updating `state` from header lines.
pub fn parse_line(line: &str, state: &mut TrcState) -> std::result::Result<TrcLine, String> {
    let line = line.trim();
    if line.is_empty() {
        return Ok(TrcLine::Skip);
    }
    if let Some(comment) = line.strip_prefix(';') {
        if state.body {
            return Ok(TrcLine::Skip);
        }
        let (key, value) = comment.trim().split_once('=').unwrap_or((comment.trim(), ""));
        match key.trim() {
            "$FILEVERSION" => {
                let (major, minor) = value.trim().split_once('.').ok_or_else(|| format!("version `{value}`"))?;
                // Digits only: `4294967295.0` is refused, not multiplied past u32.
                let v = major
                    .parse::<u32>()
                    .ok()
                    .zip(minor.parse::<u32>().ok())
                    .and_then(|(a, b)| a.checked_mul(10)?.checked_add(b));
                state.version = v
                    .filter(|v| matches!(v, 10..=13 | 20 | 21))
                    .ok_or_else(|| format!("file version `{}` (read: 1.0 to 1.3, 2.0, 2.1)", value.trim()))?;
            }
            "$STARTTIME" => {
                state.start_ns = parse_start(value).ok_or_else(|| format!("start time `{}`", value.trim()))?;
            }
            "$COLUMNS" => {
                state.columns = value.split(',').filter_map(|c| c.trim().chars().next()).collect();
                if !state.columns.contains(&'T') || !state.columns.contains(&'O') {
                    return Err(format!("columns `{value}` lack the type (T) or the time (O)"));
                }
            }
            _ => {}
        }
        return Ok(TrcLine::Skip);
    }
    state.body = true;
    let fields: Vec<&str> = line.split_whitespace().collect();
    if state.version >= 20 {
        let at = state.columns.iter().position(|&c| c == 'O').unwrap_or(1);
        let o = fields.get(at).ok_or("line too short for its columns")?;
        let time_ns = state.start_ns.checked_add(offset_ns(o)?).ok_or("time past the year 2554")?;
        return v2_line(&state.columns, &fields, time_ns);
    }
    // 1.x: `N)` then the offset.
    let [n, o, rest @ ..] = fields.as_slice() else { return Err("line too short".into()) };
    if !n.ends_with(')') {
        return Err(format!("`{n}` is not a message number `N)`"));
    }
    let time_ns = state.start_ns.checked_add(offset_ns(o)?).ok_or("time past the year 2554")?;
    v1_line(state.version, rest, time_ns)
}

/// Read a TRC file, each frame onto bus `can<N-1>` of its bus `N` (or `input.bus`).
pub fn read(input: &mut Input, out: &mut dyn Sink, shutdown: &Shutdown) -> Result<End> {
    let mut state = TrcState::default();
    let mut buses: BusMap<u32> = BusMap::new(input.bus.as_deref(), out);
    let mut skipped = Skipped::new("TRC");
    let end = read_text_log(input, "TRC", out, shutdown, |line, n, out| {
        match parse_line(utf8_line(line)?, &mut state)? {
            TrcLine::Frame { bus, frame } => {
                let b = buses.bus(&bus, out, |c| (*c, format!("can{}", c.saturating_sub(1))));
                out.frame(b, &frame);
            }
            TrcLine::Status { bus, text } => {
                let b = buses.bus(&bus, out, |c| (*c, format!("can{}", c.saturating_sub(1))));
                out.event(EventKind::BusStatus, Some(b), &format!("TRC line {n}: {text}"), 0);
            }
            TrcLine::Unknown(kind) => skipped.line(out, n, &kind, line),
            TrcLine::Skip => {}
        }
        Ok(())
    });
    skipped.finish(out);
    end
}

#[cfg(test)]
mod tests {
    use super::*;

    /// 2021-12-18 14:28:07.062001 UTC, python-can's test files' start (PEAK's
    /// converter writes it as `14:28:07.062.001` in their header comment).
    const START: u64 = 1_639_837_687_062_001_000;

    fn lines(text: &str) -> (TrcState, Vec<TrcLine>) {
        let mut st = TrcState::default();
        let out = text.lines().map(|l| parse_line(l, &mut st).unwrap()).filter(|l| *l != TrcLine::Skip).collect();
        (st, out)
    }

    fn frame(l: &TrcLine) -> (u32, Frame) {
        match l {
            TrcLine::Frame { bus, frame } => (*bus, *frame),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn start_times_are_ole_dates() {
        // python-can's test files: 44548.6028595139 = 2021-12-18 14:28:07.062001 UTC.
        assert_eq!(parse_start("44548.6028595139"), Some(START));
        assert_eq!(parse_start("25569"), Some(0));
        assert_eq!(parse_start("25569.5"), Some(43_200_000_000_000));
        assert_eq!(parse_start("1000"), None, "before 1970");
        assert_eq!(parse_start("x"), None);
        assert_eq!(offset_ns("17535.4").unwrap(), 17_535_400_000);
        assert_eq!(offset_ns("0.000001").unwrap(), 1);
        assert!(offset_ns("1.0000001").is_err());
    }

    /// The lines of each version as PEAK's examples and python-can's writer make them.
    #[test]
    fn every_version() {
        let (_, v) = lines(
            ";##\n     1)     17535  00000100  8  00 00 00 00 00 00 00 01\n     2)     17540  FFFFFFFF  4  00 00 00 08 -- -- -- -- BUSHEAVY\n    12)     48937      0704  1  RTR\n     3) 1842 0008 4 ERROR 00 19 08 08\n",
        );
        let (b, f) = frame(&v[0]);
        assert_eq!((b, f.id, f.flags, f.time_ns, f.data[7]), (1, 0x100, flags::EXTENDED, 17_535_000_000, 1));
        assert!(matches!(&v[1], TrcLine::Status { bus: 1, text } if text.contains("BUSHEAVY")));
        let (_, f) = frame(&v[2]);
        assert_eq!((f.id, f.flags, f.dlc, f.len), (0x704, flags::RTR, 1, 0));
        assert!(frame(&v[3]).1.is_error());

        let (_, v) = lines(
            ";$FILEVERSION=1.1\n;$STARTTIME=44548.6028595139\n     1)     17535.4  Tx     00000100  8  00 00 00 00 00 00 00 00 \n     2)     17540.3  Warng  FFFFFFFF  4  00 00 00 08  BUSHEAVY \n",
        );
        assert_eq!(frame(&v[0]).1.time_ns, START + 17_535_400_000);
        assert!(matches!(v[1], TrcLine::Status { .. }));

        let (_, v) =
            lines(";$FILEVERSION=1.2\n;$STARTTIME=44548.6028595139\n     1)     17535.4 2  Rx     0123  3  0A 0B 0C\n");
        let (b, f) = frame(&v[0]);
        assert_eq!((b, f.id, f.payload()), (2, 0x123, &[0x0A, 0x0B, 0x0C][..]));

        let (_, v) = lines(
            ";$FILEVERSION=1.3\n;$STARTTIME=44548.6028595139\n     1)        17535.4 1  Tx    00000100 -  8    00 00 00 00 00 00 00 02\n",
        );
        assert_eq!(frame(&v[0]).1.data[7], 2);

        let text = ";$FILEVERSION=2.1\n;$STARTTIME=44548.6028595139\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n      1     17535.400 DT 1  00000100 Tx -  8    00 00 00 00 00 00 00 03\n      2     17540.300 ST 1         - Rx -  4    00 00 00 08\n      3     17900.000 FB 2      0789 Rx -  9    00 01 02 03 04 05 06 07 08 09 0A 0B\n      4     17910.000 FE 1      0789 Rx -  2    AA BB\n      5     17920.000 RR 1      0456 Rx -  4\n      6     17930.000 ER 1         - Rx -  5    02 01 1D 00 00\n      7     17940.000 XY 1         - Rx -  0\n";
        let (_, v) = lines(text);
        assert_eq!(frame(&v[0]).1.data[7], 3);
        assert!(matches!(v[1], TrcLine::Status { bus: 1, .. }));
        let (b, f) = frame(&v[2]);
        assert_eq!((b, f.flags, f.dlc, f.len, f.data[11]), (2, flags::FD | flags::BRS, 9, 12, 0x0B));
        assert_eq!(frame(&v[3]).1.flags, flags::FD | flags::ESI, "FE: ESI, no BRS");
        assert_eq!(frame(&v[4]).1.flags, flags::RTR);
        assert!(frame(&v[5]).1.is_error());
        assert_eq!(v[6], TrcLine::Unknown("XY".into()));
        // python-can writes 29-bit ids with 7 digits.
        let (_, v) = lines(
            ";$FILEVERSION=2.1\n;$STARTTIME=25569\n;$COLUMNS=N,O,T,B,I,d,R,L,D\n      0         0.000 DT  2 18FF1234 Rx -  3    01 02 03\n      1       1.000 DT  2 8FF1234 Rx -  0\n",
        );
        assert_eq!((frame(&v[0]).1.id, frame(&v[1]).1.flags), (0x18FF_1234, flags::EXTENDED));
    }

    #[test]
    fn bad_lines_say_why() {
        let mut st = TrcState::default();
        for (line, why) in [
            ("     1)  x  0100  8", "time offset"),
            ("     1)  1.0  0800  0", "11 bits"),
            ("     1)  1.0  0100  4  00 11", "4 data bytes expected, 2"),
            ("     1)  1.0  0100  4  00 11 22 333", "data byte"),
            ("1  1.0  0100  0", "message number"),
        ] {
            let e = parse_line(line, &mut st).unwrap_err();
            assert!(e.contains(why), "{line}: {e}");
        }
        let mut st = TrcState::default();
        assert!(parse_line(";$FILEVERSION=3.0", &mut st).unwrap_err().contains("3.0"));
        // Found by the fuzzer: a version number past u32 once multiplied by ten.
        assert!(parse_line(";$FILEVERSION=4294967295.0", &mut st).unwrap_err().contains("4294967295.0"));
    }
}
