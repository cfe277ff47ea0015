//! The live view with a real viewer: `@foxglove/ws-protocol`'s `FoxgloveClient` over
//! the `ws` package (tests/interop/js/live_client.mjs), the client library Foxglove's
//! own tools are built on, connecting to a recorder that records the simulator over
//! socketcand. It decodes every message with protobufjs from the advertised schemas;
//! the finished file is read with Foxglove's reader stack (read_mcap.mjs). Nothing is
//! mocked: real sockets, the real recorder binary, the real npm packages.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use common::{Running, bellows, ctl, free_port, wait_for};
use serde_json::Value;

fn js(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/js");
    assert!(
        dir.join("node_modules/@foxglove/ws-protocol").exists(),
        "{} has no node_modules/@foxglove/ws-protocol: run scripts/setup.sh first",
        dir.display()
    );
    dir.join(name)
}

/// A viewer offering `subprotocol`, in `mode` (`read` or `stall`).
fn viewer(url: &str, subprotocol: &str, mode: &str) -> Running {
    Running(
        Command::new("node")
            .arg(js("live_client.mjs"))
            .args([url, subprotocol, mode])
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .unwrap(),
    )
}

/// What a `read` viewer printed when the server closed (it exits by itself then).
fn finish(mut v: Running) -> Value {
    let mut out = String::new();
    std::io::Read::read_to_string(v.0.stdout.as_mut().unwrap(), &mut out).unwrap();
    assert!(v.0.wait().unwrap().success(), "the viewer ends well: {out}");
    serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}: {out}"))
}

