//! `bellows validate` on the simulator's data: the model with the parameters that made
//! the "measurement" passes; the same model with a 30 % higher spring rate fails, and
//! the report says which metrics failed. The report files are checked for what a
//! reader needs (verdicts, inline plots, input checksums). Built-in model runs over the
//! test's own input and an Adams-style result read through a column mapping are
//! checked the same way, with the Cai & Gu table sections they fill.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::Path;

use common::{bellows, run_ok};

#[test]
fn right_model_passes_wrong_spring_rate_fails() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, extra: &[&str]| {
        let p = dir.path().join(name);
        run_ok(
            bellows()
                .args(["sim", "ride", "--road", "pulse", "--speed-kmh", "40", "--seconds", "4", "--seed", "5", "--to"])
                .arg(&p)
                .args(extra),
        );
    };
    sim("measured.mcap", &[]);
    sim("model.mcap", &["--no-noise"]);
    sim("stiff.mcap", &["--no-noise", "--spring-rate-scale", "1.3"]);
    let config = dir.path().join("validation.toml");
    let pair = |name: &str, sim: &str| {
        format!(
            "[[pair]]\nname = \"{name}\"\nmeasured = \"measured.mcap\"\nsimulated = \"{sim}\"\nsignal = \"seat_rear_z_m_s2\"\n\
             start_s = 1.5\nend_s = 3.5\n[pair.tolerances]\niso18571_min = 0.9\nnrmse_max = 0.05\npeak_error_max = 0.05\n\
             leq_difference_db_max = 1.0\n"
        )
    };
    std::fs::write(
        &config,
        format!(
            "title = \"Bus on a bump\"\n{}{}",
            pair("right model", "model.mcap"),
            pair("stiff springs", "stiff.mcap")
        ),
    )
    .unwrap();
    let out = dir.path().join("report");
    let run = bellows().args(["validate", "--config"]).arg(&config).arg("-o").arg(&out).arg("--json").output().unwrap();
    assert_eq!(run.status.code(), Some(3), "a failed check exits 3: {}", String::from_utf8_lossy(&run.stderr));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(r["pass"], false);
    let (good, bad) = (&r["pairs"][0], &r["pairs"][1]);
    assert_eq!(good["pass"], true, "{}", good["checks"]);
    assert_eq!(bad["pass"], false);
    let failed: Vec<&str> = bad["checks"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|c| c["pass"] == false)
        .map(|c| c["metric"].as_str().unwrap())
        .collect();
    // On a bump the spring rate shows in the waveform (NRMSE 0.12 against 0.01 for the
    // right model) and the peak (+9 %); ISO 18571 still rates both excellent here.
    assert!(failed.contains(&"nrmse") && failed.contains(&"peak_error"), "{failed:?}: {}", bad["checks"]);
    // The report: verdicts, the failed metric, plots inline, inputs with checksums.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("FAIL") && html.contains("PASS") && html.contains("nrmse"));
    assert!(html.matches("<svg").count() >= 4, "two plots per pair inline");
    assert!(!html.contains("src=\"http"), "self-contained");
    let sha = r["inputs"][0]["sha256"].as_str().unwrap();
    assert_eq!(sha.len(), 64);
    assert!(html.contains(sha));
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| nrmse |") && md.contains("**FAIL**"));
    // Text output names the failing metrics.
    let text = bellows().args(["validate", "--config"]).arg(&config).arg("-o").arg(&out).output().unwrap();
    let text = String::from_utf8(text.stdout).unwrap();
    assert!(
        text.contains("PASS  right model") && text.contains("FAIL  stiff springs: ") && text.contains("nrmse"),
        "{text}"
    );
    assert!(Path::new(r["html"].as_str().unwrap()).exists());
    open_in_chromium(&out.join("report.html"));
}

