//! The socketcand client against a server on loopback, and the control API.
//!
//! The server here is a minimal implementation of the socketcand raw-mode protocol in
//! the test itself: Debian ships no socketcand package, and a CAN-to-Ethernet gateway
//! cannot exist on this machine. It speaks what the real server's `state_raw.c` sends:
//! `< hi >`, `< ok >`, `< frame ID SECS.USECS DATA >` with the data run together.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::io::{Read, Write};
use std::net::{TcpListener, TcpStream};
use std::time::Duration;

use common::*;

fn read_command(s: &mut TcpStream) -> String {
    let mut out = Vec::new();
    let mut b = [0u8; 1];
    while s.read(&mut b).unwrap() == 1 {
        out.push(b[0]);
        if b[0] == b'>' {
            break;
        }
    }
    String::from_utf8(out).unwrap()
}

fn handshake(s: &mut TcpStream, bus: &str) {
    s.write_all(b"< hi >").unwrap();
    assert_eq!(read_command(s), format!("< open {bus} >"));
    s.write_all(b"< ok >").unwrap();
    assert_eq!(read_command(s), "< rawmode >");
    s.write_all(b"< ok >").unwrap();
}

fn now_us() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_micros() as u64
}

/// Send frames `from..to` of id 0x123 (payload = seq as u32 LE) and id 1ABCDEF0.
fn send_frames(s: &mut TcpStream, from: u32, to: u32) {
    let mut text = String::new();
    for seq in from..to {
        let t = now_us();
        let d = seq.to_le_bytes();
        text.push_str(&format!(
            "< frame 123 {}.{:06} {:02X}{:02X}{:02X}{:02X} >",
            t / 1_000_000,
            t % 1_000_000,
            d[0],
            d[1],
            d[2],
            d[3]
        ));
        if seq % 10 == 0 {
            text.push_str(&format!("< frame 1ABCDEF0 {}.{:06} >", t / 1_000_000, t % 1_000_000));
        }
    }
    s.write_all(text.as_bytes()).unwrap();
}

/// Server goes away and comes back: the recorder reconnects with backoff, records the
/// loss and the gap as events, and loses none of the frames sent while connected.
/// Meanwhile the control API reports, marks, splits and stops.
#[test]
fn reconnects_records_the_gap_and_obeys_the_control_api() {
    let dir = tempfile::tempdir().unwrap();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    let (tx, rx) = std::sync::mpsc::channel::<()>();
    let server = std::thread::spawn(move || {
        let (mut s, _) = listener.accept().unwrap();
        handshake(&mut s, "can0");
        send_frames(&mut s, 0, 500);
        std::thread::sleep(Duration::from_millis(300));
        drop(s); // the gateway goes away
        let (mut s, _) = listener.accept().unwrap();
        handshake(&mut s, "can0");
        send_frames(&mut s, 500, 1000);
        let _ = rx.recv(); // stay connected until the test is done
    });
    let socket = dir.path().join("ctl.sock");
    let out = dir.path().join("rec");
    let mut child = Running(
        bellows()
            .args(["record", "--prefix", "gw", "--out"])
            .arg(&out)
            .arg("--socket")
            .arg(&socket)
            .arg("--source")
            .arg(format!("socketcand:127.0.0.1:{port}/can0"))
            .spawn()
            .unwrap(),
    );

    wait_for("1000 + 100 frames", Duration::from_secs(15), || count(&socket, "can0", "frames") == 1100);
    let status = ctl(&socket, &["status", "--json"]);
    let b = bus(&status, "can0");
    assert_eq!((b["dropped"].as_u64(), b["state"].as_str()), (Some(0), Some("recording")));
    assert!(status["writer"]["current_file"].as_str().unwrap().contains("gw-"));
    // The socket is for its owner only.
    use std::os::unix::fs::PermissionsExt;
    assert_eq!(std::fs::metadata(&socket).unwrap().permissions().mode() & 0o777, 0o600);

    ctl(&socket, &["mark", "operator: spring 2B at 0.5 MPa"]);
    ctl(&socket, &["split"]);
    wait_for("the split", Duration::from_secs(5), || mcap_files(&out).len() == 2);
    ctl(&socket, &["stop"]);
    assert!(wait_exit(&mut child.0).success());
    tx.send(()).unwrap();
    server.join().unwrap();

    let files = mcap_files(&out);
    assert_eq!(files.len(), 2);
    let mut seqs = Vec::new();
    let mut events = Vec::new();
    for f in &files {
        let py = read_with_python(f);
        for r in py["frames"]["/can/can0/frames"].as_array().into_iter().flatten() {
            if r[1] == 0x123 {
                seqs.push(
                    u32::from_str_radix(&r[9].as_str().unwrap()[..2], 16).unwrap()
                        | u32::from_str_radix(&r[9].as_str().unwrap()[2..4], 16).unwrap() << 8,
                );
            }
        }
        events.extend(
            py["events"]
                .as_array()
                .unwrap()
                .iter()
                .map(|e| (e[1].as_str().unwrap().to_string(), e[3].as_str().unwrap().to_string())),
        );
    }
    assert_eq!(
        seqs,
        (0..1000).collect::<Vec<_>>(),
        "every frame exactly once, in order, across the reconnect and the split"
    );
    let has = |kind: &str, text: &str| events.iter().any(|(k, t)| k == kind && t.contains(text));
    assert!(has("source_lost", "server closed the connection"), "{events:?}");
    assert!(has("source_restored", "after a gap of"), "{events:?}");
    assert!(has("mark", "spring 2B at 0.5 MPa"), "{events:?}");
    assert!(has("split", "split requested"), "{events:?}");
    assert!(!socket.exists(), "the control socket is removed on exit");
}

