//! Rotation under load: a log replayed as fast as the recorder goes, split into files
//! of 120 kB, loses and duplicates nothing across the file boundaries. Every frame
//! carries its stream's sequence number, and the files, read in order by the official
//! Python reader, give every stream's numbers exactly once, in order.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use common::*;
use datasets::traffic::Plan;

#[test]
fn rotation_under_load_loses_and_duplicates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // 4 streams × 50 000 frames, replayed without pacing.
    let plan = Plan::uniform(1, 4, 1000.0, 50.0, 33);
    let log = dir.path().join("in.log");
    let sent = write_log(&plan, &log);
    let out = dir.path().join("rec");
    let config = dir.path().join("rec.toml");
    std::fs::write(
        &config,
        format!(
            "[output]\ndir = \"{}\"\ncompression = \"none\"\nrotate_bytes = 120000\n[control]\ndisabled = true\n\
             [[bus]]\nkind = \"candump\"\npath = \"{}\"\n",
            out.display(),
            log.display()
        ),
    )
    .unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&run_ok(bellows().args(["record", "--json", "--config"]).arg(&config)).stdout).unwrap();
    let files = mcap_files(&out);
    assert!(files.len() >= 20, "{} files: the run must cross many boundaries", files.len());
    assert_eq!(summary["files"].as_array().unwrap().len(), files.len());
    let mut next_seq = [0u32; 4];
    let mut per_file = Vec::new();
    for f in &files {
        let py = read_with_python(f);
        assert_eq!(py["has_summary"], true, "{}: every rotated file is closed cleanly", f.display());
        let rows = py["frames"]["/can/can0/frames"].as_array().map_or(&[][..], |v| v.as_slice());
        per_file.push(rows.len());
        for r in rows {
            let data: Vec<u8> = (0..r[9].as_str().unwrap().len())
                .step_by(2)
                .map(|i| u8::from_str_radix(&r[9].as_str().unwrap()[i..i + 2], 16).unwrap())
                .collect();
            let (stream, seq) = (data[0] as usize, u32::from_le_bytes(data[2..6].try_into().unwrap()));
            assert_eq!(
                seq,
                next_seq[stream],
                "{}: stream {stream} frame {seq} after {} (lost or duplicated at a boundary)",
                f.display(),
                next_seq[stream]
            );
            next_seq[stream] += 1;
        }
    }
    let total: u64 = next_seq.iter().map(|&n| n as u64).sum();
    assert_eq!(total, sent, "every frame sent is in exactly one file");
    let bus = &summary["buses"][0];
    assert_eq!(bus["dropped"], 0);
    eprintln!("{} frames in {} files of {:?} frames", total, files.len(), &per_file[..per_file.len().min(5)]);
}
