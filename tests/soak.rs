//! Soak: 8 buses at full load (8000 frames/s each, what a 1 Mbit/s bus carries with
//! 8-byte frames) from a socketcand gateway, rotating files ten times in the run, with
//! the recorder's default `[output]`: no frame dropped, every frame in the files,
//! memory flat, and the CPU per bus and the writer's stalls reported. Once on a quiet
//! machine, and once under load as a rig PC has it: a process spinning a core and
//! another writing 256 MiB blocks with fsync to the same disk.
//! It runs 60 s by default, so the README's test command stays short;
//! `BELLOWS_SOAK_SECONDS=600` is the ten-minute soak, which `.ci/run` runs as a step
//! of its own after the README's command.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::Path;
use std::time::{Duration, Instant};

use common::*;

const BUSES: usize = 8;
const RATE: u64 = 8 * 1000;

/// Resident memory (KiB) and CPU time (user + system, clock ticks) of a process.
fn proc_stat(pid: u32) -> Option<(u64, u64)> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // Fields after the command's closing parenthesis; utime and stime are 14 and 15.
    let rest: Vec<&str> = stat[stat.rfind(')')? + 2..].split(' ').collect();
    let ticks = rest[11].parse::<u64>().ok()? + rest[12].parse::<u64>().ok()?;
    Some((rss_kib(pid)?, ticks))
}

#[test]
fn eight_buses_at_full_load_with_rotation() {
    soak(false);
}

#[test]
fn eight_buses_at_full_load_on_a_busy_machine() {
    soak(true);
}

/// A core spun and the disk kept busy with fsync'ed 256 MiB blocks (one file in
/// `dir`, rewritten), until the returned flag is set; the threads end with it.
fn load(dir: &Path) -> (std::sync::Arc<std::sync::atomic::AtomicBool>, Vec<std::thread::JoinHandle<u64>>) {
    use std::io::{Seek, Write};
    use std::sync::atomic::{AtomicBool, Ordering::Relaxed};
    let stop = std::sync::Arc::new(AtomicBool::new(false));
    let spin = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut x = 1u64;
            while !stop.load(Relaxed) {
                for _ in 0..1_000_000 {
                    x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
                }
            }
            x
        })
    };
    let disk = {
        let stop = stop.clone();
        let path = dir.join("load.bin");
        std::thread::spawn(move || {
            let block = vec![0x5au8; 4 << 20];
            let mut f = std::fs::File::create(&path).unwrap();
            let mut blocks = 0u64;
            while !stop.load(Relaxed) {
                for _ in 0..64 {
                    f.write_all(&block).unwrap();
                }
                f.sync_all().unwrap();
                f.rewind().unwrap();
                blocks += 1;
            }
            blocks
        })
    };
    (stop, vec![spin, disk])
}

