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
//!
//! A rig against the road it reproduces: `damage_slope_m = 5` in the pair, and
//! `pseudo_damage_ratio_min = 0.5`, `pseudo_damage_ratio_max = 2.0` in its tolerances.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::analyze::{Signal, Window, checked, load};
use crate::compare::{CompareOptions, CompareReport, compare_signals, value_at};
use crate::external::{self, Columns};
use crate::model::{self, ModelConfig, ModelRun};
use crate::plot::{self, Chart, Line, Scale};
use crate::{Result, ValidateError};

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// A validation config (TOML), as `bellows validate --config` reads it.
pub struct ValidationConfig {
    #[serde(default)]
    /// Title of the report.
    pub title: Option<String>,
    /// Also write every plot as PNG (`plots/pairN/*.png`, bundled font).
    #[serde(default)]
    pub png: bool,
    #[serde(rename = "pair")]
    /// The pairs, `[[pair]]` tables.
    pub pairs: Vec<PairConfig>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
/// One measured signal against one simulated.
pub struct PairConfig {
    /// Name in the report.
    pub name: String,
    /// The measured recording or table (relative to the config).
    pub measured: PathBuf,
    /// A simulated recording or table; with `[pair.columns]`, an external result
    /// (Adams, Simulink) read through that column mapping.
    #[serde(default)]
    pub simulated: Option<PathBuf>,
    #[serde(default)]
    /// Read `simulated` through this column mapping (Adams, Simulink).
    pub columns: Option<Columns>,
    /// Or a built-in model run over the test's input.
    #[serde(default)]
    pub model: Option<ModelConfig>,
    /// The measured signal.
    pub signal: String,
    #[serde(default)]
    /// The simulated signal's name, when it differs.
    pub sim_signal: Option<String>,
    /// Which part (`start_s`, `end_s`, `rate_hz`), as the analyses take it.
    #[serde(flatten)]
    pub window: Window,
    /// How (`align`, `decay_lowpass_hz`), as `bellows compare` takes it.
    #[serde(flatten)]
    pub options: CompareOptions,
    /// Draw the hysteresis loop against this measured signal (an air-spring model
    /// run uses its driving displacement without it).
    #[serde(default)]
    pub hysteresis_x: Option<String>,
    /// Enter the pair in a Cai & Gu table section: `leq` (Table 2) or `max_acc`
    /// (Table 3), at `seat` and `speed_kmh` (default: the model's speed).
    #[serde(default)]
    pub table: Option<TableKind>,
    #[serde(default)]
    /// Seat of the table cell.
    pub seat: Option<String>,
    #[serde(default)]
    /// Speed of the table cell, km/h.
    pub speed_kmh: Option<f64>,
    #[serde(default)]
    /// Metrics to check, with their limits.
    pub tolerances: Tolerances,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
/// A Cai & Gu table section.
pub enum TableKind {
    /// Table 2: Leq per seat and speed.
    Leq,
    /// Table 3: maximum acceleration per seat and speed.
    MaxAcc,
}

#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
/// Limits per metric; a metric given is checked.
pub struct Tolerances {
    /// Least ISO/TS 18571 rating.
    pub iso18571_min: Option<f64>,
    /// Largest NRMSE.
    pub nrmse_max: Option<f64>,
    /// Largest |relative peak error|.
    pub peak_error_max: Option<f64>,
    /// Largest |Leq difference|, dB.
    pub leq_difference_db_max: Option<f64>,
    /// Largest |body-mode peak deviation|, %.
    pub natural_freq_deviation_pct_max: Option<f64>,
    /// Largest Sprague & Geers comprehensive error.
    pub sg_comprehensive_max: Option<f64>,
    /// Free decays (with `decay_lowpass_hz`): |fn deviation|, %, and |Δζ|.
    pub decay_freq_deviation_pct_max: Option<f64>,
    /// Largest |Δζ| of the free decays.
    pub damping_ratio_difference_max: Option<f64>,
    /// Rig against road (with `damage_slope_m`): the least pseudo-damage ratio,
    /// simulated over measured (0.5 is a common limit).
    pub pseudo_damage_ratio_min: Option<f64>,
    /// The largest pseudo-damage ratio (2 is a common limit).
    pub pseudo_damage_ratio_max: Option<f64>,
}

/// One metric against its tolerance.
#[derive(Debug, Clone, Serialize)]
pub struct Check {
    /// The metric.
    pub metric: &'static str,
    /// `None` when the metric could not be computed (a failure).
    pub value: Option<f64>,
    /// The limit, in words.
    pub tolerance: String,
    /// Whether the value is within it.
    pub pass: bool,
}

/// Where a pair's simulated signal came from.
#[derive(Debug, Clone, Serialize)]
#[serde(tag = "source", rename_all = "snake_case")]
pub enum Simulation {
    /// A simulated recording or table.
    File {
        /// The file.
        file: PathBuf,
    },
    /// An Adams or Simulink result through a column mapping.
    External {
        /// The file.
        file: PathBuf,
        /// How it was read.
        columns: Columns,
    },
    /// A built-in model run.
    Model(ModelRun),
}

#[derive(Debug, Clone, Serialize)]
/// One pair's result.
pub struct PairResult {
    /// Its name.
    pub name: String,
    /// Where the simulation came from.
    pub simulation: Simulation,
    /// Every metric.
    pub comparison: CompareReport,
    /// The metrics checked.
    pub checks: Vec<Check>,
    /// Whether every check passed.
    pub pass: bool,
}

#[derive(Debug, Clone, Serialize)]
/// An input file, for traceability.
pub struct InputFile {
    /// Its path.
    pub path: PathBuf,
    /// Its size.
    pub bytes: u64,
    /// SHA-256 of its content.
    pub sha256: String,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows validate` wrote.
pub struct ValidationReport {
    /// Title.
    pub title: String,
    /// The config.
    pub config: PathBuf,
    /// Bellows' name and version.
    pub software: String,
    /// Every input, with its checksum.
    pub inputs: Vec<InputFile>,
    /// Per pair.
    pub pairs: Vec<PairResult>,
    /// The Cai & Gu table sections built from pairs with `table`.
    pub tables: Vec<RideTable>,
    /// Whether every pair passed.
    pub pass: bool,
    /// The files written.
    pub html: PathBuf,
    /// The JSON report.
    pub json: PathBuf,
    /// The Markdown report.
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
    max(
        "decay_freq_deviation_pct",
        r.decay.as_ref().map(|d| d.natural_freq_deviation_pct),
        t.decay_freq_deviation_pct_max,
    );
    max(
        "damping_ratio_difference",
        r.decay.as_ref().map(|d| d.damping_ratio_difference),
        t.damping_ratio_difference_max,
    );
    let ratio = r.pseudo_damage.as_ref().map(|d| d.ratio).filter(|v| v.is_finite());
    match (t.pseudo_damage_ratio_min, t.pseudo_damage_ratio_max) {
        (None, None) => {}
        (lo, hi) => {
            let (lo, hi) = (lo.unwrap_or(0.0), hi.unwrap_or(f64::INFINITY));
            let tolerance = match (t.pseudo_damage_ratio_min, t.pseudo_damage_ratio_max) {
                (Some(_), Some(_)) => format!("{lo} to {hi}"),
                (Some(_), None) => format!("≥ {lo}"),
                _ => format!("≤ {hi}"),
            };
            out.push(Check {
                metric: "pseudo_damage_ratio",
                value: ratio,
                tolerance,
                pass: ratio.is_some_and(|v| (lo..=hi).contains(&v)),
            });
        }
    }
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

fn io(path: &Path, action: &'static str, e: std::io::Error) -> ValidateError {
    ValidateError::io(path, action, e)
}

/// The file's size and SHA-256, read in blocks (a recording may be gigabytes).
fn checksum(path: &Path) -> Result<InputFile> {
    let bytes = std::fs::metadata(path).map_err(|e| io(path, "cannot read", e))?.len();
    Ok(InputFile { path: path.to_path_buf(), bytes, sha256: crate::campaign::sha256_file(path)? })
}

/// Run the validation described by `config_path` and write the report into `out`;
/// `png` writes every plot as PNG too (as `png = true` in the config does).
pub fn run(config_path: &Path, out: &Path, png: bool) -> Result<ValidationReport> {
    let text = std::fs::read_to_string(config_path).map_err(|e| io(config_path, "cannot read", e))?;
    let mut cfg: ValidationConfig = toml::from_str(&text).map_err(|e| ValidateError::Input {
        path: config_path.to_path_buf(),
        message: format!("validation config: {e}"),
    })?;
    cfg.png |= png;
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
        let m = base.join(&p.measured);
        let window = p.window;
        let bad = |message: String| ValidateError::Input {
            path: config_path.to_path_buf(),
            message: format!("pair {} `{}`: {message}", i + 1, p.name),
        };
        if (p.tolerances.pseudo_damage_ratio_min.is_some() || p.tolerances.pseudo_damage_ratio_max.is_some())
            && p.options.damage_slope_m.is_none()
        {
            return Err(bad(
                "a pseudo_damage_ratio tolerance needs the S-N slope it is for: add damage_slope_m (5 for rubber and \
                 steel)"
                    .into(),
            ));
        }
        let mut files = vec![m.clone()];
        let measured = load(&m.clone().into(), &p.signal, &window)?;
        let sim_name = p.sim_signal.as_deref().unwrap_or(&p.signal);
        let (simulated, simulation) = match (&p.simulated, &p.model) {
            (Some(_), Some(_)) => return Err(bad("give `simulated` or [pair.model], not both".into())),
            (None, None) => return Err(bad("give `simulated` (a file) or [pair.model] (a built-in model run)".into())),
            (Some(f), None) => {
                let f = base.join(f);
                files.push(f.clone());
                match &p.columns {
                    Some(c) => (
                        checked(&f, external::read(&f, c)?, &window)?,
                        Simulation::External { file: f, columns: c.clone() },
                    ),
                    None => (load(&f.clone().into(), sim_name, &window)?, Simulation::File { file: f }),
                }
            }
            (None, Some(model)) => {
                if p.columns.is_some() {
                    return Err(bad("[pair.columns] maps a `simulated` file; a model run needs none".into()));
                }
                let end_s = measured.start_s + measured.duration_s();
                let (outputs, run) = model::run(model, config_path, &m, &window, end_s)?;
                files.extend(model_files(model, base));
                (model::pick(outputs, sim_name, &run, config_path)?, Simulation::Model(run))
            }
        };
        for f in &files {
            if !inputs.iter().any(|x| &x.path == f) {
                inputs.push(checksum(f)?);
            }
        }
        let dir = plots.join(format!("pair{}", i + 1));
        let options = CompareOptions { plot_dir: Some(dir.clone()), png: cfg.png, ..p.options.clone() };
        let x = match (&p.hysteresis_x, &simulation) {
            (Some(name), _) => Some(load(&m.clone().into(), name, &window)?),
            (None, Simulation::Model(run)) => run.driving.clone(),
            _ => None,
        };
        let mut comparison = compare_signals(measured, simulated, &options)?;
        if let Some(x) = x {
            comparison.plots.push(hysteresis(&comparison, &x, &dir, cfg.png)?);
        }
        let checks = checks(&comparison, &p.tolerances);
        let pass = checks.iter().all(|c| c.pass);
        pairs.push(PairResult { name: p.name.clone(), simulation, comparison, checks, pass });
    }
    let tables = ride_tables(&cfg, &pairs, config_path)?;
    let pass = pairs.iter().all(|p| p.pass);
    let report = ValidationReport {
        title: cfg.title.clone().unwrap_or_else(|| "Validation".into()),
        config: config_path.to_path_buf(),
        software: format!("bellows {}", env!("CARGO_PKG_VERSION")),
        inputs,
        pairs,
        tables,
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

/// Files a model run reads besides the measurement (for the checksums).
fn model_files(model: &ModelConfig, base: &Path) -> Vec<PathBuf> {
    match model {
        ModelConfig::HalfCar(d) | ModelConfig::QuarterCar(d) | ModelConfig::Tandem(d) => {
            d.road_profile.iter().map(|p| base.join(p)).collect()
        }
        ModelConfig::AirSpring(r) => r.fit.iter().map(|p| base.join(p)).collect(),
    }
}

/// Measured and simulated signal against `x` (the displacement) over the compared
/// window: the hysteresis loops.
fn hysteresis(c: &CompareReport, x: &Signal, dir: &Path, png: bool) -> Result<PathBuf> {
    let n = c.samples;
    let t = |k: usize| c.start_s + k as f64 / c.rate_hz;
    // Displacements in mm, as rig engineers read them.
    let (scale, x_unit) = if x.unit == "m" { (1e3, "mm") } else { (1.0, x.unit.as_str()) };
    let xs: Vec<f64> = (0..n).map(|k| scale * value_at(x, t(k))).collect();
    let ms: Vec<f64> = (0..n).map(|k| value_at(&c.measured, t(k))).collect();
    let ss: Vec<f64> = (0..n).map(|k| value_at(&c.simulated, t(k) + c.shift_s.unwrap_or(0.0))).collect();
    std::fs::create_dir_all(dir).map_err(|e| io(dir, "cannot create", e))?;
    let path = dir.join("hysteresis.svg");
    let title = format!("{} against {}: measured and simulated loops", c.measured.name, x.name);
    let y = format!("{} [{}]", c.measured.name, c.measured.unit);
    let x_label = format!("{} [{x_unit}]", x.name);
    plot::draw_with_png(
        &path,
        &Chart {
            title: &title,
            x_label: &x_label,
            y_label: &y,
            lines: vec![Line { label: "measured", x: &xs, y: &ms }, Line { label: "simulated", x: &xs, y: &ss }],
            scale: Scale::Linear,
            points: vec![],
        },
        png,
    )?;
    Ok(path)
}

/// One cell of a Cai & Gu table: experiment against simulation.
#[derive(Debug, Clone, Serialize)]
pub struct TableCell {
    /// Experiment's value.
    pub measured: f64,
    /// Simulation's value.
    pub simulated: f64,
    /// dB for levels, % for accelerations.
    pub difference: f64,
}

/// A Cai & Gu table section: rows are seats, columns speeds.
#[derive(Debug, Clone, Serialize)]
pub struct RideTable {
    /// Which table.
    pub kind: TableKind,
    /// Its title.
    pub title: String,
    /// Unit of the values.
    pub unit: &'static str,
    /// Unit of the differences.
    pub difference_unit: &'static str,
    /// Speeds, the columns, km/h.
    pub speeds_kmh: Vec<f64>,
    /// Seats, the rows.
    pub seats: Vec<String>,
    /// `cells[seat][speed]`.
    pub cells: Vec<Vec<Option<TableCell>>>,
}

fn ride_tables(cfg: &ValidationConfig, pairs: &[PairResult], config: &Path) -> Result<Vec<RideTable>> {
    let mut out = Vec::new();
    for kind in [TableKind::Leq, TableKind::MaxAcc] {
        let mut entries = Vec::new();
        for (p, r) in cfg.pairs.iter().zip(pairs) {
            if p.table != Some(kind) {
                continue;
            }
            let bad = |m: &str| ValidateError::Input {
                path: config.to_path_buf(),
                message: format!("pair `{}` is in a table: {m}", p.name),
            };
            let seat = p.seat.clone().ok_or_else(|| bad("give its `seat`"))?;
            let model_speed = match &r.simulation {
                Simulation::Model(run) => run.speed_kmh,
                _ => None,
            };
            let speed = p.speed_kmh.or(model_speed).ok_or_else(|| bad("give its `speed_kmh`"))?;
            let cell = match kind {
                TableKind::Leq => {
                    let [a, b, d] =
                        r.comparison.leq_db.ok_or_else(|| bad("no Leq: the signal is not an acceleration in m/s^2"))?;
                    TableCell { measured: a, simulated: b, difference: d }
                }
                TableKind::MaxAcc => {
                    let e = &r.comparison.errors;
                    TableCell {
                        measured: e.peak_reference,
                        simulated: e.peak_comparison,
                        difference: 100.0 * e.peak_error,
                    }
                }
            };
            entries.push((seat, speed, cell));
        }
        if entries.is_empty() {
            continue;
        }
        let mut seats: Vec<String> = Vec::new();
        let mut speeds: Vec<f64> = Vec::new();
        for (seat, speed, _) in &entries {
            if !seats.contains(seat) {
                seats.push(seat.clone());
            }
            if !speeds.contains(speed) {
                speeds.push(*speed);
            }
        }
        speeds.sort_by(f64::total_cmp);
        let mut cells = vec![vec![None; speeds.len()]; seats.len()];
        for (seat, speed, cell) in entries {
            let (i, j) = (
                seats.iter().position(|s| *s == seat).expect("listed"),
                speeds.iter().position(|v| *v == speed).expect("listed"),
            );
            cells[i][j] = Some(cell);
        }
        let (title, unit, difference_unit) = match kind {
            TableKind::Leq => ("Weighted level Leq per seat and speed (Cai & Gu Table 2 layout)", "dB", "dB"),
            TableKind::MaxAcc => {
                ("Maximum acceleration per seat and speed, pulse road (Cai & Gu Table 3 layout)", "m/s²", "%")
            }
        };
        out.push(RideTable { kind, title: title.into(), unit, difference_unit, speeds_kmh: speeds, seats, cells });
    }
    Ok(out)
}

/// The table's cells as text: `measured / simulated (difference)`.
fn table_rows(t: &RideTable) -> (Vec<String>, Vec<Vec<String>>) {
    let head = t.speeds_kmh.iter().map(|v| format!("{v} km/h")).collect();
    let rows = t
        .seats
        .iter()
        .zip(&t.cells)
        .map(|(seat, row)| {
            std::iter::once(seat.clone())
                .chain(row.iter().map(|c| match c {
                    Some(c) => {
                        format!("{:.2} / {:.2} ({:+.2} {})", c.measured, c.simulated, c.difference, t.difference_unit)
                    }
                    None => "-".into(),
                }))
                .collect()
        })
        .collect();
    (head, rows)
}

fn simulation_text(s: &Simulation) -> String {
    match s {
        Simulation::File { file } => format!("simulated file {}", file.display()),
        Simulation::External { file, columns } => format!(
            "external result {} (time column `{}` × {} + {} s, value column `{}` × {} + {} {})",
            file.display(),
            columns.time,
            columns.time_scale,
            columns.time_offset_s,
            columns.value,
            columns.scale,
            columns.offset,
            columns.unit
        ),
        Simulation::Model(r) => {
            format!("built-in {} model: {}; parameters from {}", r.kind, r.input, r.parameters_from)
        }
    }
}

fn verdict(pass: bool) -> &'static str {
    if pass { "PASS" } else { "FAIL" }
}

use crate::number::optional as fmt_value;

fn html(r: &ValidationReport) -> Result<String> {
    use crate::html::{inline_svg, verdict as mark};
    // Plots are inlined: read them before templating, so a read error is an error.
    let mut svgs: Vec<Vec<String>> = Vec::new();
    for p in &r.pairs {
        let mut v = Vec::new();
        for plot in &p.comparison.plots {
            v.push(std::fs::read_to_string(plot).map_err(|e| io(plot, "cannot read", e))?);
        }
        svgs.push(v);
    }
    let body = maud::html! {
        h1 { (r.title) }
        p { "Overall: " (mark(r.pass)) " (" (r.pairs.len()) " pair(s)). " (r.software) "; config " (r.config.display().to_string()) "." }
        @for (p, plots) in r.pairs.iter().zip(&svgs) {
            @let c = &p.comparison;
            h2 { (p.name) " " (mark(p.pass)) }
            p { (format!(
                "Measured {} from {}; simulated {} from {}; {:.3} to {:.3} s, {} samples at {:.1} Hz{}.",
                c.measured.name,
                c.measured.file.display(),
                c.simulated.name,
                c.simulated.file.display(),
                c.start_s,
                c.end_s,
                c.samples,
                c.rate_hz,
                c.shift_s.map_or(String::new(), |s| format!(", simulation shifted by {s:.4} s"))
            )) }
            p { "Simulation: " (simulation_text(&p.simulation)) "." }
            @if let Simulation::Model(run) = &p.simulation {
                details { summary { "model parameters" } pre { (serde_json::to_string_pretty(&run.parameters).expect("plain data")) } }
            }
            @for w in &c.warnings { p.fail { "Warning: " (w) } }
            table {
                tr { th { "metric" } th { "value" } th { "tolerance" } th { "result" } }
                @for k in &p.checks {
                    tr { td { (k.metric) } td.num { (fmt_value(k.value)) } td { (k.tolerance) } td { (mark(k.pass)) } }
                }
            }
            @match &c.iso18571 {
                Some(i) => p { (format!(
                    "ISO/TS 18571: R = {:.3} ({}): corridor {:.3}, phase {:.3}, magnitude {:.3}, slope {:.3}. {}.",
                    i.overall, i.grade, i.corridor, i.phase, i.magnitude, i.slope, c.iso18571_note
                )) },
                None => p { "ISO/TS 18571: " (c.iso18571_note) "." },
            }
            @let e = &c.errors;
            p { (format!(
                "NRMSE {:.4} (fit {:.1} %), correlation {:.4}, peak error {:+.1} %, peak time error {:+.4} s, Sprague & \
                 Geers M {:+.4} P {:.4} C {:.4}, Russell C {:.4}.",
                e.nrmse,
                e.fit_percent,
                e.correlation,
                100.0 * e.peak_error,
                e.peak_time_error_s,
                e.sg_magnitude,
                e.sg_phase,
                e.sg_comprehensive,
                e.russell_comprehensive
            )) }
            @if let Some(d) = &c.decay {
                p { (format!(
                    "Free decay (low-pass {:.1} Hz): measured fn {:.3} Hz, ζ {:.3} ({}); simulated fn {:.3} Hz, ζ {:.3} \
                     ({}); deviation {:+.1} %, Δζ {:+.3}.",
                    d.lowpass_hz,
                    d.measured.natural_freq_hz,
                    d.measured.damping_ratio,
                    crate::analyze::cycles(d.measured.cycles),
                    d.simulated.natural_freq_hz,
                    d.simulated.damping_ratio,
                    crate::analyze::cycles(d.simulated.cycles),
                    d.natural_freq_deviation_pct,
                    d.damping_ratio_difference
                )) }
            }
            @for svg in plots { div { (inline_svg(svg)) } }
        }
        @for t in &r.tables {
            @let (head, rows) = table_rows(t);
            h2 { (t.title) }
            p { "Each cell: experiment / simulation (" (t.unit) "; difference in " (t.difference_unit) ")." }
            table {
                tr { th { "seat" } @for h in &head { th { (h) } } }
                @for row in &rows { tr { @for cell in row { td { (cell) } } } }
            }
        }
        h2 { "Inputs" }
        table {
            tr { th { "file" } th { "bytes" } th { "SHA-256" } }
            @for f in &r.inputs { tr { td { (f.path.display().to_string()) } td.num { (f.bytes) } td { code { (f.sha256) } } } }
        }
    };
    Ok(crate::html::page(&r.title, body))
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
        let _ = writeln!(m, "\nSimulation: {}.", simulation_text(&p.simulation).replace('|', "\\|"));
    }
    for t in &r.tables {
        let (head, rows) = table_rows(t);
        let _ = write!(
            m,
            "\n## {}\n\nExperiment / simulation ({}; difference in {}).\n\n| seat | {} |\n|---|{}\n",
            t.title,
            t.unit,
            t.difference_unit,
            head.join(" | "),
            "---|".repeat(head.len())
        );
        for row in rows {
            let _ = writeln!(m, "| {} |", row.join(" | "));
        }
    }
    let _ = write!(m, "\n## Inputs\n\n| file | SHA-256 |\n|---|---|\n");
    for f in &r.inputs {
        let _ = writeln!(m, "| {} | `{}` |", f.path.display(), f.sha256);
    }
    m
}
