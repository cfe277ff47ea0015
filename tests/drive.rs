//! `bellows drive identify|iterate`: road simulation by drive-file iteration on the
//! simulated servo-hydraulic rig.
//!
//! - The rig's FRF from a random drive, recorded through the recorder, against the
//!   actuator model's closed form (`ServoActuator::closed_loop` with the spring's
//!   linear stiffness and damping): an independent, analytical reference.
//! - The demo's road load (a class C road at 50 km/h on the bus's rear spring) as the
//!   target, its force and its compression: the compression played as its own drive
//!   misses by a third; the iteration gets below 5 % in the band within 6 plays, the
//!   error falling each play, the pseudo-damage ratio near 1.
//! - An FRF of the wrong sign makes the error grow: the iteration stops and says why.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::Path;

use common::*;
use identify::model::servo::ServoActuator;
use num_complex::Complex64;

fn road_target(dir: &Path) -> std::path::PathBuf {
    road_target_scaled(dir, 1.0)
}

/// The road load with its compression scaled by `scale` (the force left as it is).
fn road_target_scaled(dir: &Path, scale: f64) -> std::path::PathBuf {
    let bus = identify::model::vehicle::HalfCar::city_bus();
    let road = datasets::sim::RideTest {
        vehicle: bus,
        speed_kmh: 50.0,
        road: datasets::sim::Road::Random { class: identify::model::road::RoadClass::C },
        duration_s: 60.0,
    };
    let mut load = road.road_load(400).unwrap();
    load.compression_m.iter_mut().for_each(|v| *v *= scale);
    let path = dir.join(format!("road_{scale}.rsp"));
    demo::write_road_load(&path, &load, true).unwrap();
    path
}

fn identify(out: &Path, args: &[&str]) -> serde_json::Value {
    let done = run_ok(bellows().args(["drive", "identify", "--json", "--out"]).arg(out).args(args));
    serde_json::from_slice(&done.stdout).unwrap()
}

