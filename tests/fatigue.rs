//! `bellows fatigue`: rainflow counting, damage and the damage-equivalent range.
//!
//! - The worked example of ASTM E1049-85 (§5.4.4, Fig. 6): its table's counts, and the
//!   damage-equivalent range worked out by hand from them.
//! - A million-sample random load against two independent implementations (PyPI,
//!   tests/interop/fatigue_peer.py): `rainflow` for the ASTM count with the residue as
//!   half cycles, fatpack for the four-point count with the residue closed by
//!   repetition and as half cycles: equal cycles, half cycles, largest range and counts
//!   per range bin, and the damage-equivalent range within 1e-9 relative.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::fmt::Write;
use std::path::Path;

use common::*;

fn f(v: &serde_json::Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("no number {key} in {v}"))
}

#[test]
fn the_astm_example_counts_as_the_standard_does() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("astm.csv");
    let mut s = String::from("time_s,load_n\n");
    for (k, v) in [-2, 1, -3, 5, -1, 3, -4, 4, -2].iter().enumerate() {
        let _ = writeln!(s, "{k},{v}");
    }
    std::fs::write(&table, s).unwrap();
    let r =
        json(bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--slope-m", "2", "--del-cycles", "1"]));
    // Table 4 of the standard: ranges 3 (½), 4 (1½), 6 (½), 8 (1), 9 (½); the 4 and the
    // 8 are each a whole cycle and half cycles, so six halves and one whole.
    assert_eq!(f(&r, "cycles"), 4.0, "{r}");
    assert_eq!(r["half_cycles"], 6);
    assert_eq!(f(&r, "max_range"), 9.0);
    // Σ n·S² = ½·9 + 1·16 + ½·16 + ½·36 + 1·64 + ½·81 = 151, by hand from the table.
    assert_eq!(f(&r, "pseudo_damage"), 151.0);
    assert!((f(&r, "del_range") - 151f64.sqrt()).abs() < 1e-12, "{r}");
    // With an S-N curve through 10 N at 1e4 cycles (slope 2): C = 1e6, damage 151e-6.
    let d = json(bellows().arg("fatigue").arg(&table).args([
        "--signal",
        "load_n",
        "--slope-m",
        "2",
        "--reference-range",
        "10",
        "--reference-cycles",
        "1e4",
    ]));
    assert!((f(&d, "damage") - 151e-6).abs() < 1e-18, "{d}");
    assert!((f(&d, "repeats_to_failure") - 1e6 / 151.0).abs() < 1e-6);
    // Repeated, the four-point count closes the residue into whole cycles.
    let rep = json(bellows().arg("fatigue").arg(&table).args([
        "--signal",
        "load_n",
        "--method",
        "four-point",
        "--residue",
        "repeat",
    ]));
    assert_eq!((f(&rep, "cycles"), rep["half_cycles"].as_u64().unwrap()), (4.0, 0), "{rep}");
    // An S-N curve from a file with a knee at 5 N: slope 2 above (through 10 N at 1e4
    // cycles, so N(S) = 1e6/S²), slope 4 below (N(S) = 2.5e7/S⁴ · 1e0, equal at the knee:
    // 4e4 cycles). Miner by hand over the table's cycles: ½/N(3) + 1½/N(4) + ½/N(6) +
    // 1/N(8) + ½/N(9), with N(3) = 2.5e7/81 and N(4) = 2.5e7/256 below the knee.
    let sn = dir.path().join("sn.csv");
    std::fs::write(&sn, "# range_n, cycles\nrange_n,cycles\n20, 2500\n5; 40000\n1\t25000000\n").unwrap();
    let t = json(bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--sn-file"]).arg(&sn));
    let by_hand = 0.5 * 81.0 / 2.5e7 + 1.5 * 256.0 / 2.5e7 + 0.5 * 36.0 / 1e6 + 64.0 / 1e6 + 0.5 * 81.0 / 1e6;
    assert!((f(&t, "damage") / by_hand - 1.0).abs() < 1e-12, "{} against {by_hand}", t["damage"]);
    assert_eq!(t["sn_table"]["points"].as_array().unwrap().len(), 3);
    // A file that is not a curve names its line; both curves at once are refused.
    std::fs::write(&sn, "range_n,cycles\n20,2500\n5,forty thousand\n").unwrap();
    let out = bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--sn-file"]).arg(&sn).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("sn.csv") && e.contains("line 3"), "{e}");
    let out = bellows()
        .arg("fatigue")
        .arg(&table)
        .args(["--signal", "load_n", "--reference-range", "10", "--sn-file"])
        .arg(&sn)
        .output()
        .unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("not both"));
}

