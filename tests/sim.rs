//! The simulator end to end: `bellows sim` into MCAP, candump and socketcand, checked
//! by independent peers (cantools decodes the simulated frames as the recorder did,
//! python-can receives them from the socketcand server) and by identification getting
//! the simulated physics back.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

use common::{Running, bellows, count, ctl, files_made_while, json, python, run_ok, wait_exit, wait_for};

fn interop(script: &str) -> String {
    format!("{}/tests/interop/{script}", env!("CARGO_MANIFEST_DIR"))
}

/// A rig test recorded into MCAP: cantools decodes every raw frame to the values of
/// the decoded channels, and the test-run metadata says what the test was.
#[test]
fn sim_rig_mcap_decodes_like_cantools() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("rig.mcap");
    let r = json(bellows().args(["sim", "rig", "--cycles", "1", "--speed-mm-s", "50", "--to"]).arg(&file));
    let frames = r[0]["frames"].as_u64().unwrap();
    // 4 s at 1024 Hz, two messages per sample, plus the 128 Hz setpoint.
    assert_eq!(frames, 2 * 4097 + 513);
    let db = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/dbc/mts_rig.dbc");
    let out = Command::new(python()).arg(interop("check_signals.py")).arg(&file).arg(&db).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let rig = &summary["buses"]["rig"];
    assert_eq!(rig["mismatches"], serde_json::json!([]), "{summary}");
    assert_eq!(rig["decoded"].as_u64(), Some(frames), "{summary}");
    assert_eq!(rig["raw_known"].as_u64(), Some(frames), "{summary}");
    let info = json(bellows().arg("info").arg(&file));
    let meta = &info["metadata"]["bellows.test_run"];
    assert_eq!(meta["initial_height_m"], "0.32");
    assert_eq!(meta["test_kind"], "rig");
}

/// The nine-test campaign, fitted back from its recordings alone (initial heights from
/// their metadata): the polytropic exponent the simulator used for the sweep rate and
/// the specimen's area and volume come back.
#[test]
fn sim_campaign_is_fitted_back() {
    let dir = tempfile::tempdir().unwrap();
    let camp = dir.path().join("camp");
    let done = json(bellows().args(["sim", "rig", "--campaign", "--to"]).arg(&camp));
    assert_eq!(done.as_array().unwrap().len(), 9);
    let files: Vec<_> = std::fs::read_dir(&camp).unwrap().map(|e| e.unwrap().path()).collect();
    let r = json(bellows().args(["fit", "airspring"]).args(&files));
    let p = &r["physical"];
    let get = |n: &str| {
        p["parameters"].as_array().unwrap().iter().find(|e| e["name"] == n).unwrap()["value"].as_f64().unwrap()
    };
    let n_sim = datasets::sim::polytropic_for(&datasets::sim::RigProgram::Triangle {
        amplitude_m: 0.05,
        speed_m_s: 0.01,
        cycles: 3,
    });
    assert!((get("polytropic_n") - n_sim).abs() < 0.01, "n {} vs {n_sim}", get("polytropic_n"));
    let spring = identify::model::airspring::AirSpring::sri1r230a();
    assert!((get("area_a0") / spring.area_m2[0] - 1.0).abs() < 0.002);
    assert!((get("ref_volume") / spring.ref_volume_m3 - 1.0).abs() < 0.02);
    assert!((get("friction_max") / spring.friction_max_n - 1.0).abs() < 0.1);
    assert!(r["physical"]["warnings"].as_array().unwrap().iter().any(|w| w.as_str().unwrap().contains("viscous")));
    // The fitted spring as a built-in model run: `bellows validate` drives it with one
    // test's measured displacement, charged from the test's metadata, and compares its
    // load and pressure with the measurement (the campaign is reused here because it
    // is the expensive part).
    let fit = dir.path().join("fit.json");
    std::fs::write(&fit, serde_json::to_string(&r).unwrap()).unwrap();
    let mut sorted = files.clone();
    sorted.sort();
    let test = sorted[4].file_name().unwrap().to_str().unwrap().to_string();
    let config = dir.path().join("v.toml");
    std::fs::write(
        &config,
        format!(
            "[[pair]]\nname = \"load\"\nmeasured = \"camp/{test}\"\nsignal = \"load_n\"\n\
             model = {{ kind = \"air_spring\", fit = \"fit.json\" }}\ntolerances = {{ nrmse_max = 0.03 }}\n\
             [[pair]]\nname = \"pressure\"\nmeasured = \"camp/{test}\"\nsignal = \"spring_pressure_pa\"\n\
             model = {{ kind = \"air_spring\", fit = \"fit.json\" }}\ntolerances = {{ nrmse_max = 0.03 }}\n\
             [[pair]]\nname = \"load, textbook spring\"\nmeasured = \"camp/{test}\"\nsignal = \"load_n\"\n\
             model = {{ kind = \"air_spring\", spring = {{ polytropic_n = 1.4 }} }}\ntolerances = {{ nrmse_max = 0.03 }}\n"
        ),
    )
    .unwrap();
    let out = dir.path().join("report");
    let run = bellows().args(["validate", "--config"]).arg(&config).arg("-o").arg(&out).arg("--json").output().unwrap();
    let v: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let nrmse = |i: usize| v["pairs"][i]["checks"][0]["value"].as_f64().unwrap();
    // In-sample, the load's NRMSE is the load cell's noise (20 N r.m.s. on a loop of
    // about 1.2 kN r.m.s.): 0.018.
    assert_eq!(v["pairs"][0]["pass"], true, "load NRMSE {}", nrmse(0));
    assert_eq!(v["pairs"][1]["pass"], true, "pressure NRMSE {}", nrmse(1));
    // The isentropic n of a textbook is wrong for a slow sweep: the loop is too steep.
    assert_eq!(v["pairs"][2]["pass"], false, "n = 1.4: NRMSE {}", nrmse(2));
    assert_eq!(run.status.code(), Some(3));
    eprintln!("air-spring model NRMSE: load {:.4}, pressure {:.4}, n = 1.4 {:.4}", nrmse(0), nrmse(1), nrmse(2));
    let sim = &v["pairs"][0]["simulation"];
    assert!(sim["parameters_from"].as_str().unwrap().contains("fit.json"), "{sim}");
    assert!(sim["input"].as_str().unwrap().contains("metadata"), "{sim}");
    let loop_svg = std::fs::read_to_string(out.join("plots/pair1/hysteresis.svg")).unwrap();
    assert!(loop_svg.contains("load_n against") && loop_svg.matches("<polyline").count() >= 2);
}

