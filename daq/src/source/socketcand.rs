//! socketcand client: CAN over TCP from a CAN-to-Ethernet gateway running the
//! linux-can/socketcand ASCII protocol.
//!
//! Handshake: the server greets with `< hi >`; we send `< open BUS >` and `< rawmode >`,
//! each answered by `< ok >`. In raw mode the server sends
//! `< frame ID SECS.USECS DATA >`, `< fdframe ID FLAGS SECS.USECS DATA >`,
//! `< rtr ID SECS.USECS DLC >` and `< error CLASS SECS.USECS >`. An ID of 8 hex digits
//! is a 29-bit one. DATA is hex, either run together (what socketcand sends) or as
//! space-separated bytes (what its protocol document shows); both are accepted.
//!
//! The parser ([`Framer`], [`parse_message`]) is pure and separate from the socket, so
//! it is tested on byte strings. Reconnection is the recorder's job: `run` returns an
//! error when the server goes away and is called again with backoff.

use std::io::{Read, Write};
use std::net::{TcpStream, ToSocketAddrs};
use std::path::PathBuf;
use std::time::{Duration, Instant};

use super::{BusId, End, Output, Source, hex_val, now_ns, parse_decimal_ns, parse_hex_u32};
use crate::error::{DaqError, Result};
use recording::frame::{Frame, MAX_DATA_LEN, flags, len_to_fd_dlc};
use recording::layout::EventKind;
use recording::shutdown::Shutdown;

/// socketcand's registered port.
pub const DEFAULT_PORT: u16 = 29536;
/// Longest message we accept; a real one is under 200 bytes (an FD frame with 64 bytes).
const MAX_MESSAGE: usize = 1024;
/// Gateway timestamps further than this from our clock are not wall-clock times (the
/// gateway counts from boot, or its clock is wrong): we then stamp frames on arrival.
const MAX_CLOCK_SKEW_NS: u64 = 10_000_000_000;
/// After a read that did not fill the buffer, wait this long before the next one, so
/// that one wake-up reads every frame that arrived meanwhile. socketcand sends each
/// frame as it comes, so without the wait a busy bus costs a wake-up, a `recv` and an
/// ACK per frame or two; with it, at most one per interval. Frames keep the gateway's
/// timestamps, so only the delivery is later, by at most this much. Not used while
/// frames are stamped on arrival, where the wait would coarsen the timestamps.
const COALESCE: Duration = Duration::from_millis(10);
/// Tokens kept on the stack when a message is split; longer messages (a CAN FD frame
/// with spaced data bytes) fall back to a `Vec`.
const STACK_TOKENS: usize = 16;

/// Configuration of a socketcand bus.
#[derive(Debug, Clone, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct SocketcandConfig {
    /// Bus name in the recording; default: the remote bus name.
    #[serde(default)]
    pub name: Option<String>,
    /// `HOST:PORT` of the server.
    pub address: String,
    /// Bus on the server, e.g. `can0`.
    pub channel: String,
    #[serde(default)]
    /// DBC for the bus.
    pub dbc: Option<PathBuf>,
    #[serde(default)]
    /// The bus's bit rate, bit/s, for the record only (the gateway sets it).
    pub bitrate: Option<u32>,
}

/// One message from the server.
#[derive(Debug, PartialEq, Eq)]
pub enum Message {
    /// The server's greeting.
    Hi,
    /// A command acknowledged.
    Ok,
    /// `< error TEXT >` that is not an error frame (a refused command).
    Error(String),
    /// A frame; `time_ns` is the gateway's timestamp.
    Frame(Frame),
    /// The server echoing a command.
    Echo,
    /// Anything else (statistics, future commands): ignored but not an error.
    Other(String),
}

/// Splits the byte stream into `< ... >` messages, with bounded memory.
#[derive(Debug, Default)]
pub struct Framer {
    buf: Vec<u8>,
    start: usize,
}