/// A "server" that is not socketcand: the source says so and keeps retrying, while
/// the other bus records everything. SIGTERM then ends the run cleanly.
#[test]
fn garbage_from_the_server_is_a_clear_error_and_other_buses_keep_recording() {
    let dir = tempfile::tempdir().unwrap();
    let listener = TcpListener::bind("127.0.0.1:0").unwrap();
    let port = listener.local_addr().unwrap().port();
    std::thread::spawn(move || {
        for s in listener.incoming() {
            let _ = s.unwrap().write_all(b"HTTP/1.1 400 Bad Request\r\n\r\n");
        }
    });
    let plan = datasets::traffic::Plan::uniform(1, 2, 1000.0, 1.0, 3);
    let log = dir.path().join("rig.log");
    write_log(&plan, &log);
    let out = dir.path().join("rec");
    let socket = dir.path().join("ctl.sock");
    let mut child = Running(
        bellows()
            .args(["record", "--out"])
            .arg(&out)
            .arg("--socket")
            .arg(&socket)
            .args([
                "--source",
                &format!("socketcand:127.0.0.1:{port}/can7"),
                "--source",
                &format!("candump:{}", log.display()),
            ])
            .spawn()
            .unwrap(),
    );
    wait_for("the replay", Duration::from_secs(10), || count(&socket, "can0", "written") == 2000);
    let status = ctl(&socket, &["status", "--json"]);
    let gw = bus(&status, "can7");
    assert!(gw["state"].as_str().unwrap().contains("is this a socketcand server"), "{gw}");
    std::process::Command::new("kill").arg("-TERM").arg(child.0.id().to_string()).status().unwrap();
    assert!(wait_exit(&mut child.0).success());
    let py = read_with_python(&single_mcap(&out));
    assert_eq!(py["has_summary"], true, "SIGTERM finishes the file");
    assert_eq!(py["frames"]["/can/can0/frames"].as_array().map(Vec::len), Some(2000));
    let lost = py["events"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e[1] == "source_lost" && e[3].as_str().unwrap().contains("HTTP/1.1"));
    assert!(lost, "{}", py["events"]);
}

/// `bellows gen --serve` is a socketcand server that two independent clients, python-
/// can's socketcand interface and `bellows record`, both read correctly: every frame of
/// the plan, in order, with the plan's bytes and wall-clock timestamps.
#[test]
fn gen_server_feeds_python_can_and_the_recorder_alike() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let mut server = bellows()
        .env("BELLOWS_LOG", "info")
        .args([
            "gen",
            "--serve",
            "127.0.0.1:0",
            "--wait-clients",
            "2",
            "--buses",
            "1",
            "--ids",
            "2",
            "--rate-hz",
            "200",
            "--seconds",
            "2",
            "--seed",
            "5",
        ])
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut lines = std::io::BufReader::new(server.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr = first
        .split_whitespace()
        .find(|w| w.starts_with("127.0.0.1:"))
        .unwrap_or_else(|| panic!("no address in `{first}`"))
        .to_string();
    let port = addr.rsplit(':').next().unwrap().to_string();
    std::thread::spawn(move || for _ in lines {});
    let plan = datasets::traffic::Plan::uniform(1, 2, 200.0, 2.0, 5);
    let n = plan.frames().count();

    let socket = dir.path().join("ctl.sock");
    let out = dir.path().join("rec");
    let mut rec = Running(
        bellows()
            .args(["record", "--out"])
            .arg(&out)
            .arg("--socket")
            .arg(&socket)
            .arg("--source")
            .arg(format!("socketcand:{addr}/can0"))
            .spawn()
            .unwrap(),
    );
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/interop/socketcand_client.py");
    let py = std::process::Command::new(python())
        .arg(script)
        .args(["127.0.0.1", &port, "can0", &n.to_string()])
        .output()
        .unwrap();
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    assert!(server.wait().unwrap().success());
    wait_for("the recorder to have everything", Duration::from_secs(10), || {
        count(&socket, "can0", "written") == n as u64
    });
    ctl(&socket, &["stop"]);
    assert!(wait_exit(&mut rec.0).success());

    let want: Vec<(u64, String)> =
        plan.frames().map(|f| (f.id as u64, f.data.iter().map(|b| format!("{b:02X}")).collect())).collect();
    let got_py: Vec<serde_json::Value> = serde_json::from_slice(&py.stdout).unwrap();
    let got_py: Vec<(u64, String)> =
        got_py.iter().map(|r| (r[0].as_u64().unwrap(), r[2].as_str().unwrap().to_string())).collect();
    assert_eq!(got_py, want, "python-can");
    let recorded = read_with_python(&single_mcap(&out));
    let got_rec: Vec<(u64, String)> = recorded["frames"]["/can/can0/frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|r| (r[1].as_u64().unwrap(), r[9].as_str().unwrap().to_string()))
        .collect();
    assert_eq!(got_rec, want, "bellows record");
    // Live traffic carries the wall clock of the moment it was sent.
    let t0 = recorded["frames"]["/can/can0/frames"][0][0].as_u64().unwrap();
    let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64;
    assert!(now - t0 < 60_000_000_000, "first frame at {t0}, now {now}");
}
