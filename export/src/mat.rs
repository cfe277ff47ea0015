//! MATLAB MAT-files, Level 5 (the "v5"/"v7" format without compression): what MATLAB
//! `load` and `scipy.io.loadmat` read.
//!
//! v5 rather than v7.3 (HDF5): it needs no HDF5 library and every MATLAB since 5 and
//! scipy read it. Its element sizes are 32-bit, and MATLAB refuses a v5 variable of 2
//! GiB or more, so a message whose struct would reach that is refused with its name
//! and what to do (a time window, fewer signals, or Parquet), never written cut.
//!
//! Layout: a 128-byte header (text, version 0x0100, `IM` for little-endian), then one
//! `miMATRIX` element per variable. A struct is its field-name length, the names
//! padded to it, then one matrix per field. Doubles are column vectors, text is
//! `mxCHAR` in UTF-16 code units.

use std::collections::HashSet;
use std::io::{Seek, Write};
use std::path::Path;

use crate::{ExportError, Result};

const MI_INT8: u32 = 1;
const MI_UINT16: u32 = 4;
const MI_INT32: u32 = 5;
const MI_UINT32: u32 = 6;
const MI_DOUBLE: u32 = 9;
const MI_MATRIX: u32 = 14;
const MX_STRUCT: u32 = 2;
const MX_CHAR: u32 = 4;
const MX_DOUBLE: u32 = 6;

/// MATLAB's longest variable or field name (`namelengthmax`).
pub const NAME_MAX: usize = 63;
/// MATLAB refuses a v5 variable of this size or more, bytes.
pub const VARIABLE_MAX: u64 = 1 << 31;

/// A value to write.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// A column of doubles (N × 1).
    Doubles(Vec<f64>),
    /// A character row vector.
    Text(String),
    /// A 1 × 1 struct, fields in order (names already valid: see [`matlab_name`]).
    Struct(Vec<(String, Value)>),
    /// A column of this many doubles whose values come later: [`create`] leaves room
    /// for them and [`Columns::push`] fills it, so a long column is never held.
    Later(u64),
}

/// A valid MATLAB name for `s`, unique among `taken` (which it joins): letters,
/// digits and `_`, starting with a letter, at most 63 characters. Every other
/// character becomes `_`, a name that does not start with a letter gets an `x` in
/// front, a long one is cut, and a name already taken gets `_2`, `_3`, ...
pub fn matlab_name(s: &str, taken: &mut HashSet<String>) -> String {
    let mut n: String = s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' { c } else { '_' }).collect();
    if !n.starts_with(|c: char| c.is_ascii_alphabetic()) {
        n.insert(0, 'x');
    }
    n.truncate(NAME_MAX);
    let mut out = n.clone();
    let mut k = 2;
    while taken.contains(&out) {
        let suffix = format!("_{k}");
        out = format!("{}{suffix}", &n[..n.len().min(NAME_MAX - suffix.len())]);
        k += 1;
    }
    taken.insert(out.clone());
    out
}

/// A data element: tag (type, byte count), data, padding to 8 bytes.
fn element(out: &mut Vec<u8>, kind: u32, data: &[u8]) {
    out.extend_from_slice(&kind.to_le_bytes());
    out.extend_from_slice(&(data.len() as u32).to_le_bytes());
    out.extend_from_slice(data);
    out.resize(out.len().next_multiple_of(8), 0);
}

