//! DBC signal definitions and decoding.
//!
//! [`Database::parse`] reads a DBC with the `can-dbc` crate and keeps what decoding
//! needs. [`MessageDef::decode`] is pure: payload bytes in, one value per signal out.
//! It handles Intel (little-endian) and Motorola (big-endian) byte order, signed and
//! unsigned raw values, IEEE float and double signals (`SIG_VALTYPE_`), scale and
//! offset, value tables (choices), payloads up to 64 bytes (CAN FD), and multiplexing
//! as the DBC format defines it:
//! - simple: one switch (`M`), each multiplexed signal (`m<N>`) present when the
//!   switch's raw value is N;
//! - extended (`SG_MUL_VAL_ <id> <signal> <switch> <lo>-<hi>, ...;`): the switch and
//!   the value ranges under which a signal is present;
//! - cascaded: a switch that is itself multiplexed (`m<N>M`), so a signal is present
//!   only when every switch above it is present and selects it.
//!
//! In a message with one switch, a signal's values are its `m<N>` and its
//! `SG_MUL_VAL_` ranges together; with several switches only `SG_MUL_VAL_` can say
//! which switch a signal hangs from, so a multiplexed signal without one is never
//! decoded, with a warning (cantools decodes it as if it were not multiplexed, which
//! gives values for frames that do not carry it). A signal that the frame does not
//! carry (another multiplexer value, or a payload too short for it) decodes to
//! `None`, never to 0.
//!
//! Names longer than 32 characters are shortened in the `SG_` and `BO_` lines; the
//! attributes `SystemSignalLongSymbol` and `SystemMessageLongSymbol` hold the real
//! names, which CANoe and cantools show. They are the names here, the short ones kept
//! as [`SignalDef::alias`] and [`MessageDef::alias`].

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use can_dbc::{AttributeValue, ByteOrder, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};

use crate::error::{RecordingError, Result};
use crate::frame::Frame;

/// How a signal's raw bits become a number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RawKind {
    /// Unsigned integer.
    Unsigned,
    /// Two's-complement signed integer.
    Signed,
    /// IEEE 754 single (32-bit signal).
    Float32,
    /// IEEE 754 double (64-bit signal).
    Float64,
}

/// Whether a signal is always present or depends on a multiplexer switch.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Mux {
    /// Present whenever the frame is long enough (a top-level switch is too).
    Plain,
    /// Present when the switch `switch` (an index into the message's signals) is
    /// present and its raw value lies in one of `values` (inclusive ranges).
    When {
        /// The switch's index in `signals`.
        switch: usize,
        /// Raw switch values that select the signal, as inclusive ranges.
        values: Vec<(i64, i64)>,
    },
    /// Multiplexed, but the DBC does not say by which switch (several switches and no
    /// `SG_MUL_VAL_`), or its switches select each other in a loop: never decoded (the
    /// database's warnings say which).
    Unresolved,
}

#[derive(Debug, Clone)]
/// One signal of a DBC message.
pub struct SignalDef {
    /// Its name.
    pub name: String,
    /// Start bit as the DBC gives it.
    pub start_bit: u32,
    /// Width in bits.
    pub size: u32,
    /// Intel (little-endian) order; Motorola otherwise.
    pub little_endian: bool,
    /// How the raw bits become a number.
    pub kind: RawKind,
    /// Physical = raw × factor + offset.
    pub factor: f64,
    /// Physical = raw × factor + offset.
    pub offset: f64,
    /// Lower limit of the physical range (min = max = 0: none).
    pub min: f64,
    /// Upper limit of the physical range.
    pub max: f64,
    /// Its unit.
    pub unit: String,
    /// Whether it is multiplexed, and by what.
    pub mux: Mux,
    /// It is a multiplexer switch (`M`, or `m<N>M` in cascaded multiplexing).
    pub is_switch: bool,
    /// The name in the `SG_` line, when the DBC gives a longer one
    /// (`SystemSignalLongSymbol`), which is `name`.
    pub alias: Option<String>,
    /// Value table: raw value to label.
    pub choices: Vec<(i64, String)>,
    /// The DBC comment.
    pub comment: Option<String>,
}

#[derive(Debug, Clone)]
/// One message of a DBC file.
pub struct MessageDef {
    /// Its name.
    pub name: String,
    /// The name in the `BO_` line, when the DBC gives a longer one
    /// (`SystemMessageLongSymbol`), which is `name`.
    pub alias: Option<String>,
    /// Identifier without the extended flag.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Payload size declared in the DBC, bytes.
    pub size: u32,
    /// Its signals, in DBC order.
    pub signals: Vec<SignalDef>,
    /// The switches (indexes in `signals`), each after every switch it depends on:
    /// the order a frame's switches are read in.
    pub switches: Vec<usize>,
    /// The DBC comment.
    pub comment: Option<String>,
    /// How often the message is sent, ms: the `GenMsgCycleTime` attribute (Vector's
    /// convention), when the DBC gives one above 0 (0 means sent on event).
    pub cycle_time_ms: Option<f64>,
    /// A J1939 parameter group: its `VFrameFormat` is `J1939PG`, or the DBC's
    /// `ProtocolType` is `J1939` and the message is extended with no `VFrameFormat`.
    /// Frames match it by PGN, from any sender (see [`Database::message_index`]), and
    /// it may be up to 1785 bytes (the transport protocol's largest).
    pub j1939: bool,
}

/// The messages of one DBC file.
#[derive(Debug, Clone, Default)]
pub struct Database {
    /// The file it was read from.
    pub path: PathBuf,
    /// Its messages, in file order.
    pub messages: Vec<MessageDef>,
    by_id: HashMap<(u32, bool), usize>,
    /// Standard (11-bit) ids straight to their message index plus one (0: none), the
    /// lookup every frame of a rig bus makes.
    standard: Vec<u16>,
    /// J1939 messages by PGN (the first a PGN's messages in file order).
    by_pgn: HashMap<u32, usize>,
    /// What is wrong but decodable, each naming the line: signals past their message's
    /// declared size. [`Database::load`] logs them.
    pub warnings: Vec<String>,
}

fn numeric(v: &can_dbc::NumericValue) -> f64 {
    match v {
        can_dbc::NumericValue::Uint(u) => *u as f64,
        can_dbc::NumericValue::Int(i) => *i as f64,
        can_dbc::NumericValue::Double(d) => *d,
    }
}

impl Database {
    /// Read and parse a DBC file.
    pub fn load(path: &Path) -> Result<Database> {
        let bytes = std::fs::read(path).map_err(|e| RecordingError::io(path, "cannot read DBC", e))?;
        // DBC files are often Windows-1252; every byte we need (identifiers, numbers) is
        // ASCII, so anything else is replaced rather than refused.
        let text = String::from_utf8_lossy(&bytes);
        let db = Self::parse(path, &text)?;
        for w in &db.warnings {
            tracing::warn!("{}: {w}", path.display());
        }
        Ok(db)
    }