/// The built-in half car run over each test's road (speed, road and seed from the
/// recording's metadata) against the simulator's noisy "measurements": bumps at 40 and
/// 50 km/h, a random road (the same road re-created from its seed), a drop test's free
/// decay, and an Adams-style spreadsheet in mm/s² behind a column mapping. A model
/// with 30 % stiffer springs fails. The tables and PNG plots are checked.
#[test]
fn built_in_models_and_external_results() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, args: &[&str]| {
        run_ok(bellows().args(["sim", "ride"]).args(args).arg("--to").arg(dir.path().join(name)));
    };
    sim("bump40.mcap", &["--road", "pulse", "--speed-kmh", "40", "--seconds", "5", "--seed", "5"]);
    sim("bump50.mcap", &["--road", "pulse", "--speed-kmh", "50", "--seconds", "5", "--seed", "6"]);
    sim("random.mcap", &["--road", "random", "--speed-kmh", "50", "--seconds", "30", "--seed", "7"]);
    sim("drop.mcap", &["--road", "drop", "--speed-kmh", "5", "--seconds", "12", "--seed", "8"]);
    // "Adams": the noise-free bump, exported, rewritten as a spreadsheet with title
    // lines, whitespace columns and mm/s².
    sim("adams_src.mcap", &["--road", "pulse", "--speed-kmh", "40", "--seconds", "5", "--seed", "5", "--no-noise"]);
    let csv_dir = dir.path().join("csv");
    run_ok(
        bellows()
            .arg("export")
            .arg(dir.path().join("adams_src.mcap"))
            .args(["--format", "csv", "--signals", "seat_rear_z_m_s2", "-o"])
            .arg(&csv_dir),
    );
    let csv = std::fs::read_to_string(csv_dir.join("AccelSeatRear.csv")).unwrap();
    let mut tab = String::from("Adams/View 2023 bus_v3\nAnalysis: bump_40\n TIME  SEAT_REAR.ACC_Z\n");
    for line in csv.lines().skip(1) {
        let (t, a) = line.split_once(',').unwrap();
        tab.push_str(&format!(" {t}  {}\n", a.parse::<f64>().unwrap() * 1000.0));
    }
    std::fs::write(dir.path().join("bump40_adams.tab"), tab).unwrap();
    let config = dir.path().join("validation.toml");
    std::fs::write(
        &config,
        r#"title = "Bus: built-in model and Adams against the tests"
png = true

[[pair]]
name = "rear seat, bump 40 km/h"
measured = "bump40.mcap"
signal = "seat_rear_z_m_s2"
start_s = 1.5
end_s = 3.5
table = "max_acc"
seat = "rear"
model = { kind = "half_car" }
tolerances = { nrmse_max = 0.05, iso18571_min = 0.9, peak_error_max = 0.03 }

[[pair]]
name = "rear seat, bump 50 km/h"
measured = "bump50.mcap"
signal = "seat_rear_z_m_s2"
start_s = 1.5
end_s = 3.5
table = "max_acc"
seat = "rear"
model = { kind = "half_car" }
tolerances = { nrmse_max = 0.05, peak_error_max = 0.03 }

[[pair]]
name = "rear seat, bump 40 km/h, stiff springs"
measured = "bump40.mcap"
signal = "seat_rear_z_m_s2"
start_s = 1.5
end_s = 3.5
[pair.model]
kind = "half_car"
parameters = { spring_rate_scale = 1.3 }
[pair.tolerances]
nrmse_max = 0.05

[[pair]]
name = "front seat, random road 50 km/h"
measured = "random.mcap"
signal = "seat_front_z_m_s2"
start_s = 2.0
table = "leq"
seat = "front"
model = { kind = "half_car" }
tolerances = { leq_difference_db_max = 0.2, nrmse_max = 0.1, natural_freq_deviation_pct_max = 5.0 }

[[pair]]
name = "seat above the rear axle, drop test"
measured = "drop.mcap"
signal = "seat_middle_z_m_s2"
start_s = 5.0
decay_lowpass_hz = 4.0
model = { kind = "half_car" }
tolerances = { decay_freq_deviation_pct_max = 2.0, damping_ratio_difference_max = 0.02 }

[[pair]]
name = "rear seat, bump 40 km/h, Adams"
measured = "bump40.mcap"
simulated = "bump40_adams.tab"
signal = "seat_rear_z_m_s2"
start_s = 1.5
end_s = 3.5
columns = { time = "TIME", value = "SEAT_REAR.ACC_Z", scale = 0.001, unit = "m/s^2", header_line = 3 }
tolerances = { nrmse_max = 0.05 }
"#,
    )
    .unwrap();
    let out = dir.path().join("report");
    let run = bellows().args(["validate", "--config"]).arg(&config).arg("-o").arg(&out).arg("--json").output().unwrap();
    assert_eq!(run.status.code(), Some(3), "the stiff model fails: {}", String::from_utf8_lossy(&run.stderr));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let pairs = r["pairs"].as_array().unwrap();
    let verdicts: Vec<bool> = pairs.iter().map(|p| p["pass"].as_bool().unwrap()).collect();
    let checks: Vec<&serde_json::Value> = pairs.iter().map(|p| &p["checks"]).collect();
    assert_eq!(verdicts, [true, true, false, true, true, true], "{checks:#?}");
    // Where each simulation came from.
    let sim0 = &pairs[0]["simulation"];
    assert_eq!(sim0["source"], "model");
    assert_eq!(sim0["kind"], "half_car");
    assert_eq!(sim0["speed_kmh"], 40.0);
    assert!(sim0["input"].as_str().unwrap().contains("metadata"), "{sim0}");
    assert_eq!(pairs[2]["simulation"]["parameters"]["spring_rate_scale"], 1.3);
    assert!(pairs[3]["simulation"]["input"].as_str().unwrap().contains("seed 7"));
    assert_eq!(pairs[5]["simulation"]["source"], "external");
    // The drop test: fn and ζ of both decays, close to the model's own body modes.
    let d = &pairs[4]["comparison"]["decay"];
    let f = d["measured"]["natural_freq_hz"].as_f64().unwrap();
    let modes = identify::model::vehicle::HalfCar::city_bus().modes();
    assert!(modes[..2].iter().any(|m| (f / m.natural_freq_hz - 1.0).abs() < 0.1), "{f} Hz vs {modes:?}");
    // Table 3 layout: rear seat at 40 and 50 km/h, measured against simulated maxima.
    let tables = r["tables"].as_array().unwrap();
    let max_acc = tables.iter().find(|t| t["kind"] == "max_acc").unwrap();
    assert_eq!(max_acc["speeds_kmh"], serde_json::json!([40.0, 50.0]));
    assert_eq!(max_acc["seats"], serde_json::json!(["rear"]));
    for cell in max_acc["cells"][0].as_array().unwrap() {
        let (m, s) = (cell["measured"].as_f64().unwrap(), cell["simulated"].as_f64().unwrap());
        assert!(m > 1.0 && (s / m - 1.0).abs() < 0.03, "{cell}");
    }
    let leq = tables.iter().find(|t| t["kind"] == "leq").unwrap();
    let c = &leq["cells"][0][0];
    assert!(c["measured"].as_f64().unwrap() > 100.0 && c["difference"].as_f64().unwrap().abs() < 0.2, "{c}");
    // The report shows the sections, the simulation sources and the decay plot; PNG
    // beside every SVG.
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("Table 3 layout") && html.contains("Table 2 layout") && html.contains("built-in half_car"));
    assert!(html.contains("model parameters") && html.contains("external result"));
    let decay_svg = std::fs::read_to_string(out.join("plots/pair5/decay_overlay.svg")).unwrap();
    assert!(decay_svg.contains("<circle") && decay_svg.contains("measured peaks"));
    let pngs = std::fs::read_dir(out.join("plots/pair1"))
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().unwrap() == "png")
        .count();
    assert_eq!(pngs, 2, "time and PSD overlays as PNG");
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("| rear |") && md.contains("Simulation: built-in half_car model"), "{md}");
}

