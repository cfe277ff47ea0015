//! Arguments of the analysis commands (`psd`, `frf`, `align`, `natfreq`, `leq`, `fit airspring`) and
//! their text output; the work is `validate::analyze`.

use std::fmt::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use validate::analyze::{
    self as an, AirspringOptions, AlignOptions, FatigueOptions, LeqOptions, NatfreqOptions, Posture, PsdOptions, Window,
};
use validate::compare::CompareOptions;
use validate::options::FrfOptions;

/// The window and the outputs, shared by the analysis commands.
#[derive(Args, Debug, Clone)]
pub struct WindowArgs {
    #[command(flatten)]
    pub window: Window,
    /// Print the full result as JSON.
    #[arg(long)]
    pub json: bool,
    /// Write SVG plots into this folder.
    #[arg(long, value_name = "DIR")]
    pub plot: Option<PathBuf>,
}

impl WindowArgs {
    fn window(&self) -> Window {
        self.window
    }
}

#[derive(Args, Debug)]
pub struct FatigueArgs {
    /// MCAP recording (decoded channels), CSV/Parquet table with a time_s column, or RPC
    /// III file.
    pub file: PathBuf,
    /// The load, stress or strain signal: name, Message.signal or bus/Message.signal;
    /// for tables the column.
    #[arg(long)]
    pub signal: String,
    #[command(flatten)]
    pub options: FatigueOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Args, Debug)]
pub struct PsdArgs {
    /// MCAP recording (decoded channels) or CSV/Parquet table with a time_s column.
    pub file: PathBuf,
    /// Signal: name, Message.signal or bus/Message.signal; for tables the column.
    #[arg(long)]
    pub signal: String,
    #[command(flatten)]
    pub options: PsdOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Args, Debug)]
pub struct FrfArgs {
    /// MCAP recording (decoded channels), CSV/Parquet table with a time_s column, or RPC
    /// III file.
    pub file: PathBuf,
    /// The excitation (a displacement; a floor's or an axle's acceleration): name,
    /// Message.signal or bus/Message.signal; for tables the column.
    #[arg(long)]
    pub input: String,
    /// The response (the load; the seat's or the body's acceleration).
    #[arg(long)]
    pub output: String,
    #[command(flatten)]
    pub options: FrfOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Args, Debug)]
pub struct AlignArgs {
    /// The reference: MCAP recording or CSV/Parquet table (the result is on its clock).
    pub first: PathBuf,
    /// The record whose clock is measured against the first's.
    pub second: PathBuf,
    /// The signal: name, Message.signal or bus/Message.signal; for tables the column.
    /// Once: the same name in both; twice: the first's, then the second's. The same
    /// motion must be in both (the rig's load cell recorded by the MTS controller and by
    /// the CAN gateway, one body accelerometer on two loggers).
    #[arg(long, required = true, num_args = 1, value_name = "SIGNAL")]
    pub signal: Vec<String>,
    /// Store the map in the second (a recording): from then on every analysis and
    /// export reads its times on the first's clock. The stamps in the file stay as
    /// recorded; the map is a metadata record (`bellows info` shows it).
    #[arg(long)]
    pub write: bool,
    #[command(flatten)]
    pub options: AlignOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Args, Debug)]
pub struct NatfreqArgs {
    /// MCAP recording (decoded channels) or CSV/Parquet table with a time_s column.
    pub file: PathBuf,
    /// The body response (acceleration or displacement). Give it more than once (three
    /// seats, both axles) for the modal identification of several modes at once; the
    /// time-history and spectral methods use the first.
    #[arg(long, required = true)]
    pub signal: Vec<String>,
    /// The excitation below it (axle), for the FRF and an SDOF fit.
    #[arg(long)]
    pub input: Option<String>,
    #[command(flatten)]
    pub options: NatfreqOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Args, Debug)]
pub struct LeqArgs {
    /// MCAP recording (decoded channels) or CSV/Parquet table with a time_s column.
    pub file: PathBuf,
    /// Fore-aft acceleration signal (m/s²).
    #[arg(long)]
    pub x: Option<String>,
    /// Lateral acceleration signal.
    #[arg(long)]
    pub y: Option<String>,
    /// Vertical acceleration signal.
    #[arg(long)]
    pub z: Option<String>,
    #[command(flatten)]
    pub options: LeqOptions,
    /// The floor's vertical acceleration under the seat of --z: SEAT % (ISO 10326-1).
    #[arg(long)]
    pub floor: Option<String>,
    #[command(flatten)]
    pub w: WindowArgs,
}

