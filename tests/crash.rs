//! `kill -9` while recording: the file keeps everything up to the last flush, `bellows
//! info` says it is incomplete, and `bellows recover` makes it complete.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::time::{Duration, Instant};

use common::*;
use datasets::traffic::Plan;

#[test]
fn kill_9_loses_at_most_one_flush_interval_and_recover_completes_the_file() {
    let dir = tempfile::tempdir().unwrap();
    // 4 streams at 1 kHz for 60 s, replayed in real time: a known stream whose
    // position at any moment is known from the elapsed time.
    let plan = Plan::uniform(1, 4, 1000.0, 60.0, 9);
    let log = dir.path().join("in.log");
    write_log(&plan, &log);
    let out = dir.path().join("rec");
    let flush_ms = 200u64;
    let mut child = bellows()
        .args(["record", "--no-control", "--realtime", "--flush-ms", &flush_ms.to_string(), "--out"])
        .arg(&out)
        .arg("--source")
        .arg(format!("candump:{}", log.display()))
        .spawn()
        .unwrap();
    let started = Instant::now();
    std::thread::sleep(Duration::from_millis(3000));
    child.kill().unwrap(); // SIGKILL
    let killed_after = started.elapsed();
    child.wait().unwrap();

    let file = single_mcap(&out);
    let info = run_ok(bellows().arg("info").arg("--json").arg(&file)).stdout;
    let info: serde_json::Value = serde_json::from_slice(&info).unwrap();
    assert_eq!(info["complete"], false, "a killed recording has no summary");
    assert!(info["stopped"]["reason"].as_str().unwrap().contains("file ends"), "{info}");

    let fixed = dir.path().join("fixed.mcap");
    let report: serde_json::Value =
        serde_json::from_slice(&run_ok(bellows().arg("recover").arg("--json").arg(&file).arg(&fixed)).stdout).unwrap();
    assert_eq!(report["input_complete"], false);
    let py = read_with_python(&fixed);
    assert_eq!(py["has_summary"], true, "the recovered file is complete and indexed");

    // What survived is a gap-free prefix of every stream...
    let rows = py["frames"]["/can/can0/frames"].as_array().unwrap();
    let mut next_seq = [0u32; 4];
    for r in rows {
        let data = hex(r[9].as_str().unwrap());
        let (stream, seq) = (data[0] as usize, u32::from_le_bytes(data[2..6].try_into().unwrap()));
        assert_eq!(
            seq, next_seq[stream],
            "stream {stream}: frame {seq} follows {} (a gap or a duplicate)",
            next_seq[stream]
        );
        next_seq[stream] += 1;
    }
    // ...that reaches to within one flush interval of the kill. The replay started
    // some time after spawn (process start, file creation); we allow 0.5 s for that.
    let recovered_s = next_seq.iter().copied().min().unwrap() as f64 / 1000.0;
    let bound = killed_after.as_secs_f64() - flush_ms as f64 / 1000.0 - 0.5;
    assert!(
        recovered_s >= bound,
        "recovered {recovered_s:.3} s of data, killed after {killed_after:?}: more than one flush interval lost"
    );
    assert!(recovered_s <= killed_after.as_secs_f64() + 0.05, "recovered more than was replayed: {recovered_s}");
    assert_eq!(
        report["messages"].as_u64().unwrap(),
        py["topics"].as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum::<u64>()
    );
    eprintln!(
        "killed after {:.3} s; recovered {recovered_s:.3} s of data ({} frames); bytes lost {}",
        killed_after.as_secs_f64(),
        rows.len(),
        report["bytes_lost"]
    );
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}