/// The report in a real browser: headless Chromium parses it (the DOM it builds holds
/// the verdicts and the inline SVG plots) and renders a screenshot, kept under the
/// target directory for CI's output.
fn open_in_chromium(html: &Path) {
    let chromium = Path::new("/usr/bin/chromium");
    assert!(chromium.exists(), "chromium is missing: run scripts/setup.sh (it installs Debian's chromium)");
    let profile = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let out = std::process::Command::new(chromium)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--window-size=1100,2400",
            ])
            .arg(format!("--user-data-dir={}", profile.path().display()))
            .args(extra)
            .arg(format!("file://{}", html.display()))
            .output()
            .expect("chromium runs");
        assert!(out.status.success(), "chromium failed: {}", String::from_utf8_lossy(&out.stderr));
        out
    };
    let dom = String::from_utf8(run(&["--dump-dom"]).stdout).unwrap();
    assert!(dom.contains("class=\"fail\"") && dom.contains("class=\"pass\""), "verdicts in the rendered DOM");
    assert!(dom.matches("<svg").count() >= 4 && dom.contains("<polyline"), "inline plots parsed as SVG");
    let shot = Path::new(env!("CARGO_TARGET_TMPDIR")).join("validation-report.png");
    let _ = std::fs::remove_file(&shot);
    run(&[&format!("--screenshot={}", shot.display())]);
    let png = std::fs::read(&shot).expect("chromium wrote the screenshot");
    assert!(png.starts_with(b"\x89PNG") && png.len() > 20_000, "{} bytes", png.len());
    eprintln!("report screenshot: {}", shot.display());
}

