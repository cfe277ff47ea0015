//! MTS RPC III time histories, against two independent implementations (PyPI):
//! `rpc3-file` (reads and writes) and `rpc-reader` (reads), driven by
//! tests/interop/rpc3_peer.py.
//!
//! - Files rpc3-file writes (16-bit and float, 5000 points: not a whole number of
//!   1024-point frames) read equal in Bellows, imported and read directly, within half
//!   a scale step of the values meant, with every header key kept.
//! - Files Bellows exports read equal in both peers: rpc3-file gives Bellows' values
//!   and its sample count; rpc-reader, which knows no `SAMPLES`, reads the padding of
//!   the last frame as data and scales short integers by INT_FULL_SCALE / 32768 more
//!   than MTS's SCALE says (checked as such, and documented).
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::{Path, PathBuf};

use common::*;

fn peer(args: &[&str], path: &Path) -> serde_json::Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/rpc3_peer.py");
    let mut cmd = std::process::Command::new(python());
    cmd.arg(script).arg(args[0]).arg(path).args(&args[1..]);
    let out = cmd.output().unwrap();
    assert!(out.status.success(), "rpc3_peer.py {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// `time_s` and the named columns of a CSV table Bellows exported.
fn csv_columns(path: &Path, names: &[&str]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let at: Vec<usize> = names
        .iter()
        .map(|n| {
            header.iter().position(|h| h.split(" [").next() == Some(*n)).unwrap_or_else(|| panic!("{n}: {header:?}"))
        })
        .collect();
    let (mut time, mut cols) = (Vec::new(), vec![Vec::new(); names.len()]);
    for l in lines {
        let cells: Vec<f64> = l.split(',').map(|c| c.parse().unwrap()).collect();
        time.push(cells[0]);
        for (col, &i) in cols.iter_mut().zip(&at) {
            col.push(cells[i]);
        }
    }
    (time, cols)
}

fn numbers(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
}

/// The single CSV file `bellows export` wrote into `dir`.
fn one_csv(dir: &Path) -> PathBuf {
    let files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "csv"))
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    files[0].clone()
}

#[test]
fn files_rpc3_file_writes_read_equal_in_bellows() {
    let dir = tempfile::tempdir().unwrap();
    let names = ["Spring_load", "Actuator_disp", "Body_accel"];
    let descs = ["Spring load", "Actuator disp", "Body accel"];
    for kind in ["int", "float"] {
        let rsp = dir.path().join(format!("{kind}.rsp"));
        let meant = peer(&["write", "5000", kind], &rsp);
        let theirs = peer(&["read"], &rsp);
        let params = &theirs["params"];
        assert_eq!(params["SAMPLES"], "5000");

        // Imported into a recording, exported as a table: every point.
        let mcap = dir.path().join(format!("{kind}.mcap"));
        let report = json(bellows().arg("import").arg(&rsp).arg("-o").arg(&mcap));
        assert_eq!(report["samples"], 5000, "{report}");
        assert_eq!(report["rate_hz"], 512.0);
        assert!(report["time_source"].as_str().unwrap().starts_with("DATE "), "{report}");
        let out = dir.path().join(format!("{kind}_csv"));
        run_ok(bellows().arg("export").arg(&mcap).args(["--format", "csv", "-o"]).arg(&out));
        let (time, cols) = csv_columns(&one_csv(&out), &names);
        assert_eq!(time.len(), 5000, "the padding of the fifth frame is not data");
        for (k, t) in time.iter().enumerate().step_by(97) {
            assert!((t - k as f64 / 512.0).abs() < 1e-9, "{k}: {t}");
        }
        for (c, desc) in descs.iter().enumerate() {
            let want = numbers(&meant[*desc]);
            let peer_values = numbers(&theirs["rpc3_file"][c]["data"]);
            let scale: f64 = params[format!("SCALE.CHAN_{}", c + 1)].as_str().unwrap().parse().unwrap();
            let step = if kind == "int" { scale } else { 0.0 };
            for (k, got) in cols[c].iter().enumerate() {
                // Half a count from what was meant (float: a float's rounding), and
                // equal to what rpc3-file reads back (it keeps 32-bit floats).
                let f32_ulp = f64::from(f32::EPSILON) * got.abs().max(1e-30);
                assert!((got - want[k]).abs() <= step / 2.0 + f32_ulp, "{kind} {desc} {k}: {got}, meant {}", want[k]);
                assert!(
                    (got - peer_values[k]).abs() <= f32_ulp,
                    "{kind} {desc} {k}: {got}, rpc3-file {}",
                    peer_values[k]
                );
            }
        }

        // The header kept, key for key.
        let info = json(bellows().arg("info").arg(&mcap));
        let kept = &info["metadata"]["bellows.rpc3_header"];
        for (k, v) in params.as_object().unwrap() {
            // rpc3-file gives numbers as Python prints them; the text is the file's.
            let text = kept[k].as_str().unwrap_or_else(|| panic!("{k} not kept: {kept}"));
            match (text.parse::<f64>(), v.as_str().unwrap().parse::<f64>()) {
                (Ok(a), Ok(b)) => assert_eq!(a, b, "{k}"),
                _ => assert_eq!(text, v.as_str().unwrap(), "{k}"),
            }
        }

        // The file itself is an analysis input, with the same values as the import.
        let direct = json(bellows().arg("psd").arg(&rsp).args(["--signal", "Spring_load", "--resolution-hz", "1"]));
        let imported = json(bellows().arg("psd").arg(&mcap).args(["--signal", "Spring_load", "--resolution-hz", "1"]));
        assert_eq!(direct["rms"], imported["rms"], "{direct}\n{imported}");
        assert_eq!(direct["signal"]["unit"], "N");
    }
}

