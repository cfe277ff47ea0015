//! The recorder as a systemd service: the unit in packaging/systemd, its command run
//! as systemd would run it (its ExecStart, under a notification socket this test
//! binds, with a watchdog), and the installed binary a rig PC takes. systemd itself
//! is not run: the container has none, so the test plays the service manager's part
//! of the protocol (it reads the datagrams systemd would).
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::os::unix::net::UnixDatagram;
use std::path::Path;
use std::time::{Duration, Instant};

use common::*;
use datasets::traffic::Plan;

fn unit() -> String {
    std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("packaging/systemd/bellows-record.service"))
        .unwrap()
}

/// The value of `key=` in the unit.
fn setting<'a>(unit: &'a str, key: &str) -> &'a str {
    unit.lines()
        .find_map(|l| l.strip_prefix(key).and_then(|r| r.strip_prefix('=')))
        .unwrap_or_else(|| panic!("the unit has no {key}="))
}

#[test]
fn the_unit_command_notifies_ready_watchdog_and_stopping() {
    let unit = unit();
    assert_eq!(setting(&unit, "Type"), "notify");
    assert_eq!(setting(&unit, "Restart"), "on-failure");
    let watchdog_s: f64 = setting(&unit, "WatchdogSec").parse().unwrap();
    assert!(watchdog_s > 1.0, "WatchdogSec must exceed the default flush interval (1 s)");
    let exec: Vec<&str> = setting(&unit, "ExecStart").split_whitespace().collect();
    assert_eq!(exec[0], "/usr/local/bin/bellows");
    let config_at = exec.iter().position(|a| *a == "/etc/bellows/record.toml").expect("the config in /etc");

    // The unit's command, with this build's binary and a config of the test's: a
    // log replayed in real time for 3 s (a source that ends, so the run stops).
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("in.log");
    write_log(&Plan::uniform(1, 2, 200.0, 3.0, 5), &log);
    let config = dir.path().join("record.toml");
    std::fs::write(
        &config,
        format!(
            "[output]\ndir = \"{}\"\n[control]\nsocket = \"{}\"\n[[bus]]\nkind = \"candump\"\npath = \"{}\"\nrealtime = true\n",
            dir.path().join("rec").display(),
            dir.path().join("ctl.sock").display(),
            log.display()
        ),
    )
    .unwrap();
    let mut args: Vec<String> = exec[1..].iter().map(|s| s.to_string()).collect();
    args[config_at - 1] = config.display().to_string();
    let notify = dir.path().join("notify.sock");
    let socket = UnixDatagram::bind(&notify).unwrap();
    socket.set_read_timeout(Some(Duration::from_millis(200))).unwrap();
    let started = Instant::now();
    let mut child = bellows()
        .args(&args)
        .env("NOTIFY_SOCKET", &notify)
        // WatchdogSec=0.4: a ping every 0.2 s.
        .env("WATCHDOG_USEC", "400000")
        .env_remove("WATCHDOG_PID")
        .spawn()
        .unwrap();
    let mut got: Vec<(f64, String)> = Vec::new();
    let mut buf = [0u8; 4096];
    while child.try_wait().unwrap().is_none() {
        assert!(started.elapsed() < Duration::from_secs(60), "the recorder did not stop: {got:?}");
        if let Ok(n) = socket.recv(&mut buf) {
            got.push((started.elapsed().as_secs_f64(), String::from_utf8_lossy(&buf[..n]).into_owned()));
        }
    }
    while let Ok(n) = socket.recv(&mut buf) {
        got.push((started.elapsed().as_secs_f64(), String::from_utf8_lossy(&buf[..n]).into_owned()));
    }
    assert!(child.wait().unwrap().success());
    let first = |what: &str| got.iter().position(|(_, m)| m.lines().any(|l| l == what));
    let ready = first("READY=1").unwrap_or_else(|| panic!("no READY=1: {got:?}"));
    let stopping = first("STOPPING=1").unwrap_or_else(|| panic!("no STOPPING=1: {got:?}"));
    assert!(got[ready].1.contains("STATUS=recording 1 sources"), "{:?}", got[ready]);
    let pings: Vec<f64> = got.iter().filter(|(_, m)| m == "WATCHDOG=1").map(|(t, _)| *t).collect();
    // About 3 s of recording at one ping per 0.2 s, all between READY and STOPPING.
    assert!(pings.len() >= 8, "{} watchdog pings in {:.1} s: {got:?}", pings.len(), started.elapsed().as_secs_f64());
    assert!(pings.iter().all(|t| *t >= got[ready].0 && *t <= got[stopping].0));
    let gaps = pings.windows(2).map(|w| w[1] - w[0]).fold(0.0, f64::max);
    assert!(gaps < 0.4, "a gap of {gaps:.2} s between pings would have had the service restarted");
    eprintln!(
        "service: READY at {:.2} s, {} pings, the longest gap {gaps:.2} s, STOPPING at {:.2} s",
        got[ready].0,
        pings.len(),
        got[stopping].0
    );
}

/// `scripts/install.sh` into a staging folder: a binary under 50 MB that runs, its
/// debug info beside it, the unit pointing at it, the example config (kept when one
/// is there already).
#[test]
fn the_installed_binary_is_one_a_rig_pc_takes() {
    let dest = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let target = Path::new(env!("CARGO_BIN_EXE_bellows")).parent().unwrap().parent().unwrap().to_path_buf();
    let install = |extra: &str| {
        let out = std::process::Command::new(root.join("scripts/install.sh"))
            .arg("/opt/bellows")
            .env("DESTDIR", dest.path())
            .env("CARGO_TARGET_DIR", &target)
            .output()
            .unwrap();
        assert!(out.status.success(), "install.sh {extra}: {}", String::from_utf8_lossy(&out.stderr));
    };
    install("");
    let bin = dest.path().join("opt/bellows/bin/bellows");
    let size = std::fs::metadata(&bin).unwrap().len();
    assert!(size < 50_000_000, "the installed binary is {size} bytes");
    let v = run_ok(std::process::Command::new(&bin).arg("--version"));
    assert!(String::from_utf8_lossy(&v.stdout).starts_with("bellows "));
    assert!(dest.path().join("opt/bellows/lib/debug/opt/bellows/bin/bellows.debug").exists());
    let unit = std::fs::read_to_string(dest.path().join("etc/systemd/system/bellows-record.service")).unwrap();
    assert_eq!(setting(&unit, "ExecStart"), "/opt/bellows/bin/bellows record --config /etc/bellows/record.toml");
    // The example config is a valid recorder config (an unknown key or a bad value
    // fails the recorder's own loading).
    let config = dest.path().join("etc/bellows/record.toml");
    let c = daq::config::RecorderConfig::load(&config).unwrap();
    assert_eq!(c.output.min_free_bytes, Some(20_000_000_000));
    std::fs::write(&config, "# the operator's own\n").unwrap();
    install("again");
    assert_eq!(std::fs::read_to_string(&config).unwrap(), "# the operator's own\n", "an existing config is kept");
    eprintln!("installed binary: {:.1} MB", size as f64 / 1e6);
}
