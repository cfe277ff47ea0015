//! `bellows campaign` end to end: simulated rig and ride recordings of every kind, a
//! truncated one and one that is not MCAP, analysed by kind; the outputs read back by
//! pyarrow (metrics table, the Hive-partitioned signals dataset) and hashlib; the
//! campaign re-run, extended, changed and killed half-way.
#![allow(clippy::unwrap_used)]

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use common::{bellows, json, python, run_ok};
use identify::model::airspring::AirSpring;
use serde_json::Value;

/// What pyarrow and hashlib read of a campaign folder (tests/interop/read_campaign.py),
/// with one filtered read of the dataset when `prune` is given.
fn read_campaign(out: &Path, prune: Option<(&str, &str, &str)>) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/read_campaign.py");
    let mut cmd = Command::new(python());
    cmd.arg(script).arg(out);
    if let Some((rec, bus, msg)) = prune {
        cmd.args([rec, bus, msg]);
    }
    let o = cmd.output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

fn sim(args: &[&str], to: &Path) {
    run_ok(bellows().arg("sim").args(args).arg("--to").arg(to));
}

fn ride(dir: &Path, road: &str, speed: u32, seconds: u32, seed: u32) -> PathBuf {
    let path = dir.join(format!("ride_{road}_{speed}kmh_s{seed}.mcap"));
    let (speed, seconds, seed) = (speed.to_string(), seconds.to_string(), seed.to_string());
    sim(&["ride", "--road", road, "--speed-kmh", &speed, "--seconds", &seconds, "--seed", &seed], &path);
    path
}

fn campaign(args: &[&str], out: &Path) -> Value {
    json(bellows().arg("campaign").args(args).arg("--out").arg(out))
}

/// The metrics rows of `analysis` and `subject` of the recording at `path`.
fn rows_of<'a>(metrics: &'a Value, path: &Path, analysis: &str, subject: &str) -> Vec<&'a Value> {
    let real = std::fs::canonicalize(path).unwrap();
    metrics["rows"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| {
            Path::new(r["path"].as_str().unwrap()) == real && r["analysis"] == analysis && r["subject"] == subject
        })
        .collect()
}

fn one<'a>(metrics: &'a Value, path: &Path, analysis: &str, subject: &str) -> &'a Value {
    let r = rows_of(metrics, path, analysis, subject);
    assert_eq!(r.len(), 1, "{analysis}/{subject} of {}", path.display());
    r[0]
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