#[test]
fn bad_config_is_explained() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("v.toml");
    std::fs::write(
        &config,
        "[[pair]]\nname = \"x\"\nmeasured = \"a.mcap\"\nsimulated = \"b.csv\"\nsignal = \"s\"\ntolerance = 1\n",
    )
    .unwrap();
    let out = bellows().args(["validate", "--config"]).arg(&config).output().unwrap();
    let e = String::from_utf8(out.stderr).unwrap();
    assert!(!out.status.success() && e.contains("v.toml") && e.contains("tolerance"), "{e}");
    std::fs::write(&config, "title = \"t\"\npair = []\n").unwrap();
    let e = String::from_utf8(bellows().args(["validate", "--config"]).arg(&config).output().unwrap().stderr).unwrap();
    assert!(e.contains("no [[pair]]"), "{e}");
}

/// Rig against road: the pseudo-damage ratio of a pair. A rig that reproduces the
/// road's load at 0.9 of its amplitude does 0.9⁵ = 0.590 of its damage for slope 5 (every
/// rainflow range scales with the load), inside 0.5 to 2; at 0.8 it does 0.328 and
/// fails; a ratio tolerance without the slope it is for is a config error.
#[test]
fn rig_against_road_by_pseudo_damage_ratio() {
    let dir = tempfile::tempdir().unwrap();
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut x = 0.0;
    let load: Vec<f64> = (0..20_000)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            x = 0.95 * x + (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            1000.0 * x
        })
        .collect();
    for (name, scale) in [("road", 1.0), ("rig90", 0.9), ("rig80", 0.8)] {
        let mut s = String::from("time_s,load_n\n");
        for (k, v) in load.iter().enumerate() {
            s.push_str(&format!("{},{}\n", k as f64 / 500.0, v * scale));
        }
        std::fs::write(dir.path().join(format!("{name}.csv")), s).unwrap();
    }
    let config = dir.path().join("v.toml");
    let pair = |rig: &str| {
        format!(
            "[[pair]]\nname = \"{rig}\"\nmeasured = \"road.csv\"\nsimulated = \"{rig}.csv\"\nsignal = \"load_n\"\n\
             damage_slope_m = 5\ntolerances = {{ pseudo_damage_ratio_min = 0.5, pseudo_damage_ratio_max = 2.0 }}\n"
        )
    };
    std::fs::write(&config, pair("rig90") + &pair("rig80")).unwrap();
    let out = dir.path().join("report");
    let run = bellows().args(["validate", "--config"]).arg(&config).arg("-o").arg(&out).arg("--json").output().unwrap();
    assert_eq!(run.status.code(), Some(3), "the 0.8 rig fails: {}", String::from_utf8_lossy(&run.stderr));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    let pairs = r["pairs"].as_array().unwrap();
    for (p, scale, pass) in [(&pairs[0], 0.9f64, true), (&pairs[1], 0.8, false)] {
        let d = &p["comparison"]["pseudo_damage"];
        let ratio = d["ratio"].as_f64().unwrap();
        assert!((ratio / scale.powi(5) - 1.0).abs() < 1e-9, "{d}");
        assert_eq!(d["cycles"][0], d["cycles"][1], "the same cycles: {d}");
        let check = &p["checks"][0];
        assert_eq!(
            (check["metric"].as_str().unwrap(), check["pass"].as_bool().unwrap()),
            ("pseudo_damage_ratio", pass)
        );
        assert_eq!(check["tolerance"], "0.5 to 2");
    }
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("pseudo_damage_ratio"), "{md}");
    std::fs::write(&config, pair("rig90").replace("damage_slope_m = 5\n", "")).unwrap();
    let e = String::from_utf8(bellows().args(["validate", "--config"]).arg(&config).output().unwrap().stderr).unwrap();
    assert!(e.contains("v.toml") && e.contains("damage_slope_m"), "{e}");
}
