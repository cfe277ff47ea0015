//! `bellows align`: the offset and drift between two clocks, from one motion recorded
//! on both.
//!
//! - Two tables of a known motion, the second on a clock 12.5 ms ahead and 200 ppm
//!   fast, at another rate, with noise: Bellows finds the offset and drift within
//!   their standard errors, and agrees with an independent SciPy implementation
//!   (tests/interop/align_peer.py).
//! - Two recordings imported from candump logs, a rig controller's at 200 Hz and a
//!   vehicle logger's at 100 Hz whose clock is an hour and 40 ms ahead and 150 ppm
//!   slow, with receive jitter: the recordings' own start times are taken into
//!   account, and the known clock is recovered.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::fmt::Write;
use std::path::Path;

use common::*;

/// A motion that does not repeat: 20 sinusoids, 0.2 to 7 Hz (a random road's body
/// motion), at true time `t`.
fn motion(t: f64) -> f64 {
    (0..20)
        .map(|k| {
            let f = 0.2 * 1.2f64.powi(k);
            let phase = 1.3 * f64::from(k * k);
            (2.0 * std::f64::consts::PI * f * t + phase).sin() / (1.0 + 0.3 * f)
        })
        .sum()
}

/// A fixed generator: uniform in (-0.5, 0.5).
struct Noise(u64);

impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// A table of the motion sampled at `rate_hz` from `t0_s` on a clock reading
/// `true + offset_s + drift · true` (`clock` is `(offset_s, drift)`), with noise of
/// r.m.s. `noise / √12`.
fn table(path: &Path, n: usize, rate_hz: f64, t0_s: f64, clock: (f64, f64), noise: f64, seed: u64) {
    let (offset_s, drift) = clock;
    let mut g = Noise(seed);
    let mut s = String::from("time_s,disp_m\n");
    for k in 0..n {
        let clock = t0_s + k as f64 / rate_hz;
        let v = motion((clock - offset_s) / (1.0 + drift)) + noise * g.next();
        let _ = writeln!(s, "{clock:.6},{v:.6}");
    }
    std::fs::write(path, s).unwrap();
}

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {v}"))
}

#[test]
fn tables_on_two_clocks_agree_with_scipy_and_the_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("rig.csv"), dir.path().join("vehicle.csv"));
    table(&a, 120 * 500, 500.0, 0.0, (0.0, 0.0), 0.2, 1);
    table(&b, 110 * 400, 400.0, 3.0, (0.0125, 200e-6), 0.2, 2);
    let plots = dir.path().join("plots");
    let r = json(bellows().arg("align").arg(&a).arg(&b).args(["--signal", "disp_m", "--plot"]).arg(&plots));
    let (offset, drift) = (f(&r, "offset_s"), f(&r, "drift_ppm"));
    let (offset_std, drift_std) = (f(&r, "offset_std_s"), f(&r, "drift_std_ppm"));
    assert!((offset - 0.0125).abs() < 4.0 * offset_std, "offset {offset} ± {offset_std}");
    assert!((drift - 200.0).abs() < 4.0 * drift_std, "drift {drift} ± {drift_std}");
    // The issue's target: within one sample (2.5 ms at 400 Hz) and 10 ppm, with noise.
    assert!((offset - 0.0125).abs() < 2.5e-3 && (drift - 200.0).abs() < 10.0, "{r}");
    assert_eq!(r["inverted"], false);
    assert!((f(&r, "rate_hz") - 400.0).abs() < 1e-6, "{r}");
    let windows = r["windows"].as_array().unwrap();
    assert_eq!(windows.len(), 10, "ten 10 s windows fit in the 100 s the two share: {r}");
    assert!(windows.iter().all(|w| w["used"] == true), "{r}");
    assert!(plots.join("align.svg").metadata().unwrap().len() > 1000);

    // SciPy's windows are Bellows' first pass (no refinement), so the two agree to
    // within a small part of a sample and of their standard errors.
    let out = std::process::Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/align_peer.py"))
        .args([&a, &b])
        .args(["disp_m", "10", "16", "1000"])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let peer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(peer["delays"].as_array().unwrap().len(), 10);
    let (po, pd) = (f(&peer, "offset_s"), f(&peer, "drift_ppm"));
    eprintln!("tables: bellows {offset} ± {offset_std}, {drift} ± {drift_std}; scipy {po}, {pd}; {peer}");
    assert!((offset - po).abs() < 2.0 * offset_std.max(f(&peer, "offset_std_s")), "bellows {offset}, scipy {po}");
    assert!((drift - pd).abs() < 2.0 * drift_std.max(f(&peer, "drift_std_ppm")), "bellows {drift}, scipy {pd}");

    // Swapped, the first's clock is measured against the second's: t_first =
    // (t_second − offset) / (1 + drift), so both signs flip.
    let sw = json(bellows().arg("align").arg(&b).arg(&a).args(["--signal", "disp_m"]));
    let (so, sd) = (f(&sw, "offset_s"), f(&sw, "drift_ppm"));
    assert!((so + 0.0125 / (1.0 + 200e-6)).abs() < 4.0 * f(&sw, "offset_std_s"), "swapped offset {so}: {sw}");
    assert!((sd + 200.0 / (1.0 + 200e-6)).abs() < 4.0 * f(&sw, "drift_std_ppm"), "swapped drift {sd}: {sw}");

    // The text output says the same.
    let text = run_ok(bellows().arg("align").arg(&a).arg(&b).args(["--signal", "disp_m"]));
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains(&format!("offset:   {:.3} ms", offset * 1e3)), "{text}");
    assert!(text.contains("10 of 10 used, at 400.0 Hz"), "{text}");
}