impl Framer {
    /// Add received bytes.
    pub fn push(&mut self, bytes: &[u8]) {
        if self.start > 0 && self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        }
        self.buf.extend_from_slice(bytes);
    }

    /// The next complete message's inner bytes (between `<` and `>`), `Ok(None)` when
    /// more bytes are needed.
    pub fn next_raw(&mut self) -> std::result::Result<Option<&[u8]>, String> {
        let rest = &self.buf[self.start..];
        let skip = rest.iter().take_while(|c| c.is_ascii_whitespace()).count();
        let rest = &rest[skip..];
        if rest.is_empty() {
            self.start = self.buf.len();
            return Ok(None);
        }
        if rest[0] != b'<' {
            let shown: String = String::from_utf8_lossy(&rest[..rest.len().min(40)]).into_owned();
            return Err(format!(
                "expected `<` but the server sent `{}`: is this a socketcand server?",
                shown.escape_debug()
            ));
        }
        let Some(end) = rest.iter().position(|&c| c == b'>') else {
            if rest.len() > MAX_MESSAGE {
                return Err(format!("message longer than {MAX_MESSAGE} bytes without a closing `>`"));
            }
            // Keep the partial message, drop what was consumed.
            let from = self.start + skip;
            self.buf.drain(..from);
            self.start = 0;
            return Ok(None);
        };
        let begin = self.start + skip + 1;
        self.start = self.start + skip + end + 1;
        Ok(Some(&self.buf[begin..begin + end - 1]))
    }

    /// The next complete message's inner text, trimmed, `Ok(None)` when more bytes are
    /// needed.
    pub fn next_message(&mut self) -> std::result::Result<Option<&str>, String> {
        match self.next_raw()? {
            None => Ok(None),
            Some(raw) => message_text(raw).map(Some),
        }
    }
}

fn message_text(raw: &[u8]) -> std::result::Result<&str, String> {
    std::str::from_utf8(raw).map(str::trim).map_err(|_| "message is not ASCII".to_string())
}

fn parse_id(s: &str) -> std::result::Result<(u32, bool), String> {
    let (id, extended) = parse_id_bytes(s.as_bytes()).ok_or_else(|| format!("`{s}` is not a hex CAN id"))?;
    if id > recording::frame::max_id(extended) {
        return Err(format!("id `{s}` out of range"));
    }
    Ok((id, extended))
}

/// A hex id and whether it is a 29-bit one (8 digits), not yet checked against the
/// range.
fn parse_id_bytes(s: &[u8]) -> Option<(u32, bool)> {
    Some((parse_hex_u32(s)?, s.len() == 8))
}

/// The bytes inside `< >` parsed. socketcand's everyday message, a classic frame with
/// its data run together (`frame 123 1765000000.123456 11223344`), is parsed straight
/// from the bytes; anything else, or anything unusual about it, goes through
/// [`parse_message`], which also words the errors. Both give the same frame.
pub fn parse_raw(raw: &[u8]) -> std::result::Result<Message, String> {
    match classic_frame(raw) {
        Some(f) => Ok(Message::Frame(f)),
        None => parse_message(message_text(raw)?),
    }
}

/// `frame ID SECS.USECS DATA` (`frame` and one space, then the fields separated by
/// ASCII whitespace, the data bytes run together), or `None`.
fn classic_frame(raw: &[u8]) -> Option<Frame> {
    let mut rest = raw.trim_ascii().strip_prefix(b"frame ")?;
    let (id, extended) = parse_id_bytes(super::next_field(&mut rest)?)?;
    let time_ns = parse_decimal_ns(super::next_field(&mut rest)?)?;
    let mut f = Frame { time_ns, id, ..Frame::default() };
    let data = super::next_field(&mut rest).unwrap_or_default();
    let n = super::hex_pairs(data, &mut f.data[..8])?;
    if id > recording::frame::max_id(extended) || !rest.trim_ascii().is_empty() {
        return None;
    }
    f.len = n as u8;
    f.dlc = n as u8;
    if extended {
        f.flags |= flags::EXTENDED;
    }
    Some(f)
}

fn parse_hex_data(tokens: &[&str], out: &mut [u8; MAX_DATA_LEN]) -> std::result::Result<usize, String> {
    let mut n = 0;
    for t in tokens {
        let b = t.as_bytes();
        if b.len() % 2 != 0 && b.len() != 1 {
            return Err(format!("data `{t}` has an odd number of hex digits"));
        }
        let mut i = 0;
        while i < b.len() {
            let (hi, lo) = if b.len() == 1 { (Some(0), hex_val(b[0])) } else { (hex_val(b[i]), hex_val(b[i + 1])) };
            let (Some(hi), Some(lo)) = (hi, lo) else {
                return Err(format!("data `{t}` is not hex"));
            };
            if n == MAX_DATA_LEN {
                return Err("more than 64 data bytes".into());
            }
            out[n] = (hi << 4) | lo;
            n += 1;
            i += 2;
        }
    }
    Ok(n)
}

