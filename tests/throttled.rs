//! A writer slower than its bus: the recorder writes onto a disk paced to 150 kB/s (a
//! FUSE filesystem, tests/interop/slowfs.py) while a socketcand gateway sends 8000
//! frames/s in real time, about 450 kB/s of uncompressed MCAP. The live source never
//! waits: batches that find the writer's queue full are counted as dropped, per bus and
//! as events; memory stays bounded by the queue; and every frame received is either in
//! the files or counted as dropped, exactly.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

use common::*;

/// The slow disk, unmounted when dropped.
struct SlowFs {
    mountpoint: PathBuf,
    server: Child,
}

impl SlowFs {
    fn mount(backing: &Path, mountpoint: &Path, bytes_per_s: u64) -> SlowFs {
        std::fs::create_dir_all(backing).unwrap();
        std::fs::create_dir_all(mountpoint).unwrap();
        let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/slowfs.py");
        let server = Command::new(python())
            .arg(script)
            .arg(backing)
            .arg(mountpoint)
            .arg(bytes_per_s.to_string())
            .spawn()
            .expect("python runs");
        let fs = SlowFs { mountpoint: mountpoint.to_path_buf(), server };
        wait_for("the FUSE mount", Duration::from_secs(10), || {
            std::fs::read_to_string("/proc/mounts").unwrap().contains(&mountpoint.display().to_string())
        });
        fs
    }
}

impl Drop for SlowFs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg("-l").arg(&self.mountpoint).status();
        let _ = self.server.kill();
        let _ = self.server.wait();
    }
}

#[test]
fn slow_disk_drops_are_counted_and_memory_stays_bounded() {
    let dir = tempfile::tempdir().unwrap();
    let _fs = SlowFs::mount(&dir.path().join("backing"), &dir.path().join("slow"), 150_000);
    let port = free_port();
    let seconds = 12;
    let mut gateway = Running(
        bellows()
            .args(["gen", "--buses", "1", "--ids", "4", "--rate-hz", "2000", "--seconds", &seconds.to_string()])
            .arg("--serve")
            .arg(format!("127.0.0.1:{port}"))
            .spawn()
            .unwrap(),
    );
    let socket = dir.path().join("ctl.sock");
    let config = dir.path().join("rec.toml");
    std::fs::write(
        &config,
        format!(
            "[output]\ndir = \"{}\"\ncompression = \"none\"\nflush_interval_ms = 500\nqueue_batches = 64\n\
             [control]\nsocket = \"{}\"\n[[bus]]\nkind = \"socketcand\"\naddress = \"127.0.0.1:{port}\"\nchannel = \"can0\"\n",
            dir.path().join("slow/rec").display(),
            socket.display()
        ),
    )
    .unwrap();
    let recorder = spawn_recorder(&config);
    let pid = recorder.0.id();
    // Memory while the writer is behind: sampled until the gateway has sent everything.
    let started = Instant::now();
    let mut rss = Vec::new();
    while gateway.0.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(60), "the gateway did not finish");
        if let Some(r) = rss_kib(pid) {
            rss.push((started.elapsed().as_secs_f64(), r));
        }
        std::thread::sleep(Duration::from_millis(250));
    }
    let live = ctl(&socket, &["status", "--json"]);
    let dropped_live = live["buses"][0]["dropped"].as_u64().unwrap();
    assert!(dropped_live > 0, "the writer fell behind, so frames were dropped and counted: {live}");
    let summary = stop_recorder(recorder, &socket);
    let bus = &summary["buses"][0];
    let (frames, written, dropped) =
        (bus["frames"].as_u64().unwrap(), bus["written"].as_u64().unwrap(), bus["dropped"].as_u64().unwrap());
    assert_eq!(frames, written + dropped, "every frame received is written or counted as dropped");
    assert!(frames as f64 > 0.9 * 8000.0 * seconds as f64, "{frames} frames: the gateway's traffic arrived");
    // The files hold exactly what was counted as written, each stream's frames in order
    // (with the dropped batches as gaps, never a repeat).
    let mut in_files = 0u64;
    let mut last = [None::<u32>; 4];
    let mut drop_events = 0u64;
    for f in summary["files"].as_array().unwrap() {
        let py = read_with_python(Path::new(f.as_str().unwrap()));
        for r in py["frames"]["/can/can0/frames"].as_array().into_iter().flatten() {
            let hex = r[9].as_str().unwrap();
            let b = |i: usize| u8::from_str_radix(&hex[2 * i..2 * i + 2], 16).unwrap();
            let (stream, seq) = (b(0) as usize, u32::from_le_bytes([b(2), b(3), b(4), b(5)]));
            assert!(last[stream].is_none_or(|l| seq > l), "stream {stream}: {seq} after {:?}", last[stream]);
            last[stream] = Some(seq);
            in_files += 1;
        }
        for e in py["events"].as_array().unwrap() {
            if e[1] == "drops" {
                drop_events += e[4].as_u64().unwrap();
            }
        }
    }
    assert_eq!(in_files, written);
    assert_eq!(drop_events, dropped, "the drops events in the files add up to the count");
    // Bounded memory: after the first seconds the queue is full and RSS stops growing.
    let settled: Vec<u64> = rss.iter().filter(|(t, _)| *t > 3.0).map(|(_, r)| *r).collect();
    let (lo, hi) = (*settled.iter().min().unwrap(), *settled.iter().max().unwrap());
    assert!(hi - lo < 16 * 1024, "RSS grew from {lo} to {hi} KiB while the writer was behind");
    eprintln!(
        "slow disk: {frames} frames received, {written} written, {dropped} dropped ({:.0} %); RSS {lo}-{hi} KiB",
        100.0 * dropped as f64 / frames as f64
    );
}