/// A drop test of the bus: the time-history method finds a body mode of the model (the
/// seat above the rear axle sees bounce and pitch together, so either linearised
/// eigenvalue, within 10 %).
#[test]
fn sim_drop_test_natural_frequency() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("drop.mcap");
    run_ok(bellows().args(["sim", "ride", "--road", "drop", "--speed-kmh", "5", "--seconds", "12", "--to"]).arg(&file));
    let r = json(bellows().arg("natfreq").arg(&file).args([
        "--signal",
        "seat_middle_z_m_s2",
        "--method",
        "decay",
        "--lowpass-hz",
        "4",
    ]));
    let f = r["decay"]["natural_freq_hz"].as_f64().unwrap();
    let modes = identify::model::vehicle::HalfCar::city_bus().modes();
    let near = modes[..2].iter().map(|m| (f / m.natural_freq_hz - 1.0).abs()).fold(f64::MAX, f64::min);
    assert!(near < 0.1, "{f} Hz vs {modes:?}");

    // The modal identification over three seats and both axles separates the two body
    // modes (issue 18's target: 2 % in frequency, 15 % in damping) through the whole
    // recording path: CAN frames, DBC quantisation, receive jitter, five messages on
    // their own time stamps. The reference is the linearised matrices' eigenvalues.
    let mut args = vec!["natfreq".to_string(), file.display().to_string(), "--lowpass-hz".into(), "4".into()];
    args.extend(["--plot".into(), dir.path().join("plots").display().to_string()]);
    for s in ["seat_front_z_m_s2", "seat_middle_z_m_s2", "seat_rear_z_m_s2", "axle_front_z_m_s2", "axle_rear_z_m_s2"] {
        args.extend(["--signal".to_string(), s.to_string()]);
    }
    let r = json(bellows().args(&args));
    let found = r["modal"]["modes"].as_array().unwrap();
    assert_eq!(found.len(), 2, "{}", r["modal"]);
    for (got, want) in found.iter().zip(&modes[..2]) {
        let f = got["natural_freq_hz"].as_f64().unwrap();
        let z = got["damping_ratio"].as_f64().unwrap();
        assert!((f / want.natural_freq_hz - 1.0).abs() < 0.02, "{got} vs {want:?}");
        assert!((z / want.damping_ratio - 1.0).abs() < 0.15, "{got} vs {want:?}");
        assert_eq!(got["shape"].as_array().unwrap().len(), 5);
    }
    // Bounce moves the front and rear seats together, pitch against each other.
    let phase = |m: usize, s: usize| found[m]["shape"][s]["phase_deg"].as_f64().unwrap().abs();
    assert!((phase(0, 0) - phase(0, 2)).abs() < 30.0, "{}", r["modal"]);
    assert!((phase(1, 0) - phase(1, 2)).abs() > 150.0, "{}", r["modal"]);
    // The time history of the first signal is still there, and the stabilisation diagram.
    assert!(r["decay"]["natural_freq_hz"].as_f64().is_some(), "{r}");
    let plots: Vec<&str> = r["plots"].as_array().unwrap().iter().map(|p| p.as_str().unwrap()).collect();
    assert!(plots.iter().any(|p| p.contains("stabilisation")), "{plots:?}");
    let text = String::from_utf8(run_ok(bellows().args(&args).arg("--modes").arg("3")).stdout).unwrap();
    assert!(text.contains("modal (ERA):") && text.contains("mode 2: fn 1.5"), "{text}");
}

