//! J1939 end to end, against independent peers: `can-j1939` ECUs on a python-can
//! virtual bus make the traffic (several senders of one PGN, DM1 by BAM from two
//! senders at once, 20 bytes by RTS/CTS with the receiver's CTS and acknowledgement,
//! a broadcast that stops after its first packet, a connection the sender aborts;
//! tests/interop/j1939_traffic.py) and python-can's candump writer logs it. The
//! recorder replays the log with tests/data/j1939.dbc; what it decodes, read back by
//! the official Python MCAP reader, must be what can-j1939 received (transfers
//! reassembled by can-j1939) decoded by cantools: per message and source address, the
//! same samples at the same times with the same values. The bus is virtual because
//! can-j1939's ECUs run in Python on the host, where there is no kernel CAN; the frames
//! and the log are real.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::collections::BTreeSet;
use std::path::Path;
use std::process::Command;

use common::*;

#[test]
fn j1939_decodes_what_can_j1939_received_per_sender() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let dbc = root.join("tests/data/j1939.dbc");
    let log = dir.path().join("j1939.log");
    let out =
        Command::new(python()).arg(root.join("tests/interop/j1939_traffic.py")).arg(&dbc).arg(&log).output().unwrap();
    assert!(out.status.success(), "j1939_traffic.py failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let peer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let expected = peer["expected"].as_object().unwrap();
    // What the traffic is meant to hold, so a peer that received nothing fails too.
    let keys: BTreeSet<&str> = expected.keys().map(String::as_str).collect();
    let want = [
        "AirSuspensionState@0x2F",
        "CCVS1@0x00",
        "CCVS1@0x0B",
        "DM1@0x00",
        "DM1@0x03",
        "DM1@0x0B",
        "EEC1@0x00",
        "EEC1@0x01",
    ];
    assert_eq!(keys, want.into_iter().collect(), "what can-j1939 received");
    assert!(expected["AirSuspensionState@0x2F"].as_array().unwrap().len() >= 5);
    assert!(expected["DM1@0x03"].as_array().unwrap().len() >= 2);

    let mcap = record_log(&log, &dir.path().join("rec"), Some(&dbc));
    let py = read_with_python(&mcap);
    let signals = py["signals"].as_object().unwrap();
    let got: BTreeSet<&str> = signals.keys().map(|t| t.strip_prefix("/signals/can0/").unwrap()).collect();
    assert_eq!(got, keys, "decoded channels: one per message and sender");
    let raw = py["frames"]["/can/can0/frames"].as_array().unwrap().len() as u64;
    assert_eq!(raw, peer["frames"].as_u64().unwrap(), "every frame of the log in the raw channel");
    for (key, rows) in expected {
        let rows = rows.as_array().unwrap();
        let ours = signals[&format!("/signals/can0/{key}")].as_array().unwrap();
        assert_eq!(ours.len(), rows.len(), "{key}: samples");
        for (k, (a, b)) in ours.iter().zip(rows).enumerate() {
            // A transfer is stamped with its last data packet, as can-j1939 stamps it.
            assert_eq!(a[0], b[0], "{key} sample {k}: time");
            let (a, b) = (a[1].as_object().unwrap(), b[1].as_object().unwrap());
            let names = |m: &serde_json::Map<String, serde_json::Value>| m.keys().cloned().collect::<BTreeSet<_>>();
            // DM1 of one frame (8 bytes) has no second DTC: absent, as cantools leaves it.
            assert_eq!(names(a), names(b), "{key} sample {k}: signals");
            for (s, v) in b {
                let (x, y) = (a[s].as_f64().unwrap(), v.as_f64().unwrap());
                assert!((x - y).abs() <= 1e-12 * y.abs().max(1.0), "{key} sample {k}: {s} is {x}, cantools {y}");
            }
        }
    }

    // The broadcast that stopped and the aborted connection are events, not values.
    let events: Vec<(String, String)> = py["events"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e[1].as_str().unwrap().to_string(), e[3].as_str().unwrap().to_string()))
        .filter(|(k, _)| k.starts_with("tp_"))
        .collect();
    let kinds: Vec<&str> = events.iter().map(|(k, _)| k.as_str()).collect();
    assert_eq!(kinds, ["tp_incomplete", "tp_aborted"], "{events:?}");
    let (bam, abort) = (&events[0].1, &events[1].1);
    assert!(
        bam.contains("from 0x17 to all (BAM), PGN 65226 (DM1): 1 of 2 packets")
            && bam.contains("nothing more for 750 ms (J1939-21 T1)"),
        "{bam}"
    );
    assert!(
        abort.contains("from 0x2E to 0xF9 (RTS/CTS), PGN 61184 (AirSuspensionState): 0 of 3 packets")
            && abort.contains("reason 2"),
        "{abort}"
    );
    // TP frames are the transport's, not unknown ids.
    assert!(!py["events"].as_array().unwrap().iter().any(|e| e[1] == "unknown_ids"), "{}", py["events"]);

    // A name without the sender finds one sender's channel, and is ambiguous for two.
    let rec = recording::Recording::open(&mcap).unwrap();
    assert_eq!(rec.resolve("AirSuspensionState.BellowsPressureFL").unwrap().message, "AirSuspensionState@0x2F");
    let e = rec.resolve("EEC1.EngineSpeed").unwrap_err().to_string();
    assert!(e.contains("can0/EEC1@0x00.EngineSpeed") && e.contains("can0/EEC1@0x01.EngineSpeed"), "{e}");
    assert_eq!(rec.resolve("EEC1@0x01.EngineSpeed").unwrap().message, "EEC1@0x01");
}