/// Parse the text inside `< >`.
pub fn parse_message(text: &str) -> std::result::Result<Message, String> {
    // Split without allocating: on a CAN FD bus every frame comes through here.
    let mut stack = [""; STACK_TOKENS];
    let mut n = 0;
    let mut split = text.split_ascii_whitespace();
    let spilled: Vec<&str>;
    let tokens: &[&str] = loop {
        match split.next() {
            Some(t) if n < STACK_TOKENS => {
                stack[n] = t;
                n += 1;
            }
            Some(t) => {
                spilled = stack.iter().copied().chain(std::iter::once(t)).chain(split).collect();
                break &spilled;
            }
            None => break &stack[..n],
        }
    };
    let time =
        |s: &str| parse_decimal_ns(s.as_bytes()).ok_or_else(|| format!("`{s}` is not a SECONDS.USECS timestamp"));
    match tokens {
        ["hi"] => Ok(Message::Hi),
        ["ok"] => Ok(Message::Ok),
        ["echo"] => Ok(Message::Echo),
        ["frame", id, ts, data @ ..] => {
            let (id, extended) = parse_id(id)?;
            let mut f = Frame { time_ns: time(ts)?, id, ..Frame::default() };
            let n = parse_hex_data(data, &mut f.data)?;
            if n > 8 {
                return Err(format!("classic frame with {n} data bytes"));
            }
            f.len = n as u8;
            f.dlc = n as u8;
            if extended {
                f.flags |= flags::EXTENDED;
            }
            Ok(Message::Frame(f))
        }
        ["fdframe", id, fl, ts, data @ ..] => {
            let (id, extended) = parse_id(id)?;
            let fl = parse_hex_u32(fl.as_bytes()).ok_or_else(|| format!("`{fl}` is not hex FD flags"))?;
            let mut f = Frame { time_ns: time(ts)?, id, flags: flags::FD, ..Frame::default() };
            let n = parse_hex_data(data, &mut f.data)?;
            f.dlc = len_to_fd_dlc(n).ok_or_else(|| format!("{n} bytes is not a CAN FD length"))?;
            f.len = n as u8;
            if extended {
                f.flags |= flags::EXTENDED;
            }
            if fl & 1 != 0 {
                f.flags |= flags::BRS;
            }
            if fl & 2 != 0 {
                f.flags |= flags::ESI;
            }
            Ok(Message::Frame(f))
        }
        ["rtr", id, ts, dlc] => {
            let (id, extended) = parse_id(id)?;
            let dlc: u8 = dlc.parse().ok().filter(|d| *d <= 8).ok_or_else(|| format!("`{dlc}` is not a DLC 0-8"))?;
            let mut f = Frame { time_ns: time(ts)?, id, flags: flags::RTR, dlc, ..Frame::default() };
            if extended {
                f.flags |= flags::EXTENDED;
            }
            Ok(Message::Frame(f))
        }
        ["error", class, ts]
            if parse_hex_u32(class.as_bytes()).is_some() && parse_decimal_ns(ts.as_bytes()).is_some() =>
        {
            let class = parse_hex_u32(class.as_bytes()).unwrap_or(0) & 0x1FFF_FFFF;
            Ok(Message::Frame(Frame {
                time_ns: time(ts)?,
                id: class,
                flags: flags::ERROR,
                dlc: 8,
                len: 8,
                ..Frame::default()
            }))
        }
        ["error", rest @ ..] => Ok(Message::Error(rest.join(" "))),
        [] => Err("empty message `< >`".into()),
        _ => Ok(Message::Other(text.to_string())),
    }
}

/// Reads one bus of a socketcand server.
#[derive(Debug)]
pub struct SocketcandSource {
    config: SocketcandConfig,
    warned_clock: bool,
}

impl SocketcandSource {
    /// The source for `config`.
    pub fn new(config: SocketcandConfig) -> Self {
        SocketcandSource { config, warned_clock: false }
    }

    fn err(&self, message: impl Into<String>) -> DaqError {
        DaqError::Socketcand { addr: self.config.address.clone(), message: message.into() }
    }

    fn connect(&self) -> Result<TcpStream> {
        let addrs: Vec<_> = self
            .config
            .address
            .to_socket_addrs()
            .map_err(|e| self.err(format!("cannot resolve address: {e}")))?
            .collect();
        let mut last = None;
        for a in &addrs {
            match TcpStream::connect_timeout(a, Duration::from_secs(3)) {
                Ok(s) => return Ok(s),
                Err(e) => last = Some(e),
            }
        }
        Err(self.err(format!(
            "cannot connect: {} (is socketcand running and listening there?)",
            last.map(|e| e.to_string()).unwrap_or_else(|| "no address".into())
        )))
    }

