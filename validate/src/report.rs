//! `bellows validate --config validation.toml -o DIR`: pairs of measured and simulated
//! signals scored by `compare`, each metric checked against its tolerance, written as
//! a self-contained HTML report (plots inline as SVG), JSON and Markdown.
//!
//! ```toml
//! title = "Bus on class B road, model v3"
//!
//! [[pair]]
//! name = "front seat, bump at 40 km/h"
//! measured = "bump_measured.mcap"     # paths relative to this file
//! simulated = "bump_adams.csv"
//! signal = "seat_front_z_m_s2"
//! sim_signal = "seat_z"               # optional
//! start_s = 1.5                       # optional window
//! end_s = 3.0
//! [pair.tolerances]                   # any subset; each listed metric is checked
//! iso18571_min = 0.8
//! nrmse_max = 0.3
//! peak_error_max = 0.1                # |relative|
//! leq_difference_db_max = 1.0         # |dB|
//! natural_freq_deviation_pct_max = 5.0
//! sg_comprehensive_max = 0.2
//! ```

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use crate::analyze::Window;
use crate::compare::{CompareConfig, CompareReport, compare};
use crate::{Result, ValidateError};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ValidationConfig {
    #[serde(default)]
    pub title: Option<String>,
    #[serde(rename = "pair")]
    pub pairs: Vec<PairConfig>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairConfig {
    pub name: String,
    pub measured: PathBuf,
    pub simulated: PathBuf,
    pub signal: String,
    #[serde(default)]
    pub sim_signal: Option<String>,
    #[serde(default)]
    pub start_s: Option<f64>,
    #[serde(default)]
    pub end_s: Option<f64>,
    #[serde(default)]
    pub align: bool,
    #[serde(default)]
    pub tolerances: Tolerances,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerances {
    pub iso18571_min: Option<f64>,
    pub nrmse_max: Option<f64>,
    pub peak_error_max: Option<f64>,
    pub leq_difference_db_max: Option<f64>,
    pub natural_freq_deviation_pct_max: Option<f64>,
    pub sg_comprehensive_max: Option<f64>,
}

/// One metric against its tolerance.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    pub metric: &'static str,
    /// `None` when the metric could not be computed (a failure).
    pub value: Option<f64>,
    pub tolerance: String,
    pub pass: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct PairResult {
    pub name: String,
    pub comparison: CompareReport,
    pub checks: Vec<Check>,
    pub pass: bool,
}

#[derive(Debug, Clone, Serialize)]
pub struct InputFile {
    pub path: PathBuf,
    pub bytes: u64,
    pub sha256: String,
}

#[derive(Debug, Clone, Serialize)]
pub struct ValidationReport {
    pub title: String,
    pub config: PathBuf,
    pub software: String,
    pub inputs: Vec<InputFile>,
    pub pairs: Vec<PairResult>,
    pub pass: bool,
    /// The files written.
    pub html: PathBuf,
    pub json: PathBuf,
    pub markdown: PathBuf,
}

fn checks(r: &CompareReport, t: &Tolerances) -> Vec<Check> {
    let mut out = Vec::new();
    let mut max = |metric: &'static str, value: Option<f64>, tol: Option<f64>| {
        if let Some(tol) = tol {
            out.push(Check {
                metric,
                value,
                tolerance: format!("≤ {tol}"),
                pass: value.is_some_and(|v| v.abs() <= tol),
            });
        }
    };
    max("nrmse", Some(r.errors.nrmse), t.nrmse_max);
    max("peak_error", Some(r.errors.peak_error), t.peak_error_max);
    max("leq_difference_db", r.leq_db.map(|l| l[2]), t.leq_difference_db_max);
    max("natural_freq_deviation_pct", r.natural_freq_hz.map(|f| f[2]), t.natural_freq_deviation_pct_max);
    max("sg_comprehensive", Some(r.errors.sg_comprehensive), t.sg_comprehensive_max);
    if let Some(tol) = t.iso18571_min {
        let value = r.iso18571.as_ref().map(|i| i.overall);
        out.push(Check {
            metric: "iso18571_overall",
            value,
            tolerance: format!("≥ {tol}"),
            pass: value.is_some_and(|v| v >= tol),
        });
    }
    out
}

fn io(path: &Path, action: &'static str, e: impl std::fmt::Display) -> ValidateError {
    ValidateError::Io { path: path.to_path_buf(), action, message: e.to_string() }
}

fn checksum(path: &Path) -> Result<InputFile> {
    let bytes = std::fs::read(path).map_err(|e| io(path, "cannot read", e))?;
    let digest = Sha256::digest(&bytes);
    let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
    Ok(InputFile { path: path.to_path_buf(), bytes: bytes.len() as u64, sha256 })
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// Run the validation described by `config_path` and write the report into `out`.
pub fn run(config_path: &Path, out: &Path) -> Result<ValidationReport> {
    let text = std::fs::read_to_string(config_path).map_err(|e| io(config_path, "cannot read", e))?;
    let cfg: ValidationConfig = toml::from_str(&text).map_err(|e| ValidateError::Input {
        path: config_path.to_path_buf(),
        message: format!("validation config: {e}"),
    })?;
    if cfg.pairs.is_empty() {
        return Err(ValidateError::Input {
            path: config_path.to_path_buf(),
            message: "no [[pair]] to compare; see docs/ANALYSIS.md for the format".into(),
        });
    }
    let base = config_path.parent().unwrap_or(Path::new("."));
    let plots = out.join("plots");
    std::fs::create_dir_all(&plots).map_err(|e| io(&plots, "cannot create", e))?;
    let mut pairs = Vec::new();
    let mut inputs: Vec<InputFile> = Vec::new();
    for (i, p) in cfg.pairs.iter().enumerate() {
        let (m, s) = (base.join(&p.measured), base.join(&p.simulated));
        for f in [&m, &s] {
            if !inputs.iter().any(|x| &x.path == f) {
                inputs.push(checksum(f)?);
            }
        }
        let dir = plots.join(format!("pair{}", i + 1));
        let comparison = compare(&CompareConfig {
            measured: m,
            simulated: s,
            signal: p.signal.clone(),
            sim_signal: p.sim_signal.clone(),
            window: Window { start_s: p.start_s, end_s: p.end_s, rate_hz: None },
            align: p.align,
            plot_dir: Some(dir),
        })?;
        let checks = checks(&comparison, &p.tolerances);
        let pass = checks.iter().all(|c| c.pass);
        pairs.push(PairResult { name: p.name.clone(), comparison, checks, pass });
    }
    let pass = pairs.iter().all(|p| p.pass);
    let report = ValidationReport {
        title: cfg.title.clone().unwrap_or_else(|| "Validation".into()),
        config: config_path.to_path_buf(),
        software: format!("bellows {}", env!("CARGO_PKG_VERSION")),
        inputs,
        pairs,
        pass,
        html: out.join("report.html"),
        json: out.join("report.json"),
        markdown: out.join("report.md"),
    };
    std::fs::write(&report.html, html(&report)?).map_err(|e| io(&report.html, "cannot write", e))?;
    std::fs::write(&report.markdown, markdown(&report)).map_err(|e| io(&report.markdown, "cannot write", e))?;
    let json = serde_json::to_string_pretty(&report).expect("plain data");
    std::fs::write(&report.json, json).map_err(|e| io(&report.json, "cannot write", e))?;
    Ok(report)
}

fn verdict(pass: bool) -> &'static str {
    if pass { "PASS" } else { "FAIL" }
}

fn fmt_value(v: Option<f64>) -> String {
    v.map_or("not computed".into(), |v| format!("{v:.4}"))
}

fn html(r: &ValidationReport) -> Result<String> {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{t}</title><style>\
         body{{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px}}\
         th{{background:#eee}}.pass{{color:#060;font-weight:bold}}.fail{{color:#b00;font-weight:bold}}\
         svg{{max-width:100%;height:auto}}</style></head><body><h1>{t}</h1>\
         <p>Overall: <span class=\"{c}\">{v}</span> ({n} pair(s)). {sw}; config {cfg}.</p>",
        t = esc(&r.title),
        c = verdict(r.pass).to_lowercase(),
        v = verdict(r.pass),
        n = r.pairs.len(),
        sw = esc(&r.software),
        cfg = esc(&r.config.display().to_string()),
    );
    for p in &r.pairs {
        let c = &p.comparison;
        let _ = write!(
            h,
            "<h2>{} <span class=\"{}\">{}</span></h2><p>Measured {} from {}; simulated {} from {}; {:.3} to {:.3} s, {} \
             samples at {:.1} Hz{}.</p><table><tr><th>metric</th><th>value</th><th>tolerance</th><th>result</th></tr>",
            esc(&p.name),
            verdict(p.pass).to_lowercase(),
            verdict(p.pass),
            esc(&c.measured.name),
            esc(&c.measured.file.display().to_string()),
            esc(&c.simulated.name),
            esc(&c.simulated.file.display().to_string()),
            c.start_s,
            c.end_s,
            c.samples,
            c.rate_hz,
            c.shift_s.map_or(String::new(), |s| format!(", simulation shifted by {s:.4} s"))
        );
        for k in &p.checks {
            let _ = write!(
                h,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td class=\"{}\">{}</td></tr>",
                k.metric,
                fmt_value(k.value),
                esc(&k.tolerance),
                verdict(k.pass).to_lowercase(),
                verdict(k.pass)
            );
        }
        let _ = write!(h, "</table>");
        match &c.iso18571 {
            Some(i) => {
                let _ = write!(
                    h,
                    "<p>ISO/TS 18571: R = {:.3} ({}): corridor {:.3}, phase {:.3}, magnitude {:.3}, slope {:.3}. {}.</p>",
                    i.overall,
                    i.grade,
                    i.corridor,
                    i.phase,
                    i.magnitude,
                    i.slope,
                    esc(&c.iso18571_note)
                );
            }
            None => {
                let _ = write!(h, "<p>ISO/TS 18571: {}.</p>", esc(&c.iso18571_note));
            }
        }
        let e = &c.errors;
        let _ = write!(
            h,
            "<p>NRMSE {:.4} (fit {:.1} %), correlation {:.4}, peak error {:+.1} %, peak time error {:+.4} s, Sprague &amp; \
             Geers M {:+.4} P {:.4} C {:.4}, Russell C {:.4}.</p>",
            e.nrmse,
            e.fit_percent,
            e.correlation,
            100.0 * e.peak_error,
            e.peak_time_error_s,
            e.sg_magnitude,
            e.sg_phase,
            e.sg_comprehensive,
            e.russell_comprehensive
        );
        for plot in &c.plots {
            let svg = std::fs::read_to_string(plot).map_err(|e| io(plot, "cannot read", e))?;
            let body = svg.find("<svg").map_or(svg.as_str(), |i| &svg[i..]);
            let _ = write!(h, "<div>{body}</div>");
        }
    }
    let _ = write!(h, "<h2>Inputs</h2><table><tr><th>file</th><th>bytes</th><th>SHA-256</th></tr>");
    for f in &r.inputs {
        let _ = write!(
            h,
            "<tr><td>{}</td><td>{}</td><td><code>{}</code></td></tr>",
            esc(&f.path.display().to_string()),
            f.bytes,
            f.sha256
        );
    }
    let _ = write!(h, "</table></body></html>");
    Ok(h)
}

fn markdown(r: &ValidationReport) -> String {
    let mut m = format!("# {}\n\nOverall: **{}** ({}).\n", r.title, verdict(r.pass), r.software);
    for p in &r.pairs {
        let _ = write!(
            m,
            "\n## {}: {}\n\n| metric | value | tolerance | result |\n|---|---|---|---|\n",
            p.name,
            verdict(p.pass)
        );
        for k in &p.checks {
            let _ = writeln!(m, "| {} | {} | {} | {} |", k.metric, fmt_value(k.value), k.tolerance, verdict(k.pass));
        }
    }
    let _ = write!(m, "\n## Inputs\n\n| file | SHA-256 |\n|---|---|\n");
    for f in &r.inputs {
        let _ = writeln!(m, "| {} | `{}` |", f.path.display(), f.sha256);
    }
    m
}