fn read_with_foxglove(mcap: &Path) -> Value {
    let out = Command::new("node").arg(js("read_mcap.mjs")).arg(mcap).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

struct Rig {
    dir: tempfile::TempDir,
    socket: PathBuf,
    live_port: u16,
    sim: Running,
    recorder: Running,
    frames_sent: u64,
}

/// The simulator's ride (`seconds` long, in real time) served over socketcand, and a
/// recorder of both its buses with the DBC and the live view; `live` is extra
/// `[live]` lines.
fn start(seconds: u32, live: &str) -> Rig {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    // The reference: the same seed written to a log counts the frames.
    let log = dir.path().join("ref.log");
    common::run_ok(bellows().args(["sim", "ride", "--seconds", &seconds.to_string(), "--seed", "4", "--to"]).arg(&log));
    let frames_sent = std::fs::read_to_string(&log).unwrap().lines().count() as u64;
    let (can_port, live_port) = (free_port(), free_port());
    let sim = Running(
        bellows()
            .args(["sim", "ride", "--seconds", &seconds.to_string(), "--seed", "4", "--clients", "2", "--to"])
            .arg(format!("socketcand:127.0.0.1:{can_port}"))
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(Duration::from_millis(300));
    let socket = dir.path().join("ctl.sock");
    let dbc = Path::new(root).join("datasets/dbc/vehicle_accel.dbc");
    let mut config = format!(
        "[output]\ndir = {out:?}\n[control]\nsocket = {socket:?}\n[live]\nlisten = \"127.0.0.1:{live_port}\"\n{live}\n",
        out = dir.path().join("rec"),
    );
    for bus in ["seats", "axles"] {
        config += &format!(
            "[[bus]]\nkind = \"socketcand\"\naddress = \"127.0.0.1:{can_port}\"\nchannel = \"{bus}\"\nname = \"{bus}\"\ndbc = {dbc:?}\n"
        );
    }
    let path = dir.path().join("live.toml");
    std::fs::write(&path, config).unwrap();
    let recorder = common::spawn_recorder(&path);
    wait_for("the live view", Duration::from_secs(10), || {
        socket.exists() && ctl(&socket, &["status", "--json"])["live"]["listen"].is_string()
    });
    Rig { dir, socket, live_port, sim, recorder, frames_sent }
}

impl Rig {
    fn url(&self) -> String {
        format!("ws://127.0.0.1:{}", self.live_port)
    }

    /// Wait for every frame to be written, stop the recorder; its summary and file.
    fn stop(self) -> (Value, PathBuf, tempfile::TempDir) {
        let (summary, file, dir, _) = self.stop_with_status();
        (summary, file, dir)
    }

    /// The same, and the last `ctl status` before the stop.
    fn stop_with_status(mut self) -> (Value, PathBuf, tempfile::TempDir, Value) {
        let (socket, total) = (self.socket.clone(), self.frames_sent);
        wait_for("every frame written", Duration::from_secs(60), || {
            common::count(&socket, "seats", "written") + common::count(&socket, "axles", "written") == total
        });
        assert!(self.sim.0.wait().unwrap().success());
        // The live values are published a few times a second: wait until they hold
        // every frame's values (each frame carries three signals and a counter).
        let mut status = Value::Null;
        wait_for("the live values of every frame", Duration::from_secs(10), || {
            status = ctl(&socket, &["status", "--json"]);
            let counted: u64 = status["signals"]
                .as_array()
                .into_iter()
                .flatten()
                .filter(|g| g["signal"].as_str().is_some_and(|n| n.ends_with("_m_s2")))
                .map(|g| g["count"].as_u64().unwrap())
                .sum();
            counted == 3 * total
        });
        // ... and as text, a row per signal with its unit.
        let text =
            String::from_utf8(common::run_ok(bellows().args(["ctl", "--socket"]).arg(&socket).arg("status")).stdout)
                .unwrap();
        let row = text.lines().find(|l| l.starts_with("seats/AccelSeatFront.seat_front_z_m_s2"));
        assert!(row.is_some_and(|r| r.ends_with("m/s^2")), "{text}");
        let summary = common::stop_recorder(self.recorder, &socket);
        (summary, common::single_mcap(&self.dir.path().join("rec")), self.dir, status)
    }
}

/// Each topic a viewer received equals the file's messages of that topic from the
/// viewer's first one to the end: nothing lost, nothing changed, in order. Returns
/// the messages compared.
fn same_as_file(viewer: &Value, file: &Value) -> usize {
    same_in(viewer, file, &["frames", "signals"])
}

/// [`same_as_file`] for some kinds of topic (`frames`, `signals`).
fn same_in(viewer: &Value, file: &Value, kinds: &[&str]) -> usize {
    let mut compared = 0;
    for &kind in kinds {
        let topics = viewer[kind].as_object().unwrap();
        assert_eq!(topics.len(), file[kind].as_object().unwrap().len(), "{kind}: every channel reached the viewer");
        for (topic, got) in topics {
            let got = got.as_array().unwrap();
            let all = file[kind][topic].as_array().unwrap_or_else(|| panic!("{topic} is not in the file"));
            let from =
                all.iter().position(|m| *m == got[0]).unwrap_or_else(|| panic!("{topic}: {} not in the file", got[0]));
            assert_eq!(got.len(), all.len() - from, "{topic}: from the first message on, every one");
            assert!(got[..] == all[from..], "{topic}: the messages equal the file's");
            compared += got.len();
        }
    }
    for e in viewer["events"].as_array().unwrap() {
        assert!(file["events"].as_array().unwrap().contains(e), "event {e} is in the file");
    }
    compared
}

/// Two viewers, one offering each subprotocol, see the recording as it is written:
/// the messages they decode equal the finished file's for the span they were
/// connected, on every raw and decoded channel.
#[test]
fn viewers_of_either_subprotocol_see_what_the_file_gets() {
    let rig = start(3, "");
    let a = viewer(&rig.url(), "foxglove.websocket.v1", "read");
    let b = viewer(&rig.url(), "foxglove.sdk.v1", "read");
    let socket = rig.socket.clone();
    wait_for("two viewers", Duration::from_secs(10), || {
        ctl(&socket, &["status", "--json"])["live"]["clients"].as_array().is_some_and(|c| c.len() == 2)
    });
    let status = ctl(&socket, &["status", "--json"]);
    let text = String::from_utf8(common::run_ok(bellows().args(["ctl", "--socket"]).arg(&socket).arg("status")).stdout)
        .unwrap();
    assert!(
        text.contains(&format!("live view ws://127.0.0.1:{}", rig.live_port)) && text.contains("2 viewer(s)"),
        "{text}"
    );
    let (summary, file, _dir, last) = rig.stop_with_status();
    let (a, b) = (finish(a), finish(b));
    assert_eq!(a["protocol"], "foxglove.websocket.v1");
    assert_eq!(b["protocol"], "foxglove.sdk.v1");
    assert_eq!(a["serverInfo"]["name"], "bellows record");
    let recorded = read_with_foxglove(&file);
    // `ctl status`'s live values are the file's: per signal the last value, the
    // minimum and the maximum over the run, and how many.
    for g in last["signals"].as_array().unwrap() {
        let (bus, message, signal) =
            (g["bus"].as_str().unwrap(), g["message"].as_str().unwrap(), g["signal"].as_str().unwrap());
        let values: Vec<f64> = recorded["signals"][format!("/signals/{bus}/{message}")]
            .as_array()
            .unwrap()
            .iter()
            .map(|m| m[1][signal].as_f64().unwrap_or(0.0))
            .collect();
        let (lo, hi) = values.iter().fold((f64::MAX, f64::MIN), |(l, h), v| (l.min(*v), h.max(*v)));
        assert_eq!(g["count"].as_u64().unwrap(), values.len() as u64, "{bus}/{message}.{signal}");
        // To the ulp serde_json's decimal parsing may be off by (both sides are parsed).
        for (k, want) in [("last", *values.last().unwrap()), ("min", lo), ("max", hi)] {
            let got = g[k].as_f64().unwrap();
            assert!((got - want).abs() <= 1e-12 * want.abs().max(1.0), "{bus}/{message}.{signal} {k}: {got} vs {want}");
        }
    }
    assert!(last["signals"].as_array().unwrap().iter().any(|g| g["unit"] == "m/s^2"), "{}", last["signals"]);
    let n = same_as_file(&a, &recorded) + same_as_file(&b, &recorded);
    assert!(n > 10_000, "{n} messages compared");
    // The recording's schemas are the ones advertised.
    for (topic, schema) in a["schemas"].as_object().unwrap() {
        assert_eq!(*schema, recorded["schemas"][topic], "{topic}");
    }
    let live = &summary["live"];
    assert_eq!(live["dropped_total"], 0, "{live}");
    assert_eq!(live["past_clients"].as_array().unwrap().len(), 2, "{live}");
    let sent: u64 = live["past_clients"].as_array().unwrap().iter().map(|c| c["sent"].as_u64().unwrap()).sum();
    let received: u64 =
        [&a, &b].iter().flat_map(|v| v["topics"].as_object().unwrap().values()).map(|n| n.as_u64().unwrap()).sum();
    assert_eq!(sent, received, "the counts the recorder reports are the viewers' own");
    assert!(status["live"]["channels"].as_u64().unwrap() >= 8, "{status}");
    for b in summary["buses"].as_array().unwrap() {
        assert_eq!(b["dropped"], 0, "{b}");
    }
}

/// A viewer that subscribes and stops reading (a dead link): the recording still has
/// every frame, and the viewer's own queue drops its oldest messages, counted.
#[test]
fn a_stalled_viewer_costs_the_recording_nothing() {
    let rig = start(5, "queue_messages = 500");
    let mut v = viewer(&rig.url(), "foxglove.websocket.v1", "stall");
    let mut line = String::new();
    std::io::BufRead::read_line(&mut std::io::BufReader::new(v.0.stdout.as_mut().unwrap()), &mut line).unwrap();
    assert!(line.contains("stalled"), "{line}");
    let socket = rig.socket.clone();
    wait_for("the viewer's drops", Duration::from_secs(30), || {
        ctl(&socket, &["status", "--json"])["live"]["clients"][0]["dropped"].as_u64().unwrap_or(0) > 0
    });
    let total = rig.frames_sent;
    let (summary, file, _dir) = rig.stop();
    drop(v);
    let written: u64 = summary["buses"].as_array().unwrap().iter().map(|b| b["written"].as_u64().unwrap()).sum();
    let dropped: u64 = summary["buses"].as_array().unwrap().iter().map(|b| b["dropped"].as_u64().unwrap()).sum();
    assert_eq!((written, dropped), (total, 0), "{summary}");
    let info = common::json(bellows().arg("info").arg(&file));
    let frames: u64 = info["channels"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["topic"].as_str().unwrap().starts_with("/can/"))
        .map(|c| c.get("frames").unwrap_or(&c["messages"]).as_u64().unwrap())
        .sum();
    assert_eq!(frames, total, "every frame is in the file");
    let live = &summary["live"];
    assert!(live["dropped_total"].as_u64().unwrap() > 0, "{live}");
}

/// Off loopback the live view needs a token: without one the recorder refuses to
/// start and says what to do; with one, a viewer without it or with a wrong one is
/// refused (401), with it connects; a client offering no Foxglove subprotocol gets 400.
/// The same recorder decimates the decoded channels to 20 messages/s per viewer
/// (`channel_max_rate_hz`): the viewer gets, of the file's messages, exactly the first
/// at least 50 ms after the last one sent, and every raw frame.
#[test]
fn a_token_guards_the_live_view_off_loopback() {
    let dir = tempfile::tempdir().unwrap();
    let out = bellows()
        .args(["record", "--no-control", "--source", "socketcand:127.0.0.1:9/can0", "--live", "0.0.0.0:0", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("needs a token") && err.contains("--live-token"), "{err}");
    assert!(std::fs::read_dir(dir.path()).unwrap().next().is_none(), "no file was made");

    // Decoded channels thinned (one message a frame, so the rule is seen per frame);
    // raw frames, in batches, untouched.
    let rig = start(4, "token = \"s3cret\"\nchannel_max_rate_hz = { \"/signals/*\" = 20 }");
    let ok = viewer(&format!("{}/?token=s3cret", rig.url()), "foxglove.sdk.v1", "read");
    let refused = |url: &str, protocol: &str| {
        let v = Command::new("node").arg(js("live_client.mjs")).args([url, protocol, "read"]).output().unwrap();
        assert_eq!(v.status.code(), Some(3), "{}", String::from_utf8_lossy(&v.stderr));
        serde_json::from_slice::<Value>(&v.stdout).unwrap()["refused"].as_u64().unwrap()
    };
    assert_eq!(refused(&rig.url(), "foxglove.websocket.v1"), 401);
    assert_eq!(refused(&format!("{}/?token=wrong", rig.url()), "foxglove.websocket.v1"), 401);
    assert_eq!(refused(&format!("{}/?token=s3cret", rig.url()), "chat.v2"), 400);
    let (_summary, file, _dir) = rig.stop();
    let v = finish(ok);
    let recorded = read_with_foxglove(&file);
    assert!(same_in(&v, &recorded, &["frames"]) > 1000);
    let time = |m: &Value| m[0].as_str().unwrap().parse::<u64>().unwrap();
    for (topic, got) in v["signals"].as_object().unwrap() {
        let all = recorded["signals"][topic].as_array().unwrap();
        let first = all.iter().position(|m| *m == got[0]).unwrap();
        let mut want = vec![&all[first]];
        for m in &all[first + 1..] {
            if time(m) >= time(want.last().unwrap()) + 50_000_000 {
                want.push(m);
            }
        }
        let got: Vec<&Value> = got.as_array().unwrap().iter().collect();
        assert!(got.len() > 20 && got == want, "{topic}: {} sent, {} by the 20 Hz rule", got.len(), want.len());
    }
}

/// The first sample of `values` (log time, value) above `level`.
fn first_above(values: &[(u64, f64)], level: f64) -> u64 {
    values.iter().find(|(_, v)| *v > level).unwrap().0
}

/// `[[limit]]`s on a simulated rig test: each crossing is an event at the first sample
/// beyond the limit (the sample itself, so well within one sample period), read back
/// by the official Python reader; `action = "stop"` finishes the file there and the
/// recorder exits 0 on its own. The expected times come from the load signal of the
/// same log recorded without limits.
#[test]
fn limits_record_their_crossing_and_stop_ends_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let log = dir.path().join("rig.log");
    common::run_ok(bellows().args(["sim", "rig", "--cycles", "1", "--speed-mm-s", "50", "--to"]).arg(&log));
    let dbc = root.join("datasets/dbc/mts_rig.dbc");
    let plain = common::record_log(&log, &dir.path().join("plain"), Some(&dbc));
    let py = common::read_with_python(&plain);
    let load: Vec<(u64, f64)> = py["signals"]["/signals/rig/RigMotion"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m[0].as_u64().unwrap(), m[1]["load_n"].as_f64().unwrap_or(0.0)))
        .collect();
    let peak = load.iter().map(|(_, v)| *v).fold(f64::MIN, f64::max);
    assert!(peak > 1000.0, "a rig test loads the spring: {peak} N");
    let (warn, stop) = ((0.5 * peak).round(), (0.8 * peak).round());
    let socket = dir.path().join("ctl.sock");
    let config = format!(
        "[output]\ndir = {out:?}\n[control]\nsocket = {socket:?}\n\
         [[bus]]\nkind = \"candump\"\npath = {log:?}\nrealtime = true\ndbc = {dbc:?}\n\
         [[limit]]\nsignal = \"load_n\"\nmax = {warn}\n\
         [[limit]]\nsignal = \"load_n\"\nmax = {stop}\naction = \"stop\"\n",
        out = dir.path().join("rec"),
    );
    let path = dir.path().join("limits.toml");
    std::fs::write(&path, config).unwrap();
    let mut rec = common::spawn_recorder(&path);
    let status = common::wait_exit_within(&mut rec.0, Duration::from_secs(30));
    assert!(status.success(), "a limit's stop is a clean end");
    let file = common::single_mcap(&dir.path().join("rec"));
    let got = common::read_with_python(&file);
    assert_eq!(got["has_summary"], true, "the file is finished");
    let limits: Vec<&Value> = got["events"].as_array().unwrap().iter().filter(|e| e[1] == "limit").collect();
    assert_eq!(limits.len(), 2, "{limits:?}");
    assert_eq!(limits[0][0].as_u64().unwrap(), first_above(&load, warn), "{}", limits[0][3]);
    assert_eq!(limits[1][0].as_u64().unwrap(), first_above(&load, stop), "{}", limits[1][3]);
    let text = limits[1][3].as_str().unwrap();
    assert!(text.contains(&format!("above max {stop} N")) && text.contains("stopping"), "{text}");
    // Stopped there: the file ends within half a second of the crossing, before the log does.
    let last = got["frames"]["/can/rig/frames"].as_array().unwrap().last().unwrap()[0].as_u64().unwrap();
    let t_stop = first_above(&load, stop);
    assert!(last >= t_stop && last < t_stop + 500_000_000, "last frame {last}, limit {t_stop}");
    assert!(last < load.last().unwrap().0, "the log went on after the limit");
    // The same events are lines for Foxglove's Log panel.
    let info = common::json(bellows().arg("info").arg(&file));
    let log_channel = info["channels"].as_array().unwrap().iter().find(|c| c["topic"] == "/bellows/log").cloned();
    let log_channel = log_channel.expect("a /bellows/log channel");
    assert_eq!(log_channel["schema"], "foxglove.Log", "{log_channel}");
    assert_eq!(log_channel["messages"].as_u64(), Some(got["events"].as_array().unwrap().len() as u64));
}

/// A limit on a signal no DBC has is refused before anything records, naming the
/// config line.
#[test]
fn a_limit_on_an_unknown_signal_is_refused_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let log = dir.path().join("rig.log");
    common::run_ok(bellows().args(["sim", "rig", "--cycles", "1", "--to"]).arg(&log));
    let config = format!(
        "[output]\ndir = {out:?}\n[control]\ndisabled = true\n[[bus]]\nkind = \"candump\"\npath = {log:?}\ndbc = {dbc:?}\n\n\
         [[limit]]\nsignal = \"lod_n\"\nmax = 5\n",
        out = dir.path().join("rec"),
        dbc = root.join("datasets/dbc/mts_rig.dbc"),
    );
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, config).unwrap();
    let out = bellows().args(["record", "--config"]).arg(&path).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("line 11") && err.contains("lod_n") && err.contains("no bus's DBC has that signal"), "{err}");
    assert!(!dir.path().join("rec").exists(), "nothing was recorded");
}