#[test]
fn the_rigs_frf_is_the_actuator_models() {
    let dir = tempfile::tempdir().unwrap();
    // A lightly loaded spring (30 kPa, 0.6 MPa of load pressure against the 21 MPa
    // supply): the valve's flow gain is then the same both ways, as the linear model
    // has it.
    let f = identify(dir.path(), &["--pressure-kpa", "30"]);
    let rig = demo::drive::Rig { initial_pressure_pa: 30e3, ..demo::drive::Rig::bus_rear() };
    let s = rig.spring;
    let n = datasets::sim::polytropic_for(&datasets::sim::RigProgram::random(0.002, 0.25, 30.0, 120.0, 1).unwrap());
    let spring = identify::model::airspring::AirSpring { polytropic_n: n, ..s };
    let charge = spring.charge(rig.initial_pressure_pa, rig.initial_height_m);
    let k = spring.stiffness_n_m(charge, rig.initial_height_m);
    let a = ServoActuator::rig_50kn();
    let freq: Vec<f64> = f["freq_hz"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let coh: Vec<f64> = f["coherence"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let mut worst = (0.0f64, 0.0);
    let mut checked = 0;
    for (i, fr) in freq.iter().enumerate() {
        if !(0.5..=25.0).contains(fr) {
            continue;
        }
        let [re, im] = [f["h1"][i][0].as_f64().unwrap(), f["h1"][i][1].as_f64().unwrap()];
        let h = Complex64::new(re, im);
        let model = a.closed_loop(*fr, k, spring.viscous_n_s_m);
        let rel = (h - model).norm() / model.norm();
        assert!(coh[i] > 0.99, "{fr} Hz: coherence {}", coh[i]);
        if rel > worst.0 {
            worst = (rel, *fr);
        }
        checked += 1;
    }
    assert!(checked > 90, "{checked} bins");
    // The spring's friction is not in the linear model; the loop's stiffness (the oil
    // column's 4βA²/V_t, 4e7 N/m) is 400 times the spring's, so it barely shows.
    assert!(worst.0 < 0.03, "largest deviation {:.2} % at {} Hz", worst.0 * 100.0, worst.1);
    // The rig's own dynamics matter in the band: at 20 Hz it gives about half the
    // command, lagging by more than 60°.
    let k20 = freq.iter().position(|x| *x >= 20.0).unwrap();
    let h20 = Complex64::new(f["h1"][k20][0].as_f64().unwrap(), f["h1"][k20][1].as_f64().unwrap());
    assert!(h20.norm() < 0.7 && h20.arg().to_degrees() < -60.0, "{h20}");
    assert!(Path::new(f["recording"].as_str().unwrap()).is_file());
}

/// `bellows drive iterate --json`: its report (exit status 0 when it converged, 2
/// when it stopped short; the report says which).
fn iterate(target: &Path, out: &Path, args: &[&str]) -> serde_json::Value {
    let done = bellows()
        .args(["drive", "iterate", "--json", "--target"])
        .arg(target)
        .arg("--out")
        .arg(out)
        .args(args)
        .output()
        .unwrap();
    assert!(matches!(done.status.code(), Some(0 | 2)), "{}", String::from_utf8_lossy(&done.stderr));
    let r: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    assert_eq!(done.status.success(), r["converged"].as_bool().unwrap());
    r
}

fn errors(r: &serde_json::Value) -> Vec<f64> {
    r["iterations"].as_array().unwrap().iter().map(|i| i["nrmse"].as_f64().unwrap()).collect()
}

/// The road's spring load as the target (the drive a displacement, the response the
/// load cell): the valve's direction-dependent flow and the spring's friction and gas
/// make it need iterations; below 5 % within 6 plays, the error falling each play.
#[test]
fn iteration_reaches_the_road_load() {
    let dir = tempfile::tempdir().unwrap();
    let target = road_target(dir.path());
    let out = dir.path().join("load");
    let r = iterate(&target, &out, &["--target-signal", "spring_load_n", "--response", "load_n"]);
    let e = errors(&r);
    eprintln!("errors per iteration {e:?}");
    assert!(r["converged"].as_bool().unwrap(), "{}", r["stopped"]);
    assert!(e.len() >= 2 && e.len() <= 6 && *e.last().unwrap() < 0.05, "{e:?}");
    assert!(e[0] > 0.05, "the inverse FRF alone reached the target: the rig is linear ({e:?})");
    assert!(e.windows(2).all(|w| w[1] < 0.7 * w[0]), "{e:?}");
    let last = r["iterations"].as_array().unwrap().last().unwrap();
    let damage = last["damage_ratio"].as_f64().unwrap();
    assert!((0.85..1.15).contains(&damage), "pseudo-damage ratio {damage}");
    // Each drive is an RPC III file the readers take, each play a recording.
    for i in r["iterations"].as_array().unwrap() {
        let f = export::rpc3::Rpc3File::open(Path::new(i["drive"].as_str().unwrap())).unwrap();
        assert_eq!(f.header.channels[0].desc, "drive_compression_m");
        assert!(Path::new(i["recording"].as_str().unwrap()).is_file());
    }
    assert!(Path::new(r["plot"].as_str().unwrap()).is_file());
}

/// The road's spring compression as the target: played as its own drive the rig
/// misses it by a third (its loop's lag); the inverse FRF gets within 5 % at once, and
/// a tighter tolerance takes more plays, each better.
#[test]
fn iteration_reaches_the_road_compression() {
    let dir = tempfile::tempdir().unwrap();
    let target = road_target(dir.path());
    let r = iterate(&target, &dir.path().join("compression"), &["--tolerance-pct", "0.5"]);
    let e = errors(&r);
    let uncorrected = r["uncorrected_nrmse"].as_f64().unwrap();
    eprintln!("uncorrected {uncorrected}, then {e:?}: {}", r["stopped"]);
    assert!(uncorrected > 0.2, "the target as its own drive gives {uncorrected}: the rig's dynamics do not matter");
    assert!(e[0] < 0.05, "{e:?}");
    assert!(r["converged"].as_bool().unwrap() && *e.last().unwrap() < 0.005, "{e:?}");
    assert!(e.windows(2).all(|w| w[1] < w[0]), "{e:?}");
}

/// An FRF of the wrong sign: each correction adds to the error (by 1 + g), and the
/// second play's error is larger than the first's: the iteration stops there and says
/// why, exit status 2. The target is the road's compression at a fifth, so that the
/// growing drives stay within the valve's flow for the plays the test needs.
#[test]
fn a_growing_error_stops_the_iteration() {
    let dir = tempfile::tempdir().unwrap();
    let target = road_target_scaled(dir.path(), 0.2);
    let mut f = identify(&dir.path().join("identify"), &[]);
    for p in f["h1"].as_array_mut().unwrap() {
        for v in p.as_array_mut().unwrap().iter_mut() {
            *v = serde_json::json!(-v.as_f64().unwrap());
        }
    }
    let wrong = dir.path().join("wrong_frf.json");
    std::fs::write(&wrong, serde_json::to_string(&f).unwrap()).unwrap();
    let done = bellows()
        .args(["drive", "iterate", "--json", "--target"])
        .arg(&target)
        .arg("--frf")
        .arg(&wrong)
        .arg("--out")
        .arg(dir.path().join("wrong"))
        .output()
        .unwrap();
    assert_eq!(done.status.code(), Some(2), "{}", String::from_utf8_lossy(&done.stderr));
    let r: serde_json::Value = serde_json::from_slice(&done.stdout).unwrap();
    assert!(!r["converged"].as_bool().unwrap());
    let why = r["stopped"].as_str().unwrap();
    assert!(why.contains("grew"), "{why}");
    let e = errors(&r);
    assert_eq!(e.len(), 2, "{e:?}");
    // Played with the wrong sign the response is the target's opposite: twice its error.
    assert!((e[0] - 2.0).abs() < 0.2 && e[1] > e[0], "{e:?}");
}