    /// Parse DBC text; `path` is only used in messages.
    pub fn parse(path: &Path, text: &str) -> Result<Database> {
        let bad = |message: String| RecordingError::Dbc { path: path.to_path_buf(), message };
        let dbc = can_dbc::Dbc::try_from(text).map_err(|e| match e {
            can_dbc::DbcError::Pest(p) => {
                let (line, col) = match p.line_col {
                    pest::error::LineColLocation::Pos(lc) | pest::error::LineColLocation::Span(lc, _) => lc,
                };
                let src = text.lines().nth(line.saturating_sub(1)).unwrap_or("").trim();
                bad(format!(
                    "line {line}, column {col}: syntax error near `{}` (expected a DBC statement)",
                    src.chars().take(80).collect::<String>()
                ))
            }
            other => {
                bad(format!("{other} (the DBC parser does not say where; check the numbers in BO_ and SG_ lines)"))
            }
        })?;
        let mut db = Database { path: path.to_path_buf(), ..Default::default() };
        // can-dbc cuts an id without the extended flag to 16 bits (274923520 becomes
        // 0): the ids are read again from the `BO_` lines, as written.
        let written_ids = bo_lines(text);
        let mut first_line: HashMap<(u32, bool), usize> = HashMap::new();
        for (k, m) in dbc.messages.iter().enumerate() {
            let line = written_ids.get(k).filter(|b| b.name == m.name);
            let (id, extended) = match (m.id, line) {
                (MessageId::Extended(id), _) => (id, true),
                (MessageId::Standard(_), Some(b)) if b.raw > 0x7FF => {
                    if b.raw > 0x1FFF_FFFF {
                        return Err(bad(format!(
                            "line {}: message {} has id {} ({:#X}), more than 29 bits (an extended id is the \
                             29-bit id plus 2147483648, 0x80000000)",
                            b.line, m.name, b.raw, b.raw
                        )));
                    }
                    db.warnings.push(format!(
                        "line {}: message {} has id {} ({:#X}), more than 11 bits but without the extended flag; it \
                         is read as the 29-bit id {:#X} (write it as {} to say so)",
                        b.line,
                        m.name,
                        b.raw,
                        b.raw,
                        b.raw,
                        b.raw | 0x8000_0000
                    ));
                    (b.raw as u32, true)
                }
                (MessageId::Standard(id), _) => (id as u32, false),
            };
            let line_no = line.map_or(0, |b| b.line);
            let j1939 = extended && is_j1939(&dbc, &m.id);
            let max_bytes = if j1939 { crate::j1939::MAX_TP_BYTES as u64 } else { 64 };
            if m.size > max_bytes {
                return Err(bad(if j1939 {
                    format!(
                        "line {line_no}: message {} declares {} bytes; the J1939 transport protocol carries at most {max_bytes}",
                        m.name, m.size
                    )
                } else {
                    format!(
                        "line {line_no}: message {} declares {} bytes; CAN FD carries at most 64 (a J1939 message, \
                         with VFrameFormat J1939PG, up to 1785)",
                        m.name, m.size
                    )
                }));
            }
            let long_message = dbc.attribute_values_message.iter().find_map(|a| match &a.value {
                AttributeValue::String(v) if a.name == "SystemMessageLongSymbol" && a.message_id == m.id => {
                    Some(v.clone())
                }
                _ => None,
            });
            let mut signals = Vec::with_capacity(m.signals.len());
            for s in &m.signals {
                if s.size == 0 || s.size > 64 {
                    return Err(bad(format!("signal {}.{} is {} bits; a signal has 1 to 64", m.name, s.name, s.size)));
                }
                let kind = match dbc.extended_value_type_for_signal(m.id, &s.name) {
                    Some(SignalExtendedValueType::IEEEfloat32Bit) => RawKind::Float32,
                    Some(SignalExtendedValueType::IEEEdouble64bit) => RawKind::Float64,
                    _ if s.value_type == ValueType::Signed => RawKind::Signed,
                    _ => RawKind::Unsigned,
                };
                if (kind == RawKind::Float32 && s.size != 32) || (kind == RawKind::Float64 && s.size != 64) {
                    return Err(bad(format!("signal {}.{} is declared float but is {} bits", m.name, s.name, s.size)));
                }
                let choices = dbc
                    .value_descriptions_for_signal(m.id, &s.name)
                    .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                    .unwrap_or_default();
                let long = dbc.attribute_values_signal.iter().find_map(|a| match &a.value {
                    AttributeValue::String(v)
                        if a.name == "SystemSignalLongSymbol" && a.message_id == m.id && a.signal_name == s.name =>
                    {
                        Some(v.clone())
                    }
                    _ => None,
                });
                let little_endian = s.byte_order == ByteOrder::LittleEndian;
                let def = SignalDef {
                    name: long.clone().unwrap_or_else(|| s.name.clone()),
                    alias: long.map(|_| s.name.clone()),
                    start_bit: s.start_bit as u32,
                    size: s.size as u32,
                    little_endian,
                    kind,
                    factor: s.factor,
                    offset: s.offset,
                    min: numeric(&s.min),
                    max: numeric(&s.max),
                    unit: s.unit.clone(),
                    // Set below, once every signal of the message is known.
                    mux: Mux::Plain,
                    is_switch: matches!(
                        s.multiplexer_indicator,
                        MultiplexIndicator::Multiplexor | MultiplexIndicator::MultiplexorAndMultiplexedSignal(_)
                    ),
                    choices,
                    comment: dbc.signal_comment(m.id, &s.name).map(str::to_string),
                };
                let last = def.last_bit();
                if u64::from(last) >= max_bytes * 8 {
                    return Err(bad(format!(
                        "signal {}.{} ends at bit {last}, beyond {max_bytes} bytes",
                        m.name, s.name
                    )));
                }
                // cantools (strict) refuses such a DBC. Refusing would stop a recording
                // for one bad signal among hundreds, so it is said, and the signal
                // decodes from frames long enough to carry it (None from the rest).
                if u64::from(last / 8) >= m.size {
                    db.warnings.push(format!(
                        "{}signal {}.{} reaches byte {} but {} declares {} bytes; it is empty in frames of that \
                         size: fix the signal's start bit or length, or the message's size",
                        signal_line(text, &m.name, &s.name).map_or(String::new(), |l| format!("line {l}: ")),
                        m.name,
                        s.name,
                        last / 8,
                        m.name,
                        m.size
                    ));
                }
                signals.push(def);
            }
            let switches = multiplexing(&dbc, m, &mut signals, &mut db.warnings, |s| signal_line(text, &m.name, s));
            let idx = db.messages.len();
            if db.by_id.insert((id, extended), idx).is_some() {
                let first = first_line.get(&(id, extended)).copied().unwrap_or(0);
                let written = line.map_or(id as u64, |b| b.raw);
                return Err(bad(format!(
                    "line {line_no}: message {} has id {written} ({}{id:#X}), which line {first} already defines; \
                     give each message its own id",
                    m.name,
                    if extended { "29-bit " } else { "" }
                )));
            }
            first_line.insert((id, extended), line_no);
            if j1939 {
                db.by_pgn.entry(crate::j1939::pgn(id)).or_insert(idx);
            }
            if !extended && id < 0x800 && idx < u16::MAX as usize {
                db.standard.resize(0x800, 0);
                db.standard[id as usize] = idx as u16 + 1;
            }
            db.messages.push(MessageDef {
                name: long_message.clone().unwrap_or_else(|| m.name.clone()),
                alias: long_message.map(|_| m.name.clone()),
                id,
                extended,
                size: m.size as u32,
                signals,
                switches,
                comment: dbc.message_comment(m.id).map(str::to_string),
                cycle_time_ms: cycle_time_ms(&dbc, &m.id),
                j1939,
            });
        }
        Ok(db)
    }

