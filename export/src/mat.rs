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
use std::io::Write;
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

/// Bytes of `value` as one `miMATRIX` element named `name` (empty for fields).
fn matrix(name: &str, value: &Value) -> Vec<u8> {
    let mut body = Vec::new();
    let (class, dims) = match value {
        Value::Doubles(v) => (MX_DOUBLE, [v.len() as i32, 1]),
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
                body.extend_from_slice(&matrix("", v));
            }
        }
    }
    let mut out = Vec::with_capacity(body.len() + 8);
    out.extend_from_slice(&MI_MATRIX.to_le_bytes());
    out.extend_from_slice(&(body.len() as u32).to_le_bytes());
    out.extend_from_slice(&body);
    out
}

/// Bytes `value` takes as a variable, before writing: the check against
/// [`VARIABLE_MAX`] without building it.
fn size(value: &Value) -> u64 {
    let pad = |n: u64| n.next_multiple_of(8);
    let head = 8 + 16 + 16 + 8 + 64; // tag, flags, dims, name (at most 63 + padding)
    head + match value {
        Value::Doubles(v) => 8 + pad(8 * v.len() as u64),
        Value::Text(t) => 8 + pad(2 * t.encode_utf16().count() as u64),
        Value::Struct(f) => 8 + 8 + pad(64 * f.len() as u64) + f.iter().map(|(_, v)| size(v)).sum::<u64>(),
    }
}

/// Write `variables` (names valid, see [`matlab_name`]) to `path`. A variable of 2 GiB
/// or more is refused before anything is written.
pub fn write(path: &Path, variables: &[(String, Value)], header_text: &str) -> Result<()> {
    write_limited(path, variables, header_text, VARIABLE_MAX)
}

fn write_limited(path: &Path, variables: &[(String, Value)], header_text: &str, limit: u64) -> Result<()> {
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
    for (name, v) in variables {
        w.write_all(&matrix(name, v)).map_err(io)?;
    }
    w.flush().map_err(io)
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
        let e = write_limited(&path, &vars, "test", 4096).unwrap_err().to_string();
        assert!(e.contains("`Big`") && e.contains("under 2 GiB") && e.contains("--start/--end"), "{e}");
        assert!(!path.exists());
        write_limited(&path, &vars, "test", 1 << 20).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 8000);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