#[test]
fn files_bellows_writes_read_equal_in_rpc3_file_and_rpc_reader() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("ride.mcap");
    run_ok(bellows().args(["sim", "ride", "--seconds", "3", "--seed", "4", "--to"]).arg(&rec));
    let signals = ["seat_front_x_m_s2", "seat_front_y_m_s2", "seat_front_z_m_s2"];
    let csv = dir.path().join("csv");
    run_ok(
        bellows().arg("export").arg(&rec).args(["--format", "csv", "--signals", &signals.join(","), "-o"]).arg(&csv),
    );
    let (time, ours) = csv_columns(&one_csv(&csv), &signals);
    let n = time.len();
    assert_eq!(n, 3840, "3 s at 1280 Hz");
    assert!(n % 1024 != 0);
    for format in ["rpc3", "rpc3-float"] {
        let rsp = dir.path().join(format!("{format}.rsp"));
        let r = json(
            bellows()
                .arg("export")
                .arg(&rec)
                .args(["--format", format, "--signals", &signals.join(","), "-o"])
                .arg(&rsp),
        );
        assert_eq!(r["tables"][0]["rows"], n, "{r}");
        assert!(r["notes"][0].as_str().unwrap().contains("mean spacing"), "{r}");
        let theirs = peer(&["read"], &rsp);
        let params = &theirs["params"];
        let dt: f64 = params["DELTA_T"].as_str().unwrap().parse().unwrap();
        assert!((dt - (time[n - 1] - time[0]) / (n - 1) as f64).abs() < 1e-12, "DELTA_T {dt}");
        for (c, name) in signals.iter().enumerate() {
            let a = &theirs["rpc3_file"][c];
            assert_eq!((a["name"].as_str().unwrap(), a["unit"].as_str().unwrap()), (*name, "m/s^2"));
            let v = numbers(&a["data"]);
            assert_eq!(v.len(), n, "rpc3-file reads SAMPLES points");
            let b = &theirs["rpc_reader"][c];
            assert_eq!(b["name"], *name);
            let w = numbers(&b["data"]);
            assert_eq!(w.len(), 4096, "rpc-reader reads whole frames, the padding too");
            let scale: f64 = params[format!("SCALE.CHAN_{}", c + 1)].as_str().unwrap().parse().unwrap();
            // rpc-reader multiplies short integers by INT_FULL_SCALE / 32768 too.
            let extra = if format == "rpc3" { 32752.0 / 32768.0 } else { 1.0 };
            let step = if format == "rpc3" { scale } else { 0.0 };
            for k in 0..n {
                let ulp = f64::from(f32::EPSILON) * ours[c][k].abs().max(1e-30);
                assert!(
                    (v[k] - ours[c][k]).abs() <= step / 2.0 + ulp,
                    "{format} {name} {k}: rpc3-file {}, ours {}",
                    v[k],
                    ours[c][k]
                );
                assert!(
                    (w[k] - v[k] * extra).abs() <= 4.0 * ulp + 1e-12,
                    "{format} {name} {k}: rpc-reader {}, rpc3-file {}",
                    w[k],
                    v[k]
                );
            }
            // The padding holds the last value (a drive that stays where it ended).
            assert!(w[n..].iter().all(|x| *x == w[n - 1]), "{format} {name}");
        }
    }

    // Two messages have two time bases: refused, unless resampled (and then said).
    let two = ["seat_front_z_m_s2", "seat_rear_z_m_s2"];
    let rsp = dir.path().join("two.drv");
    let out = bellows()
        .arg("export")
        .arg(&rec)
        .args(["--format", "rpc3", "--signals", &two.join(","), "-o"])
        .arg(&rsp)
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && e.contains("--resample-hz") && e.contains("seats/AccelSeatRear"), "{e}");
    let r = json(
        bellows()
            .arg("export")
            .arg(&rec)
            .args(["--format", "rpc3-float", "--signals", &two.join(","), "--resample-hz", "1000", "-o"])
            .arg(&rsp),
    );
    assert!(r["notes"][0].as_str().unwrap().starts_with("resampled to 1000 Hz"), "{r}");
    let theirs = peer(&["read"], &rsp);
    assert_eq!(theirs["params"]["DELTA_T"].as_str().unwrap().parse::<f64>().unwrap(), 1e-3);
    let rear_csv = dir.path().join("rear");
    run_ok(
        bellows()
            .arg("export")
            .arg(&rec)
            .args(["--format", "csv", "--signals", "seat_rear_z_m_s2", "-o"])
            .arg(&rear_csv),
    );
    let (rt, rv) = csv_columns(&one_csv(&rear_csv), &["seat_rear_z_m_s2"]);
    let start: f64 = time[0].max(rt[0]);
    let got = numbers(&theirs["rpc3_file"][1]["data"]);
    for k in (0..got.len()).step_by(211) {
        // Linear interpolation of the rear seat at the grid point, here.
        let t = start + k as f64 / 1000.0;
        let j = rt.partition_point(|x| *x <= t).max(1) - 1;
        let want = if j + 1 < rt.len() {
            rv[0][j] + (t - rt[j]) / (rt[j + 1] - rt[j]) * (rv[0][j + 1] - rv[0][j])
        } else {
            rv[0][j]
        };
        assert!((got[k] - want).abs() <= 1e-6 * want.abs().max(1.0), "{k} at {t}: {} against {want}", got[k]);
    }
}

#[test]
fn a_bad_rpc_file_is_an_error_that_names_the_file_and_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let rsp = dir.path().join("cut.rsp");
    peer(&["write", "3000", "int"], &rsp);
    let whole = std::fs::read(&rsp).unwrap();
    std::fs::write(&rsp, &whole[..whole.len() - 5000]).unwrap();
    for args in [vec!["psd", "--signal", "Spring_load"], vec!["import", "-o", "x.mcap"]] {
        let mut cmd = bellows();
        cmd.current_dir(dir.path()).arg(args[0]).arg(&rsp).args(&args[1..]);
        let out = cmd.output().unwrap();
        let e = String::from_utf8_lossy(&out.stderr).to_string();
        assert!(!out.status.success() && e.contains("cut.rsp") && e.contains("truncated"), "{args:?}: {e}");
        assert!(!e.contains("panicked"), "{e}");
    }
    assert!(!dir.path().join("x.mcap").exists(), "nothing is written from a file that cannot be read");
}