fn int32s(v: &[i32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// A stretch of a MAT-file: bytes, or room left for a [`Value::Later`] column.
#[derive(Debug)]
enum Part {
    Bytes(Vec<u8>),
    Room(u64),
}

fn parts_len(parts: &[Part]) -> u64 {
    parts
        .iter()
        .map(|p| match p {
            Part::Bytes(b) => b.len() as u64,
            Part::Room(n) => *n,
        })
        .sum()
}

/// `value` as one `miMATRIX` element named `name` (empty for fields), in parts.
fn matrix_parts(name: &str, value: &Value, out: &mut Vec<Part>) {
    let mut body = Vec::new();
    let mut rest = Vec::new();
    let (class, dims) = match value {
        Value::Doubles(v) => (MX_DOUBLE, [v.len() as i32, 1]),
        Value::Later(n) => (MX_DOUBLE, [*n as i32, 1]),
        Value::Text(t) => (MX_CHAR, [1, t.encode_utf16().count() as i32]),
        Value::Struct(_) => (MX_STRUCT, [1, 1]),
    };
    let flags: Vec<u8> = [class, 0u32].iter().flat_map(|x| x.to_le_bytes()).collect();
    element(&mut body, MI_UINT32, &flags);
    element(&mut body, MI_INT32, &int32s(&dims));
    element(&mut body, MI_INT8, name.as_bytes());
    match value {
        Value::Doubles(v) => {
            let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
            element(&mut body, MI_DOUBLE, &bytes);
        }
        Value::Later(n) => {
            // The tag now, the doubles (a multiple of 8 bytes: no padding) later.
            body.extend_from_slice(&MI_DOUBLE.to_le_bytes());
            body.extend_from_slice(&((8 * n) as u32).to_le_bytes());
            rest.push(Part::Room(8 * n));
        }
        Value::Text(t) => {
            let bytes: Vec<u8> = t.encode_utf16().flat_map(|u| u.to_le_bytes()).collect();
            element(&mut body, MI_UINT16, &bytes);
        }
        Value::Struct(fields) => {
            let len = fields.iter().map(|(n, _)| n.len()).max().unwrap_or(0) + 1;
            element(&mut body, MI_INT32, &int32s(&[len as i32]));
            let mut names = Vec::with_capacity(len * fields.len());
            for (n, _) in fields {
                names.extend_from_slice(n.as_bytes());
                names.resize(names.len() + len - n.len(), 0);
            }
            element(&mut body, MI_INT8, &names);
            for (_, v) in fields {
                matrix_parts("", v, &mut rest);
            }
        }
    }
    let total = body.len() as u64 + parts_len(&rest);
    let mut head = Vec::with_capacity(body.len() + 8);
    head.extend_from_slice(&MI_MATRIX.to_le_bytes());
    head.extend_from_slice(&(total as u32).to_le_bytes());
    head.extend_from_slice(&body);
    out.push(Part::Bytes(head));
    // Adjacent bytes in one part: one write each.
    for p in rest {
        match (out.last_mut(), p) {
            (Some(Part::Bytes(a)), Part::Bytes(b)) => a.extend_from_slice(&b),
            (_, p) => out.push(p),
        }
    }
}

#[cfg(test)]
fn matrix(name: &str, value: &Value) -> Vec<u8> {
    let mut parts = Vec::new();
    matrix_parts(name, value, &mut parts);
    parts
        .into_iter()
        .flat_map(|p| match p {
            Part::Bytes(b) => b,
            Part::Room(n) => vec![0; n as usize],
        })
        .collect()
}

/// Bytes `value` takes as a variable, before writing: the check against
/// [`VARIABLE_MAX`] without building it.
fn size(value: &Value) -> u64 {
    let pad = |n: u64| n.next_multiple_of(8);
    let head = 8 + 16 + 16 + 8 + 64; // tag, flags, dims, name (at most 63 + padding)
    head + match value {
        Value::Doubles(v) => 8 + pad(8 * v.len() as u64),
        Value::Later(n) => 8 + 8 * n,
        Value::Text(t) => 8 + pad(2 * t.encode_utf16().count() as u64),
        Value::Struct(f) => 8 + 8 + pad(64 * f.len() as u64) + f.iter().map(|(_, v)| size(v)).sum::<u64>(),
    }
}

/// Write `variables` (names valid, see [`matlab_name`]) to `path`. A variable of 2 GiB
/// or more is refused before anything is written.
pub fn write(path: &Path, variables: &[(String, Value)], header_text: &str) -> Result<()> {
    create(path, variables, header_text)?.finish()
}

/// Write `variables` to `path`, leaving room for their [`Value::Later`] columns, which
/// [`Columns::push`] then fills in the order they appear. A variable of 2 GiB or more is
/// refused before anything is written.
pub fn create(path: &Path, variables: &[(String, Value)], header_text: &str) -> Result<Columns> {
    create_limited(path, variables, header_text, VARIABLE_MAX)
}

fn create_limited(path: &Path, variables: &[(String, Value)], header_text: &str, limit: u64) -> Result<Columns> {
    for (name, v) in variables {
        let bytes = size(v);
        if bytes >= limit {
            return Err(ExportError::Selection(format!(
                "{}: `{name}` would take {:.2} GiB, and a MAT v5 variable must stay under 2 GiB; export a time window \
                 (--start/--end), fewer signals (--signals), or --format parquet",
                path.display(),
                bytes as f64 / (1u64 << 30) as f64
            )));
        }
    }
    let io = |source| ExportError::Io { path: path.to_path_buf(), action: "cannot write", source };
    let file = std::fs::File::create(path).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        action: "cannot create",
        source,
    })?;
    let mut w = std::io::BufWriter::with_capacity(1 << 20, file);
    let mut head = format!("MATLAB 5.0 MAT-file, {header_text}").into_bytes();
    head.truncate(116);
    head.resize(116, b' ');
    head.extend_from_slice(&[0; 8]);
    head.extend_from_slice(&0x0100u16.to_le_bytes());
    head.extend_from_slice(b"IM");
    w.write_all(&head).map_err(io)?;
    let mut at = head.len() as u64;
    let mut rooms = Vec::new();
    for (name, v) in variables {
        let mut parts = Vec::new();
        matrix_parts(name, v, &mut parts);
        for p in parts {
            match p {
                Part::Bytes(b) => {
                    w.write_all(&b).map_err(io)?;
                    at += b.len() as u64;
                }
                Part::Room(n) => {
                    w.seek(std::io::SeekFrom::Current(n as i64)).map_err(io)?;
                    rooms.push(Room { at, len: n, filled: 0, pending: Vec::new() });
                    at += n;
                }
            }
        }
    }
    let file = w.into_inner().map_err(|e| io(e.into_error()))?;
    // Room at the very end is not yet in the file: its length says it is there.
    file.set_len(at).map_err(io)?;
    Ok(Columns { path: path.to_path_buf(), file, rooms })
}