#[test]
fn a_signal_that_does_not_move_or_is_missing_is_refused_with_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.csv"), dir.path().join("b.csv"));
    table(&a, 60 * 100, 100.0, 0.0, (0.0, 0.0), 0.0, 1);
    let mut flat = String::from("time_s,disp_m\n");
    for k in 0..6000 {
        let _ = writeln!(flat, "{:.2},1.0", f64::from(k) / 100.0);
    }
    std::fs::write(&b, flat).unwrap();
    let out = bellows().arg("align").arg(&a).arg(&b).args(["--signal", "disp_m"]).output().unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("b.csv") && e.contains("constant") && e.contains("choose a signal that moves"), "{e}");
    let out = bellows().arg("align").arg(&a).arg(&b).args(["--signal", "disp_m", "--signal", "x"]).output();
    let e = String::from_utf8_lossy(&out.unwrap().stderr).to_string();
    assert!(e.contains("no column `x`") && e.contains("disp_m"), "{e}");
}

const DBC: &str = r#"VERSION ""
BU_: Rig Logger
BO_ 256 Rig: 8 Rig
 SG_ actuator_m : 0|32@1- (1e-06,0) [-2|2] "m" Rig
BO_ 512 Body: 8 Logger
 SG_ body_z_m_s2 : 0|32@1- (1e-06,0) [-2|2] "m/s2" Logger
"#;

/// The true time the rig's recording starts at, s since the epoch.
const TRUE0: f64 = 1_797_000_000.0;