/// Triggered storage on the seed paper's natural case, a drop test: with a
/// `[trigger]` on the rear seat's vertical acceleration the recorder writes one file,
/// and it holds exactly the frames of the log from `pre_s` before the crossing to
/// `post_s` after it, of both buses, nothing missing. The crossing is found in the same
/// log recorded without a trigger, read by the official Python reader.
#[test]
fn a_trigger_writes_one_file_around_the_drop() {
    let dir = tempfile::tempdir().unwrap();
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let log = dir.path().join("drop.log");
    common::run_ok(
        bellows().args(["sim", "ride", "--road", "drop", "--seconds", "12", "--seed", "5", "--to"]).arg(&log),
    );
    let dbc = root.join("datasets/dbc/vehicle_accel.dbc");
    let plain = common::read_with_python(&common::record_log(&log, &dir.path().join("plain"), Some(&dbc)));
    let z: Vec<(u64, f64)> = plain["signals"]["/signals/seats/AccelSeatRear"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| (m[0].as_u64().unwrap(), m[1]["seat_rear_z_m_s2"].as_f64().unwrap_or(0.0)))
        .collect();
    let peak = z.iter().map(|(_, v)| *v).fold(f64::MIN, f64::max);
    let level = (0.5 * peak * 1000.0).round() / 1000.0;
    let t = z.windows(2).find(|w| w[0].1 < level && w[1].1 >= level).unwrap()[1].0;
    let (pre, post) = (0.5, 2.0);
    let config = format!(
        "[output]\ndir = {out:?}\n[control]\ndisabled = true\n\
         [[bus]]\nkind = \"candump\"\npath = {log:?}\ndbc = {dbc:?}\n\
         [trigger]\nsignal = \"seat_rear_z_m_s2\"\nlevel = {level}\nedge = \"rising\"\npre_s = {pre}\npost_s = {post}\nholdoff_s = 20\n",
        out = dir.path().join("rec"),
    );
    let path = dir.path().join("trigger.toml");
    std::fs::write(&path, config).unwrap();
    common::run_ok(bellows().args(["record", "--config"]).arg(&path));
    let files = common::mcap_files(&dir.path().join("rec"));
    assert_eq!(files.len(), 1, "one window, one file: {files:?}");
    let got = common::read_with_python(&files[0]);
    assert_eq!(got["has_summary"], true);
    let (from, to) = (t - (pre * 1e9) as u64, t + (post * 1e9) as u64);
    let mut compared = 0;
    for bus in ["/can/seats/frames", "/can/axles/frames"] {
        let want: Vec<&Value> = plain["frames"][bus]
            .as_array()
            .unwrap()
            .iter()
            .filter(|f| (from..=to).contains(&f[0].as_u64().unwrap()))
            .collect();
        let have: Vec<&Value> = got["frames"][bus].as_array().unwrap().iter().collect();
        assert!(want.len() > 1000, "{bus}: {} frames in the window", want.len());
        assert!(have == want, "{bus}: {} frames in the file, {} in the log's window", have.len(), want.len());
        compared += have.len();
    }
    let triggers: Vec<&Value> = got["events"].as_array().unwrap().iter().filter(|e| e[1] == "trigger").collect();
    assert_eq!(triggers.len(), 1, "{triggers:?}");
    assert_eq!(triggers[0][0].as_u64(), Some(t), "the event is at the crossing sample");
    assert!(compared > 2000);
}