/// Every kind of recording gets its analyses, checked against independent values: the
/// simulator's own parameters (air spring, the bus's eigenvalues, the sine's frequency
/// and amplitude), `bellows leq` on the same file, hashlib's SHA-256, and the
/// recordings' message counts (`bellows info`) for the dataset read by pyarrow.
#[test]
fn a_campaign_analyses_each_recording_by_its_kind() {
    let dir = tempfile::tempdir().unwrap();
    let recs = dir.path().join("recs");
    sim(&["rig", "--campaign"], &recs.join("rig"));
    let sine = recs.join("rig_sine_2Hz.mcap");
    sim(&["rig", "--program", "sine", "--freq-hz", "2", "--amplitude-mm", "10", "--cycles", "8"], &sine);
    let rides = recs.join("ride");
    std::fs::create_dir_all(&rides).unwrap();
    let r40 = ride(&rides, "random", 40, 30, 3);
    let r60 = ride(&rides, "random", 60, 30, 4);
    let pulse = ride(&rides, "pulse", 40, 8, 5);
    let drop = ride(&rides, "drop", 5, 12, 6);
    // A recording cut off half-way (no summary, as a crash leaves it), and a file that
    // is no recording at all: both reported and skipped.
    let bytes = std::fs::read(&r40).unwrap();
    let cut = recs.join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    let junk = recs.join("notes.mcap");
    std::fs::write(&junk, "not a recording\n").unwrap();

    let out = dir.path().join("out");
    let r = campaign(&[recs.to_str().unwrap()], &out);
    assert_eq!(r["recordings"], 16, "9 rig sweeps, a sine, 4 rides, 2 bad files");
    assert_eq!((r["analysed"].as_u64(), r["reused"].as_u64()), (Some(16), Some(0)));
    let skipped = r["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 2, "{skipped:?}");
    let why = |p: &Path| {
        let real = std::fs::canonicalize(p).unwrap();
        skipped.iter().find(|s| Path::new(s["path"].as_str().unwrap()) == real).unwrap()["reason"]
            .as_str()
            .unwrap()
            .to_string()
    };
    assert!(why(&cut).contains("incomplete") && why(&cut).contains("bellows recover"), "{}", why(&cut));
    assert!(why(&junk).contains("notes.mcap"), "{}", why(&junk));

    let got = read_campaign(&out, None);
    let metrics = &got["metrics"];
    assert_eq!(metrics["rows"].as_array().unwrap().len() as u64, r["rows"].as_u64().unwrap());
    // Each row names its recording by path and content hash, as hashlib computes it.
    for row in metrics["rows"].as_array().unwrap() {
        assert_eq!(row["sha256"], got["sha256"][row["path"].as_str().unwrap()], "{row}");
    }

    // Rig sweeps: the per-test load at the initial height is the specimen's elastic
    // force there (the fit's polynomial runs between the loading and unloading
    // branches, friction on either side); the joint fit recovers the simulator's
    // polytropic exponent.
    let spring = AirSpring::sri1r230a();
    for t in datasets::sim::campaign(spring) {
        let file = recs.join("rig").join(format!("{}.mcap", t.name()));
        let row = one(metrics, &file, "airspring", "air_spring");
        let want = spring.elastic_force_n(spring.charge(t.initial_pressure_pa, t.initial_height_m), t.initial_height_m);
        let load = f(&row["load_n"]);
        assert!((load / want - 1.0).abs() < 0.03, "{}: {load} N vs the specimen's {want} N", t.name());
        assert_eq!(f(&row["initial_pressure_pa"]), t.initial_pressure_pa);
        assert_eq!(row["kind"], "rig_quasi_static");
    }
    let n = common::fitted(&r["airspring"], "polytropic_n");
    let n_sim = datasets::sim::polytropic_for(&datasets::sim::campaign(spring)[0].program);
    assert!((n - n_sim).abs() < 0.01, "{n} vs {n_sim}");
    let table = std::fs::read_to_string(out.join("tables/airspring_load_capacity_kg.csv")).unwrap();
    assert_eq!(table.lines().count(), 4, "three heights and a header:\n{table}");

    // The sine: its frequency and amplitude as commanded.
    let d = one(metrics, &sine, "dynamic_stiffness", "air_spring");
    assert!((f(&d["freq_hz"]) - 2.0).abs() < 0.01, "{d}");
    assert!((f(&d["amplitude_m"]) / 0.010 - 1.0).abs() < 0.02, "{d}");
    assert!(f(&d["dynamic_stiffness_n_m"]) > 0.0 && d["kind"] == "rig_sine");
    // Its load cell's fatigue row is `bellows fatigue`'s on the same file.
    let row = one(metrics, &sine, "fatigue", "load_n");
    let single = json(bellows().arg("fatigue").arg(&sine).args(["--signal", "load_n"]));
    for (col, key) in [("pseudo_damage_m5", "pseudo_damage"), ("del_range_n", "del_range"), ("cycles", "cycles")] {
        assert_eq!(f(&row[col]), f(&single[key]), "{col}: {row}");
    }

    // Rides: each seat's ISO 2631 values are `bellows leq`'s on the same file; Leq rises
    // with speed on the same road class.
    for seat in ["seat_front", "seat_middle", "seat_rear"] {
        let axes: Vec<String> = ["x", "y", "z"].iter().map(|a| format!("{seat}_{a}_m_s2")).collect();
        let cli = json(bellows().arg("leq").arg(&r40).args(["--x", &axes[0], "--y", &axes[1], "--z", &axes[2]]));
        let row = one(metrics, &r40, "iso2631", seat);
        assert_eq!(f(&row["aw_total_m_s2"]), f(&cli["total_aw_m_s2"]), "{seat}");
        assert_eq!(f(&row["leq_db"]), f(&cli["total_leq_db"]), "{seat}");
        assert_eq!(f(&row["vdv_z_m_s1_75"]), f(&cli["axes"][2]["vdv_m_s1_75"]), "{seat}");
        let faster = one(metrics, &r60, "iso2631", seat);
        assert!(f(&faster["leq_db"]) > f(&row["leq_db"]), "{seat}: Leq at 60 km/h above 40 km/h");
        assert_eq!(f(&row["speed_kmh"]), 40.0);
        assert_eq!(row["road"], "random_b");
    }
    let leq_csv = std::fs::read_to_string(out.join("tables/leq_db.csv")).unwrap();
    assert!(
        leq_csv.starts_with("speed_kmh,seat_front,seat_middle,seat_rear\n40,") && leq_csv.contains("\n60,"),
        "{leq_csv}"
    );
    // The pulse: the peak per seat is the largest |z| of the signal itself.
    let py = common::read_with_python(&pulse);
    let z: f64 = py["signals"]["/signals/seats/AccelSeatRear"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m[1]["seat_rear_z_m_s2"].as_f64().unwrap_or(0.0).abs())
        .fold(0.0, f64::max);
    assert_eq!(f(&one(metrics, &pulse, "peak", "seat_rear")["peak_z_m_s2"]), z);
    assert!(std::fs::read_to_string(out.join("tables/pulse_peak_z_m_s2.csv")).unwrap().contains("\n40,"));

    // The drop: both body modes within 2 % of the bus model's eigenvalues, damping
    // within 15 %.
    let model = identify::model::vehicle::HalfCar::city_bus().modes();
    for (k, want) in model[..2].iter().enumerate() {
        let m = one(metrics, &drop, "modal", &format!("mode_{}", k + 1));
        let (fr, z) = (f(&m["natural_freq_hz"]), f(&m["damping_ratio"]));
        assert!((fr / want.natural_freq_hz - 1.0).abs() < 0.02, "mode {k}: {fr} Hz vs {}", want.natural_freq_hz);
        assert!((z / want.damping_ratio - 1.0).abs() < 0.15, "mode {k}: ζ {z} vs {}", want.damping_ratio);
    }
    assert_eq!(one(metrics, &drop, "natfreq", "seat_middle_z_m_s2")["kind"], "free_decay");

    // The signals dataset: every decoded message of every recording, as many rows as
    // the recording has messages on that channel; a filtered read touches one file.
    let results = r["results"].as_array().unwrap();
    let mut want = BTreeMap::new();
    for res in results.iter().filter(|x| x["skipped"].is_null()) {
        let info = json(bellows().arg("info").arg(res["path"].as_str().unwrap()));
        for c in info["channels"].as_array().unwrap() {
            if let Some(rest) = c["topic"].as_str().unwrap().strip_prefix("/signals/") {
                let (bus, message) = rest.split_once('/').unwrap();
                want.insert(
                    format!("{}/{bus}/{message}", res["key"].as_str().unwrap()),
                    c["messages"].as_u64().unwrap(),
                );
            }
        }
    }
    let have: BTreeMap<String, u64> =
        got["partitions"].as_object().unwrap().iter().map(|(k, v)| (k.clone(), v.as_u64().unwrap())).collect();
    assert_eq!(have, want);
    let key =
        results.iter().find(|x| x["path"] == std::fs::canonicalize(&r40).unwrap().to_str().unwrap()).unwrap()["key"]
            .as_str()
            .unwrap()
            .to_string();
    let pruned = read_campaign(&out, Some((&key, "seats", "AccelSeatFront")))["pruned"].clone();
    assert_eq!(pruned["files"], 1, "{pruned}");
    assert_eq!(pruned["rows"].as_u64(), want.get(&format!("{key}/seats/AccelSeatFront")).copied());
    let cols: Vec<&str> = pruned["columns"].as_array().unwrap().iter().map(|c| c.as_str().unwrap()).collect();
    assert!(cols.starts_with(&["time_ns", "time_s"]) && cols.contains(&"seat_front_z_m_s2"), "{cols:?}");

    let index = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(index.contains("Skipped") && index.contains("cut.mcap") && index.contains("Load capacity"), "{index}");
}

/// A second run analyses nothing; a new recording is the only one analysed; a
/// changed one is analysed again and its old partitions go; a run killed with SIGKILL
/// half-way resumes without redoing what it finished, and ends with the same table as
/// a clean run, whatever the number of jobs; nothing half-written is left.
#[test]
fn a_campaign_resumes_and_redoes_only_what_changed() {
    let dir = tempfile::tempdir().unwrap();
    let recs = dir.path().join("recs");
    std::fs::create_dir_all(&recs).unwrap();
    let files: Vec<PathBuf> = (0..6).map(|k| ride(&recs, "random", 30 + 10 * k, 40, k)).collect();
    let pattern = format!("{}/ride_*.mcap", recs.display());

    // Killed half-way: a kept result is there, the table is not.
    let out = dir.path().join("out");
    let mut child =
        common::Running(bellows().args(["campaign", &pattern, "--jobs", "1", "--out"]).arg(&out).spawn().unwrap());
    let kept = out.join(".campaign/recordings");
    let count = || {
        std::fs::read_dir(&kept)
            .map_or(0, |d| d.flatten().filter(|e| e.path().extension().is_some_and(|x| x == "json")).count())
    };
    let hashes_path = out.join(".campaign/hashes.json");
    common::wait_for("the first kept result and the hash cache", Duration::from_secs(120), || {
        count() >= 1 && hashes_path.exists()
    });
    sigkill(&mut child.0);
    let done_before = count();
    assert!((1..6).contains(&done_before), "killed after {done_before} of 6");
    assert!(!out.join("metrics.parquet").exists());
    // The hash cache was written as the run went, with the hashes sha256sum computes.
    let hashes: BTreeMap<String, Value> = serde_json::from_slice(&std::fs::read(&hashes_path).unwrap()).unwrap();
    let (noted, h) = hashes.iter().next().unwrap();
    let sum = Command::new("sha256sum").arg(noted).output().unwrap();
    assert_eq!(h["sha256"].as_str().unwrap(), String::from_utf8_lossy(&sum.stdout).split(' ').next().unwrap());
    // The resumed run takes those hashes instead of reading the files again: a byte
    // changed behind the campaign's back, with the size and modification time kept, is
    // not seen (the cache's documented trade), so the file counts as done.
    let original = std::fs::read(noted).unwrap();
    let mtime = std::fs::metadata(noted).unwrap().modified().unwrap();
    let mut changed_bytes = original.clone();
    changed_bytes[original.len() / 2] ^= 0xff;
    std::fs::write(noted, &changed_bytes).unwrap();
    std::fs::File::options().write(true).open(noted).unwrap().set_modified(mtime).unwrap();

    let r = campaign(&[&pattern, "--jobs", "2"], &out);
    assert_eq!(
        (r["analysed"].as_u64().unwrap(), r["reused"].as_u64().unwrap()),
        (6 - done_before as u64, done_before as u64)
    );
    std::fs::write(noted, &original).unwrap();
    std::fs::File::options().write(true).open(noted).unwrap().set_modified(mtime).unwrap();
    let resumed = read_campaign(&out, None);
    let clean_out = dir.path().join("clean");
    let clean = campaign(&[&pattern, "--jobs", "1"], &clean_out);
    assert_eq!(clean["analysed"], 6);
    let clean_read = read_campaign(&clean_out, None);
    assert_eq!(
        resumed["metrics"], clean_read["metrics"],
        "the resumed two-job run equals a clean one-job run, row for row"
    );
    assert_eq!(resumed["partitions"], clean_read["partitions"]);
    for e in walk(&out) {
        assert!(!e.to_string_lossy().contains(".tmp-"), "left half-written: {}", e.display());
    }

    // Again: nothing to do.
    let again = campaign(&[&pattern], &out);
    assert_eq!((again["analysed"].as_u64(), again["reused"].as_u64()), (Some(0), Some(6)));
    // A new recording: only it.
    let new = ride(&recs, "random", 90, 40, 9);
    let more = campaign(&[&pattern], &out);
    assert_eq!((more["analysed"].as_u64(), more["reused"].as_u64()), (Some(1), Some(6)));
    assert_eq!(more["recordings"], 7);
    // A changed recording (another run written over it): analysed again, and the old
    // content's partitions are gone from the dataset.
    let old_key = key_of(&more, &files[0]);
    std::fs::remove_file(&files[0]).unwrap();
    sim(&["ride", "--road", "random", "--speed-kmh", "30", "--seconds", "40", "--seed", "77"], &files[0]);
    let changed = campaign(&[&pattern], &out);
    assert_eq!((changed["analysed"].as_u64(), changed["reused"].as_u64()), (Some(1), Some(6)));
    let new_key = key_of(&changed, &files[0]);
    assert_ne!(old_key, new_key);
    let parts = read_campaign(&out, None)["partitions"].as_object().unwrap().keys().cloned().collect::<Vec<_>>();
    assert!(
        parts.iter().all(|p| !p.starts_with(&old_key)) && parts.iter().any(|p| p.starts_with(&new_key)),
        "{parts:?}"
    );
    assert!(parts.iter().any(|p| p.starts_with(&key_of(&changed, &new))));
}

fn key_of(r: &Value, path: &Path) -> String {
    let real = std::fs::canonicalize(path).unwrap();
    r["results"].as_array().unwrap().iter().find(|x| Path::new(x["path"].as_str().unwrap()) == real).unwrap()["key"]
        .as_str()
        .unwrap()
        .to_string()
}

/// SIGKILL: no handler runs, as when the machine loses power or the OOM killer strikes.
fn sigkill(child: &mut std::process::Child) {
    child.kill().unwrap();
    child.wait().unwrap();
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            if e.path().is_dir() {
                stack.push(e.path());
            }
            out.push(e.path());
        }
    }
    out
}