    /// The message a frame belongs to, if the DBC knows it.
    pub fn message_for(&self, frame: &Frame) -> Option<&MessageDef> {
        self.message_index(frame).map(|i| &self.messages[i])
    }

    /// Index in `messages` of the frame's message (none for error and remote frames):
    /// the message of its id; for a 29-bit id the DBC does not give, the J1939
    /// message of its PGN (priority, source address and, for PDU1, the destination
    /// masked), so one DBC decodes a parameter group from every sender.
    pub fn message_index(&self, frame: &Frame) -> Option<usize> {
        if frame.is_error() || frame.is_rtr() {
            return None;
        }
        if !frame.is_extended()
            && let Some(&i) = self.standard.get(frame.id as usize)
        {
            return i.checked_sub(1).map(usize::from);
        }
        let exact = self.by_id.get(&(frame.id, frame.is_extended())).copied();
        if exact.is_none() && frame.is_extended() && !self.by_pgn.is_empty() {
            return self.message_of_pgn(crate::j1939::pgn(frame.id));
        }
        exact
    }

    /// Index of the J1939 message of a PGN.
    pub fn message_of_pgn(&self, pgn: u32) -> Option<usize> {
        self.by_pgn.get(&pgn).copied()
    }

    /// Whether any message is a J1939 parameter group.
    pub fn has_j1939(&self) -> bool {
        !self.by_pgn.is_empty()
    }

    /// A message by name (or by the short name of a long one).
    pub fn message(&self, name: &str) -> Option<&MessageDef> {
        self.messages
            .iter()
            .find(|m| m.name == name)
            .or_else(|| self.messages.iter().find(|m| m.alias.as_deref() == Some(name)))
    }
}

/// A `BO_` line as written: the message's name, its id and the line (from 1).
struct BoLine {
    name: String,
    raw: u64,
    line: usize,
}

/// Every `BO_` line, in file order (the order can-dbc gives the messages in).
fn bo_lines(text: &str) -> Vec<BoLine> {
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        if words.next() != Some("BO_") {
            continue;
        }
        let (Some(id), Some(name)) = (words.next(), words.next()) else { continue };
        // `BO_ 256 Name: 8 X` or `BO_ 256 Name : 8 X`.
        if let Ok(raw) = id.parse::<u64>() {
            out.push(BoLine { name: name.trim_end_matches(':').to_string(), raw, line: i + 1 });
        }
    }
    out
}

/// Each signal's [`Mux`] from its `m<N>` marker and the message's `SG_MUL_VAL_`
/// lines (by the names in the `SG_` lines), and the order the switches are read in.
/// What the DBC leaves open (a multiplexed signal with several switches to choose
/// from and no `SG_MUL_VAL_`, a switch that is not one, a loop) becomes
/// [`Mux::Unresolved`] and a warning naming the line.
fn multiplexing(
    dbc: &can_dbc::Dbc,
    m: &can_dbc::Message,
    signals: &mut [SignalDef],
    warnings: &mut Vec<String>,
    line_of: impl Fn(&str) -> Option<usize>,
) -> Vec<usize> {
    let at = |s: &str| line_of(s).map_or(String::new(), |l| format!("line {l}: "));
    let index = |name: &str| m.signals.iter().position(|s| s.name == name);
    let switches: Vec<usize> = (0..signals.len()).filter(|&i| signals[i].is_switch).collect();
    let single = match switches.as_slice() {
        [only] => Some(*only),
        _ => None,
    };
    let extended: Vec<_> = dbc.extended_multiplex.iter().filter(|x| x.message_id == m.id).collect();
    for (i, s) in m.signals.iter().enumerate() {
        let marker = match s.multiplexer_indicator {
            MultiplexIndicator::MultiplexedSignal(v) | MultiplexIndicator::MultiplexorAndMultiplexedSignal(v) => {
                Some(v)
            }
            MultiplexIndicator::Plain | MultiplexIndicator::Multiplexor => None,
        };
        let ranges = extended.iter().find(|x| x.signal_name == s.name);
        let Some(marker) = marker else {
            if ranges.is_some() {
                warnings.push(format!(
                    "{}SG_MUL_VAL_ names {}.{}, which is not multiplexed (no m<N> in its SG_ line); it is ignored",
                    at(&s.name),
                    m.name,
                    s.name
                ));
            }
            continue;
        };
        let to_i64 = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
        let listed = |x: &can_dbc::ExtendedMultiplex| -> Vec<(i64, i64)> {
            x.mappings.iter().map(|r| (to_i64(r.min_value), to_i64(r.max_value))).collect()
        };
        signals[i].mux = match (single, ranges) {
            // One switch: `m<N>`, and any SG_MUL_VAL_ ranges under it too (as cantools).
            (Some(sw), Some(x)) if index(&x.multiplexor_signal_name) == Some(sw) => {
                let mut values = vec![(to_i64(marker), to_i64(marker))];
                values.extend(listed(x));
                Mux::When { switch: sw, values }
            }
            (Some(sw), None) if sw != i => Mux::When { switch: sw, values: vec![(to_i64(marker), to_i64(marker))] },
            (_, Some(x)) => match index(&x.multiplexor_signal_name) {
                Some(sw) if signals[sw].is_switch && sw != i => Mux::When { switch: sw, values: listed(x) },
                _ => {
                    warnings.push(format!(
                        "{}SG_MUL_VAL_ hangs {}.{} from `{}`, which is not a multiplexer switch of {}; the signal \
                         is not decoded",
                        at(&s.name),
                        m.name,
                        s.name,
                        x.multiplexor_signal_name,
                        m.name
                    ));
                    Mux::Unresolved
                }
            },
            (_, None) => {
                warnings.push(format!(
                    "{}{}.{} is multiplexed (m{marker}) but {} has {} multiplexer switches and no SG_MUL_VAL_ says \
                     which one selects it; the signal is not decoded (add `SG_MUL_VAL_ {} {} <switch> \
                     {marker}-{marker};`)",
                    at(&s.name),
                    m.name,
                    s.name,
                    m.name,
                    switches.len(),
                    m.id.raw(),
                    s.name
                ));
                Mux::Unresolved
            }
        };
    }
    // Switches in dependency order: each after the switch it hangs from. A switch that
    // is not reached (a loop, or under an unresolved one) is unresolved itself, and so
    // is everything under it.
    let mut order: Vec<usize> = Vec::new();
    let mut progress = true;
    while progress {
        progress = false;
        for &sw in &switches {
            if order.contains(&sw) {
                continue;
            }
            let ready = match &signals[sw].mux {
                Mux::Plain => true,
                Mux::When { switch, .. } => order.contains(switch),
                Mux::Unresolved => false,
            };
            if ready {
                order.push(sw);
                progress = true;
            }
        }
    }
    for &sw in &switches {
        if !order.contains(&sw) && signals[sw].mux != Mux::Unresolved {
            warnings.push(format!(
                "{}the multiplexer switches of {} select each other in a loop ({} among them); the signals under \
                 them are not decoded",
                at(&m.signals[sw].name),
                m.name,
                m.signals[sw].name
            ));
            signals[sw].mux = Mux::Unresolved;
        }
    }
    for signal in signals.iter_mut() {
        if let Mux::When { switch, .. } = signal.mux
            && !order.contains(&switch)
        {
            signal.mux = Mux::Unresolved;
        }
    }
    order
}

