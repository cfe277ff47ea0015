//! A full disk while recording: the recorder says so (log, `ctl status`), counts every
//! frame it cannot write, keeps what it wrote recoverable, and, with
//! `resume_after_error_s`, goes on in a new file once space returns. The accounting is
//! exact: frames in the files plus frames counted as dropped make every frame sent,
//! give or take those written after the failed file's last flush, which the status
//! reports as the bound.
//!
//! The full disk is a real one: a 4 MiB tmpfs mounted for the test (the tests run as
//! root, as CI does), with 3 MiB of ballast that the test deletes to make room.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::io::Read;
use std::path::Path;
use std::process::Command;
use std::time::Duration;

use common::*;
use datasets::traffic::Plan;

/// A tmpfs of `size` at `dir`, unmounted when dropped.
struct Tmpfs(std::path::PathBuf);

impl Tmpfs {
    fn mount(dir: &Path, size: &str) -> Tmpfs {
        std::fs::create_dir_all(dir).unwrap();
        let out = Command::new("mount").args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"]).arg(dir).output();
        let out = out.expect("mount runs");
        assert!(
            out.status.success(),
            "cannot mount a tmpfs (this test needs root, as CI has): {}",
            String::from_utf8_lossy(&out.stderr)
        );
        Tmpfs(dir.to_path_buf())
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.0).status();
    }
}

/// `ctl status --json`, or null while the recorder is not listening yet.
fn status(socket: &Path) -> serde_json::Value {
    let out = bellows().arg("ctl").arg("--socket").arg(socket).args(["status", "--json"]).output().unwrap();
    serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null)
}

fn frames_in(file: &Path) -> u64 {
    let py = read_with_python(file);
    py["frames"]["/can/can0/frames"].as_array().map_or(0, |a| a.len() as u64)
}

#[test]
fn disk_full_is_reported_counted_recoverable_and_resumed() {
    let dir = tempfile::tempdir().unwrap();
    // 4 streams at 1 kHz for 12 s in real time: 48 000 frames, about 2.6 MB of
    // uncompressed MCAP, against 1 MiB of free space.
    let plan = Plan::uniform(1, 4, 1000.0, 12.0, 21);
    let log = dir.path().join("in.log");
    write_log(&plan, &log);
    let total: u64 = std::fs::read_to_string(&log).unwrap().lines().count() as u64;
    let disk = dir.path().join("disk");
    let _mount = Tmpfs::mount(&disk, "4m");
    let ballast = disk.join("ballast");
    std::fs::write(&ballast, vec![0u8; 3 << 20]).unwrap();
    let out = disk.join("rec");
    let socket = dir.path().join("ctl.sock");
    let config = dir.path().join("rec.toml");
    std::fs::write(
        &config,
        format!(
            "[output]\ndir = \"{}\"\ncompression = \"none\"\nflush_interval_ms = 200\nresume_after_error_s = 0.3\n\
             [control]\nsocket = \"{}\"\n[[bus]]\nkind = \"candump\"\npath = \"{}\"\nrealtime = true\n",
            out.display(),
            socket.display(),
            log.display()
        ),
    )
    .unwrap();
    let mut child = Running(
        bellows()
            .args(["record", "--json", "--config"])
            .arg(&config)
            .stdout(std::process::Stdio::piped())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Drain both pipes from the start, so a chatty log cannot block the recorder.
    let drain = |mut r: Box<dyn Read + Send>| {
        std::thread::spawn(move || {
            let mut v = Vec::new();
            let _ = r.read_to_end(&mut v);
            v
        })
    };
    let stdout = drain(Box::new(child.0.stdout.take().unwrap()));
    let stderr = drain(Box::new(child.0.stderr.take().unwrap()));
    // The disk fills: ctl status says so while the recorder goes on counting.
    wait_for("the writer's error", Duration::from_secs(20), || status(&socket)["writer"]["error"].is_string());
    let s = status(&socket);
    let error = s["writer"]["error"].as_str().unwrap().to_string();
    assert!(error.contains("No space left") && error.contains("rec/"), "names the cause and the file: {error}");
    std::thread::sleep(Duration::from_millis(700));
    let dropped_while_full = status(&socket)["buses"][0]["dropped"].as_u64().unwrap();
    assert!(dropped_while_full > 0, "frames arriving while the disk is full are counted");
    // Space returns: the recorder resumes in a new file by itself.
    std::fs::remove_file(&ballast).unwrap();
    wait_for("the writer to resume", Duration::from_secs(5), || {
        let s = status(&socket);
        s["writer"]["error"].is_null() && s["writer"]["resumed_errors"].as_array().is_some_and(|a| !a.is_empty())
    });
    let exit = child.0.wait().unwrap();
    let (stdout, stderr) = (stdout.join().unwrap(), String::from_utf8_lossy(&stderr.join().unwrap()).into_owned());
    assert!(exit.success(), "resumed, so the run ends well: {stderr}");
    let summary: serde_json::Value = serde_json::from_slice(&stdout).unwrap();
    assert!(stderr.contains("No space left"), "the log says it too: {stderr}");
    let bus = &summary["buses"][0];
    let (frames, dropped, at_risk) = (
        bus["frames"].as_u64().unwrap(),
        bus["dropped"].as_u64().unwrap(),
        bus["unflushed_at_error"].as_u64().unwrap(),
    );
    assert_eq!(frames, total, "every frame of the log reached the recorder");
    let files: Vec<std::path::PathBuf> =
        summary["files"].as_array().unwrap().iter().map(|f| f.as_str().unwrap().into()).collect();
    assert_eq!(files.len(), 2, "the failed file and the one after: {files:?}");
    // The failed file is incomplete, and recoverable.
    let info: serde_json::Value =
        serde_json::from_slice(&run_ok(bellows().args(["info", "--json"]).arg(&files[0])).stdout).unwrap();
    assert_eq!(info["complete"], false);
    let fixed = dir.path().join("fixed.mcap");
    run_ok(bellows().arg("recover").arg(&files[0]).arg(&fixed));
    let (in_first, in_second) = (frames_in(&fixed), frames_in(&files[1]));
    // Frames in files + frames counted as dropped = frames sent, but for at most the
    // frames written after the failed file's last flush (0.2 s, about 800).
    let accounted = in_first + in_second + dropped;
    assert!(
        accounted <= total && accounted + at_risk >= total,
        "{in_first} + {in_second} + {dropped} dropped, {at_risk} at risk, of {total}"
    );
    assert!(at_risk <= 4 * 1000 / 5 + 256 * 4, "at risk {at_risk}: more than one flush interval");
    let second = read_with_python(&files[1]);
    let events = second["events"].as_array().unwrap();
    assert!(
        events.iter().any(|e| e[1] == "resumed" && e[3].as_str().unwrap().contains("No space left")),
        "the new file says why it exists: {events:?}"
    );
    assert!(summary["resumed_errors"][0].as_str().unwrap().contains("No space left"));
    eprintln!(
        "disk full: {in_first} frames recovered from the failed file, {in_second} in the next, {dropped} counted as \
         dropped, {at_risk} at risk, of {total}"
    );
}