/// A recording without test-run metadata (an imported log) gets the analyses its
/// signals allow: the same ride imported from its candump log is analysed as a ride,
/// and its values are those of the simulator's own recording of the same traffic.
#[test]
fn a_recording_without_metadata_gets_what_its_signals_allow() {
    let dir = tempfile::tempdir().unwrap();
    let recorded = ride(dir.path(), "random", 50, 20, 8);
    let log = dir.path().join("ride.log");
    sim(&["ride", "--road", "random", "--speed-kmh", "50", "--seconds", "20", "--seed", "8"], &log);
    let imported = dir.path().join("imported").join("ride.mcap");
    std::fs::create_dir_all(imported.parent().unwrap()).unwrap();
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/dbc/vehicle_accel.dbc");
    run_ok(bellows().arg("import").arg(&log).arg("-o").arg(&imported).arg("--dbc").arg(&dbc));
    let r =
        campaign(&[recorded.to_str().unwrap(), imported.to_str().unwrap(), "--no-signals"], &dir.path().join("out"));
    let kinds: Vec<&Value> = r["results"].as_array().unwrap().iter().map(|x| &x["kind"]).collect();
    assert_eq!(kinds, ["ride", "ride"], "{}", r["results"]);
    let imported_meta = &r["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|x| x["path"].as_str().unwrap().contains("imported"))
        .unwrap()["metadata"];
    assert!(imported_meta.get("test_kind").is_none() && imported_meta.get("speed_kmh").is_none(), "{imported_meta}");
    let metrics = &read_campaign(&dir.path().join("out"), None)["metrics"];
    for seat in ["seat_front", "seat_middle", "seat_rear"] {
        let (a, b) = (one(metrics, &recorded, "iso2631", seat), one(metrics, &imported, "iso2631", seat));
        // The simulator records its frames' times to the nanosecond; the candump log
        // keeps microseconds, so the imported ride's samples sit up to 1 µs earlier:
        // the values agree to the 8th digit, not to the last bit.
        for k in ["aw_total_m_s2", "leq_db", "vdv_z_m_s1_75", "mtvv_z_m_s2"] {
            let (x, y) = (f(&a[k]), f(&b[k]));
            assert!((x - y).abs() <= 1e-7 * x.abs(), "{seat} {k}: {x} against {y}");
        }
        assert!(b["speed_kmh"].is_null(), "no metadata, no speed: {b}");
    }
    assert_eq!(r["rows"], metrics["rows"].as_array().unwrap().len());
    assert!(r["signals"].is_null() && !dir.path().join("out/signals").exists(), "--no-signals writes no dataset");
}