/// The room [`create`] left for one [`Value::Later`] column.
#[derive(Debug)]
struct Room {
    at: u64,
    len: u64,
    filled: u64,
    pending: Vec<u8>,
}

/// Bytes a column gathers before it is written (per column: a table of many signals
/// holds this much for each).
const PENDING_BYTES: usize = 256 << 10;

/// The [`Value::Later`] columns of a file [`create`] wrote, filled as values come.
#[derive(Debug)]
pub struct Columns {
    path: std::path::PathBuf,
    file: std::fs::File,
    rooms: Vec<Room>,
}

impl Columns {
    /// Append `values` to the `k`-th [`Value::Later`] column (in the order of the
    /// variables and fields). More values than the room was made for is an error.
    pub fn push(&mut self, k: usize, values: &[f64]) -> Result<()> {
        let path = self.path.clone();
        let r = self.rooms.get_mut(k).ok_or_else(|| ExportError::Io {
            path: path.clone(),
            action: "cannot write",
            source: std::io::Error::other(format!("no column {k}")),
        })?;
        if r.filled + r.pending.len() as u64 + 8 * values.len() as u64 > r.len {
            return Err(ExportError::Io {
                path,
                action: "cannot write",
                source: std::io::Error::other(format!(
                    "column {k} was made for {} values and got more; was the recording written to meanwhile?",
                    r.len / 8
                )),
            });
        }
        r.pending.extend(values.iter().flat_map(|x| x.to_le_bytes()));
        if r.pending.len() >= PENDING_BYTES {
            Self::write_pending(&self.file, &self.path, r)?;
        }
        Ok(())
    }