#[derive(Subcommand, Debug)]
pub enum FitCommand {
    /// Fit air-spring characteristics to MTS rig tests (one file per test), or to a load
    /// table (--table) with height, pressure and load columns.
    Airspring(AirspringArgs),
}

#[derive(Args, Debug)]
pub struct AirspringArgs {
    /// Rig test recordings or tables, one per test; with --table, one load table.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
    /// The file is a load table (height, pressure, load columns), not rig tests.
    #[arg(long)]
    pub table: bool,
    #[command(flatten)]
    pub options: AirspringOptions,
    #[command(flatten)]
    pub w: WindowArgs,
}

fn emit<T: serde::Serialize>(json: bool, value: &T, text: impl FnOnce(&T) -> String) -> Result<ExitCode> {
    if json {
        println!("{}", serde_json::to_string_pretty(value)?);
    } else {
        print!("{}", text(value));
    }
    Ok(ExitCode::SUCCESS)
}

fn signal_line(s: &mut String, sig: &an::Signal, width: usize) {
    let _ = writeln!(
        s,
        "{:<width$}{} [{}], {:.3} Hz, {:.1} s",
        "signal:",
        sig.name,
        sig.unit,
        sig.rate_hz,
        sig.duration_s()
    );
}

fn plots(s: &mut String, p: &[PathBuf]) {
    for p in p {
        let _ = writeln!(s, "plot: {}", p.display());
    }
}