    /// Read until the framer yields a message, with a deadline.
    fn expect(&self, stream: &mut TcpStream, framer: &mut Framer, what: &str, deadline: Instant) -> Result<Message> {
        let mut chunk = [0u8; 4096];
        loop {
            if let Some(text) = framer.next_message().map_err(|m| self.err(m))? {
                return parse_message(text).map_err(|m| self.err(format!("bad message while waiting for {what}: {m}")));
            }
            if Instant::now() > deadline {
                return Err(self.err(format!("timed out waiting for {what}")));
            }
            match stream.read(&mut chunk) {
                Ok(0) => {
                    return Err(self.err(format!("server closed the connection while waiting for {what}")));
                }
                Ok(n) => framer.push(&chunk[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) => {}
                Err(e) => return Err(self.err(format!("read failed: {e}"))),
            }
        }
    }

    fn handshake(&self, stream: &mut TcpStream, framer: &mut Framer) -> Result<()> {
        let deadline = Instant::now() + Duration::from_secs(5);
        match self.expect(stream, framer, "`< hi >`", deadline)? {
            Message::Hi => {}
            other => return Err(self.err(format!("expected `< hi >`, got {other:?}"))),
        }
        for (cmd, what) in [
            (format!("< open {} >", self.config.channel), "the reply to `open`"),
            ("< rawmode >".to_string(), "the reply to `rawmode`"),
        ] {
            stream.write_all(cmd.as_bytes()).map_err(|e| self.err(format!("write failed: {e}")))?;
            match self.expect(stream, framer, what, deadline)? {
                Message::Ok => {}
                Message::Error(t) => {
                    return Err(self.err(format!(
                        "server refused `{cmd}`: {t} (does bus `{}` exist there?)",
                        self.config.channel
                    )));
                }
                other => {
                    return Err(self.err(format!("expected `< ok >` after `{cmd}`, got {other:?}")));
                }
            }
        }
        Ok(())
    }
}

impl Source for SocketcandSource {
    fn describe(&self) -> String {
        format!("socketcand:{}/{}", self.config.address, self.config.channel)
    }

    fn is_live(&self) -> bool {
        true
    }