    fn write_pending(file: &std::fs::File, path: &Path, r: &mut Room) -> Result<()> {
        use std::os::unix::fs::FileExt;
        file.write_all_at(&r.pending, r.at + r.filled).map_err(|source| ExportError::Io {
            path: path.to_path_buf(),
            action: "cannot write",
            source,
        })?;
        r.filled += r.pending.len() as u64;
        r.pending.clear();
        Ok(())
    }

    /// Write what is gathered and check every column got the values it was made for.
    pub fn finish(mut self) -> Result<()> {
        for (k, r) in self.rooms.iter_mut().enumerate() {
            Self::write_pending(&self.file, &self.path, r)?;
            if r.filled != r.len {
                return Err(ExportError::Io {
                    path: self.path.clone(),
                    action: "cannot write",
                    source: std::io::Error::other(format!(
                        "column {k} got {} of the {} values it was made for; was the recording written to meanwhile?",
                        r.filled / 8,
                        r.len / 8
                    )),
                });
            }
        }
        Ok(())
    }
}

// ------------------------------------------------------------------------ reading

const MI_UINT8: u32 = 2;
const MI_INT16: u32 = 3;
const MI_SINGLE: u32 = 7;
const MI_INT64: u32 = 12;
const MI_UINT64: u32 = 13;
const MI_COMPRESSED: u32 = 15;
/// Largest inflated variable read, bytes (a zlib bomb stops here).
const INFLATE_MAX: u64 = 4 << 30;

/// A numeric column read from a MAT-file: its name and values.
pub type Column = (String, Vec<f64>);

/// The numeric columns of a MAT-file (v5/v6/v7: MATLAB's `save` default, compressed
/// or not), as the external-results mapping names them: a vector variable `t` is
/// `t`; a matrix `y` of k columns is `y(:,1)` ... `y(:,k)`; a struct's fields are
/// `s.field` (nested: `simout.signals.values(:,2)`, as Simulink's "structure with
/// time" saves), a struct array's `s(2).field`. Every numeric class is read as
/// doubles; text, cells, sparse, complex and objects are left out. v7.3 files (HDF5)
/// are refused with what to do. Every length is checked against the file.
pub fn read(path: &Path) -> Result<Vec<Column>> {
    let bytes = std::fs::read(path).map_err(|source| ExportError::Io {
        path: path.to_path_buf(),
        action: "cannot read",
        source,
    })?;
    parse(path, &bytes)
}

/// [`read`] on bytes already in memory (`path` names them in errors).
pub fn parse(path: &Path, bytes: &[u8]) -> Result<Vec<Column>> {
    let bad = |offset: usize, message: String| ExportError::Table {
        path: path.to_path_buf(),
        message: format!("MAT-file, byte {offset}: {message}"),
    };
    if bytes.len() < 128 {
        return Err(bad(0, "shorter than the 128-byte MAT-file header".into()));
    }
    if bytes.starts_with(b"MATLAB 7.3") || bytes[..128].windows(4).any(|w| w == b"HDF\r") {
        return Err(bad(
            0,
            "a v7.3 MAT-file (HDF5), which is not read: save it with `save(..., '-v7')` or export CSV".into(),
        ));
    }
    match &bytes[126..128] {
        b"IM" => {}
        b"MI" => return Err(bad(126, "big-endian MAT-file; save it on a little-endian machine or as CSV".into())),
        _ => return Err(bad(126, "no endian indicator: not a MAT-file (v5 or later)".into())),
    }
    let mut out = Vec::new();
    let mut at = 128;
    while at + 8 <= bytes.len() {
        let (kind, data, next) = tag(bytes, at).map_err(|m| bad(at, m))?;
        match kind {
            MI_MATRIX => variable(data, "", 0, &mut out).map_err(|m| bad(at, m))?,
            MI_COMPRESSED => {
                use std::io::Read;
                let mut inflated = Vec::new();
                flate2::read::ZlibDecoder::new(data)
                    .take(INFLATE_MAX)
                    .read_to_end(&mut inflated)
                    .map_err(|e| bad(at, format!("compressed variable does not inflate: {e}")))?;
                let mut k = 0;
                while k + 8 <= inflated.len() {
                    let (kind, data, next) = tag(&inflated, k).map_err(|m| bad(at, format!("inside it: {m}")))?;
                    if kind == MI_MATRIX {
                        variable(data, "", 0, &mut out).map_err(|m| bad(at, m))?;
                    }
                    k = next;
                }
            }
            _ => {}
        }
        at = next;
    }
    Ok(out)
}