/// The same seed gives the same bytes; another seed other bytes.
#[test]
fn sim_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let log = |name: &str, seed: &str| {
        let p = dir.path().join(name);
        run_ok(bellows().args(["sim", "ride", "--seconds", "1", "--seed", seed, "--to"]).arg(&p));
        std::fs::read(p).unwrap()
    };
    let (a, b, c) = (log("a.log", "7"), log("b.log", "7"), log("c.log", "8"));
    assert_eq!(a, b);
    assert_ne!(a, c);
    let text = String::from_utf8(a).unwrap();
    assert_eq!(text.lines().count(), 7 * 1280);
    assert!(text.lines().next().unwrap().contains(" seats 20"), "{}", text.lines().next().unwrap());
}

/// `sim ride --to socketcand:…` is a server python-can's socketcand interface reads:
/// every frame of the seats bus arrives, in order, with the payload the log form has.
#[test]
fn sim_socketcand_serves_python_can() {
    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("ref.log");
    run_ok(bellows().args(["sim", "ride", "--seconds", "1", "--seed", "3", "--to"]).arg(&log));
    let want: Vec<String> = std::fs::read_to_string(&log)
        .unwrap()
        .lines()
        .filter(|l| l.contains(" seats "))
        .map(|l| l.rsplit('#').next().unwrap().to_string())
        .collect();
    let mut server = Running(
        bellows()
            .args(["sim", "ride", "--seconds", "1", "--seed", "3", "--fast", "--to", "socketcand:127.0.0.1:0"])
            .stderr(Stdio::piped())
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let mut lines = BufReader::new(server.0.stderr.take().unwrap()).lines();
    let first = lines.next().unwrap().unwrap();
    let addr =
        first.split_whitespace().find(|w| w.starts_with("127.0.0.1:")).unwrap_or_else(|| panic!("{first}")).to_string();
    std::thread::spawn(move || for _ in lines {});
    let port = addr.rsplit(':').next().unwrap().to_string();
    let py = Command::new(python())
        .arg(interop("socketcand_client.py"))
        .args(["127.0.0.1", &port, "seats", &want.len().to_string()])
        .output()
        .unwrap();
    assert!(py.status.success(), "{}", String::from_utf8_lossy(&py.stderr));
    let got: Vec<serde_json::Value> = serde_json::from_slice(&py.stdout).unwrap();
    let got: Vec<String> = got.iter().map(|r| r[2].as_str().unwrap().to_string()).collect();
    assert_eq!(got.len(), want.len());
    assert_eq!(got, want);
    assert!(server.0.wait().unwrap().success());
}

/// `bellows demo` on a fresh folder: every file it names exists, the index links the
/// plots, and the numbers are the simulated physics (the air spring's exponent, a body
/// mode, Leq rising with speed).
#[test]
fn demo_runs_the_whole_job() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("demo");
    let done = run_ok(bellows().args(["demo", "--ride-seconds", "20", "--json", "--out"]).arg(&out));
    let r: serde_json::Value = serde_json::from_slice(&done.stdout).expect("JSON on stdout");
    // Progress on stderr counts every step once, up to the total it announces, and the
    // recorder's per-file log lines stay out of it.
    let stderr = String::from_utf8_lossy(&done.stderr);
    let steps: Vec<(usize, usize)> = stderr
        .lines()
        .filter_map(|l| l.strip_prefix('[')?.split_whitespace().next()?.split_once('/'))
        .filter_map(|(k, n)| Some((k.parse().ok()?, n.parse().ok()?)))
        .collect();
    assert!(
        steps.len() > 10 && steps.iter().enumerate().all(|(i, &(k, n))| k == i + 1 && n == steps.len()),
        "{stderr}"
    );
    assert!(!stderr.contains("recording to new file"), "{stderr}");
    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("Load capacity") && index.contains("<img src=\"plots/"), "{}", &index[..500]);
    for rec in r["recordings"].as_array().unwrap() {
        assert!(Path::new(rec.as_str().unwrap()).exists(), "{rec}");
    }
    for p in r["airspring"]["plots"].as_array().unwrap() {
        assert!(Path::new(p.as_str().unwrap()).exists(), "{p}");
    }
    let n = common::fitted(&r["airspring"], "polytropic_n");
    let n_sim = datasets::sim::polytropic_for(
        &datasets::sim::campaign(identify::model::airspring::AirSpring::sri1r230a())[0].program,
    );
    assert!((n - n_sim).abs() < 0.01, "{n} vs {n_sim}");
    let f = r["natfreq"]["decay"]["natural_freq_hz"].as_f64().unwrap();
    let modes = r["body_modes_hz"].as_array().unwrap();
    assert!(modes.iter().any(|m| (f / m.as_f64().unwrap() - 1.0).abs() < 0.1), "{f} vs {modes:?}");
    // Both body modes from the drop test's five signals, each against its eigenvalue.
    let dev = r["mode_deviations"].as_array().unwrap();
    assert_eq!(dev.len(), 2, "{}", r["mode_deviations"]);
    for d in dev {
        assert!(d["freq_deviation_pct"].as_f64().unwrap().abs() < 2.0, "{d}");
        assert!(d["damping_deviation_pct"].as_f64().unwrap().abs() < 15.0, "{d}");
    }
    assert!(index.contains("Both body modes") && index.contains("pitch"), "the index shows the modes");
    // Leq of the seat above the rear axle at 40, 50, 60 km/h rises with speed.
    let leq: Vec<f64> = r["leq"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|x| x["seat"] == "seat_middle")
        .map(|x| x["leq_db"].as_f64().unwrap())
        .collect();
    assert!(leq.len() == 3 && leq.windows(2).all(|w| w[1] > w[0]), "{leq:?}");
    // SEAT for the seats with a floor accelerometer under them, and only those
    // (tests/analysis.rs checks its value against the floor's spectrum).
    for cell in r["leq"].as_array().unwrap() {
        let has_floor = cell["seat"] != "seat_middle";
        assert_eq!(cell["seat_pct"].is_array(), has_floor, "{cell}");
    }
    assert!(index.contains("SEAT %"), "the index shows SEAT");
    // The identification ran as a campaign over the demo's recordings.
    let campaign: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("campaign/campaign.json")).unwrap()).unwrap();
    assert_eq!(campaign["recordings"].as_u64(), Some(r["recordings"].as_array().unwrap().len() as u64));
    assert!(campaign["skipped"].as_array().unwrap().is_empty() && out.join("campaign/metrics.parquet").exists());
    assert!(r["seeds"].as_array().unwrap().iter().all(|s| s["pass"] == true || s["held"] == false), "{}", r["seeds"]);
    assert!(out.join("seeds/seeds.html").exists() && index.contains("seeds/seeds.html"));
    // Durability: the road's spring load played on the rig as an RPC III drive. The
    // rig follows the drive through its servo's first-order lag, whose gain is below
    // one at every frequency, so it does a little less damage than the road; the load
    // cell's 20 N noise adds thousands of small cycles but, at slope 5, a negligible
    // share of the pseudo-damage. The single counts agree with the pair's ratio (DEL
    // goes as its fifth root), and the campaign counted the rig's recording as a drive.
    let d = &r["durability"];
    for f in ["road_load", "drive", "rig"] {
        assert!(Path::new(d[f].as_str().unwrap()).exists(), "{f}: {d}");
    }
    let ratio = d["comparison"]["pseudo_damage"]["ratio"].as_f64().unwrap();
    assert!((0.95..1.0).contains(&ratio), "pseudo-damage ratio {ratio}");
    let errors = &d["comparison"]["errors"];
    assert!(
        errors["correlation"].as_f64().unwrap() > 0.98 && errors["peak_error"].as_f64().unwrap().abs() < 0.01,
        "{errors}"
    );
    let (road, rig) = (d["road"]["del_range"].as_f64().unwrap(), d["rig_fatigue"]["del_range"].as_f64().unwrap());
    assert!(
        road > 100.0 && (rig / road / ratio.powf(0.2) - 1.0).abs() < 1e-3,
        "DEL {road} N on the road, {rig} N on the rig"
    );
    assert!(index.contains("Durability") && index.contains("fatigue_matrix"), "the index shows the durability step");
    // The stiffness step: the spring under random excitation, stiffer than its linear
    // part at 20 Hz (the friction) and within 5 % of it at 1 Hz.
    let points = r["stiffness"]["points"].as_array().unwrap();
    let at = |f: f64| points.iter().find(|p| p["freq_hz"].as_f64() == Some(f)).unwrap();
    let (one, twenty) = (at(1.0), at(20.0));
    let stiff = |p: &serde_json::Value| p["measured_n_m"].as_f64().unwrap() / p["model_n_m"].as_f64().unwrap();
    assert!((stiff(one) - 1.0).abs() < 0.05 && stiff(twenty) > 1.1, "{points:?}");
    assert!(index.contains("Dynamic stiffness over frequency") && index.contains("stiffness_model.svg"));
    // The drive iteration: the road's spring load on the rig with its dynamics, below
    // 5 % within 6 plays, more than one needed, each drive a file.
    let dr = &r["drive"];
    let errors: Vec<f64> = dr["iterations"].as_array().unwrap().iter().map(|i| i["nrmse"].as_f64().unwrap()).collect();
    assert!(dr["converged"].as_bool().unwrap() && errors.len() >= 2 && errors.len() <= 6, "{errors:?}");
    assert!(*errors.last().unwrap() < 0.05 && errors[0] > 0.05, "{errors:?}");
    for i in dr["iterations"].as_array().unwrap() {
        assert!(Path::new(i["drive"].as_str().unwrap()).is_file());
    }
    assert!(index.contains("Road simulation: drive iteration") && index.contains("iterate.svg"));
    let kept: Vec<serde_json::Value> = std::fs::read_dir(out.join("campaign/.campaign/recordings"))
        .unwrap()
        .map(|e| serde_json::from_str(&std::fs::read_to_string(e.unwrap().path()).unwrap()).unwrap())
        .collect();
    // The played drive (the stiffness step's random excitation is of that kind too).
    let drive = kept
        .iter()
        .find(|k| {
            k["kind"] == "rig_drive" && k["metadata"]["program"].as_str().is_some_and(|p| p.contains("\"drive\""))
        })
        .expect("the rig's drive recording, as a drive");
    let row = drive["rows"].as_array().unwrap().iter().find(|x| x["analysis"] == "fatigue" && x["subject"] == "load_n");
    assert_eq!(row.unwrap()["values"]["del_range_n"], d["rig_fatigue"]["del_range"], "{drive}");
}

