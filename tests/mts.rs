//! MTS text exports through the one table reader, end to end: a 793 MPT data file
//! (`Specimen.dat`, tab-delimited with a decimal comma, as a German-locale 793 PC
//! writes it) and a TestSuite export, each read by an analysis with its units from the
//! header. No MTS software runs here: the files are written by this test after the
//! format the 793 manual documents (its format line `MTS793|MPT|ENU|1|iDelim|sDecimal|…`,
//! then the names and units rows); `export::mts`'s unit tests cover each delimiter
//! code and the errors.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::fmt::Write;

use common::*;

/// A 1 Hz sine of 1.5 kN amplitude about 2 kN, sampled at 100 Hz for 10 s: its
/// largest rainflow range is 3 kN, read as 3000 N, over ten periods.
#[test]
fn a_793_data_file_and_a_testsuite_export_read_with_their_units() {
    let dir = tempfile::tempdir().unwrap();
    let force = |k: usize| 2.0 + 1.5 * (2.0 * std::f64::consts::PI * k as f64 / 100.0).sin();
    // The German locale's decimal comma, as its format line says (sDecimal `,`).
    let de = |v: f64| v.to_string().replace('.', ",");
    let mut dat =
        String::from("MTS793|MPT|DEU|1|2|,|.|:|49|1|0|A\nStation: rig 2\n\nTime\tAxial Kraft\tWeg\nSec\tkN\tmm\n");
    for k in 0..=1000 {
        let _ = writeln!(dat, "{}\t{}\t{}", de(k as f64 / 100.0), de(force(k)), de(0.5));
    }
    let file = dir.path().join("Specimen.dat");
    std::fs::write(&file, &dat).unwrap();
    let r = json(bellows().arg("fatigue").arg(&file).args(["--signal", "Axial Kraft"]));
    assert_eq!(r["signal"]["unit"], "N", "{}", r["signal"]);
    assert!((r["max_range"].as_f64().unwrap() - 3000.0).abs() < 1e-6, "{}", r["max_range"]);
    let cycles = r["cycles"].as_f64().unwrap();
    assert!((9.5..=10.5).contains(&cycles), "ten periods: {cycles} cycles");
    assert!((r["signal"]["rate_hz"].as_f64().unwrap() - 100.0).abs() < 1e-9);
    // The same record as a TestSuite export (comma-separated, quoted, time in seconds).
    let mut ts = String::from("\"Test Run Name:\",\"Run 1\"\n\"Specimen Name:\",\"bellows\"\n\n");
    ts.push_str("\"Running Time\",\"Axial Force\",\"Axial Displacement\"\n\"sec\",\"kN\",\"mm\"\n");
    for k in 0..=1000 {
        let _ = writeln!(ts, "\"{}\",\"{}\",\"0.5\"", k as f64 / 100.0, force(k));
    }
    let csv = dir.path().join("run1.csv");
    std::fs::write(&csv, ts).unwrap();
    let t = json(bellows().arg("fatigue").arg(&csv).args(["--signal", "Axial Force"]));
    assert_eq!(t["max_range"], r["max_range"]);
    assert_eq!(t["pseudo_damage"], r["pseudo_damage"]);
    // A bad delimiter code names the file and the field.
    std::fs::write(&file, dat.replacen("|2|,|", "|5|,|", 1)).unwrap();
    let out = bellows().arg("fatigue").arg(&file).args(["--signal", "Axial Kraft"]).output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("Specimen.dat") && e.contains("iDelim"), "{e}");
}
