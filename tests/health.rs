//! Bus health end to end: a log replayed through the recorder with a DBC that gives
//! cycle times. A message that stops for 200 ms is a `timeout` event and, when it
//! comes back, a `timeout_end` with the gap; controller error frames walk the error
//! states (`error_state` events) and are counted by class; the run summary has the
//! measured cycle times. The events are read back by the official Python MCAP reader.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::fmt::Write;

use common::*;

const DBC: &str = r#"VERSION ""
BU_: Rig
BO_ 256 Fast: 8 Rig
 SG_ a : 0|16@1+ (1,0) [0|65535] "" Rig
BO_ 512 Slow: 8 Rig
 SG_ b : 0|16@1+ (1,0) [0|65535] "" Rig
BA_DEF_ BO_ "GenMsgCycleTime" INT 0 65535;
BA_DEF_DEF_ "GenMsgCycleTime" 0;
BA_ "GenMsgCycleTime" BO_ 256 10;
BA_ "GenMsgCycleTime" BO_ 512 100;
"#;

#[test]
fn timeouts_and_error_states_are_events() {
    let dir = tempfile::tempdir().unwrap();
    let dbc = dir.path().join("rig.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    // 2 s: Fast every 10 ms but for 1.0 to 1.2 s, Slow every 100 ms; at 0.5 s the
    // controller reports error-passive, at 1.5 s bus-off, at 1.6 s restarted.
    let t0 = 1_797_000_000.0;
    let mut log = String::new();
    for k in 0..=200u32 {
        let t = t0 + f64::from(k) * 0.01;
        if !(100..120).contains(&k) {
            let _ = writeln!(log, "({t:.6}) can0 100#0102030405060708");
        }
        if k % 10 == 0 {
            let _ = writeln!(log, "({t:.6}) can0 200#0102030405060708");
        }
        match k {
            // CAN_ERR_FLAG | CAN_ERR_CRTL, data[1] = CAN_ERR_CRTL_TX_PASSIVE.
            50 => {
                let _ = writeln!(log, "({:.6}) can0 20000004#0020000000000000", t + 0.001);
            }
            // CAN_ERR_BUSOFF, then CAN_ERR_RESTARTED.
            150 => {
                let _ = writeln!(log, "({:.6}) can0 20000040#0000000000000000", t + 0.001);
            }
            160 => {
                let _ = writeln!(log, "({:.6}) can0 20000100#0000000000000000", t + 0.001);
            }
            _ => {}
        }
    }
    let path = dir.path().join("in.log");
    std::fs::write(&path, log).unwrap();
    let out = dir.path().join("rec");
    let summary: serde_json::Value = serde_json::from_slice(
        &run_ok(
            bellows()
                .args(["record", "--json", "--no-control", "--out"])
                .arg(&out)
                .arg("--dbc")
                .arg(&dbc)
                .arg("--source")
                .arg(format!("candump:{}", path.display())),
        )
        .stdout,
    )
    .unwrap();
    let h = &summary["health"][0];
    assert_eq!(h["bus"], "can0");
    assert_eq!(h["error_state"], "active", "{h}");
    assert_eq!(h["errors"]["controller"], 1);
    assert_eq!(h["errors"]["bus_off"], 1);
    assert_eq!(h["errors"]["restarted"], 1);
    let fast = &h["messages"][0];
    assert_eq!((fast["name"].as_str(), fast["timeouts"].as_u64()), (Some("Fast"), Some(1)), "{fast}");
    assert_eq!(h["messages"][1]["timeouts"], 0);
    let py = read_with_python(&single_mcap(&out));
    let events: Vec<(String, String)> = py["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e[1].as_str().unwrap().to_string(), e[3].as_str().unwrap().to_string()))
        .filter(|(k, _)| ["timeout", "timeout_end", "error_state"].contains(&k.as_str()))
        .collect();
    let kinds: Vec<&str> = events.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(kinds, ["error_state", "timeout", "timeout_end", "error_state", "error_state"], "{events:?}");
    assert!(events[0].1.contains("from error active to passive"), "{}", events[0].1);
    assert!(events[1].1.contains("Fast missing for") && events[1].1.contains("10 ms cycles"), "{}", events[1].1);
    assert!(events[2].1.contains("Fast received again after 210 ms"), "{}", events[2].1);
    assert!(events[3].1.contains("to bus_off") && events[4].1.contains("bus_off to active"), "{events:?}");
}