/// The element at `at`: its type, its data, and where the next one starts (data padded
/// to 8 bytes; a small element holds up to 4 bytes in its tag).
fn tag(b: &[u8], at: usize) -> std::result::Result<(u32, &[u8], usize), String> {
    let word = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().expect("4 bytes"));
    if at + 8 > b.len() {
        return Err("an element's tag is cut off".into());
    }
    let first = word(at);
    if first >> 16 != 0 {
        let n = (first >> 16) as usize;
        if n > 4 {
            return Err(format!("small element of {n} bytes (at most 4)"));
        }
        return Ok((first & 0xFFFF, &b[at + 4..at + 4 + n], at + 8));
    }
    let n = word(at + 4) as usize;
    let end = (at + 8).checked_add(n).filter(|&e| e <= b.len()).ok_or_else(|| {
        format!("an element of type {first} claims {n} bytes, {} are left", b.len().saturating_sub(at + 8))
    })?;
    // Compressed elements are not padded; everything else is, to 8 bytes.
    let next = if first == MI_COMPRESSED { end } else { end.next_multiple_of(8).min(b.len()) };
    Ok((first, &b[at + 8..end], next))
}

/// Numbers of a numeric element as doubles.
fn numbers(kind: u32, d: &[u8]) -> Option<Vec<f64>> {
    macro_rules! each {
        ($t:ty) => {
            d.chunks_exact(std::mem::size_of::<$t>())
                .map(|c| <$t>::from_le_bytes(c.try_into().expect("size of the type")) as f64)
                .collect()
        };
    }
    Some(match kind {
        MI_INT8 => d.iter().map(|&x| x as i8 as f64).collect(),
        MI_UINT8 => d.iter().map(|&x| x as f64).collect(),
        MI_INT16 => each!(i16),
        MI_UINT16 => each!(u16),
        MI_INT32 => each!(i32),
        MI_UINT32 => each!(u32),
        MI_SINGLE => each!(f32),
        MI_DOUBLE => each!(f64),
        MI_INT64 => each!(i64),
        MI_UINT64 => each!(u64),
        _ => return None,
    })
}