/// The line (from 1) of signal `signal`'s `SG_` in message `message`'s `BO_` block.
fn signal_line(text: &str, message: &str, signal: &str) -> Option<usize> {
    let mut in_message = false;
    for (i, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("BO_") => in_message = words.nth(1).map(|n| n.trim_end_matches(':')) == Some(message),
            Some("SG_") if in_message && words.next() == Some(signal) => return Some(i + 1),
            _ => {}
        }
    }
    None
}

impl SignalDef {
    /// Highest payload bit (in the linear LSB-first numbering) the signal touches.
    fn last_bit(&self) -> u32 {
        if self.little_endian {
            self.start_bit + self.size - 1
        } else {
            // Motorola: walk from the MSB downward in DBC's sawtooth numbering.
            let msb_linear = (self.start_bit / 8) * 8 + (7 - self.start_bit % 8);
            let lsb_linear = msb_linear + self.size - 1;
            (lsb_linear / 8) * 8 + (7 - lsb_linear % 8)
        }
    }

    /// The raw bits, or `None` if the payload is too short to hold them.
    #[inline]
    pub fn raw(&self, data: &[u8]) -> Option<u64> {
        // Classic CAN: a signal within the first 8 bytes is one load, one shift and one
        // mask (the byte loops below were a fifth of an import's decoding time).
        let size = self.size as usize;
        let mask = if size == 64 { u64::MAX } else { (1u64 << size) - 1 };
        if let Some(first8) = data.first_chunk::<8>() {
            if self.little_endian {
                let start = self.start_bit as usize;
                if start + size <= 64 {
                    return Some((u64::from_le_bytes(*first8) >> start) & mask);
                }
            } else {
                let msb = (self.start_bit as usize / 8) * 8 + (7 - self.start_bit as usize % 8);
                let lsb = msb + size - 1;
                if lsb < 64 {
                    return Some((u64::from_be_bytes(*first8) >> (63 - lsb)) & mask);
                }
            }
        }
        self.raw_bytes(data)
    }

    /// [`SignalDef::raw`] for any payload: byte by byte.
    fn raw_bytes(&self, data: &[u8]) -> Option<u64> {
        // The signal spans at most 9 bytes (64 bits at any bit offset): load them into
        // a u128 window in the byte order of the signal, then shift and mask once.
        let size = self.size as usize;
        let mask = if size == 64 { u64::MAX } else { (1u64 << size) - 1 };
        if self.little_endian {
            let start = self.start_bit as usize;
            let (first, last) = (start / 8, (start + size - 1) / 8);
            let bytes = data.get(first..=last)?;
            let mut v: u128 = 0;
            for (i, &b) in bytes.iter().enumerate() {
                v |= (b as u128) << (8 * i);
            }
            Some((v >> (start % 8)) as u64 & mask)
        } else {
            // Big-endian linear numbering: bit 0 is the MSB of byte 0.
            let msb = (self.start_bit as usize / 8) * 8 + (7 - self.start_bit as usize % 8);
            let lsb = msb + size - 1;
            let (first, last) = (msb / 8, lsb / 8);
            let bytes = data.get(first..=last)?;
            let mut v: u128 = 0;
            for &b in bytes {
                v = (v << 8) | b as u128;
            }
            let shift = (last - first + 1) * 8 - 1 - (lsb - first * 8);
            Some((v >> shift) as u64 & mask)
        }
    }

    /// The raw value as the integer (or float) it stands for, before scaling.
    pub fn raw_number(&self, raw: u64) -> f64 {
        match self.kind {
            RawKind::Unsigned => raw as f64,
            RawKind::Signed => {
                let shift = 64 - self.size;
                (((raw << shift) as i64) >> shift) as f64
            }
            RawKind::Float32 => f32::from_bits(raw as u32) as f64,
            RawKind::Float64 => f64::from_bits(raw),
        }
    }

    /// Physical value: raw × factor + offset.
    pub fn physical(&self, raw: u64) -> f64 {
        self.raw_number(raw) * self.factor + self.offset
    }

    /// The raw bits for a physical value, as a sensor's encoder makes them: rounded to
    /// the nearest step of `factor`, saturated at the limits of the raw field (a real
    /// transmitter clips, it does not wrap), two's complement for signed fields.
    pub fn encode_raw(&self, physical: f64) -> u64 {
        let size = self.size.min(64);
        let mask = if size == 64 { u64::MAX } else { (1u64 << size) - 1 };
        match self.kind {
            RawKind::Float32 => (physical as f32).to_bits() as u64,
            RawKind::Float64 => physical.to_bits(),
            RawKind::Unsigned => {
                let v = ((physical - self.offset) / self.factor).round();
                let v = if v.is_nan() { 0.0 } else { v.clamp(0.0, mask as f64) };
                v as u64 & mask
            }
            RawKind::Signed => {
                let half = if size == 64 { i64::MAX as f64 } else { (1u64 << (size - 1)) as f64 };
                let v = ((physical - self.offset) / self.factor).round();
                let v = if v.is_nan() { 0.0 } else { v.clamp(-half, half - 1.0) };
                (v as i64 as u64) & mask
            }
        }
    }

    /// Write raw bits into the payload, in the signal's byte order; bits outside the
    /// payload are left out.
    pub fn put(&self, data: &mut [u8], raw: u64) {
        let size = self.size as usize;
        for j in 0..size {
            // j counts from the value's least significant bit.
            let bit = (raw >> j) & 1;
            let (byte, shift) = if self.little_endian {
                let pos = self.start_bit as usize + j;
                (pos / 8, pos % 8)
            } else {
                let msb = (self.start_bit as usize / 8) * 8 + (7 - self.start_bit as usize % 8);
                let pos = msb + size - 1 - j;
                (pos / 8, 7 - pos % 8)
            };
            if let Some(b) = data.get_mut(byte) {
                *b = (*b & !(1 << shift)) | ((bit as u8) << shift);
            }
        }
    }

    /// The value-table label of a raw value.
    pub fn label(&self, raw: u64) -> Option<&str> {
        let key = self.raw_number(raw) as i64;
        self.choices.iter().find(|(v, _)| *v == key).map(|(_, l)| l.as_str())
    }
}

