//! Foxglove's reader stack reads every kind of file Bellows writes, message for
//! message as the official Python reader does: `@mcap/core`'s indexed reader (summary,
//! chunk indexes, message indexes), Foxglove's wasm zstd and protobufjs building each
//! type from the file's own FileDescriptorSet (tests/interop/js/read_mcap.mjs), against
//! the official Python `mcap` reader with google.protobuf (tests/interop/read_mcap.py).
//! Both are independent of Bellows; the files cover the chunk layout with each decoded
//! message in chunks of its own, raw frames of two buses sharing chunks, events, and
//! the rewriting paths (`decode`).
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{bellows, read_with_python, run_ok};
use serde_json::Value;

/// What Foxglove's reader stack sees in `mcap`.
fn read_with_foxglove(mcap: &Path) -> Value {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/js");
    assert!(
        dir.join("node_modules/@mcap/core").exists(),
        "{} has no node_modules: run scripts/setup.sh first (it installs @mcap/core and protobufjs)",
        dir.display()
    );
    let out = Command::new("node").arg(dir.join("read_mcap.mjs")).arg(mcap).output().expect("node runs");
    assert!(out.status.success(), "@mcap/core failed on {}:\n{}", mcap.display(), String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("the reader prints JSON")
}

/// Rows of `[log_time, ...]` with the log time as a u64 (the JS reader prints it as a
/// string: it is beyond a double's 53 bits), sorted, so two readers' orders of equal
/// log times do not matter.
fn rows(v: &Value) -> Vec<String> {
    let mut out: Vec<String> = v
        .as_array()
        .map(|a| {
            a.iter()
                .map(|r| {
                    let mut r = r.as_array().expect("a row").clone();
                    let t = match &r[0] {
                        Value::String(s) => s.parse::<u64>().expect("a u64 log time"),
                        other => other.as_u64().expect("a u64 log time"),
                    };
                    for x in &mut r[1..] {
                        as_doubles(x);
                    }
                    r[0] = Value::from(t);
                    serde_json::to_string(&r).expect("JSON")
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

/// Every number as a double: JavaScript prints the double 0 as `0`, Python as `0.0`.
fn as_doubles(v: &mut Value) {
    match v {
        Value::Number(n) => *v = Value::from(n.as_f64().expect("a number")),
        Value::Array(a) => a.iter_mut().for_each(as_doubles),
        Value::Object(o) => o.values_mut().for_each(as_doubles),
        _ => {}
    }
}

/// The two readers agree on every topic's count and schema and on every decoded
/// message; returns the number of messages compared.
fn same_as_python(file: &Path) -> usize {
    let (js, py) = (read_with_foxglove(file), read_with_python(file));
    assert_eq!(js["topics"], py["topics"], "{}: message counts per topic", file.display());
    assert_eq!(js["schemas"], py["schemas"], "{}: schemas", file.display());
    let mut n = 0;
    for kind in ["frames", "signals"] {
        let topics = py[kind].as_object().cloned().unwrap_or_default();
        for (topic, want) in &topics {
            let (a, b) = (rows(&js[kind][topic]), rows(want));
            assert_eq!(a.len(), b.len(), "{}: {topic}", file.display());
            if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
                panic!("{}: {topic} message {i}: @mcap/core {} but Python {}", file.display(), a[i], b[i]);
            }
            n += a.len();
        }
    }
    assert_eq!(rows(&js["events"]), rows(&py["events"]), "{}: events", file.display());
    n + py["events"].as_array().map_or(0, Vec::len)
}

fn sim(dir: &Path, args: &[&str], name: &str) -> PathBuf {
    let out = dir.join(name);
    run_ok(bellows().arg("sim").args(args).arg("--to").arg(&out));
    out
}

#[test]
fn foxglove_reads_every_message_of_every_layout() {
    let dir = tempfile::tempdir().unwrap();
    // A ride: seven decoded messages (each in chunks of its own) on two buses.
    let ride = sim(dir.path(), &["ride", "--seconds", "3"], "ride.mcap");
    let n = same_as_python(&ride);
    assert_eq!(n, 3 * 1280 * 7 * 2 + 3, "every frame, decoded and raw, and the recorder's three events");
    // A rig test: one bus, its own DBC.
    let rig = sim(dir.path(), &["rig", "--program", "sine", "--cycles", "3"], "rig.mcap");
    assert!(same_as_python(&rig) > 1000);
    // Raw frames only, then decoded by `bellows decode` (the rewriting path).
    let log = dir.path().join("ride.log");
    run_ok(bellows().args(["sim", "ride", "--seconds", "1", "--to"]).arg(&log));
    let raw = dir.path().join("raw.mcap");
    run_ok(bellows().arg("import").arg(&log).arg("-o").arg(&raw));
    assert_eq!(same_as_python(&raw), 1280 * 7 + read_with_python(&raw)["events"].as_array().map_or(0, Vec::len));
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/dbc/vehicle_accel.dbc");
    let decoded = dir.path().join("decoded.mcap");
    run_ok(bellows().arg("decode").arg(&raw).arg("--dbc").arg(&dbc).arg("-o").arg(&decoded));
    assert!(same_as_python(&decoded) > 2 * 1280 * 5);
}