/// One `miMATRIX` (a variable, a field or a struct element) into `out`, named
/// `prefix` + its own name.
fn variable(b: &[u8], prefix: &str, depth: usize, out: &mut Vec<Column>) -> std::result::Result<(), String> {
    if depth > 16 {
        return Err("structs nested deeper than 16".into());
    }
    if b.is_empty() {
        return Ok(());
    }
    let (_, flags, at) = tag(b, 0)?;
    let (_, dims, at) = tag(b, at)?;
    let (_, name, at) = tag(b, at)?;
    if flags.len() < 8 {
        return Err("array flags shorter than 8 bytes".into());
    }
    let class = flags[0] as u32;
    let complex = flags[1] & 0x08 != 0;
    let dims: Vec<usize> =
        dims.chunks_exact(4).map(|c| i32::from_le_bytes(c.try_into().expect("4")).max(0) as usize).collect();
    let own = String::from_utf8_lossy(name).into_owned();
    let full = if prefix.is_empty() { own } else { format!("{prefix}{own}") };
    let count = dims
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d))
        .ok_or_else(|| format!("`{full}`: dimensions {dims:?} overflow"))?;
    match class {
        // An empty matrix has no values, and no columns: a 0×N one would otherwise be
        // N empty columns, and N is the file's word (the fuzz target found 0 by 1.5
        // billion, which took 60 GB to hold).
        6..=15 if count == 0 => {}
        6..=15 if !complex && dims.len() == 2 => {
            let (kind, real, _) = tag(b, at)?;
            let Some(v) = numbers(kind, real) else { return Ok(()) };
            if v.len() != count {
                return Err(format!("`{full}`: {} values for {}×{}", v.len(), dims[0], dims[1]));
            }
            let (rows, cols) = (dims[0], dims[1]);
            if rows == 1 || cols == 1 {
                out.push((full, v));
            } else {
                for j in 0..cols {
                    out.push((format!("{full}(:,{})", j + 1), v[j * rows..(j + 1) * rows].to_vec()));
                }
            }
        }
        MX_STRUCT => {
            let (_, len, at) = tag(b, at)?;
            let (_, names, mut at) = tag(b, at)?;
            let len = len.get(..4).map_or(0, |c| i32::from_le_bytes(c.try_into().expect("4")).max(0) as usize);
            if len == 0 {
                return Ok(());
            }
            let fields: Vec<String> = names
                .chunks(len)
                .map(|c| String::from_utf8_lossy(c.split(|&x| x == 0).next().unwrap_or(&[])).into_owned())
                .collect();
            // Each field of each element is an element of at least a tag: a count the
            // bytes cannot hold is the file's error (and, unchecked, a struct array of
            // 2^40 elements without fields would loop that long over nothing).
            let need = count.saturating_mul(fields.len()).saturating_mul(8);
            if need > b.len() - at.min(b.len()) {
                return Err(format!(
                    "`{full}`: a struct array of {count} elements with {} fields needs {need} bytes or more, {} are left",
                    fields.len(),
                    b.len() - at.min(b.len())
                ));
            }
            if fields.is_empty() {
                return Ok(());
            }
            for k in 0..count {
                let element = if count == 1 { full.clone() } else { format!("{full}({})", k + 1) };
                for f in &fields {
                    let (kind, data, next) = tag(b, at)?;
                    if kind == MI_MATRIX {
                        variable(data, &format!("{element}.{f}"), depth + 1, out)?;
                    }
                    at = next;
                }
            }
        }
        _ => {}
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_follow_matlab_rules() {
        let mut taken = HashSet::new();
        assert_eq!(matlab_name("seat_z_m_s2", &mut taken), "seat_z_m_s2");
        assert_eq!(matlab_name("seat_z_m_s2", &mut taken), "seat_z_m_s2_2");
        assert_eq!(matlab_name("2nd-axle.z", &mut taken), "x2nd_axle_z");
        assert_eq!(matlab_name("_hidden", &mut taken), "x_hidden");
        let long = "a".repeat(80);
        let n = matlab_name(&long, &mut taken);
        assert_eq!(n.len(), 63);
        let m = matlab_name(&long, &mut taken);
        assert_eq!((m.len(), m.ends_with("_2")), (63, true));
    }

    /// A header, then a 1 × 1 struct with a double column and text, byte by byte as
    /// the format lays them out (the MAT-File Format reference's element layout).
    #[test]
    fn elements_are_laid_out_as_the_format_says() {
        let v = Value::Struct(vec![("t".into(), Value::Doubles(vec![1.5])), ("u".into(), Value::Text("m".into()))]);
        let b = matrix("s", &v);
        let u32_at = |i: usize| u32::from_le_bytes(b[i..i + 4].try_into().unwrap());
        assert_eq!(u32_at(0), MI_MATRIX);
        assert_eq!(u32_at(4) as usize, b.len() - 8);
        assert_eq!((u32_at(8), u32_at(12), u32_at(16)), (MI_UINT32, 8, MX_STRUCT));
        assert_eq!((u32_at(24), u32_at(28), u32_at(32), u32_at(36)), (MI_INT32, 8, 1, 1));
        assert_eq!((u32_at(40), u32_at(44), b[48]), (MI_INT8, 1, b's'));
        // Field-name length 2 ("t" or "u" and a NUL), then the names.
        assert_eq!((u32_at(56), u32_at(60), u32_at(64)), (MI_INT32, 4, 2));
        assert_eq!((u32_at(72), u32_at(76), &b[80..84]), (MI_INT8, 4, &b"t\0u\0"[..]));
        assert!(size(&v) >= b.len() as u64);
    }

    /// A variable past the limit is refused before the file is created (the limit here
    /// is small; the real one, 2 GiB, is the same comparison).
    #[test]
    fn a_variable_too_big_is_refused_before_writing() {
        let dir = std::env::temp_dir().join(format!("bellows-mat-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("big.mat");
        let vars = [("Big".to_string(), Value::Struct(vec![("x".into(), Value::Doubles(vec![0.0; 1000]))]))];
        let e = create_limited(&path, &vars, "test", 4096).unwrap_err().to_string();
        assert!(e.contains("`Big`") && e.contains("under 2 GiB") && e.contains("--start/--end"), "{e}");
        assert!(!path.exists());
        create_limited(&path, &vars, "test", 1 << 20).unwrap().finish().unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 8000);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// Columns whose values come later read back as if written whole: the same bytes
    /// as [`write`] gives with the values in hand, whichever way the values arrive
    /// (pieces of uneven size, past the gathering limit, a column ending the file).
    /// Too many values or too few are errors, not a file that looks whole.
    #[test]
    fn columns_filled_later_equal_columns_written_whole() {
        let dir = std::env::temp_dir().join(format!("bellows-mat-later-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let n = 100_003usize; // more than a gathering's 32768 doubles, and odd
        let a: Vec<f64> = (0..n).map(|k| k as f64 * 0.5).collect();
        let b: Vec<f64> = (0..n).map(|k| if k % 7 == 0 { f64::NAN } else { -(k as f64) }).collect();
        let vars = |x: Value, y: Value| {
            vec![
                ("m".to_string(), Value::Struct(vec![("a".into(), x), ("u".into(), Value::Text("s".into()))])),
                ("last".to_string(), y),
            ]
        };
        let whole = dir.join("whole.mat");
        write(&whole, &vars(Value::Doubles(a.clone()), Value::Doubles(b.clone())), "t").unwrap();
        let later = dir.join("later.mat");
        let mut c = create(&later, &vars(Value::Later(n as u64), Value::Later(n as u64)), "t").unwrap();
        let mut at = 0;
        for step in [1usize, 4095, 40_000, 7].iter().cycle() {
            if at == n {
                break;
            }
            let end = (at + step).min(n);
            // The two columns in turn, as a table's rows arrive.
            c.push(0, &a[at..end]).unwrap();
            c.push(1, &b[at..end]).unwrap();
            at = end;
        }
        c.finish().unwrap();
        assert_eq!(std::fs::read(&whole).unwrap(), std::fs::read(&later).unwrap());
        let mut c = create(&later, &vars(Value::Later(3), Value::Later(2)), "t").unwrap();
        let e = c.push(1, &[1.0, 2.0, 3.0]).unwrap_err().to_string();
        assert!(e.contains("made for 2 values and got more"), "{e}");
        c.push(0, &[1.0]).unwrap();
        let e = c.finish().unwrap_err().to_string();
        assert!(e.contains("got 1 of the 3 values"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A struct array whose dimensions promise more elements than its bytes hold is an
    /// error at once; one without fields has no columns, at once too (the fuzz target
    /// found one of billions of elements and no fields, which took minutes to walk).
    #[test]
    fn a_struct_array_larger_than_its_bytes_is_refused() {
        let path = Path::new("huge.mat");
        for names in [&b""[..], b"a\0"] {
            let mut body = Vec::new();
            element(&mut body, MI_UINT32, &[MX_STRUCT as u8, 0, 0, 0, 0, 0, 0, 0]);
            element(&mut body, MI_INT32, &int32s(&[1 << 30, 4]));
            element(&mut body, MI_INT8, b"s");
            element(&mut body, MI_INT32, &int32s(&[2]));
            element(&mut body, MI_INT8, names);
            let mut file = vec![b' '; 116];
            file.extend_from_slice(&[0; 8]);
            file.extend_from_slice(&0x0100u16.to_le_bytes());
            file.extend_from_slice(b"IM");
            element(&mut file, MI_MATRIX, &body);
            match parse(path, &file) {
                Ok(cols) => assert!(names.is_empty() && cols.is_empty()),
                Err(e) => {
                    assert!(!names.is_empty() && e.to_string().contains("a struct array of 4294967296 elements"), "{e}")
                }
            }
        }
    }

    /// An empty matrix is no columns, whatever its other dimension says (the fuzz
    /// target's 0 by 1 560 281 335 doubles, 283 bytes, made that many empty columns).
    #[test]
    fn an_empty_matrix_has_no_columns_however_wide() {
        let path = Path::new("empty.mat");
        for dims in [[0, 1_560_281_335], [1_560_281_335, 0], [0, 0], [1, 0]] {
            let mut body = Vec::new();
            element(&mut body, MI_UINT32, &[6, 0, 0, 0, 0, 0, 0, 0]);
            element(&mut body, MI_INT32, &int32s(&dims));
            element(&mut body, MI_INT8, b"x");
            element(&mut body, MI_DOUBLE, &[]);
            let mut file = vec![b' '; 116];
            file.extend_from_slice(&[0; 8]);
            file.extend_from_slice(&0x0100u16.to_le_bytes());
            file.extend_from_slice(b"IM");
            element(&mut file, MI_MATRIX, &body);
            assert_eq!(parse(path, &file).unwrap(), Vec::<Column>::new(), "{dims:?}");
        }
    }

    /// Damaged input never panics: every prefix of a file, and the file with bytes
    /// flipped one at a time, either reads or is an error naming a byte offset.
    #[test]
    fn damaged_files_are_errors_not_panics() {
        let dir = std::env::temp_dir().join(format!("bellows-mat-damage-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("ok.mat");
        let vars = [
            ("t".to_string(), Value::Doubles((0..50).map(f64::from).collect())),
            (
                "s".to_string(),
                Value::Struct(vec![
                    ("a".into(), Value::Doubles(vec![1.0, 2.0])),
                    ("u".into(), Value::Text("m/s".into())),
                    ("inner".into(), Value::Struct(vec![("b".into(), Value::Doubles(vec![3.0]))])),
                ]),
            ),
        ];
        write(&path, &vars, "test").unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let cols = parse(&path, &bytes).unwrap();
        let names: Vec<&str> = cols.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["t", "s.a", "s.inner.b"]);
        assert_eq!(cols[1].1, [1.0, 2.0]);
        for n in 0..bytes.len() {
            if let Err(e) = parse(&path, &bytes[..n]) {
                assert!(e.to_string().contains("byte"), "{e}");
            }
        }
        for i in 128..bytes.len() {
            for flip in [0x01u8, 0x80, 0xFF] {
                let mut b = bytes.clone();
                b[i] ^= flip;
                let _ = parse(&path, &b);
            }
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