/// The `GenMsgCycleTime` of message `id`, ms: its own `BA_`, else the attribute's
/// default (`BA_DEF_DEF_`); `None` for 0 (sent on event) or none given.
fn cycle_time_ms(dbc: &can_dbc::Dbc, id: &can_dbc::MessageId) -> Option<f64> {
    let number = |v: &AttributeValue| match v {
        AttributeValue::Uint(n) => Some(*n as f64),
        AttributeValue::Int(n) => Some(*n as f64),
        AttributeValue::Double(x) => Some(*x),
        AttributeValue::String(_) => None,
    };
    let own = dbc
        .attribute_values_message
        .iter()
        .find(|a| a.name == "GenMsgCycleTime" && a.message_id == *id)
        .and_then(|a| number(&a.value));
    let default = || dbc.attribute_defaults.iter().find(|d| d.name == "GenMsgCycleTime").and_then(|d| number(&d.value));
    own.or_else(default).filter(|ms| ms.is_finite() && *ms > 0.0)
}

/// Whether message `id` is a J1939 parameter group: its `VFrameFormat` (own value, else
/// the attribute's default) is `J1939PG`; with no `VFrameFormat` for it, the DBC's
/// `ProtocolType` is `J1939`. `VFrameFormat` is an enum: its value is an index into
/// the `BA_DEF_` list, its default the name.
fn is_j1939(dbc: &can_dbc::Dbc, id: &can_dbc::MessageId) -> bool {
    const FORMAT: &str = "VFrameFormat";
    let names = dbc.attribute_definitions.iter().find_map(|d| match d {
        can_dbc::AttributeDefinition::Message(n, can_dbc::AttributeValueType::Enum(list)) if n == FORMAT => Some(list),
        _ => None,
    });
    let name = |v: &AttributeValue| -> Option<String> {
        match v {
            AttributeValue::String(s) => Some(s.clone()),
            AttributeValue::Uint(i) => names.and_then(|l| l.get(*i as usize)).cloned(),
            AttributeValue::Int(i) => names.and_then(|l| l.get(usize::try_from(*i).ok()?)).cloned(),
            AttributeValue::Double(_) => None,
        }
    };
    let own = dbc.attribute_values_message.iter().find(|a| a.name == FORMAT && a.message_id == *id);
    let format = match own {
        Some(a) => name(&a.value),
        None => dbc.attribute_defaults.iter().find(|d| d.name == FORMAT).and_then(|d| name(&d.value)),
    };
    match format {
        Some(f) => f == "J1939PG",
        None => dbc
            .attribute_values_database
            .iter()
            .any(|a| a.name == "ProtocolType" && matches!(&a.value, AttributeValue::String(p) if p == "J1939")),
    }
}

