//! DBC decoding against cantools, an independent implementation: random payloads for
//! every message of the test DBC (Intel and Motorola, signed, odd sizes, scale and
//! offset, multiplexing, extended ids, 64-byte FD, float and double) and of the two
//! DBC files shipped in datasets/dbc, decoded by both; every value must agree.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::Path;

use common::python;
use daq::dbc::Database;

fn xorshift(state: &mut u64) -> u64 {
    *state ^= *state << 13;
    *state ^= *state >> 7;
    *state ^= *state << 17;
    *state
}

fn check(dbc: &Path, frames_per_message: usize) -> usize {
    let db = Database::load(dbc).unwrap();
    let mut rng = 0x2631_4970u64;
    let mut frames = Vec::new();
    for m in &db.messages {
        for _ in 0..frames_per_message {
            let mut data: Vec<u8> = (0..m.size).map(|_| xorshift(&mut rng) as u8).collect();
            if let Some(sw) = m.switch {
                // Keep the multiplexer on its defined values (0, 1, 2 in the test DBC):
                // cantools refuses other values, which we decode with the multiplexed
                // signals absent (see the unit tests in daq::dbc).
                assert_eq!((m.signals[sw].start_bit, m.signals[sw].size), (0, 4));
                data[0] = (data[0] & !0x0F) | (xorshift(&mut rng) % 3) as u8;
            }
            frames.push((m, data));
        }
    }
    let input: Vec<serde_json::Value> = frames
        .iter()
        .map(|(m, d)| serde_json::json!([m.id, m.extended, d.iter().map(|b| format!("{b:02X}")).collect::<String>()]))
        .collect();
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/interop/cantools_decode.py");
    let mut child = std::process::Command::new(python())
        .arg(script)
        .arg(dbc)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    serde_json::to_writer(child.stdin.take().unwrap(), &input).unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success());
    let reference: Vec<serde_json::Map<String, serde_json::Value>> = serde_json::from_slice(&out.stdout).unwrap();
    let mut values = Vec::new();
    for ((m, data), want) in frames.iter().zip(&reference) {
        m.decode(data, &mut values);
        let got: Vec<(&str, f64)> =
            m.signals.iter().zip(&values).filter_map(|(s, v)| v.map(|v| (s.name.as_str(), v))).collect();
        let mut names: Vec<&str> = got.iter().map(|(n, _)| *n).collect();
        let mut want_names: Vec<&str> = want.keys().map(|k| k.as_str()).collect();
        names.sort();
        want_names.sort();
        assert_eq!(names, want_names, "{}: signals present for {data:02X?}", m.name);
        for (name, v) in got {
            match &want[name] {
                serde_json::Value::String(special) => {
                    let ok = match special.as_str() {
                        "nan" => v.is_nan(),
                        "inf" => v == f64::INFINITY,
                        "-inf" => v == f64::NEG_INFINITY,
                        other => panic!("unexpected {other}"),
                    };
                    assert!(ok, "{}.{name} of {data:02X?}: bellows {v}, cantools {special}", m.name);
                }
                w => {
                    let w = w.as_f64().unwrap();
                    assert!(
                        (v - w).abs() <= 1e-9 * w.abs().max(1.0),
                        "{}.{name} of {data:02X?}: bellows {v}, cantools {w}",
                        m.name
                    );
                }
            }
        }
    }
    frames.len()
}

#[test]
fn decoding_agrees_with_cantools() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let n = check(&root.join("tests/data/decode_cases.dbc"), 300);
    assert_eq!(n, 5 * 300);
    check(&root.join("datasets/dbc/mts_rig.dbc"), 100);
    check(&root.join("datasets/dbc/vehicle_accel.dbc"), 100);
}