pub fn fatigue(a: FatigueArgs) -> Result<ExitCode> {
    let r = an::fatigue(&an::FatigueConfig {
        file: a.file.into(),
        signal: a.signal,
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        let u = &r.signal.unit;
        signal_line(&mut s, &r.signal, 12);
        let _ = writeln!(
            s,
            "cycles:     {} ({} half cycles), {:?} counting, residue as {:?}",
            r.cycles, r.half_cycles, r.method, r.residue
        );
        let _ = writeln!(s, "max range:  {:.6} {u}", r.max_range);
        let _ =
            writeln!(s, "DEL:        {:.6} {u} range for {:e} cycles (slope {})", r.del_range, r.del_cycles, r.slope_m);
        let _ = writeln!(s, "pseudo-damage: {:.6e} (sum of n S^{})", r.pseudo_damage, r.slope_m);
        if let (Some(d), Some(life)) = (r.damage, r.repeats_to_failure) {
            let _ = writeln!(s, "damage:     {d:.6e} (Miner), the record {life:.4e} times to failure");
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn psd(a: PsdArgs) -> Result<ExitCode> {
    let r = an::psd(&an::PsdConfig {
        file: a.file.into(),
        signal: a.signal,
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        signal_line(&mut s, &r.signal, 12);
        let _ = writeln!(
            s,
            "welch:      {} of {} samples, resolution {:.4} Hz",
            an::segments(r.segments),
            r.segment_len,
            r.resolution_hz
        );
        let _ = writeln!(s, "r.m.s.:     {:.6} {}", r.rms, r.signal.unit);
        if let Some(p) = r.peak {
            let unit = if r.signal.unit.is_empty() { "1" } else { &r.signal.unit };
            let _ = writeln!(s, "peak:       {:.4} Hz ({:.4e} ({unit})²/Hz)", p.freq_hz, p.value);
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn frf(a: FrfArgs) -> Result<ExitCode> {
    let r = validate::frf::frf(&validate::frf::FrfConfig {
        file: a.file.into(),
        input: a.input,
        output: a.output,
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
    })?;
    emit(a.w.json, &r, |r| {
        use validate::frf::FrfKind;
        let mut s = String::new();
        signal_line(&mut s, &r.input, 12);
        signal_line(&mut s, &r.output, 12);
        let _ = writeln!(
            s,
            "welch:      {} of {} samples ({:?}, {} overlap), resolution {:.4} Hz, {:.1} independent averages",
            an::segments(r.segments),
            r.segment_len,
            r.window,
            r.overlap,
            r.resolution_hz,
            r.averages
        );
        let (what, mag, phase) = match r.kind {
            FrfKind::DynamicStiffness => ("dynamic stiffness", "|K*| N/m", "δ °"),
            FrfKind::Transmissibility => ("transmissibility", "|T|", "phase °"),
            FrfKind::Response => ("response", "|H|", "phase °"),
        };
        let est = format!("{:?}", r.estimator).to_uppercase();
        let band = format!("{:.0} % band", r.confidence * 100.0);
        let _ = writeln!(s, "{what} ({est}, {}):", r.unit);
        let _ = writeln!(s, "  {:>8}  {:>12}  {:>23}  {:>8}  {:>6}  {:>6}", "f Hz", mag, band, phase, "±", "γ²");
        let (lo, hi) = (r.freq_hz[0], r.freq_hz[r.freq_hz.len() - 1]);
        for f in [0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0].into_iter().filter(|f| *f >= lo && *f <= hi) {
            let k = r.freq_hz.iter().position(|x| *x >= f).unwrap_or(0);
            let _ = writeln!(
                s,
                "  {:>8.3}  {:>12.5e}  {:>11.4e}-{:<11.4e}  {:>8.2}  {:>6.2}  {:>6.3}",
                r.freq_hz[k],
                r.magnitude[k],
                r.magnitude_low[k],
                r.magnitude_high[k],
                r.phase_deg[k],
                r.phase_band_deg[k],
                r.coherence[k]
            );
        }
        if let Some(m) = &r.modal {
            for (i, mode) in m.modes.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "mode {}:     {:.4} Hz, ζ {:.4} (spread {:.4} Hz, {:.4}; stable over {} orders)",
                    i + 1,
                    mode.natural_freq_hz,
                    mode.damping_ratio,
                    mode.natural_freq_spread_hz,
                    mode.damping_ratio_spread,
                    mode.stable_orders.len()
                );
            }
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn align(a: AlignArgs) -> Result<ExitCode> {
    if a.signal.len() > 2 {
        bail!(
            "--signal is given once (the same name in both) or twice (the first's, then the second's), not {} times",
            a.signal.len()
        );
    }
    let r = an::align(&an::AlignConfig {
        first: a.first.into(),
        second: a.second.into(),
        signal: a.signal[0].clone(),
        second_signal: a.signal.get(1).cloned(),
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
        write: a.write,
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        signal_line(&mut s, &r.first, 10);
        signal_line(&mut s, &r.second, 10);
        let al = &r.alignment;
        let std = |v: f64, unit: &str| if v.is_finite() { format!(" ± {v:.3} {unit}") } else { String::new() };
        let _ = writeln!(
            s,
            "offset:   {:.3} ms{} (the second's clock ahead of the first's at the first's start)",
            al.offset_s * 1e3,
            std(al.offset_std_s * 1e3, "ms")
        );
        let _ = writeln!(
            s,
            "drift:    {:.2} ppm{} (positive: the second's clock runs fast)",
            al.drift_ppm,
            std(al.drift_std_ppm, "ppm")
        );
        let used = al.windows.iter().filter(|w| w.used).count();
        let _ = writeln!(
            s,
            "windows:  {used} of {} used, at {:.1} Hz, r.m.s. about the line {:.3} ms",
            al.windows.len(),
            al.rate_hz,
            al.residual_rms_s * 1e3
        );
        let _ = writeln!(s, "map:      t_first = (t_second - {:.6}) / (1 + {:.3e})", al.offset_s, al.drift_ppm * 1e-6);
        if let Some(m) = &r.written {
            let _ = writeln!(
                s,
                "written:  {} now reads on {}'s clock (offset {:.6} s, drift {:.3} ppm from its stamps)",
                r.second.file.display(),
                m.reference,
                m.offset_s,
                m.drift_ppm
            );
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn natfreq(a: NatfreqArgs) -> Result<ExitCode> {
    let mut signals = a.signal.into_iter();
    let r = an::natfreq(&an::NatfreqConfig {
        file: a.file.into(),
        signal: signals.next().expect("clap requires one --signal"),
        others: signals.collect(),
        input: a.input,
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        signal_line(&mut s, &r.signal, 14);
        match (&r.decay, &r.decay_error) {
            (Some(d), _) => {
                let _ = writeln!(
                    s,
                    "time history: fn {:.4} Hz (damped {:.4} ± {:.4} Hz), ζ {:.4} (δ {:.4}), {} from {:.2} to {:.2} s",
                    d.natural_freq_hz,
                    d.damped_freq_hz,
                    d.damped_freq_std_hz,
                    d.damping_ratio,
                    d.log_decrement,
                    an::cycles(d.cycles),
                    d.start_s,
                    d.end_s
                );
                for w in &d.warnings {
                    let _ = writeln!(s, "  warning: {w}");
                }
            }
            (None, Some(e)) => {
                let _ = writeln!(s, "time history: none ({e})");
            }
            _ => {}
        }
        match (&r.spectral, &r.spectral_error) {
            (Some(m), _) => {
                let _ = writeln!(
                    s,
                    "spectrum:     peak {:.4} Hz (resolution {:.4} Hz, {} segments)",
                    m.peak_freq_hz, m.resolution_hz, m.segments
                );
                if let Some(f) = &m.sdof {
                    let _ = writeln!(
                        s,
                        "SDOF fit:     fn {:.4} ± {:.4} Hz, ζ {:.4} ± {:.4}, R² {:.4} over {:.2}-{:.2} Hz",
                        f.natural_freq_hz,
                        f.natural_freq_se_hz,
                        f.damping_ratio,
                        f.damping_ratio_se,
                        f.r_squared,
                        f.band_hz.0,
                        f.band_hz.1
                    );
                }
                for w in &m.warnings {
                    let _ = writeln!(s, "  warning: {w}");
                }
            }
            (None, Some(e)) => {
                let _ = writeln!(s, "spectrum:     none ({e})");
            }
            _ => {}
        }
        match (&r.modal, &r.modal_error) {
            (Some(m), _) => {
                let _ = writeln!(
                    s,
                    "modal (ERA):  {} from {:.2} to {:.2} s over {} signals, orders up to {}, low-pass {:.1} Hz",
                    an::count(m.modes.len(), "mode"),
                    m.start_s,
                    m.end_s,
                    r.modal_signals.len(),
                    m.max_order,
                    m.lowpass_hz
                );
                let width = r.modal_signals.iter().map(|n| n.chars().count()).max().unwrap_or(0);
                for (k, mode) in m.modes.iter().enumerate() {
                    let _ = writeln!(
                        s,
                        "  mode {}: fn {:.4} ± {:.4} Hz, ζ {:.4} ± {:.4} (stable over {} orders; alone, {:.2} of the decay's energy)",
                        k + 1,
                        mode.natural_freq_hz,
                        mode.natural_freq_se_hz,
                        mode.damping_ratio,
                        mode.damping_ratio_se,
                        mode.stable_orders.len(),
                        mode.energy_share
                    );
                    for (name, e) in r.modal_signals.iter().zip(&mode.shape) {
                        let _ = writeln!(s, "    {name:<width$}  {:>6.3} at {:>+7.1}°", e.amplitude, e.phase_deg);
                    }
                }
                for w in &m.warnings {
                    let _ = writeln!(s, "  warning: {w}");
                }
            }
            (None, Some(e)) => {
                let _ = writeln!(s, "modal (ERA):  none ({e})");
            }
            _ => {}
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn leq(a: LeqArgs) -> Result<ExitCode> {
    let r = an::leq(&an::LeqConfig {
        file: a.file.into(),
        axes: [a.x, a.y, a.z],
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
        floor: a.floor,
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        let w = r.axes.iter().map(|x| x.signal.name.chars().count()).max().unwrap_or(0).max(6);
        let _ = writeln!(
            s,
            "{:<4} {:<w$} {:<3} {:>4} {:>10} {:>8} {:>10} {:>10} {:>6}",
            "axis", "signal", "W", "k", "aw m/s²", "Leq dB", "VDV", "MTVV", "crest"
        );
        for x in &r.axes {
            let _ = writeln!(
                s,
                "{:<4} {:<w$} {:<3} {:>4.1} {:>10.4} {:>8.2} {:>10.4} {:>10.4} {:>6.2}",
                x.axis,
                x.signal.name,
                x.weighting,
                x.k,
                x.aw_m_s2,
                x.leq_db,
                x.vdv_m_s1_75,
                x.mtvv_m_s2,
                x.crest_factor
            );
        }
        let _ = writeln!(
            s,
            "total: av {:.4} m/s², Leq {:.2} dB ({}); comfort: {}",
            r.total_aw_m_s2,
            r.total_leq_db,
            match r.posture {
                Posture::Seated => "seated",
                Posture::Standing => "standing",
            },
            r.comfort.join(" / ")
        );
        if let Some(m) = r.msdv_z_m_s1_5 {
            let _ = writeln!(s, "motion sickness: MSDV_z {m:.4} m/s^1.5 (Wf, ISO 2631-1 Annex D)");
        }
        if let Some(e) = &r.exposure {
            let h = |t: f64| if t.is_finite() { format!("{:.1} h", t / 3600.0) } else { "never".into() };
            let _ = writeln!(
                s,
                "exposure over {:.1} h (2002/44/EC): A(8) {:.3} m/s² ({}), daily VDV {:.2} m/s^1.75 ({}): {}",
                e.exposure_s / 3600.0,
                e.a8_m_s2,
                e.a8_axis,
                e.vdv_m_s1_75,
                e.vdv_axis,
                e.verdict
            );
            let _ = writeln!(
                s,
                "  action value reached after {} (A(8) 0.5 m/s²) or {} (VDV 9.1); limit after {} (A(8) 1.15) or {} (VDV 21)",
                h(e.a8_action_after_s),
                h(e.vdv_action_after_s),
                h(e.a8_limit_after_s),
                h(e.vdv_limit_after_s)
            );
        }
        if let Some(t) = &r.seat {
            let pct = |p: Option<f64>| p.map_or("-".to_string(), |p| format!("{p:.1} %"));
            let _ = writeln!(
                s,
                "SEAT (ISO 10326-1) against {}: {} by VDV, {} by r.m.s. (floor aw {:.4} m/s², VDV {:.4})",
                t.floor.name,
                pct(t.seat_vdv_pct),
                pct(t.seat_rms_pct),
                t.floor_aw_m_s2,
                t.floor_vdv_m_s1_75
            );
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}

pub fn fit(c: FitCommand) -> Result<ExitCode> {
    let FitCommand::Airspring(a) = c;
    if a.table {
        let [file] = a.files.as_slice() else { bail!("--table takes one table file") };
        let r = an::airspring_table(file, a.options.degree)?;
        return emit(a.w.json, &r, |r| {
            let mut s = String::new();
            let read: Vec<String> = r
                .units
                .iter()
                .map(|u| {
                    let load = if u.quantity == "load" && u.unit == "kg" { " of load (× g to N)" } else { "" };
                    format!("{} `{}` in {}{load}", u.quantity, u.column, u.unit)
                })
                .collect();
            let _ = writeln!(s, "read: {}", read.join("; "));
            for w in &r.warnings {
                let _ = writeln!(s, "warning: {w}");
            }
            let _ = writeln!(
                s,
                "effective area fit (degree {}): R² {:.4}, r.m.s. {:.5} m²",
                r.fit.area.coefficients.len() - 1,
                r.fit.area.r_squared,
                r.fit.area.rms_residual
            );
            for &i in &r.fit.flagged_rows {
                let row = r.rows[i];
                let _ = writeln!(
                    s,
                    "flagged row {}: {:.0} mm, {:.2} MPa, {:.0} N ({:+.1} % from the fit), left out of the fit",
                    i + 1,
                    row.height_m * 1e3,
                    row.pressure_pa / 1e6,
                    row.load_n,
                    r.fit.relative_residuals[i] * 100.0
                );
            }
            capacity(&mut s, &r.heights_m, &r.pressures_pa, &r.capacity_kg);
            s
        });
    }
    let r = an::airspring(&an::AirspringConfig {
        files: a.files,
        window: a.w.window(),
        options: a.options,
        plot_dir: a.w.plot.clone(),
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{:<24} {:>10} {:>12} {:>10} {:>12} {:>10}",
            "test", "load R²", "load rms N", "p R²", "p rms Pa", "loop J"
        );
        for e in &r.empirical {
            let _ = writeln!(
                s,
                "{:<24} {:>10.5} {:>12.1} {:>10.5} {:>12.0} {:>10}",
                e.test,
                e.load.r_squared,
                e.load.rms_residual,
                e.pressure.r_squared,
                e.pressure.rms_residual,
                e.loop_area_j.map_or("-".into(), |a| format!("{a:.1}"))
            );
        }
        if let Some(p) = &r.physical {
            let _ = writeln!(
                s,
                "\njoint physical fit over {} points: load r.m.s. {:.1} N, pressure r.m.s. {:.0} Pa",
                p.points, p.load_rms_n, p.pressure_rms_pa
            );
            let width = p.parameters.iter().map(|e| e.name.chars().count()).max().unwrap_or(0);
            for e in &p.parameters {
                let _ = writeln!(s, "  {:<width$} {:>14.6e} ± {:<10.2e} {}", e.name, e.value, e.std_error, e.unit);
            }
            for t in p.tests.iter().filter(|t| t.flagged) {
                let _ = writeln!(
                    s,
                    "  FLAGGED {}: load r.m.s. {:.0} N, pressure r.m.s. {:.0} Pa",
                    t.test, t.load_rms_n, t.pressure_rms_pa
                );
            }
            for w in &p.warnings {
                let _ = writeln!(s, "  warning: {w}");
            }
        }
        if !r.dynamic.is_empty() {
            let _ = writeln!(
                s,
                "\n{:<36} {:>8} {:>8} {:>12} {:>10} {:>8}",
                "dynamic stiffness", "f Hz", "X mm", "|K*| kN/m", "loss °", "η"
            );
            for d in &r.dynamic {
                let _ = writeln!(
                    s,
                    "{:<36} {:>8.3} {:>8.2} {:>12.2} {:>10.2} {:>8.4}",
                    d.test,
                    d.freq_hz,
                    d.amplitude_m * 1e3,
                    d.magnitude_n_m / 1e3,
                    d.loss_angle_deg,
                    d.loss_factor
                );
            }
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        if let Some(c) = &r.characteristics {
            capacity(&mut s, &c.heights_m, &c.pressures_pa, &c.load_kg);
            let _ = writeln!(s, "natural frequency of the carried mass, Hz:");
            for (i, h) in c.heights_m.iter().enumerate() {
                let row: Vec<String> = c.natural_freq_hz[i].iter().map(|f| format!("{f:>8.3}")).collect();
                let _ = writeln!(s, "  {:>6.0} mm {}", h * 1e3, row.join(""));
            }
        }
        plots(&mut s, &r.plots);
        s
    })
}

fn capacity(s: &mut String, heights: &[f64], pressures: &[f64], kg: &[Vec<f64>]) {
    let head: Vec<String> = pressures.iter().map(|p| format!("{:>8.2}", p / 1e6)).collect();
    let _ = writeln!(s, "\nload capacity, kg (Table 1 layout; columns MPa):\n  height   {}", head.join(""));
    for (i, h) in heights.iter().enumerate() {
        let row: Vec<String> = kg[i].iter().map(|v| format!("{v:>8.0}")).collect();
        let _ = writeln!(s, "  {:>6.0} mm{}", h * 1e3, row.join(""));
    }
}

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The measured recording or table (the reference).
    pub measured: PathBuf,
    /// The simulated recording or table (CSV/Parquet from Adams or Simulink: time_s + columns).
    pub simulated: PathBuf,
    /// Signal to compare: name, Message.signal or bus/Message.signal; for tables the column.
    #[arg(long)]
    pub signal: String,
    /// The simulated signal's name, when it differs.
    #[arg(long)]
    pub sim_signal: Option<String>,
    #[command(flatten)]
    pub options: CompareOptions,
    /// Write each plot as PNG too (with --plot).
    #[arg(long)]
    pub png: bool,
    #[command(flatten)]
    pub w: WindowArgs,
}

pub fn compare(a: CompareArgs) -> Result<ExitCode> {
    let r = validate::compare::compare(&validate::compare::CompareConfig {
        measured: a.measured.into(),
        simulated: a.simulated.into(),
        signal: a.signal,
        sim_signal: a.sim_signal,
        window: a.w.window(),
        options: CompareOptions { plot_dir: a.w.plot.clone(), png: a.png, ..a.options },
    })?;
    emit(a.w.json, &r, |r| {
        let mut s = String::new();
        let _ = writeln!(s, "measured:   {} [{}] from {}", r.measured.name, r.measured.unit, r.measured.file.display());
        let _ =
            writeln!(s, "simulated:  {} [{}] from {}", r.simulated.name, r.simulated.unit, r.simulated.file.display());
        let _ = writeln!(
            s,
            "window:     {:.3} to {:.3} s, {} samples at {:.1} Hz",
            r.start_s, r.end_s, r.samples, r.rate_hz
        );
        if let Some(sh) = r.shift_s {
            let _ = writeln!(s, "aligned:    simulation shifted by {:.4} s", sh);
        }
        match &r.iso18571 {
            Some(i) => {
                let _ = writeln!(
                    s,
                    "ISO/TS 18571: R {:.3} ({}) = 0.4 corridor {:.3} + 0.2 phase {:.3} + 0.2 magnitude {:.3} + 0.2 slope {:.3}; shift {} samples at 10 kHz",
                    i.overall, i.grade, i.corridor, i.phase, i.magnitude, i.slope, i.shift_samples
                );
            }
            None => {
                let _ = writeln!(s, "ISO/TS 18571: {}", r.iso18571_note);
            }
        }
        let e = &r.errors;
        let _ = writeln!(
            s,
            "NRMSE {:.4} (fit {:.1} %), correlation {:.4}, max |difference| {:.4}",
            e.nrmse, e.fit_percent, e.correlation, r.max_abs_difference
        );
        let _ = writeln!(
            s,
            "peak: measured {:.4}, simulated {:.4} ({:+.1} %), time error {:+.4} s",
            e.peak_reference,
            e.peak_comparison,
            100.0 * e.peak_error,
            e.peak_time_error_s
        );
        let _ =
            writeln!(s, "Sprague & Geers: M {:+.4}, P {:.4}, C {:.4}", e.sg_magnitude, e.sg_phase, e.sg_comprehensive);
        let _ = writeln!(
            s,
            "Russell: M {:+.4}, P {:.4}, C {:.4}",
            e.russell_magnitude, e.russell_phase, e.russell_comprehensive
        );
        if let Some([a, b, d]) = r.leq_db {
            let _ = writeln!(s, "Leq (Wk): measured {a:.2} dB, simulated {b:.2} dB, difference {d:+.2} dB");
        }
        if let Some([a, b, d]) = r.natural_freq_hz {
            let _ = writeln!(s, "body-mode peak: measured {a:.3} Hz, simulated {b:.3} Hz ({d:+.1} %)");
        }
        if let Some(d) = &r.pseudo_damage {
            let _ = writeln!(
                s,
                "pseudo-damage (m = {}): measured {:.4e} ({:.1} cycles), simulated {:.4e} ({:.1} cycles), ratio {:.4}",
                d.slope_m, d.measured, d.cycles[0], d.simulated, d.cycles[1], d.ratio
            );
        }
        if let Some(d) = &r.decay {
            let _ = writeln!(
                s,
                "free decay: measured fn {:.3} Hz ζ {:.3}, simulated fn {:.3} Hz ζ {:.3} ({:+.1} %, Δζ {:+.3})",
                d.measured.natural_freq_hz,
                d.measured.damping_ratio,
                d.simulated.natural_freq_hz,
                d.simulated.damping_ratio,
                d.natural_freq_deviation_pct,
                d.damping_ratio_difference
            );
        }
        if !r.bands.is_empty() {
            let _ = writeln!(s, "one-third-octave bands, simulated minus measured, dB:");
            for b in &r.bands {
                let _ = writeln!(s, "  {:>7.2} Hz {:>+7.2}", b.centre_hz, b.difference_db);
            }
        }
        for w in &r.warnings {
            let _ = writeln!(s, "warning: {w}");
        }
        plots(&mut s, &r.plots);
        s
    })
}
