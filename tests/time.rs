//! Time you can trust, from a log: a bus whose stamps go back 2 s, then come from a
//! device whose clock was never set (1970), then from one a year ahead, then right
//! again. Each is an event at the frame where it happens (read back by the official
//! Python MCAP reader), the frames are recorded as stamped, and the readers keep
//! working: the official reader reads every frame, `bellows dump` gives the log back
//! line for line, `bellows info` and the CSV export run. The frames channel says its
//! clock is the log's. (The recording machine's clock stepping is checked in the VM,
//! tests/vm/guest_vcan.sh, where the clock can be set.)
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::fmt::Write;

use common::*;

const DBC: &str = r#"VERSION ""
BU_: Rig
BO_ 256 Load: 8 Rig
 SG_ load_n : 0|32@1- (0.01,0) [-80000|80000] "N" Rig
"#;

#[test]
fn backwards_and_implausible_stamps_are_events_and_readers_keep_working() {
    let dir = tempfile::tempdir().unwrap();
    let dbc = dir.path().join("rig.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    let t0 = 1_797_000_000.0;
    let mut log = String::new();
    let mut line = |t: f64, k: u32| {
        let _ = writeln!(log, "({t:.6}) can0 100#{:08X}00000000", k.swap_bytes());
    };
    // 0..1 s, then 2 s back (t0 - 1), then 1970, then a year ahead, then t0 + 2.
    for k in 0..100 {
        line(t0 + f64::from(k) * 0.01, k);
    }
    for k in 0..10 {
        line(t0 - 1.0 + f64::from(k) * 0.01, 100 + k);
    }
    for k in 0..5 {
        line(12.0 + f64::from(k) * 0.01, 200 + k);
    }
    for k in 0..3 {
        line(t0 + 365.0 * 86_400.0 + f64::from(k) * 0.01, 300 + k);
    }
    for k in 0..10 {
        line(t0 + 2.0 + f64::from(k) * 0.01, 400 + k);
    }
    let path = dir.path().join("in.log");
    std::fs::write(&path, &log).unwrap();
    let mcap = record_log(&path, &dir.path().join("rec"), Some(&dbc));

    let py = read_with_python(&mcap);
    assert_eq!(py["frames"]["/can/can0/frames"].as_array().unwrap().len(), 128, "every frame read");
    assert_eq!(py["signals"]["/signals/can0/Load"].as_array().unwrap().len(), 128, "every frame decoded");
    let events: Vec<(u64, String, String, u64)> = py["events"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|e| e[1].as_str().unwrap().starts_with("time_"))
        .map(|e| {
            (
                e[0].as_u64().unwrap(),
                e[1].as_str().unwrap().into(),
                e[3].as_str().unwrap().into(),
                e[4].as_u64().unwrap(),
            )
        })
        .collect();
    let kinds: Vec<&str> = events.iter().map(|e| e.1.as_str()).collect();
    // Back 2 s; back to 1970 (also implausible); forward to next year (implausible
    // still); back from next year to t0 + 2 (plausible again, 8 implausible frames).
    assert_eq!(
        kinds,
        ["time_backwards", "time_backwards", "time_implausible", "time_backwards", "time_implausible"],
        "{events:?}"
    );
    let ns = |t: f64| (t * 1e6).round() as u64 * 1000;
    assert_eq!((events[0].0, events[0].3), (ns(t0 - 1.0), 1990), "{:?}", events[0]);
    assert!(events[0].2.contains("a frame stamped 1.990 s before the frame ahead of it"), "{}", events[0].2);
    assert_eq!(events[2].0, ns(12.0));
    assert!(events[2].2.contains("frames stamped before 2000 (1970-01-01"), "{}", events[2].2);
    assert_eq!((events[4].0, events[4].3), (ns(t0 + 2.0), 8));
    assert!(events[4].2.contains("plausible stamps again after 8 implausible ones"), "{}", events[4].2);

    // The log back, line for line, stamps as they were.
    let dump = String::from_utf8(run_ok(bellows().arg("dump").arg(&mcap)).stdout).unwrap();
    assert_eq!(dump, log);
    let info = json(bellows().arg("info").arg(&mcap));
    assert_eq!(info["complete"], true);
    let rec = recording::Recording::open(&mcap).unwrap();
    let frames = rec.channels().find(|c| c.topic == "/can/can0/frames").unwrap();
    assert_eq!(frames.metadata.get("clock").map(String::as_str), Some("log"), "{:?}", frames.metadata);
    let out = dir.path().join("csv");
    run_ok(bellows().arg("export").arg(&mcap).args(["--format", "csv", "-o"]).arg(&out));
    let csv = std::fs::read_to_string(out.join("Load.csv")).unwrap();
    assert_eq!(csv.lines().count(), 129, "a header and every sample");
}