/// A fixed generator (xorshift): uniform in (-0.5, 0.5).
struct Uniform(u64);

impl Uniform {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

/// A random load: an AR(1) process (a narrow-band-ish spring force) with a slow
/// mean shift, n samples at 1 kHz, printed with 9 decimals (what both sides read).
fn random_load(path: &Path, n: usize) {
    let mut s = String::with_capacity(n * 28);
    s.push_str("time_s,load_n\n");
    let (mut g, mut x) = (Uniform(0x9E37_79B9_7F4A_7C15), 0.0f64);
    for k in 0..n {
        x = 0.97 * x + 400.0 * g.next();
        let mean = 2000.0 * (k as f64 * 2.0 * std::f64::consts::PI / 250_000.0).sin();
        let _ = writeln!(s, "{:.3},{:.9}", k as f64 / 1000.0, mean + x);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn a_million_samples_count_as_rainflow_and_fatpack_count_them() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("load.csv");
    random_load(&table, 1_000_000);
    let (slope, n_eq) = ("5", "1e6");
    let run = |method: &str, residue: &str| {
        json(bellows().arg("fatigue").arg(&table).args([
            "--signal",
            "load_n",
            "--method",
            method,
            "--residue",
            residue,
            "--slope-m",
            slope,
            "--del-cycles",
            n_eq,
        ]))
    };
    let astm = run("astm", "half-cycles");
    let edges = serde_json::to_string(&astm["matrices"]["range_edges"]).unwrap();
    let out = std::process::Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/fatigue_peer.py"))
        .arg(&table)
        .args(["load_n", slope, n_eq, &edges])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let peer: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    for (ours, theirs) in [
        (&astm, &peer["rainflow_astm"]),
        (&run("four-point", "repeat"), &peer["fatpack_repeat"]),
        (&run("four-point", "half-cycles"), &peer["fatpack_half"]),
    ] {
        assert_eq!(f(ours, "cycles"), f(theirs, "cycles"), "{theirs}");
        assert_eq!(ours["half_cycles"], theirs["half_cycles"]);
        assert_eq!(f(ours, "max_range"), f(theirs, "max_range"));
        let (a, b) = (f(ours, "del_range"), f(theirs, "del_range"));
        assert!((a - b).abs() <= 1e-9 * b, "DEL {a} against {b}");
        let per_bin: Vec<f64> = ours["matrices"]["range_mean"]
            .as_array()
            .unwrap()
            .iter()
            .map(|row| row.as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum())
            .collect();
        let want: Vec<f64> = theirs["per_range_bin"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
        assert_eq!(per_bin, want);
        assert!(ours["max_residue"].as_u64().unwrap() < 200, "the residue, not the record: {}", ours["max_residue"]);
        eprintln!("{} cycles, DEL {a} (peer {b}), residue {}", f(ours, "cycles"), ours["max_residue"]);
    }
    assert!(f(&astm, "cycles") > 100_000.0, "{}", astm["cycles"]);
}

#[test]
fn plots_and_bad_options() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("load.csv");
    random_load(&table, 20_000);
    let plots = dir.path().join("plots");
    let r = json(bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--plot"]).arg(&plots));
    assert_eq!(r["plots"].as_array().unwrap().len(), 4, "{r}");
    // The rainflow matrix as a heat map: a cell per non-empty range-mean bin.
    let matrix = r["plots"].as_array().unwrap().iter().find(|p| p.as_str().unwrap().contains("matrix")).unwrap();
    let svg = std::fs::read_to_string(matrix.as_str().unwrap()).unwrap();
    let cells = r["matrices"]["range_mean"]
        .as_array()
        .unwrap()
        .iter()
        .flat_map(|row| row.as_array().unwrap())
        .filter(|c| c.as_f64().unwrap() > 0.0)
        .count();
    assert!(
        cells > 50 && svg.matches("<rect").count() >= cells,
        "{cells} cells, {} rects",
        svg.matches("<rect").count()
    );
    for p in r["plots"].as_array().unwrap() {
        assert!(std::fs::metadata(p.as_str().unwrap()).unwrap().len() > 1000);
    }
    let history = r["damage_history"].as_array().unwrap();
    assert_eq!(history.len(), 256);
    let last = history.last().unwrap()[1].as_f64().unwrap();
    assert!((last - f(&r, "pseudo_damage")).abs() <= 1e-9 * last, "the history ends at the whole damage");
    let out = bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--slope-m=-1"]).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("load.csv") && e.contains("slope_m"), "{e}");
}

/// A stationary, nearly Gaussian load: the sum of two AR(2) resonances (1.5 Hz body,
/// 11 Hz axle) driven by the sum of four uniform numbers, at 500 Hz.
fn gaussian_load(path: &Path, n: usize) {
    let mut s = String::from("time_s,load_n\n");
    let mut g = Uniform(0x2545_F491_4F6C_DD1D);
    let rate = 500.0;
    let ar2 = |f: f64, zeta: f64| {
        let w = 2.0 * std::f64::consts::PI * f / rate;
        let r = (-zeta * w).exp();
        (2.0 * r * w.cos(), -r * r)
    };
    let (a, b) = (ar2(1.5, 0.05), ar2(11.0, 0.08));
    let (mut x, mut y) = ([0.0f64; 2], [0.0f64; 2]);
    for k in 0..n {
        let e = (0..4).map(|_| g.next()).sum::<f64>();
        let xn = a.0 * x[0] + a.1 * x[1] + 30.0 * e;
        let yn = b.0 * y[0] + b.1 * y[1] + 40.0 * e;
        x = [xn, x[0]];
        y = [yn, y[0]];
        let _ = writeln!(s, "{:.4},{:.9}", k as f64 / rate, xn + yn);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn spectral_damage_equals_flife_on_the_same_psd() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("gauss.csv");
    gaussian_load(&table, 200_000);
    let out = run_ok(bellows().arg("fatigue").arg(&table).args(["--signal", "load_n", "--slope-m", "4", "--json"]));
    let report_path = dir.path().join("report.json");
    std::fs::write(&report_path, &out.stdout).unwrap();
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let s = &r["spectral"];
    let peer = std::process::Command::new(python())
        .arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/spectral_peer.py"))
        .arg(&report_path)
        .output()
        .unwrap();
    assert!(peer.status.success(), "{}", String::from_utf8_lossy(&peer.stderr));
    let p: serde_json::Value = serde_json::from_slice(&peer.stdout).unwrap();
    // FLife's curve is in amplitudes (C = 1): ranges are twice, so ×2^m.
    for method in ["narrow_band", "dirlik", "tovo_benasciutti"] {
        let ours = f(s, method);
        let theirs = f(&p, method) * 2f64.powi(4);
        assert!((ours - theirs).abs() <= 1e-6 * theirs, "{method}: {ours} against FLife's {theirs}");
    }
    let ours_m: Vec<f64> = s["moments"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    let theirs_m: Vec<f64> = p["moments"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    for (a, b) in ours_m.iter().zip([theirs_m[0], theirs_m[1], theirs_m[2], theirs_m[4]]) {
        assert!((a - b).abs() <= 1e-9 * b.abs(), "moment {a} against {b}");
    }
    // Two resonances, so a broad band: α₂ well below 1, and Dirlik (the method for
    // broad bands) near the rainflow count of the same record, narrow band above it.
    let (rain, dirlik, nb) =
        (f(&r, "pseudo_damage"), s["pseudo_damage"][1].as_f64().unwrap(), s["pseudo_damage"][0].as_f64().unwrap());
    eprintln!("alpha2 {}, rainflow {rain:e}, Dirlik {dirlik:e}, narrow band {nb:e}", s["alpha2"]);
    assert!(f(s, "alpha2") < 0.6, "{s}");
    assert!((dirlik / rain - 1.0).abs() < 0.2, "Dirlik {dirlik} against rainflow {rain}");
    assert!(nb > rain, "the narrow band is conservative for a broad band: {nb} against {rain}");
}