/// The shipped gateway config records the simulator over socketcand: both buses, every
/// frame, decoded with the DBC the config names.
#[test]
fn gateway_config_records_the_simulator() {
    let dir = tempfile::tempdir().unwrap();
    let root = env!("CARGO_MANIFEST_DIR");
    let log = dir.path().join("ref.log");
    run_ok(bellows().args(["sim", "ride", "--seconds", "2", "--seed", "9", "--to"]).arg(&log));
    let total = std::fs::read_to_string(&log).unwrap().lines().count() as u64;
    let mut server = Running(
        bellows()
            .args([
                "sim",
                "ride",
                "--seconds",
                "2",
                "--seed",
                "9",
                "--clients",
                "2",
                "--to",
                "socketcand:127.0.0.1:29536",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    std::thread::sleep(std::time::Duration::from_millis(300));
    let socket = dir.path().join("ctl.sock");
    let out = dir.path().join("rec");
    let mut rec = Running(
        bellows()
            .current_dir(root)
            .args(["record", "--config", "datasets/configs/gateway.toml", "--out"])
            .arg(&out)
            .arg("--socket")
            .arg(&socket)
            .spawn()
            .unwrap(),
    );
    wait_for("every frame", std::time::Duration::from_secs(30), || {
        count(&socket, "seats", "written") + count(&socket, "axles", "written") == total
    });
    assert!(server.0.wait().unwrap().success());
    ctl(&socket, &["stop"]);
    assert!(wait_exit(&mut rec.0).success());
    let file = common::single_mcap(&out);
    let info = json(bellows().arg("info").arg(&file));
    let msgs = |topic: &str| {
        info["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            // A raw channel counts its frames; its messages are batches of them.
            .map_or(0, |c| c.get("frames").unwrap_or(&c["messages"]).as_u64().unwrap())
    };
    assert_eq!(msgs("/can/seats/frames") + msgs("/can/axles/frames"), total);
    assert_eq!(msgs("/signals/seats/AccelSeatFront"), 2 * 1280);
    assert_eq!(msgs("/signals/axles/AccelAxleRear"), 2 * 1280);
    // The configs shipped beside it load.
    for c in ["mts_rig.toml", "vehicle.toml", "gateway.toml"] {
        let path = Path::new(root).join("datasets/configs").join(c);
        daq::config::RecorderConfig::load(&path).unwrap_or_else(|e| panic!("{c}: {e}"));
    }
}

/// The sine campaign through `fit airspring --model dynamic`: |K*| lies between the gas
/// law's stiffness for the exponent the simulator used at that rate and that plus the
/// most friction and the viscous term can add; it falls with amplitude (friction) and
/// the loss angle grows with frequency (the viscous term).
#[test]
fn sine_campaign_dynamic_stiffness() {
    let dir = tempfile::tempdir().unwrap();
    let camp = dir.path().join("sine");
    json(bellows().args(["sim", "rig", "--campaign", "sine", "--to"]).arg(&camp));
    let files: Vec<_> = std::fs::read_dir(&camp).unwrap().map(|e| e.unwrap().path()).collect();
    let r = json(bellows().args(["fit", "airspring", "--model", "dynamic"]).args(&files));
    let d = r["dynamic"].as_array().unwrap();
    assert_eq!(d.len(), 10);
    let spring = identify::model::airspring::AirSpring::sri1r230a();
    let get = |f: f64, mm: f64| {
        d.iter()
            .find(|x| {
                (x["freq_hz"].as_f64().unwrap() - f).abs() < 0.01
                    && (x["amplitude_m"].as_f64().unwrap() - mm / 1e3).abs() < 0.001
            })
            .unwrap()
    };
    for f in [0.5, 1.0, 2.0, 5.0, 10.0] {
        let n = datasets::sim::polytropic_for(&datasets::sim::RigProgram::Sine {
            amplitude_m: 0.01,
            freq_hz: f,
            cycles: 10,
        });
        let s = identify::model::airspring::AirSpring { polytropic_n: n, ..spring };
        let k = s.stiffness_n_m(s.charge(0.5e6, 0.32), 0.32);
        let (k10, k5) =
            (get(f, 10.0)["magnitude_n_m"].as_f64().unwrap(), get(f, 5.0)["magnitude_n_m"].as_f64().unwrap());
        // A friction force bounded by Fmax has a first harmonic of at most 4·Fmax/π;
        // the viscous term adds c·ω in quadrature.
        let w = 2.0 * std::f64::consts::PI * f;
        let bound = |a: f64| k + 4.0 * spring.friction_max_n / (std::f64::consts::PI * a) + spring.viscous_n_s_m * w;
        assert!(k10 > k && k10 < bound(0.01), "{f} Hz: |K*| {k10} vs gas law {k}, bound {}", bound(0.01));
        assert!(k5 > k && k5 < bound(0.005), "{f} Hz: |K*| {k5} vs gas law {k}, bound {}", bound(0.005));
        assert!(k5 > k10, "{f} Hz: friction stiffens small amplitudes ({k5} vs {k10})");
    }
    let loss = |f: f64| get(f, 10.0)["loss_angle_deg"].as_f64().unwrap();
    assert!(loss(10.0) > loss(2.0) && loss(2.0) > loss(0.5), "{} {} {}", loss(0.5), loss(2.0), loss(10.0));
}

/// A simulation never lands on an existing file (a recording, say) unless told to:
/// the file stays byte for byte; with --overwrite it is replaced.
#[test]
fn sim_never_replaces_a_file_unless_told_to() {
    let dir = tempfile::tempdir().unwrap();
    for name in ["ride.mcap", "ride.log"] {
        let file = dir.path().join(name);
        std::fs::write(&file, b"a real recording").unwrap();
        let sim = || {
            let mut c = bellows();
            c.args(["sim", "ride", "--road", "drop", "--seconds", "1", "--to"]).arg(&file);
            c
        };
        let o = sim().output().unwrap();
        assert_eq!(o.status.code(), Some(1));
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(name) && err.contains("already exists") && err.contains("--overwrite"), "{err}");
        assert_eq!(std::fs::read(&file).unwrap(), b"a real recording");
        run_ok(sim().arg("--overwrite"));
        assert!(std::fs::metadata(&file).unwrap().len() > 1000, "{name} was replaced by the simulation");
    }
    // Only the two targets are left: no staging files.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

/// The simulator and import write through the recorder's one entry: the target file
/// and nothing else, neither beside it nor in the temporary folder (the old path wrote
/// every frame as a hidden candump log beside the target and the DBC to a temporary
/// file, recorded into a staging folder and linked the result into place). inotify
/// lists every file made, also one removed again before the command ends.
#[test]
fn sim_and_import_make_only_their_target() {
    let dir = tempfile::tempdir().unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let (out, scratch) = (dir.path(), tmp.path());
    let run = |args: &[&str]| {
        files_made_while(&[out, scratch], || {
            run_ok(bellows().env("TMPDIR", scratch).current_dir(out).args(args));
        })
    };
    // The watch sees a file that is gone again when the command ends.
    let seen = files_made_while(&[out, scratch], || {
        std::fs::write(scratch.join("gone"), b"x").unwrap();
        std::fs::remove_file(scratch.join("gone")).unwrap();
    });
    assert_eq!(seen, ["gone"]);
    let made = run(&["sim", "ride", "--road", "drop", "--seconds", "5", "--to", "ride.mcap"]);
    assert_eq!(made, ["ride.mcap"], "sim ride made more than its target");
    let made = run(&["sim", "ride", "--road", "drop", "--seconds", "5", "--to", "ride.log"]);
    assert_eq!(made, ["ride.log"], "sim ride --to a log made more than its target");
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/dbc/vehicle_accel.dbc");
    let made = run(&["import", "ride.log", "-o", "imported.mcap", "--dbc", dbc.to_str().unwrap()]);
    assert_eq!(made, ["imported.mcap"], "import made more than its target");
    let info = daq::Recording::open(&out.join("imported.mcap")).unwrap().info();
    assert!(info.complete && info.messages > 0, "the import is a complete recording: {info:?}");
}

/// A levelling test on the simulated rig (load control, the levelling valve and Li &
/// McLean's capillary line), recorded over CAN into MCAP and exported: the spring
/// starts at its ride height, sinks under 30 % more load, is refilled to the edge of
/// the valve's dead band (2° on a 180 mm lever: 6.29 mm low), rises when the load comes
/// off and is vented to 6.29 mm high. Throughout, the recorded pressure times the
/// spring's effective area at the recorded height is the recorded load (the rig's
/// load cell and transducer agree through the air spring's area), within noise.
#[test]
fn sim_levelling_refills_and_vents_the_spring() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("level.mcap");
    let args = ["sim", "rig", "--program", "level", "--load-step-pct", "30", "--hold-s", "60", "--to"];
    run_ok(bellows().args(args).arg(&rec));
    let out = dir.path().join("csv");
    let signals = "actuator_displacement_m,load_n,spring_pressure_pa";
    run_ok(bellows().arg("export").arg(&rec).args(["--format", "csv", "--signals", signals, "-o"]).arg(&out));
    let column = |file: &str, col: usize| -> Vec<f64> {
        let text = std::fs::read_to_string(out.join(file)).unwrap();
        text.lines().skip(1).map(|l| l.split(',').nth(col).unwrap().parse().unwrap()).collect()
    };
    let (t, compression, load) = (column("RigMotion.csv", 0), column("RigMotion.csv", 1), column("RigMotion.csv", 2));
    let pressure = column("RigPneumatic.csv", 1);
    assert_eq!(t.len(), pressure.len());
    let at = |s: f64| t.iter().position(|x| *x - t[0] >= s).unwrap();
    let band = 0.18 * 2f64.to_radians().tan();
    let mean = |x: &[f64], s: f64| x[at(s)..at(s + 0.5)].iter().sum::<f64>() / (at(s + 0.5) - at(s)) as f64;
    assert!(mean(&compression, 1.0).abs() < 1e-4, "at the ride height first");
    let deepest = compression.iter().cloned().fold(f64::MIN, f64::max);
    assert!(deepest > 3.0 * band, "the step sinks it by {deepest} m before the valve refills it");
    let held = mean(&compression, 61.0);
    assert!((held - band).abs() < 3e-4, "refilled to {} mm low", held * 1e3);
    let vented = mean(&compression, 121.0);
    assert!((vented + band).abs() < 3e-4, "vented to {} mm high", -vented * 1e3);
    let spring = identify::model::airspring::AirSpring::sri1r230a();
    for s in [1.0, 10.0, 61.0, 70.0, 121.0] {
        let i = at(s);
        let want = pressure[i] * spring.area_m2(0.32 - compression[i]);
        assert!((load[i] / want - 1.0).abs() < 0.01, "at {s} s: load {} N, p·A {want} N", load[i]);
    }
    let info = json(bellows().arg("info").arg(&rec));
    assert!(info.to_string().contains(r#"\"kind\":\"levelling\""#), "the program is in the metadata");
}

/// `sim rig --program drive`: a drive file (here a CSV in mm at 1000 Hz: any table the
/// analyses read) is played in displacement control. The recorded actuator position
/// is the drive through the servo's first-order lag (5 ms, at the rig's 1024 Hz):
/// after the start, a 1 Hz, 10 mm sine comes out as the discrete filter's exact
/// response to it, `(1 − a)/(1 − a·e^(−iωT))` with `a = e^(−T/τ)`, to within the DBC's
/// 1 µm. A drive in newtons, or one that leaves the spring's stroke, is refused with
/// what to do.
#[test]
fn a_drive_file_plays_through_the_servo() {
    let dir = tempfile::tempdir().unwrap();
    let drive = dir.path().join("road.csv");
    let mut s = String::from("time_s,stroke_mm,force_n\n");
    for k in 0..=5000 {
        let t = k as f64 / 1000.0;
        s.push_str(&format!("{t},{},{}\n", 10.0 * (2.0 * std::f64::consts::PI * t).sin(), 1000.0 * t));
    }
    std::fs::write(&drive, s).unwrap();
    let rec = dir.path().join("rig.mcap");
    let args = ["sim", "rig", "--program", "drive", "--drive-signal"];
    let r =
        json(bellows().args(args).arg("stroke_mm").arg("--drive").arg(&drive).arg("--no-noise").arg("--to").arg(&rec));
    assert_eq!(r[0]["test"], "rig_drive_road_500kPa_320mm", "{r}");
    let program: serde_json::Value =
        serde_json::from_str(recording::Recording::open(&rec).unwrap().test_run().program.as_deref().unwrap()).unwrap();
    assert_eq!((program["kind"].as_str(), program["samples"].as_u64()), (Some("drive"), Some(5001)), "{program}");
    // The stroke period for the gas's exponent, from the crossings of its mean.
    assert!((program["period_s"].as_f64().unwrap() - 1.0).abs() < 0.15, "{program}");
    let x = validate::analyze::load(&rec.clone().into(), "actuator_displacement_m", &Default::default()).unwrap();
    let (rate, tau) = (datasets::sim::RIG_RATE_HZ, 0.005);
    let a = (-1.0 / (rate * tau)).exp();
    let w = 2.0 * std::f64::consts::PI / rate;
    // H = (1 − a) / (1 − a·cos ω + i·a·sin ω).
    let (re, im) = (1.0 - a * w.cos(), a * w.sin());
    let (gain, phase) = ((1.0 - a) / re.hypot(im), -im.atan2(re));
    let mut worst = 0.0f64;
    for (k, v) in x.values.iter().enumerate().skip(100) {
        let want = 0.010 * gain * (w * k as f64 + phase).sin();
        worst = worst.max((v - want).abs());
    }
    assert!(worst < 1.5e-6, "largest difference from the lagged drive {worst} m");
    // About 4.5 ms of delay at 1 Hz.
    assert!(gain < 0.9999 && phase < -0.025, "the lag is there: gain {gain}, phase {phase}");
    let out = bellows()
        .args(args)
        .arg("force_n")
        .arg("--drive")
        .arg(&drive)
        .arg("--to")
        .arg(dir.path().join("f.mcap"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("road.csv") && e.contains("m or mm"), "{e}");
    let out = bellows()
        .args(args)
        .arg("stroke_mm")
        .args(["--height-mm", "180", "--drive"])
        .arg(&drive)
        .arg("--to")
        .arg(dir.path().join("h.mcap"))
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("175-425 mm"), "{e}");
}
