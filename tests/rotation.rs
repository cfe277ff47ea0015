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

/// `[output] max_total_bytes` and `min_free_bytes`: rotating files of about 40 kB in
/// a folder held to 150 kB, the oldest finished files are deleted, each with a
/// `deleted` event, and the folder stays within the limit but for the open file; an
/// earlier run's recording in the folder is left alone. Then with `min_free_bytes`
/// above what any disk here has, every finished file goes and the open one stays.
/// The log is replayed in real time, as a live bus delivers, so the writer rotates
/// and the closer deletes while frames arrive.
#[test]
fn old_files_are_deleted_to_keep_within_the_limits() {
    let dir = tempfile::tempdir().unwrap();
    let plan = Plan::uniform(1, 4, 1000.0, 5.0, 7);
    let log = dir.path().join("in.log");
    write_log(&plan, &log);
    let out = dir.path().join("rec");
    std::fs::create_dir_all(&out).unwrap();
    let other_run = out.join("bellows-20200101T000000Z-001.mcap");
    std::fs::write(&other_run, vec![0u8; 200_000]).unwrap();
    let record = |limit: &str| -> serde_json::Value {
        let config = dir.path().join("rec.toml");
        std::fs::write(
            &config,
            format!(
                "[output]\ndir = \"{}\"\ncompression = \"none\"\nrotate_bytes = 40000\nflush_interval_ms = 200\n{limit}\n\
                 [control]\ndisabled = true\n[[bus]]\nkind = \"candump\"\npath = \"{}\"\nrealtime = true\n",
                out.display(),
                log.display()
            ),
        )
        .unwrap();
        serde_json::from_slice(&run_ok(bellows().args(["record", "--json", "--config"]).arg(&config)).stdout).unwrap()
    };
    let size = |p: &std::path::Path| std::fs::metadata(p).unwrap().len();
    let summary = record("max_total_bytes = 150000");
    let kept: Vec<std::path::PathBuf> =
        summary["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    let deleted = summary["deleted"].as_array().unwrap();
    assert!(
        deleted.len() >= 5,
        "{} deleted, {} kept: the run made many files over the limit",
        deleted.len(),
        kept.len()
    );
    assert!(deleted.iter().all(|d| !std::path::Path::new(d.as_str().unwrap()).exists()));
    assert!(kept.iter().all(|f| f.exists()));
    // Within the limit but for the open file at the end (which may be up to a file
    // and a chunk over, and the other run's file is not counted against us: it
    // cannot be deleted), and the folder holds nothing else.
    let ours: u64 = kept.iter().map(|f| size(f)).sum();
    assert!(ours <= 150_000 + 40_000 + 16_384, "{ours} bytes kept");
    assert_eq!(mcap_files(&out).len(), kept.len() + 1);
    assert!(other_run.exists(), "another run's file is never deleted unless configured");
    // The deletions are events, in the files that are left.
    let events: Vec<String> = kept
        .iter()
        .flat_map(|f| read_with_python(f)["events"].as_array().cloned().unwrap_or_default())
        .filter(|e| e[1] == "deleted")
        .map(|e| e[3].as_str().unwrap().to_string())
        .collect();
    assert!(!events.is_empty() && events[0].contains("over max_total_bytes"), "{events:?}");
    for f in &kept {
        std::fs::remove_file(f).unwrap();
    }
    // Free space below any disk's: every finished file goes, the open one stays.
    let summary = record("min_free_bytes = 1_000_000_000_000_000_000");
    let kept = summary["files"].as_array().unwrap();
    assert_eq!(kept.len(), 1, "only the last file, open until the end: {kept:?}");
    assert!(summary["deleted"].as_array().unwrap().len() >= 5);
    assert!(other_run.exists());
    assert_eq!(mcap_files(&out).len(), 2);
}
