//! `bellows validate` on the simulator's data: the model with the parameters that made
//! the "measurement" passes; the same model with a 30 % higher spring rate fails, and
//! the report says which metrics failed. The report files are checked for what a
//! reader needs (verdicts, inline plots, input checksums).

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