/// A candump log of `id`'s signal: the motion sampled every `1/rate_hz` s of true
/// time from `since_s` after [`TRUE0`], stamped by a clock reading `true + offset +
/// drift·(true − TRUE0)` (`clock` is `(offset, drift)`), with ±0.1 ms of receive
/// jitter on each stamp.
fn log(path: &Path, id: u32, rate_hz: f64, seconds: f64, since_s: f64, clock: (f64, f64)) {
    let (offset, drift) = clock;
    let jitter_s = 0.2e-3;
    let mut g = Noise(u64::from(id));
    let mut s = String::new();
    for k in 0..(seconds * rate_hz) as usize {
        let t = since_s + k as f64 / rate_hz;
        let stamp = TRUE0 + t + offset + drift * t + jitter_s * g.next();
        let raw = (motion(t) * 1e6).round() as i32;
        let _ = writeln!(s, "({stamp:.6}) can0 {id:03X}#{:08X}00000000", raw.swap_bytes());
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn recordings_on_clocks_an_hour_apart_are_aligned_by_their_start_times_and_motion() {
    let dir = tempfile::tempdir().unwrap();
    let dbc = dir.path().join("rig.dbc");
    std::fs::write(&dbc, DBC).unwrap();
    // The rig's clock is true and its controller sends at 200 Hz for 90 s; the
    // logger's is an hour and 40 ms ahead, 150 ppm slow, starts 5 s later, and sends
    // at 100 Hz; both with 0.2 ms of receive jitter.
    let (rig, veh) = (dir.path().join("rig.log"), dir.path().join("veh.log"));
    log(&rig, 0x100, 200.0, 90.0, 0.0, (0.0, 0.0));
    log(&veh, 0x200, 100.0, 80.0, 5.0, (3600.04, -150e-6));
    let ra = record_log(&rig, &dir.path().join("a"), Some(&dbc));
    let rb = record_log(&veh, &dir.path().join("b"), Some(&dbc));
    let r = json(bellows().arg("align").arg(&ra).arg(&rb).args(["--signal", "actuator_m", "--signal", "body_z_m_s2"]));
    // The logger's start is 3605.04 s after the rig's by their clocks.
    assert!((f(&r, "starts_apart_s") - (3605.04 - 5.0 * 150e-6)).abs() < 1e-3, "{r}");
    let (offset, drift) = (f(&r, "offset_s"), f(&r, "drift_ppm"));
    let (offset_std, drift_std) = (f(&r, "offset_std_s"), f(&r, "drift_std_ppm"));
    assert!((offset - 3600.04).abs() < 4.0 * offset_std && offset_std < 50e-6, "offset {offset} ± {offset_std}");
    assert!((drift + 150.0).abs() < 4.0 * drift_std && drift_std < 2.0, "drift {drift} ± {drift_std}");
    assert_eq!(f(&r, "rate_hz").round(), 100.0);
    eprintln!("recordings: offset {offset} ± {offset_std}, drift {drift} ± {drift_std}");

    // --write stores the map in the logger's recording; from then on its reads are on
    // the rig's clock, so the same alignment finds nothing left.
    let before = read_with_python(&rb);
    let w = json(bellows().arg("align").arg(&ra).arg(&rb).args([
        "--signal",
        "actuator_m",
        "--signal",
        "body_z_m_s2",
        "--write",
    ]));
    let map = &w["written"];
    assert_eq!(map["reference"], ra.file_name().unwrap().to_str().unwrap(), "{w}");
    assert!((f(map, "offset_s") - offset).abs() < 1e-9 && (f(map, "drift_ppm") - drift).abs() < 1e-6, "{w}");
    let again =
        json(bellows().arg("align").arg(&ra).arg(&rb).args(["--signal", "actuator_m", "--signal", "body_z_m_s2"]));
    let (o2, d2) = (f(&again, "offset_s"), f(&again, "drift_ppm"));
    assert!(o2.abs() < 4.0 * offset_std && d2.abs() < 4.0 * drift_std, "left after the map: {o2} s, {d2} ppm: {again}");
    // Its time_s is the rig's: the two have one time zero, and the logger's first
    // sample is 5 s after the rig's.
    assert_eq!(f(&again, "starts_apart_s"), 0.0, "{again}");
    assert!((f(&again["second"], "start_s") - 5.0).abs() < 1e-3, "the logger started 5 s after the rig: {again}");
    assert!(again["warnings"].to_string().contains("read through the clock map"), "{again}");
    eprintln!("after --write: offset {o2} s, drift {d2} ppm");
    // The file is still every message it was, to the official reader, with every CRC
    // holding, and the map is a metadata record it sees.
    let after = read_with_python(&rb);
    assert_eq!(after["topics"], before["topics"]);
    assert!(after["records_crc_checked"].as_u64().unwrap() > 0);
    let stored = &after["metadata"]["bellows.time_map"];
    assert_eq!(stored["offset_s"].as_str().unwrap().parse::<f64>().unwrap(), f(map, "offset_s"), "{after}");
    let info = json(bellows().args(["info", "--verify"]).arg(&rb));
    assert_eq!(info["complete"], true, "{info}");
    assert!(info["damaged"].is_null() && info["stopped"].is_null(), "{info}");
    assert_eq!(f(&info["time_map"], "drift_ppm"), f(map, "drift_ppm"));
    // A second --write composes with the first (what is left, on top of it).
    let twice = json(bellows().arg("align").arg(&ra).arg(&rb).args([
        "--signal",
        "actuator_m",
        "--signal",
        "body_z_m_s2",
        "--write",
    ]));
    let m2 = &twice["written"];
    assert!((f(m2, "offset_s") - offset).abs() < 4.0 * offset_std, "{twice}");
    assert!((f(m2, "drift_ppm") - drift).abs() < 4.0 * drift_std, "{twice}");

    // A table second has nowhere to keep the map: said, with what to do.
    let table = dir.path().join("t.csv");
    std::fs::write(&table, "time_s,body_z_m_s2\n0,1\n").unwrap();
    let out = bellows().arg("align").arg(&ra).arg(&table).args(["--signal", "actuator_m", "--write"]).output();
    let e = String::from_utf8_lossy(&out.unwrap().stderr).to_string();
    assert!(e.contains("t.csv is a table") && e.contains("give the recording second"), "{e}");
}
