//! A power cut while recording, for real: in the qemu VM (tests/vm/run.sh) two
//! recorders write onto an ext4 virtio disk, one with fsync = "flush" (the default),
//! one with fsync = "none"; the guest is cut off with sysrq "o" (no sync, no unmount),
//! booted again, and each file is recovered. With "flush" at most one flush interval
//! (200 ms, 800 frames here, plus the 50 ms batching) is lost; with "none" the page
//! cache held nearly everything, and it is gone. The disk image is a real file on the
//! host, so what the guest had flushed is what survives. The recorders replay a log in
//! real time, which is written as a live recording is (buffered): an import's direct
//! writes would put nearly everything on disk whatever the fsync policy.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

use std::path::Path;
use std::process::Command;

fn boot(guest: &str, disk: &Path) -> String {
    let here = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/vm");
    let out = Command::new("bash")
        .arg(format!("{here}/run.sh"))
        .arg(env!("CARGO_BIN_EXE_bellows"))
        .arg(format!("{here}/{guest}"))
        .arg(disk)
        .output()
        .expect("bash runs");
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(out.status.success(), "VM script failed: {}", String::from_utf8_lossy(&out.stderr));
    assert!(!stdout.contains("BELLOWS-VM: FAIL"), "{stdout}");
    stdout
}

fn value(text: &str, key: &str) -> u64 {
    let at = text.find(&format!("{key}=")).unwrap_or_else(|| panic!("no {key} in:\n{text}"));
    text[at + key.len() + 1..].split(|c: char| !c.is_ascii_digit()).next().unwrap().parse().unwrap()
}

#[test]
fn power_cut_loses_at_most_one_flush_interval_with_fsync() {
    let dir = tempfile::tempdir().unwrap();
    let disk = dir.path().join("disk.img");
    std::fs::File::create(&disk).unwrap().set_len(128 << 20).unwrap();
    let mkfs = Command::new("mke2fs").args(["-q", "-F", "-t", "ext4"]).arg(&disk).output().expect("mke2fs runs");
    assert!(mkfs.status.success(), "mke2fs: {}", String::from_utf8_lossy(&mkfs.stderr));
    let first = boot("guest_powercut_record.sh", &disk);
    let (flush_at_cut, none_at_cut) = (value(&first, "flush_frames"), value(&first, "none_frames"));
    assert!(flush_at_cut > 4000 && none_at_cut > 4000, "both recorders ran for seconds:\n{first}");
    let second = boot("guest_powercut_check.sh", &disk);
    let (flush, none) = (value(&second, "recovered flush"), value(&second, "recovered none"));
    eprintln!(
        "power cut: fsync=flush recovered {flush} of {flush_at_cut} frames; fsync=none recovered {none} of {none_at_cut}"
    );
    // 4 streams at 1 kHz: one 200 ms flush interval is 800 frames, and 50 ms of
    // batching adds 200. The count was read just before the cut, so frames that came
    // in after it may be recovered too: only the lower bound is a guarantee.
    assert!(flush + 1000 >= flush_at_cut, "fsync=flush lost more than one flush interval: {flush} of {flush_at_cut}");
    assert!(none < flush, "without fsync the page cache held the data, and it is lost: {none} vs {flush}");
}