/// One soak at a time: two at once on a 2-core machine would each be the other's load.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn soak(busy: bool) {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let seconds: u64 = std::env::var("BELLOWS_SOAK_SECONDS").ok().and_then(|s| s.parse().ok()).unwrap_or(60);
    let rotate_s = (seconds / 10).max(5);
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let mut gateway = Running(
        bellows()
            .args(["gen", "--buses", &BUSES.to_string(), "--ids", "8", "--rate-hz", "1000"])
            .args(["--seconds", &seconds.to_string(), "--wait-clients", &BUSES.to_string()])
            .arg("--serve")
            .arg(format!("127.0.0.1:{port}"))
            .spawn()
            .unwrap(),
    );
    let socket = dir.path().join("ctl.sock");
    // The default [output] but for the folder and the rotation.
    let mut config = format!(
        "[output]\ndir = \"{}\"\nrotate_seconds = {rotate_s}\n[control]\nsocket = \"{}\"\n",
        dir.path().join("rec").display(),
        socket.display()
    );
    for b in 0..BUSES {
        config.push_str(&format!(
            "[[bus]]\nkind = \"socketcand\"\naddress = \"127.0.0.1:{port}\"\nchannel = \"can{b}\"\n"
        ));
    }
    let config_path = dir.path().join("rec.toml");
    std::fs::write(&config_path, config).unwrap();
    let (stop_load, loaders) = if busy { load(dir.path()) } else { Default::default() };
    let recorder = spawn_recorder(&config_path);
    let pid = recorder.0.id();
    let started = Instant::now();
    let mut samples = Vec::new();
    let mut gateway_cpu = 0;
    while gateway.0.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(seconds + 120), "the gateway did not finish");
        if let Some(s) = proc_stat(pid) {
            samples.push((started.elapsed().as_secs_f64(), s.0, s.1));
        }
        if let Some((_, t)) = proc_stat(gateway.0.id()) {
            gateway_cpu = t;
        }
        std::thread::sleep(Duration::from_secs(1));
    }
    let elapsed = started.elapsed().as_secs_f64();
    let summary = stop_recorder(recorder, &socket);
    stop_load.store(true, std::sync::atomic::Ordering::Relaxed);
    let loaded: Vec<u64> = loaders.into_iter().map(|t| t.join().unwrap()).collect();
    let buses = summary["buses"].as_array().unwrap();
    assert_eq!(buses.len(), BUSES);
    for b in buses {
        assert_eq!(b["frames"].as_u64().unwrap(), RATE * seconds, "{}: every frame the gateway sent", b["name"]);
        assert_eq!(b["dropped"], 0, "{}: nothing dropped", b["name"]);
        assert_eq!(b["written"], b["frames"]);
    }
    // Every frame is in the files, which rotated on time.
    let files = summary["files"].as_array().unwrap();
    assert!(files.len() as u64 >= seconds / rotate_s, "{} files for {seconds} s at {rotate_s} s each", files.len());
    let mut in_files = 0u64;
    for f in files {
        let info: serde_json::Value = serde_json::from_slice(
            &run_ok(bellows().args(["info", "--json"]).arg(Path::new(f.as_str().unwrap()))).stdout,
        )
        .unwrap();
        assert_eq!(info["complete"], true, "{f}");
        for c in info["channels"].as_array().unwrap() {
            if c["topic"].as_str().unwrap().ends_with("/frames") {
                in_files += c.get("frames").unwrap_or(&c["messages"]).as_u64().unwrap();
            }
        }
    }
    assert_eq!(in_files, RATE * seconds * BUSES as u64);
    // Flat memory: after the first 10 % of the run, RSS stays within 32 MiB, plus what
    // the queue held at its fullest (batches of 256 frames of 88 bytes: bounded by
    // the config, and freed again; it grows when the writer stalls, not with time).
    let settled: Vec<u64> = samples.iter().filter(|s| s.0 > 0.1 * seconds as f64).map(|s| s.1).collect();
    let (lo, hi) = (*settled.iter().min().unwrap(), *settled.iter().max().unwrap());
    let queued_kib = summary["writer_stalls"]["queue"]["peak_batches"].as_u64().unwrap() * 256 * 88 / 1024;
    assert!(hi - lo < 32 * 1024 + queued_kib, "RSS from {lo} to {hi} KiB (the queue held up to {queued_kib} KiB)");
    let hz = 100.0; // USER_HZ on Linux
    let cpu = samples.last().unwrap().2 as f64 / hz / elapsed;
    let bytes: u64 = files.iter().map(|f| std::fs::metadata(f.as_str().unwrap()).unwrap().len()).sum();
    let st = &summary["writer_stalls"];
    eprintln!(
        "soak{}: {BUSES} buses × {RATE} frames/s for {seconds} s, {} files, {:.0} MB; recorder CPU {:.1} % of a core \
         ({:.2} % per bus), gateway {:.1} %; RSS {lo}-{hi} KiB; writer stalls p50 {} ms, p99 {} ms, p99.9 {} ms, \
         max {} ms ({}), queue {} batches, peak {}; fsync (its own thread) p99 {} ms, max {} ms; closing a rotated file \
         (the closer's thread) max {} ms{}",
        if busy { " on a busy machine" } else { "" },
        files.len(),
        bytes as f64 / 1e6,
        100.0 * cpu,
        100.0 * cpu / BUSES as f64,
        100.0 * gateway_cpu as f64 / hz / elapsed,
        st["p50_ms"],
        st["p99_ms"],
        st["p999_ms"],
        st["max_ms"],
        st["longest_in"].as_str().unwrap_or("-"),
        st["queue"]["capacity_batches"],
        st["queue"]["peak_batches"],
        st["fsync"]["p99_ms"],
        st["fsync"]["max_ms"],
        st["close"]["max_ms"],
        if busy {
            format!("; the disk load wrote {} × 256 MiB with fsync", loaded.get(1).unwrap_or(&0))
        } else {
            String::new()
        },
    );
}
