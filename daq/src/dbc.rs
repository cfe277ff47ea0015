//! DBC signal definitions and decoding.
//!
//! [`Database::parse`] reads a DBC with the `can-dbc` crate and keeps what decoding
//! needs. [`MessageDef::decode`] is pure: payload bytes in, one value per signal out.
//! It handles Intel (little-endian) and Motorola (big-endian) byte order, signed and
//! unsigned raw values, IEEE float and double signals (`SIG_VALTYPE_`), scale and
//! offset, value tables (choices), simple multiplexing (one switch, `m<N>` signals), and
//! payloads up to 64 bytes (CAN FD). A signal that the frame does not carry (another
//! multiplexer value, or a payload too short for it) decodes to `None`, never to 0.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use can_dbc::{ByteOrder, MessageId, MultiplexIndicator, SignalExtendedValueType, ValueType};

use crate::error::{DaqError, Result};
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

/// Whether a signal is always present or depends on the multiplexer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mux {
    /// Always present.
    Plain,
    /// The multiplexer switch itself.
    Switch,
    /// Present only when the switch's raw value is this.
    When(u64),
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
    /// Whether it is multiplexed.
    pub mux: Mux,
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
    /// Identifier without the extended flag.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Payload size declared in the DBC, bytes.
    pub size: u32,
    /// Its signals, in DBC order.
    pub signals: Vec<SignalDef>,
    /// Index of the multiplexer switch in `signals`.
    pub switch: Option<usize>,
    /// The DBC comment.
    pub comment: Option<String>,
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
        let bytes = std::fs::read(path).map_err(|e| DaqError::io(path, "cannot read DBC", e))?;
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
        let bad = |message: String| DaqError::Dbc { path: path.to_path_buf(), message };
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
        for m in &dbc.messages {
            let (id, extended) = match m.id {
                MessageId::Standard(id) => (id as u32, false),
                MessageId::Extended(id) => (id, true),
            };
            if m.size > 64 {
                return Err(bad(format!("message {} declares {} bytes; CAN FD carries at most 64", m.name, m.size)));
            }
            let mut signals = Vec::with_capacity(m.signals.len());
            let mut switch = None;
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
                let mux = match s.multiplexer_indicator {
                    MultiplexIndicator::Plain => Mux::Plain,
                    MultiplexIndicator::Multiplexor => {
                        switch = Some(signals.len());
                        Mux::Switch
                    }
                    MultiplexIndicator::MultiplexedSignal(v)
                    | MultiplexIndicator::MultiplexorAndMultiplexedSignal(v) => Mux::When(v),
                };
                let choices = dbc
                    .value_descriptions_for_signal(m.id, &s.name)
                    .map(|v| v.iter().map(|d| (d.id, d.description.clone())).collect())
                    .unwrap_or_default();
                let little_endian = s.byte_order == ByteOrder::LittleEndian;
                let def = SignalDef {
                    name: s.name.clone(),
                    start_bit: s.start_bit as u32,
                    size: s.size as u32,
                    little_endian,
                    kind,
                    factor: s.factor,
                    offset: s.offset,
                    min: numeric(&s.min),
                    max: numeric(&s.max),
                    unit: s.unit.clone(),
                    mux,
                    choices,
                    comment: dbc.signal_comment(m.id, &s.name).map(str::to_string),
                };
                let last = def.last_bit();
                if last >= 512 {
                    return Err(bad(format!("signal {}.{} ends at bit {last}, beyond 64 bytes", m.name, s.name)));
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
            let idx = db.messages.len();
            if db.by_id.insert((id, extended), idx).is_some() {
                return Err(bad(format!("message id {id:#X} is defined twice")));
            }
            if !extended && id < 0x800 && idx < u16::MAX as usize {
                db.standard.resize(0x800, 0);
                db.standard[id as usize] = idx as u16 + 1;
            }
            db.messages.push(MessageDef {
                name: m.name.clone(),
                id,
                extended,
                size: m.size as u32,
                signals,
                switch,
                comment: dbc.message_comment(m.id).map(str::to_string),
            });
        }
        Ok(db)
    }

    /// The message a frame belongs to, if the DBC knows it.
    pub fn message_for(&self, frame: &Frame) -> Option<&MessageDef> {
        self.message_index(frame).map(|i| &self.messages[i])
    }

    /// Index in `messages` of the frame's message (none for error and remote frames).
    pub fn message_index(&self, frame: &Frame) -> Option<usize> {
        if frame.is_error() || frame.is_rtr() {
            return None;
        }
        if !frame.is_extended()
            && let Some(&i) = self.standard.get(frame.id as usize)
        {
            return i.checked_sub(1).map(usize::from);
        }
        self.by_id.get(&(frame.id, frame.is_extended())).copied()
    }

    /// A message by name.
    pub fn message(&self, name: &str) -> Option<&MessageDef> {
        self.messages.iter().find(|m| m.name == name)
    }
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
        let switch = self.switch.and_then(|i| self.signals[i].raw(data));
        for (i, s) in self.signals.iter().enumerate() {
            let present = match s.mux {
                Mux::Plain | Mux::Switch => true,
                Mux::When(v) => switch == Some(v),
            };
            if present && let Some(r) = s.raw(data) {
                found(i, s, s.physical(r));
            }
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
        assert!(e.contains("defined twice"), "{e}");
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
}