    fn clock(&self) -> super::Clock {
        super::Clock::Gateway
    }

    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let bus: BusId = out.open_bus(self.config.name.as_deref().unwrap_or(&self.config.channel));
        let mut stream = self.connect()?;
        stream
            .set_read_timeout(Some(Duration::from_millis(100)))
            .map_err(|e| self.err(format!("cannot set timeout: {e}")))?;
        let _ = stream.set_nodelay(true);
        let mut framer = Framer::default();
        self.handshake(&mut stream, &mut framer)?;
        tracing::info!(source = %self.describe(), "socketcand connected in raw mode");
        let mut chunk = vec![0u8; 64 * 1024];
        loop {
            // One clock reading per read: the frames of one read arrived together.
            let now = now_ns();
            while let Some(raw) = framer.next_raw().map_err(|m| self.err(m))? {
                let message = parse_raw(raw)
                    .map_err(|m| self.err(format!("bad message `< {} >`: {m}", String::from_utf8_lossy(raw).trim())))?;
                match message {
                    Message::Frame(mut f) => {
                        if f.time_ns.abs_diff(now) > MAX_CLOCK_SKEW_NS {
                            if !self.warned_clock {
                                self.warned_clock = true;
                                out.event(EventKind::Clock, Some(bus), "gateway timestamps are not wall-clock time: frames are stamped on arrival, the gateway's time is kept in hw_time_ns", 0);
                            }
                            f.hw_time_ns = f.time_ns;
                            f.time_ns = now_ns();
                        }
                        out.frame(bus, &f);
                    }
                    Message::Error(t) => out.event(EventKind::Error, Some(bus), &format!("server: {t}"), 0),
                    _ => {}
                }
            }
            if shutdown.requested() {
                out.flush();
                return Ok(End::Shutdown);
            }
            match stream.read(&mut chunk) {
                Ok(0) => {
                    out.flush();
                    return Err(self.err("server closed the connection"));
                }
                Ok(n) => {
                    framer.push(&chunk[..n]);
                    if n < chunk.len() && !self.warned_clock {
                        std::thread::sleep(COALESCE);
                    }
                }
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut | std::io::ErrorKind::Interrupted
                    ) =>
                {
                    out.flush()
                }
                Err(e) => {
                    out.flush();
                    return Err(self.err(format!("read failed: {e}")));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(text: &str) -> Frame {
        match parse_message(text).unwrap() {
            Message::Frame(f) => f,
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn parses_server_messages() {
        assert_eq!(parse_message("hi"), Ok(Message::Hi));
        assert_eq!(parse_message(" ok "), Ok(Message::Ok));
        let f = frame("frame 123 23.424242 11223344");
        assert_eq!(
            (f.id, f.flags, f.payload(), f.time_ns),
            (0x123, 0, &[0x11u8, 0x22, 0x33, 0x44][..], 23_424_242_000)
        );
        // The protocol document's spaced form.
        assert_eq!(frame("frame 123 23.424242 11 22 33 44").payload(), &[0x11, 0x22, 0x33, 0x44]);
        assert_eq!(frame("frame 1AAAAAAA 1.5").flags, flags::EXTENDED);
        let f = frame("fdframe 00000123 01 1.000001 00112233445566778899AABB");
        assert_eq!((f.flags, f.dlc, f.len, f.id), (flags::FD | flags::BRS | flags::EXTENDED, 9, 12, 0x123));
        let f = frame("rtr 123 1.0 4");
        assert_eq!((f.flags, f.dlc), (flags::RTR, 4));
        let f = frame("error 004 1436509052.249713");
        assert_eq!((f.flags, f.id), (flags::ERROR, 4));
        assert_eq!(parse_message("error unknown command"), Ok(Message::Error("unknown command".into())));
        assert!(matches!(parse_message("stat 1 2 3 4"), Ok(Message::Other(_))));
        for bad in [
            "frame 800 1.0 00",
            "frame 123 abc 00",
            "frame 123 1.0 0011223344556677889900",
            "fdframe 123 01 1.0 001122334455667788",
            "frame 12G 1.0",
            "",
        ] {
            assert!(parse_message(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn the_fast_path_gives_what_the_general_parser_gives() {
        // Messages assembled from well-formed and malformed pieces (a seeded xorshift
        // picks them): whatever the fast path accepts must parse to the same frame
        // through `parse_message`, and everything else must go there unchanged.
        let heads = ["frame", "frame", "frame", "fdframe", "frames", "Frame", "rtr", "error", ""];
        let ids = ["123", "7FF", "800", "0", "00000123", "1FFFFFFF", "20000000", "12G", "123456789", ""];
        let times = ["1765000000.123456", "0.5", "12", "1.0000000001", "abc", "-1.0", "1.2.3", ""];
        let data = ["", "11223344", "0011223344556677", "001122334455667788", "A", "ABC", "zz", "11 22 33", "1g"];
        let seps = [" ", " ", " ", "  ", "\t", "\n", "\u{b}", "\u{a0}"];
        let mut pick = crate::source::Pick(0x9E37_79B9_7F4A_7C15);
        let mut fast = 0;
        for i in 0..20_000 {
            // Every other message from the well-formed pieces only (the first ones of
            // each list), so that the fast path is taken often.
            let good = i % 2 == 0;
            let mut any =
                |list: &[&'static str], n_good: usize| list[pick.below(if good { n_good } else { list.len() })];
            let mut m = String::new();
            m.push_str(any(&seps, 3));
            for part in [any(&heads, 1), any(&ids, 6), any(&times, 3)] {
                m.push_str(part);
                m.push_str(any(&seps, 3));
            }
            m.push_str(any(&data, 3));
            if i % 3 == 0 {
                m.push_str(any(&seps, 3));
            }
            let general = message_text(m.as_bytes()).and_then(parse_message);
            assert_eq!(parse_raw(m.as_bytes()), general, "{m:?}");
            fast += classic_frame(m.as_bytes()).is_some() as u32;
        }
        // Both paths were taken often.
        assert!((8_000..12_000).contains(&fast), "{fast} of 20000 took the fast path");
    }

    #[test]
    fn framer_splits_partial_and_joined_messages() {
        let mut f = Framer::default();
        f.push(b"< hi >< ok >< fra");
        assert_eq!(f.next_message(), Ok(Some("hi")));
        assert_eq!(f.next_message(), Ok(Some("ok")));
        assert_eq!(f.next_message(), Ok(None));
        f.push(b"me 123 1.0 AA >\n");
        assert_eq!(f.next_message(), Ok(Some("frame 123 1.0 AA")));
        assert_eq!(f.next_message(), Ok(None));
    }

    #[test]
    fn framer_rejects_garbage_and_unbounded_messages() {
        let mut f = Framer::default();
        f.push(b"HTTP/1.1 400 Bad Request\r\n");
        let e = f.next_message().unwrap_err();
        assert!(e.contains("HTTP/1.1") && e.contains("socketcand"), "{e}");
        let mut f = Framer::default();
        f.push(b"<");
        f.push(&[b'a'; 2000]);
        assert!(f.next_message().unwrap_err().contains("longer than"));
    }
}