impl MessageDef {
    /// A payload of `size` bytes with the named signals set to physical values (others
    /// zero). Unknown names are an error naming the message's signals.
    pub fn encode(&self, values: &[(&str, f64)]) -> Result<Vec<u8>, String> {
        let mut data = vec![0u8; self.size as usize];
        for (name, v) in values {
            let s = self.signals.iter().find(|s| s.name == *name).ok_or_else(|| {
                format!(
                    "message {} has no signal `{name}`; it has: {}",
                    self.name,
                    self.signals.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", ")
                )
            })?;
            s.put(&mut data, s.encode_raw(*v));
        }
        Ok(data)
    }

    /// Decode every signal: `out[i]` is the physical value of `signals[i]`, or `None`
    /// when this frame does not carry it.
    pub fn decode(&self, data: &[u8], out: &mut Vec<Option<f64>>) {
        out.clear();
        out.resize(self.signals.len(), None);
        self.decode_each(data, |i, _, v| out[i] = Some(v));
    }

    /// `found(i, signal, physical value)` for each signal this frame carries, in DBC
    /// order, without a vector in between (the recorder encodes as it decodes).
    #[inline]
    pub fn decode_each(&self, data: &[u8], mut found: impl FnMut(usize, &SignalDef, f64)) {
        if self.switches.is_empty() {
            for (i, s) in self.signals.iter().enumerate() {
                if s.mux == Mux::Plain
                    && let Some(r) = s.raw(data)
                {
                    found(i, s, s.physical(r));
                }
            }
            return;
        }
        // Each switch's raw value, when the frame carries the switch (read in
        // dependency order, so a cascaded switch sees its own switch's value).
        let mut stack = [None; 16];
        let mut heap = Vec::new();
        let value: &mut [Option<i64>] = if self.signals.len() <= stack.len() {
            &mut stack[..self.signals.len()]
        } else {
            heap.resize(self.signals.len(), None);
            &mut heap
        };
        for &sw in &self.switches {
            let s = &self.signals[sw];
            if self.present(s, value) {
                value[sw] = s.raw(data).map(|r| s.raw_number(r) as i64);
            }
        }
        for (i, s) in self.signals.iter().enumerate() {
            if self.present(s, value)
                && let Some(r) = s.raw(data)
            {
                found(i, s, s.physical(r));
            }
        }
    }

    /// Whether a frame whose switches have these raw values carries `s`.
    #[inline]
    fn present(&self, s: &SignalDef, switch_values: &[Option<i64>]) -> bool {
        match &s.mux {
            Mux::Plain => true,
            Mux::When { switch, values } => {
                switch_values[*switch].is_some_and(|v| values.iter().any(|&(lo, hi)| lo <= v && v <= hi))
            }
            Mux::Unresolved => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DBC: &str = r#"VERSION ""

NS_ :

BS_:

BU_: RIG PC

BO_ 256 Motion: 8 RIG
 SG_ displacement_m : 0|24@1- (1E-006,0) [-0.3|0.3] "m" PC
 SG_ load_n : 24|24@1- (0.01,0) [-80000|80000] "N" PC
 SG_ counter : 48|16@1+ (1,0) [0|65535] "" PC

BO_ 257 BigEndian: 8 RIG
 SG_ pressure_pa : 7|24@0+ (1,0) [0|2000000] "Pa" PC
 SG_ temp_c : 31|12@0- (0.1,-10) [-50|150] "degC" PC
 SG_ state : 35|4@0+ (1,0) [0|15] "" PC

BO_ 2566914048 Ext: 8 RIG
 SG_ mode M : 0|8@1+ (1,0) [0|255] "" PC
 SG_ a m0 : 8|16@1+ (0.5,0) [0|1000] "" PC
 SG_ b m1 : 8|16@1- (1,100) [0|1000] "" PC

BO_ 300 Fd64: 64 RIG
 SG_ last : 504|8@1+ (1,0) [0|255] "" PC
 SG_ f32 : 0|32@1- (1,0) [0|0] "" PC

CM_ SG_ 256 load_n "Load cell, tension positive";
VAL_ 257 state 0 "idle" 1 "running" 2 "hold" 3 "fault" ;
SIG_VALTYPE_ 300 f32 : 1;
"#;

    /// The one-load path for 8-byte payloads gives what the byte-by-byte path gives,
    /// for every start bit and width in both byte orders (those that fit in 8 bytes),
    /// on payloads of many bit patterns, and payloads longer than 8 bytes too.
    #[test]
    fn one_load_raw_equals_byte_by_byte() {
        let mut sd = db().message("Motion").unwrap().signals[0].clone();
        let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
        let mut checked = 0;
        for _ in 0..40 {
            // A xorshift: payloads with every bit position set and clear.
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let mut data = x.to_le_bytes().to_vec();
            data.extend_from_slice(&(!x).to_be_bytes());
            for little_endian in [true, false] {
                for start_bit in 0..64 {
                    for size in 1..=64 {
                        sd.little_endian = little_endian;
                        sd.start_bit = start_bit;
                        sd.size = size;
                        for payload in [&data[..8], &data[..]] {
                            let general = sd.raw_bytes(payload);
                            if general.is_some() {
                                checked += 1;
                            }
                            assert_eq!(sd.raw(payload), general, "le {little_endian} start {start_bit} size {size}");
                        }
                    }
                }
            }
        }
        assert!(checked > 100_000, "{checked} placements checked");
    }

    /// Encoding is decoding's inverse to within half a step, for Intel and Motorola,
    /// signed and unsigned, and saturates instead of wrapping; a hand-computed payload
    /// pins the bit layout.
    #[test]
    fn encode_round_trips_and_saturates() {
        let db = db();
        let m = db.message("Motion").unwrap();
        let data = m.encode(&[("displacement_m", -0.012345), ("load_n", 15234.56), ("counter", 513.0)]).unwrap();
        // -12345 in 24-bit two's complement = 0xFFCFC7, little endian; 1523456 = 0x173F00.
        assert_eq!(data, vec![0xC7, 0xCF, 0xFF, 0x00, 0x3F, 0x17, 0x01, 0x02]);
        let mut out = Vec::new();
        m.decode(&data, &mut out);
        assert!((out[0].unwrap() + 0.012345).abs() < 0.5e-6);
        assert!((out[1].unwrap() - 15234.56).abs() < 0.005);
        let b = db.message("BigEndian").unwrap();
        let data = b.encode(&[("pressure_pa", 812_345.0), ("temp_c", -23.4), ("state", 3.0)]).unwrap();
        b.decode(&data, &mut out);
        assert_eq!(out[0], Some(812_345.0));
        assert!((out[1].unwrap() + 23.4).abs() < 0.05 + 1e-9, "{:?}", out[1]);
        assert_eq!(out[2], Some(3.0));
        // Saturation: 4-bit unsigned state 20 → 15; 12-bit signed far below → minimum.
        let data = b.encode(&[("state", 20.0), ("temp_c", -1e9)]).unwrap();
        b.decode(&data, &mut out);
        assert_eq!(out[2], Some(15.0));
        assert!((out[1].unwrap() - (-2048.0 * 0.1 - 10.0)).abs() < 1e-9);
        assert!(m.encode(&[("nope", 1.0)]).unwrap_err().contains("displacement_m"));
    }

    fn db() -> Database {
        Database::parse(Path::new("test.dbc"), DBC).unwrap()
    }

    /// Frames worked out by hand from the bit layouts above.
    #[test]
    fn decodes_hand_computed_frames() {
        let db = db();
        let mut out = Vec::new();
        // Motion: displacement = -1000 (0xFFFC18) µm, load = 12345.67 N (1234567 =
        // 0x12D687), counter = 0xBEEF. Intel: LSB first.
        let m = db.message("Motion").unwrap();
        m.decode(&[0x18, 0xFC, 0xFF, 0x87, 0xD6, 0x12, 0xEF, 0xBE], &mut out);
        assert!((out[0].unwrap() - -0.001).abs() < 1e-12);
        assert!((out[1].unwrap() - 12345.67).abs() < 1e-9);
        assert_eq!(out[2], Some(48879.0));
        // BigEndian: pressure_pa 7|24@0+ = bytes 0..3 MSB first = 0x07A120 = 500000;
        // temp_c 31|12@0- starts at byte 3 bit 7: byte 3 and the top nibble of byte 4, 0xFF6 = -10 →
        // -10 * 0.1 - 10 = -11.0; state 35|4@0+ = byte 4 bits 3..0 = 2.
        let b = db.message("BigEndian").unwrap();
        b.decode(&[0x07, 0xA1, 0x20, 0xFF, 0x62, 0, 0, 0], &mut out);
        assert_eq!(out[0], Some(500_000.0));
        assert!((out[1].unwrap() - -11.0).abs() < 1e-12, "{:?}", out[1]);
        assert_eq!(out[2], Some(2.0));
        assert_eq!(b.signals[2].label(2), Some("hold"));
        assert_eq!(db.message("Motion").unwrap().signals[1].comment.as_deref(), Some("Load cell, tension positive"));
    }

    #[test]
    fn multiplexed_signals_are_absent_not_zero() {
        let db = db();
        let m = db.message("Ext").unwrap();
        assert!(m.extended && m.id == 2566914048 - 0x8000_0000);
        assert_eq!((m.switches.as_slice(), m.signals[0].is_switch), (&[0][..], true));
        let mut out = Vec::new();
        m.decode(&[0, 0x10, 0x00, 0, 0, 0, 0, 0], &mut out);
        assert_eq!(out, vec![Some(0.0), Some(8.0), None]);
        m.decode(&[1, 0xFF, 0xFF, 0, 0, 0, 0, 0], &mut out);
        assert_eq!(out, vec![Some(1.0), None, Some(99.0)]);
        m.decode(&[7, 0xFF, 0xFF, 0, 0, 0, 0, 0], &mut out);
        assert_eq!(out, vec![Some(7.0), None, None]);
    }

    #[test]
    fn fd_payloads_floats_and_short_frames() {
        let db = db();
        let m = db.message("Fd64").unwrap();
        let mut data = [0u8; 64];
        data[63] = 0xAB;
        data[..4].copy_from_slice(&(-2.5f32).to_bits().to_le_bytes());
        let mut out = Vec::new();
        m.decode(&data, &mut out);
        assert_eq!(out, vec![Some(171.0), Some(-2.5)]);
        // A 12-byte frame does not reach bit 504.
        m.decode(&data[..12], &mut out);
        assert_eq!(out, vec![None, Some(-2.5)]);
    }

    #[test]
    fn frames_find_their_message_by_id_and_format() {
        let db = db();
        let f = Frame::data_frame(0, 256, false, &[0; 8]).unwrap();
        assert_eq!(db.message_for(&f).unwrap().name, "Motion");
        let f = Frame::data_frame(0, 256, true, &[0; 8]).unwrap();
        assert!(db.message_for(&f).is_none(), "29-bit 0x100 is another message");
        for id in [0u32, 0x101 + 0x200, 0x7FF] {
            let f = Frame::data_frame(0, id, false, &[0; 8]).unwrap();
            assert!(db.message_for(&f).is_none(), "{id:#X} is not in the DBC");
        }
        let f = Frame::data_frame(0, 0x18FF_0000 + 0x1A00, true, &[0; 8]).unwrap();
        assert!(db.message_for(&f).is_none());
    }

    #[test]
    fn malformed_dbc_names_file_and_line() {
        let bad = DBC.replace(
            " SG_ counter : 48|16@1+ (1,0) [0|65535] \"\" PC",
            " SG_ counter : 48|16@1+ (1,0 [0|65535] \"\" PC",
        );
        let e = Database::parse(Path::new("rig.dbc"), &bad).unwrap_err().to_string();
        assert!(e.contains("rig.dbc") && e.contains("line 12"), "{e}");
        let e = Database::parse(Path::new("x.dbc"), &DBC.replace("BO_ 300 Fd64: 64", "BO_ 300 Fd64: 65"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("at most 64"), "{e}");
        let e = Database::parse(Path::new("x.dbc"), &DBC.replace("BO_ 257 BigEndian", "BO_ 256 BigEndian"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 14: message BigEndian has id 256 (0x100), which line 9 already defines"), "{e}");
    }

    /// The issue's cascaded example (the layout of cantools' extended-multiplexing test
    /// files): MUX_A selects muxed_A_1 (1) or the second switch muxed_A_2_MUX_B (2),
    /// which selects muxed_B_0 (0) or muxed_B_1 (1). With MUX_A = 1, byte 3 is not
    /// muxed_B_1, whatever it holds.
    #[test]
    fn cascaded_multiplexing_follows_every_switch() {
        let text = r#"VERSION ""
BO_ 2147483649 ext_MUX_cascaded: 8 Vector__XXX
 SG_ muxed_B_1 m1 : 24|8@1- (1,0) [0|0] "" Vector__XXX
 SG_ muxed_B_0 m0 : 16|8@1- (1,0) [0|0] "" Vector__XXX
 SG_ muxed_A_1 m1 : 8|8@1- (1,0) [0|0] "" Vector__XXX
 SG_ muxed_A_2_MUX_B m2M : 8|8@1- (1,0) [0|0] "" Vector__XXX
 SG_ MUX_A M : 0|8@1- (1,0) [0|0] "" Vector__XXX
SG_MUL_VAL_ 2147483649 muxed_B_1 muxed_A_2_MUX_B 1-1;
SG_MUL_VAL_ 2147483649 muxed_B_0 muxed_A_2_MUX_B 0-0;
SG_MUL_VAL_ 2147483649 muxed_A_2_MUX_B MUX_A 2-2;
SG_MUL_VAL_ 2147483649 muxed_A_1 MUX_A 1-1;
"#;
        let db = Database::parse(Path::new("c.dbc"), text).unwrap();
        assert!(db.warnings.is_empty(), "{:?}", db.warnings);
        let m = &db.messages[0];
        let present = |data: &[u8]| {
            let mut got = Vec::new();
            m.decode_each(data, |_, s, v| got.push((s.name.clone(), v)));
            got
        };
        let named = |v: &[(&str, f64)]| v.iter().map(|(n, x)| (n.to_string(), *x)).collect::<Vec<_>>();
        assert_eq!(present(&[1, 5, 0, 7, 0, 0, 0, 0]), named(&[("muxed_A_1", 5.0), ("MUX_A", 1.0)]));
        assert_eq!(
            present(&[2, 1, 0, 7, 0, 0, 0, 0]),
            named(&[("muxed_B_1", 7.0), ("muxed_A_2_MUX_B", 1.0), ("MUX_A", 2.0)])
        );
        assert_eq!(
            present(&[2, 0, 9, 7, 0, 0, 0, 0]),
            named(&[("muxed_B_0", 9.0), ("muxed_A_2_MUX_B", 0.0), ("MUX_A", 2.0)])
        );
        // MUX_A 3 selects nothing; the second switch 5 selects nothing either.
        assert_eq!(present(&[3, 1, 9, 7, 0, 0, 0, 0]), named(&[("MUX_A", 3.0)]));
        assert_eq!(present(&[2, 5, 9, 7, 0, 0, 0, 0]), named(&[("muxed_A_2_MUX_B", 5.0), ("MUX_A", 2.0)]));
    }

    /// SG_MUL_VAL_ ranges select a signal for every value they hold; in a message with
    /// one switch they add to the `m<N>` value. A multiplexed signal in a message with
    /// two switches and no SG_MUL_VAL_ is not guessed at: it is never decoded, and
    /// the warning names its line.
    #[test]
    fn extended_multiplexing_ranges_and_what_is_left_open() {
        let text = r#"VERSION ""
BO_ 300 Ranges: 8 X
 SG_ sel M : 0|8@1+ (1,0) [0|0] "" X
 SG_ a m1 : 8|8@1+ (1,0) [0|0] "" X
 SG_ b m5 : 16|8@1+ (1,0) [0|0] "" X
BO_ 301 TwoSwitches: 8 X
 SG_ s1 M : 0|8@1+ (1,0) [0|0] "" X
 SG_ s2 M : 8|8@1+ (1,0) [0|0] "" X
 SG_ x m1 : 16|8@1+ (1,0) [0|0] "" X
 SG_ y m2 : 24|8@1+ (1,0) [0|0] "" X
SG_MUL_VAL_ 300 b sel 5-5, 16-24;
SG_MUL_VAL_ 301 y s2 2-3;
"#;
        let db = Database::parse(Path::new("r.dbc"), text).unwrap();
        let r = db.message("Ranges").unwrap();
        let mut out = Vec::new();
        for (sel, want) in [(1u8, [true, false]), (5, [false, true]), (16, [false, true]), (24, [false, true])] {
            r.decode(&[sel, 10, 20, 0, 0, 0, 0, 0], &mut out);
            assert_eq!([out[1].is_some(), out[2].is_some()], want, "sel {sel}");
        }
        r.decode(&[25, 10, 20, 0, 0, 0, 0, 0], &mut out);
        assert_eq!(out, vec![Some(25.0), None, None]);
        let t = db.message("TwoSwitches").unwrap();
        t.decode(&[1, 3, 7, 8, 0, 0, 0, 0], &mut out);
        assert_eq!(out, vec![Some(1.0), Some(3.0), None, Some(8.0)], "y by s2 in 2..=3; x is not decoded");
        assert_eq!(db.warnings.len(), 1, "{:?}", db.warnings);
        assert!(db.warnings[0].starts_with("line 9: TwoSwitches.x is multiplexed (m1) but TwoSwitches has 2"));
        assert!(db.warnings[0].contains("SG_MUL_VAL_ 301 x <switch> 1-1;"), "{}", db.warnings[0]);
    }

    /// Long names (over 32 characters) are in attributes: they are the names, the
    /// short ones aliases. A 29-bit id written without the extended flag keeps all its
    /// bits (can-dbc cuts it to 16), with a warning; two messages on one 29-bit id are
    /// refused with the id as written.
    #[test]
    fn long_names_and_ids_as_written() {
        let text = r#"VERSION ""
BA_DEF_ SG_  "SystemSignalLongSymbol" STRING ;
BA_DEF_ BO_  "SystemMessageLongSymbol" STRING ;
BO_ 2147484000 ShortMessageName: 8 X
 SG_ Short_signal_name_cut_at_32_char : 0|16@1+ (0.5,0) [0|0] "bar" X
BO_ 274923520 NoFlag: 8 X
 SG_ v : 0|8@1+ (1,0) [0|0] "" X
BA_ "SystemMessageLongSymbol" BO_ 2147484000 "Short_message_name_that_is_longer_than_32";
BA_ "SystemSignalLongSymbol" SG_ 2147484000 Short_signal_name_cut_at_32_char "Short_signal_name_cut_at_32_characters_long";
"#;
        let db = Database::parse(Path::new("l.dbc"), text).unwrap();
        let m = db.message("ShortMessageName").unwrap();
        assert_eq!(m.name, "Short_message_name_that_is_longer_than_32");
        assert_eq!(m.alias.as_deref(), Some("ShortMessageName"));
        assert_eq!(m.signals[0].name, "Short_signal_name_cut_at_32_characters_long");
        assert_eq!(m.signals[0].alias.as_deref(), Some("Short_signal_name_cut_at_32_char"));
        let n = db.message("NoFlag").unwrap();
        assert_eq!((n.id, n.extended), (274_923_520, true));
        assert_eq!(db.warnings.len(), 1, "{:?}", db.warnings);
        assert!(
            db.warnings[0].starts_with("line 6: message NoFlag has id 274923520 (0x10630000)"),
            "{:?}",
            db.warnings
        );
        let f = Frame::data_frame(0, 0x1063_0000, true, &[7; 8]).unwrap();
        assert_eq!(db.message_for(&f).map(|m| m.name.as_str()), Some("NoFlag"));
        assert!(db.message_for(&Frame::data_frame(0, 0, false, &[7; 8]).unwrap()).is_none(), "not standard id 0");
        let twice = text.replace("BO_ 2147484000 ShortMessageName", "BO_ 274923520 ShortMessageName");
        let e = Database::parse(Path::new("l.dbc"), &twice).unwrap_err().to_string();
        assert!(
            e.contains("line 6: message NoFlag has id 274923520 (29-bit 0x10630000), which line 4 already defines"),
            "{e}"
        );
    }

    /// A signal past its message's declared size is a warning naming the line of its
    /// SG_ (cantools refuses the file); it still decodes from a frame long enough. One
    /// that ends in the last byte is fine.
    #[test]
    fn signal_outside_its_message_names_the_line() {
        let text = "VERSION \"\"\n\nBO_ 256 Foo: 8 X\n SG_ a : 0|16@1+ (0.1,0) [0|10] \"m\" X\n SG_ b : 56|8@1+ (1,0) [0|1] \"\" X\n";
        let parse = |t: &str| Database::parse(Path::new("x.dbc"), t).unwrap();
        let db = parse(text);
        assert_eq!((db.messages[0].signals.len(), db.warnings.len()), (2, 0));
        let db = parse(&text.replace("56|8@1+", "60|8@1+"));
        assert_eq!(db.warnings.len(), 1);
        assert!(
            db.warnings[0].starts_with("line 5: signal Foo.b reaches byte 8 but Foo declares 8 bytes"),
            "{:?}",
            db.warnings
        );
        let mut out = Vec::new();
        db.messages[0].decode(&[0x0A, 0, 0, 0, 0, 0, 0, 0x30, 0x0F], &mut out);
        assert_eq!(out, vec![Some(1.0), Some(243.0)], "bits 60..67 of a 9-byte frame");
        db.messages[0].decode(&[0x0A, 0, 0, 0, 0, 0, 0, 0x30], &mut out);
        assert_eq!(out, vec![Some(1.0), None], "an 8-byte frame does not carry it");
        // Motorola: start bit 7 is byte 0's MSB; 16 bits end in byte 1, from 63 in byte 8.
        let moto = text.replace("0|16@1+", "7|16@0+");
        assert!(parse(&moto).warnings.is_empty());
        let w = parse(&moto.replace("7|16@0+", "63|16@0+")).warnings;
        assert!(w.len() == 1 && w[0].starts_with("line 4: signal Foo.a reaches byte 8"), "{w:?}");
    }

    #[test]
    fn j1939_messages_match_by_pgn_from_any_sender() {
        let db = Database::parse(Path::new("j1939.dbc"), include_str!("../../../tests/data/j1939.dbc")).unwrap();
        let j: Vec<(&str, bool)> = db.messages.iter().map(|m| (m.name.as_str(), m.j1939)).collect();
        // What cantools says too: the gateway's VFrameFormat is ExtendedCAN.
        assert_eq!(
            j,
            [("EEC1", true), ("CCVS1", true), ("DM1", true), ("AirSuspensionState", true), ("GatewayStatus", false)]
        );
        let name = |id: u32| db.message_for(&Frame::data_frame(0, id, true, &[0; 8]).unwrap()).map(|m| m.name.clone());
        // EEC1 (PGN 61444) from engine #1 and #2, at another priority.
        assert_eq!(name(0x0CF0_0400).as_deref(), Some("EEC1"));
        assert_eq!(name(0x0CF0_0401).as_deref(), Some("EEC1"));
        assert_eq!(name(0x18F0_0401).as_deref(), Some("EEC1"));
        // PDU1: the destination is masked too.
        assert_eq!(name(0x18EF_002F).as_deref(), Some("AirSuspensionState"));
        // Not J1939: only its whole id.
        assert_eq!(name(0x18FF_2010).as_deref(), Some("GatewayStatus"));
        assert_eq!(name(0x18FF_2011), None);
        // The same PGN on another data page is another PGN; a standard id never matches.
        assert_eq!(name(0x0DF0_0400), None);
        assert!(db.message_for(&Frame::data_frame(0, 0x400, false, &[0; 8]).unwrap()).is_none());
        assert_eq!(db.message("AirSuspensionState").unwrap().size, 20);
        // Without ProtocolType or VFrameFormat an extended message is plain CAN.
        let plain = Database::parse(
            Path::new("p.dbc"),
            "VERSION \"\"\nBU_: A\nBO_ 2364539904 E: 8 A\n SG_ s : 0|8@1+ (1,0) [0|255] \"\" A\n",
        )
        .unwrap();
        assert!(!plain.messages[0].j1939);
        assert!(plain.message_for(&Frame::data_frame(0, 0x0CF0_0401, true, &[0; 8]).unwrap()).is_none());
        // A 65-byte message is refused unless it is J1939.
        let big = "VERSION \"\"\nBU_: A\nBO_ 2364539904 E: 100 A\n SG_ s : 792|8@1+ (1,0) [0|255] \"\" A\n";
        let e = Database::parse(Path::new("b.dbc"), big).unwrap_err().to_string();
        assert!(e.contains("CAN FD carries at most 64") && e.contains("J1939PG"), "{e}");
        let j1939 = format!(
            "{big}BA_DEF_ BO_ \"VFrameFormat\" ENUM \"StandardCAN\",\"ExtendedCAN\",\"reserved\",\"J1939PG\";\nBA_ \"VFrameFormat\" BO_ 2364539904 3;\n"
        );
        let db = Database::parse(Path::new("b.dbc"), &j1939).unwrap();
        assert!(db.messages[0].j1939);
        let mut data = vec![0u8; 100];
        data[99] = 42;
        let mut out = Vec::new();
        db.messages[0].decode(&data, &mut out);
        assert_eq!(out, [Some(42.0)]);
    }
}
