//! `bellows compare`: one measured signal against one simulated signal, every metric.
//!
//! The pair is compared over the overlap of their time ranges, on the measured
//! signal's time base (the simulated one linearly interpolated onto it). ISO/TS 18571
//! is computed on both resampled to 10 kHz, as the standard assumes; its time warping
//! grows with the square of the window, so windows longer than 10 s at 10 kHz are
//! refused for it (the spectral and statistical metrics are given for any length). An optional
//! time shift by cross-correlation is off by default, since ISO 18571's phase score
//! exists to measure it.

use std::path::{Path, PathBuf};

use identify::natfreq::{self, Decay, DecayOptions};
use identify::spectral::{self, Welch};
use identify::weighting::{Filter, Weighting};
use serde::Serialize;

use crate::analyze::{Signal, Window, load};
use crate::metrics::{self, Errors, Iso18571, Iso18571Params};
pub use crate::options::CompareOptions;
use crate::plot::{self, Chart, Line, Scale};
use crate::{Result, ValidateError};
use export::input::Source;

/// The rate ISO/TS 18571 assumes, Hz.
pub const ISO18571_RATE_HZ: f64 = 10_000.0;
/// The most samples (at 10 kHz) the ISO rating is computed for: 10 s. The time
/// warping's band is 0.2 N² cells (2e9 at 10 s); its memory stays near √N rows
/// (`metrics::dtw`), its time grows with N².
pub const ISO18571_MAX_SAMPLES: usize = 100_001;

#[derive(Debug, Clone)]
/// What `bellows compare` compares.
pub struct CompareConfig {
    /// The measured recording or table (the reference).
    pub measured: Source,
    /// The simulated recording or table.
    pub simulated: Source,
    /// The signal.
    pub signal: String,
    /// The simulated signal's name, when it differs.
    pub sim_signal: Option<String>,
    /// Which part.
    pub window: Window,
    /// How.
    pub options: CompareOptions,
}

/// Natural frequency and damping of both free decays.
#[derive(Debug, Clone, Serialize)]
pub struct DecayComparison {
    /// Low-pass corner used, Hz.
    pub lowpass_hz: f64,
    /// The measured decay.
    pub measured: Decay,
    /// The simulated decay.
    pub simulated: Decay,
    /// simulated / measured − 1, %.
    pub natural_freq_deviation_pct: f64,
    /// simulated − measured.
    pub damping_ratio_difference: f64,
}

/// Rig against road: the rainflow pseudo-damage of both signals (ASTM E1049-85, the
/// residue as half cycles) over the compared window, each on its own samples.
#[derive(Debug, Clone, Serialize)]
pub struct PseudoDamage {
    /// The S-N slope m.
    pub slope_m: f64,
    /// Σ n·S^m of the measured signal (the road), in its SI unit to the m.
    pub measured: f64,
    /// Σ n·S^m of the simulated signal (the rig).
    pub simulated: f64,
    /// simulated / measured: 1 when the rig damages the part as the road does.
    pub ratio: f64,
    /// Cycles counted in each (measured, simulated).
    pub cycles: [f64; 2],
}

/// One one-third-octave band of both spectra.
#[derive(Debug, Clone, Serialize)]
pub struct BandLevel {
    /// Band centre, Hz.
    pub centre_hz: f64,
    /// Band power in dB re (1e-6 unit)² (for accelerations in m/s², the Leq reference).
    pub measured_db: f64,
    /// Simulated band power, dB.
    pub simulated_db: f64,
    /// Simulated minus measured, dB.
    pub difference_db: f64,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows compare` found.
pub struct CompareReport {
    /// The measured signal.
    pub measured: Signal,
    /// The simulated signal.
    pub simulated: Signal,
    /// The compared window, s since the measured recording's start.
    pub start_s: f64,
    /// End of the overlap, s.
    pub end_s: f64,
    /// Rate both were resampled to, Hz.
    pub rate_hz: f64,
    /// Samples compared.
    pub samples: usize,
    /// Applied shift of the simulation, s (only with `align`).
    pub shift_s: Option<f64>,
    /// The classic error measures.
    pub errors: Errors,
    /// Largest |measured − simulated|.
    pub max_abs_difference: f64,
    /// ISO/TS 18571 rating, when computed.
    pub iso18571: Option<Iso18571>,
    /// What was done for ISO 18571, or why it was not computed.
    pub iso18571_note: String,
    /// Wk-weighted Leq of each and the difference (accelerations in m/s² only).
    pub leq_db: Option<[f64; 3]>,
    /// Spectral peak between 0.5 and 3 Hz of each and the deviation, % (records of
    /// 10 s or more).
    pub natural_freq_hz: Option<[f64; 3]>,
    /// With `decay_lowpass_hz`: both decays (or, in `warnings`, why not).
    pub decay: Option<DecayComparison>,
    /// With `damage_slope_m`: both signals' pseudo-damage and their ratio.
    pub pseudo_damage: Option<PseudoDamage>,
    /// One-third-octave band levels.
    pub bands: Vec<BandLevel>,
    /// What to be careful about.
    pub warnings: Vec<String>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
}

/// `sig` at time `t` (s since its recording's start), linearly interpolated (held
/// at the ends).
pub fn value_at(sig: &Signal, t: f64) -> f64 {
    let u = (t - sig.start_s) * sig.rate_hz;
    let i = (u.floor().max(0.0) as usize).min(sig.samples.saturating_sub(2));
    let f = (u - i as f64).clamp(0.0, 1.0);
    sig.values[i] * (1.0 - f) + sig.values[(i + 1).min(sig.samples - 1)] * f
}

fn resample(sig: &Signal, start: f64, rate: f64, n: usize, shift: f64) -> Vec<f64> {
    (0..n).map(|k| value_at(sig, start + k as f64 / rate + shift)).collect()
}

/// Read both signals and compare them.
pub fn compare(c: &CompareConfig) -> Result<CompareReport> {
    let m = load(&c.measured, &c.signal, &c.window)?;
    let s = load(&c.simulated, c.sim_signal.as_deref().unwrap_or(&c.signal), &c.window)?;
    compare_signals(m, s, &c.options)
}

/// `sig` in SI (see [`crate::analyze::to_si`]), with the note in `warnings`.
fn in_si(sig: Signal, warnings: &mut Vec<String>) -> Signal {
    let (sig, note) = crate::analyze::to_si(sig);
    warnings.extend(note);
    sig
}

fn mkdir(dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| ValidateError::io(dir, "cannot create", e))
}

/// Compare two signals already read and checked: `s` is compared with `m` over the
/// overlap of their time ranges (s since each recording's start).
pub fn compare_signals(m: Signal, s: Signal, c: &CompareOptions) -> Result<CompareReport> {
    // What reading them found (a damaged file, a unit converted), then both in SI
    // (for signals read by other means), so that a measurement in g compares with a
    // simulation in m/s².
    let mut warnings: Vec<String> = m.warnings.iter().chain(&s.warnings).cloned().collect();
    let (m, s) = (in_si(m, &mut warnings), in_si(s, &mut warnings));
    let data = |message: String| ValidateError::Data { path: s.file.clone(), signal: s.name.clone(), message };
    let quantity = |sig: &Signal| export::units::parse(&sig.unit).map(|u| u.quantity);
    if let (Some(a), Some(b)) = (quantity(&m), quantity(&s))
        && a != b
    {
        return Err(data(format!(
            "the measurement {} is {} ({}) and this {} ({}): they cannot be compared; is it the signal you meant?",
            m.name,
            a.with_article(),
            m.unit,
            b.with_article(),
            s.unit
        )));
    }
    let (start, end) = overlap(&m, &s).map_err(data)?;
    if !m.unit.is_empty() && !s.unit.is_empty() && m.unit != s.unit {
        warnings.push(format!("units differ: measured in `{}`, simulated in `{}`", m.unit, s.unit));
    }
    let rate = m.rate_hz;
    let n = ((end - start) * rate).floor() as usize + 1;
    let mv = resample(&m, start, rate, n, 0.0);
    let shift_s = c.align.then(|| best_lag_s(&mv, &resample(&s, start, rate, n, 0.0), rate));
    let sv = resample(&s, start, rate, n, shift_s.unwrap_or(0.0));
    let errors = metrics::errors(&mv, &sv, rate).ok_or_else(|| data("fewer than 2 samples in the overlap".into()))?;
    let max_abs_difference = mv.iter().zip(&sv).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    let (iso18571, iso18571_note) = iso18571_rating(&m, &s, start, end, shift_s.unwrap_or(0.0));
    let leq_db = weighted_levels(&m.unit, &mv, &sv, rate);
    let mut plots = Vec::new();
    let (bands, natural_freq_hz) = spectra(&m, &mv, &sv, rate, c, &mut plots)?;
    let decay = c.decay_lowpass_hz.and_then(|lowpass_hz| decays(&mv, &sv, rate, lowpass_hz, &mut warnings));
    let pseudo_damage = c
        .damage_slope_m
        .map(|m_slope| pseudo_damage(&m, &s, (start, end), shift_s.unwrap_or(0.0), m_slope))
        .transpose()
        .map_err(data)?;
    if let Some(dir) = &c.plot_dir {
        mkdir(dir)?;
        let t: Vec<f64> = (0..n).map(|k| start + k as f64 / rate).collect();
        if let Some(d) = &decay {
            plots.push(decay_plot(dir, &m, d, &t, &mv, &sv, c.png).map_err(|e| match e {
                ValidateError::Identify { source, .. } => data(source.to_string()),
                other => other,
            })?);
        }
        plots.push(time_plot(dir, &m, &t, &mv, &sv, c.png)?);
    }
    Ok(CompareReport {
        measured: m,
        simulated: s,
        start_s: start,
        end_s: end,
        rate_hz: rate,
        samples: n,
        shift_s,
        errors,
        max_abs_difference,
        iso18571,
        iso18571_note,
        leq_db,
        natural_freq_hz,
        decay,
        pseudo_damage,
        bands,
        warnings,
        plots,
    })
}

/// [`PseudoDamage`] of `m` over `[start, end]` and of `s` over the same span shifted by
/// `shift`: rainflow on each signal's own samples (resampling would cut peaks).
fn pseudo_damage(
    m: &Signal,
    s: &Signal,
    (start, end): (f64, f64),
    shift: f64,
    slope_m: f64,
) -> Result<PseudoDamage, String> {
    use identify::fatigue::{DamageSum, Method, Residue, cycles};
    if !(slope_m.is_finite() && slope_m > 0.0) {
        return Err(format!(
            "damage_slope_m = {slope_m}: the S-N slope must be a positive number (5 for rubber and steel)"
        ));
    }
    let count = |sig: &Signal, a: f64, b: f64| -> Result<DamageSum, String> {
        // The samples inside [a, b], a millionth of a sample's rounding allowed.
        let i0 = (((a - sig.start_s) * sig.rate_hz - 1e-6).ceil().max(0.0) as usize).min(sig.samples);
        let i1 = ((((b - sig.start_s) * sig.rate_hz + 1e-6).floor() + 1.0).max(0.0) as usize).min(sig.samples);
        let mut sum = DamageSum::default();
        for c in cycles(&sig.values[i0..i1.max(i0)], Method::Astm, Residue::HalfCycles)
            .map_err(|e| format!("pseudo-damage of {}: {e}", sig.name))?
        {
            sum.add(&c, slope_m);
        }
        Ok(sum)
    };
    let (dm, ds) = (count(m, start, end)?, count(s, start + shift, end + shift)?);
    Ok(PseudoDamage {
        slope_m,
        measured: dm.sum_n_s_m,
        simulated: ds.sum_n_s_m,
        ratio: ds.sum_n_s_m / dm.sum_n_s_m,
        cycles: [dm.cycles, ds.cycles],
    })
}

/// The time span both signals cover, s; an error when it is under 10 samples.
fn overlap(m: &Signal, s: &Signal) -> Result<(f64, f64), String> {
    let (m_end, s_end) =
        (m.start_s + (m.samples - 1) as f64 / m.rate_hz, s.start_s + (s.samples - 1) as f64 / s.rate_hz);
    let (start, end) = (m.start_s.max(s.start_s), m_end.min(s_end));
    if end - start < 10.0 / m.rate_hz {
        return Err(format!(
            "the signals overlap for {:.4} s only, under 10 samples (measured {:.3}-{:.3} s, simulated \
             {:.3}-{:.3} s): both need a common time origin and a window longer than that",
            (end - start).max(0.0),
            m.start_s,
            m_end,
            s.start_s,
            s_end
        ));
    }
    Ok((start, end))
}

/// The lag (s) of maximum cross-correlation of `sv` against `mv`, up to a fifth of the
/// window either way.
fn best_lag_s(mv: &[f64], sv: &[f64], rate: f64) -> f64 {
    let n = mv.len();
    let max = n / 5;
    let score = |lag: i64| {
        let (a, b): (&[f64], &[f64]) = if lag >= 0 {
            (&mv[..n - lag as usize], &sv[lag as usize..])
        } else {
            (&mv[(-lag) as usize..], &sv[..n - (-lag) as usize])
        };
        a.iter().zip(b).map(|(x, y)| x * y).sum::<f64>() / a.len() as f64
    };
    let best = (-(max as i64)..=max as i64).max_by(|a, b| score(*a).total_cmp(&score(*b))).unwrap_or(0);
    best as f64 / rate
}

/// ISO/TS 18571 at its 10 kHz, or why it was not computed.
fn iso18571_rating(m: &Signal, s: &Signal, start: f64, end: f64, shift: f64) -> (Option<metrics::Iso18571>, String) {
    let n_iso = ((end - start) * ISO18571_RATE_HZ).floor() as usize + 1;
    if n_iso > ISO18571_MAX_SAMPLES {
        return (
            None,
            format!(
                "not computed: {:.2} s is {n_iso} samples at 10 kHz, and its time warping costs about 0.2 N² \
                 (ISO/TS 18571 is meant for transients: pick a window of at most {:.1} s around one with \
                 --start/--end); the spectral and statistical metrics cover long records",
                end - start,
                ISO18571_MAX_SAMPLES as f64 / ISO18571_RATE_HZ
            ),
        );
    }
    let mi = resample(m, start, ISO18571_RATE_HZ, n_iso, 0.0);
    let si = resample(s, start, ISO18571_RATE_HZ, n_iso, shift);
    (
        metrics::iso18571(&mi, &si, &Iso18571Params::default()),
        format!(
            "both signals resampled (linear) from {:.0} Hz to 10 kHz over {n_iso} samples, as the standard assumes",
            m.rate_hz
        ),
    )
}

/// Wk-weighted levels (measured, simulated, difference; dB) of accelerations.
fn weighted_levels(unit: &str, mv: &[f64], sv: &[f64], rate: f64) -> Option<[f64; 3]> {
    let is_acc = matches!(unit, "m/s^2" | "m/s²" | "m/s2");
    if !(is_acc && Filter::new(Weighting::Wk, rate).is_some() && mv.len() as f64 / rate >= 1.0) {
        return None;
    }
    let leq = |x: &[f64]| {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        let centred: Vec<f64> = x.iter().map(|v| v - mean).collect();
        let w = Filter::new(Weighting::Wk, rate).expect("checked").apply(&centred);
        identify::comfort::leq_db(identify::comfort::aw(&w).unwrap_or(0.0))
    };
    let (a, b) = (leq(mv), leq(sv));
    Some([a, b, b - a])
}

/// One-third-octave band levels and the body-mode peaks from Welch spectra, with the
/// PSD overlay plot when plots are asked for.
fn spectra(
    m: &Signal,
    mv: &[f64],
    sv: &[f64],
    rate: f64,
    c: &CompareOptions,
    plots: &mut Vec<PathBuf>,
) -> Result<(Vec<BandLevel>, Option<[f64; 3]>)> {
    let n = mv.len();
    let secs = n as f64 / rate;
    let resolution = if secs >= 20.0 { 0.1 } else { (4.0 / secs).max(rate / n as f64) };
    let mut bands = Vec::new();
    let mut natural_freq_hz = None;
    let Ok(welch) = Welch::for_resolution(rate, resolution) else { return Ok((bands, None)) };
    let (Ok(pm), Ok(ps)) = (spectral::psd(mv, rate, welch), spectral::psd(sv, rate, welch)) else {
        return Ok((bands, None));
    };
    for k in -3..=19 {
        let fc = 10f64.powf(k as f64 / 10.0);
        let (lo, hi) = (fc / 10f64.powf(0.05), fc * 10f64.powf(0.05));
        if hi > rate / 2.0 || hi - lo < 2.0 * pm.resolution_hz {
            continue;
        }
        let db = |p: f64| 10.0 * (p.max(1e-300) / 1e-12).log10();
        let (a, b) = (db(pm.band_power(lo, hi)), db(ps.band_power(lo, hi)));
        bands.push(BandLevel { centre_hz: fc, measured_db: a, simulated_db: b, difference_db: b - a });
    }
    if secs >= 10.0
        && let (Some(a), Some(b)) = (pm.peak(0.5, 3.0), ps.peak(0.5, 3.0))
    {
        natural_freq_hz = Some([a.freq_hz, b.freq_hz, 100.0 * (b.freq_hz / a.freq_hz - 1.0)]);
    }
    if let Some(dir) = &c.plot_dir {
        mkdir(dir)?;
        let path = dir.join("psd_overlay.svg");
        let y = format!("PSD [({})²/Hz]", if m.unit.is_empty() { "1" } else { &m.unit });
        plot::draw_with_png(
            &path,
            &Chart {
                title: "PSD, measured and simulated",
                x_label: "frequency [Hz]",
                y_label: &y,
                lines: vec![
                    Line { label: "measured", x: &pm.freq_hz[1..], y: &pm.density[1..] },
                    Line { label: "simulated", x: &ps.freq_hz[1..], y: &ps.density[1..] },
                ],
                scale: Scale::LogLog,
                points: vec![],
            },
            c.png,
        )?;
        plots.push(path);
    }
    Ok((bands, natural_freq_hz))
}

/// Natural frequency and damping of both free decays; a side without one is a warning.
fn decays(mv: &[f64], sv: &[f64], rate: f64, lowpass_hz: f64, warnings: &mut Vec<String>) -> Option<DecayComparison> {
    let opts = DecayOptions { lowpass_hz: lowpass_hz.min(0.45 * rate), ..DecayOptions::default() };
    match (natfreq::free_decay(mv, rate, opts), natfreq::free_decay(sv, rate, opts)) {
        (Ok(a), Ok(b)) => Some(DecayComparison {
            lowpass_hz: opts.lowpass_hz,
            natural_freq_deviation_pct: 100.0 * (b.natural_freq_hz / a.natural_freq_hz - 1.0),
            damping_ratio_difference: b.damping_ratio - a.damping_ratio,
            measured: a,
            simulated: b,
        }),
        (a, b) => {
            for (which, r) in [("measured", a.err()), ("simulated", b.err())] {
                if let Some(e) = r {
                    warnings.push(format!("no free decay in the {which} signal: {e}"));
                }
            }
            None
        }
    }
}

/// Both decays low-passed, with the maxima the method picked.
fn decay_plot(
    dir: &Path,
    m: &Signal,
    d: &DecayComparison,
    t: &[f64],
    mv: &[f64],
    sv: &[f64],
    png: bool,
) -> Result<PathBuf> {
    let (n, rate, start) = (t.len(), m.rate_hz, t[0]);
    let lp = |x: &[f64]| {
        natfreq::lowpass_zero_phase(x, rate, d.lowpass_hz).map_err(|e| ValidateError::Identify {
            path: m.file.clone(),
            signal: m.name.clone(),
            source: e,
        })
    };
    let (fm, fs) = (lp(mv)?, lp(sv)?);
    // The detected maxima, on the low-passed signals they were picked from.
    let peaks = |dec: &Decay, y: &[f64]| -> (Vec<f64>, Vec<f64>) {
        dec.peak_times_s
            .iter()
            .map(|&tp| {
                let k = ((tp * rate).round() as usize).min(n - 1);
                (start + tp, y[k])
            })
            .unzip()
    };
    let ((pmx, pmy), (psx, psy)) = (peaks(&d.measured, &fm), peaks(&d.simulated, &fs));
    let title = format!(
        "Free decay: measured fn {:.3} Hz ζ {:.3}, simulated fn {:.3} Hz ζ {:.3}",
        d.measured.natural_freq_hz, d.measured.damping_ratio, d.simulated.natural_freq_hz, d.simulated.damping_ratio
    );
    let y = format!("{} [{}], low-passed at {:.1} Hz", m.name, m.unit, d.lowpass_hz);
    let path = dir.join("decay_overlay.svg");
    plot::draw_with_png(
        &path,
        &Chart {
            title: &title,
            x_label: "time [s]",
            y_label: &y,
            lines: vec![Line { label: "measured", x: t, y: &fm }, Line { label: "simulated", x: t, y: &fs }],
            scale: Scale::Linear,
            points: vec![
                Line { label: "measured peaks", x: &pmx, y: &pmy },
                Line { label: "simulated peaks", x: &psx, y: &psy },
            ],
        },
        png,
    )?;
    Ok(path)
}

/// Both time histories with the ISO/TS 18571 corridors around the measured one.
fn time_plot(dir: &Path, m: &Signal, t: &[f64], mv: &[f64], sv: &[f64], png: bool) -> Result<PathBuf> {
    let tmax = mv.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let band = |f: f64| -> (Vec<f64>, Vec<f64>) {
        (mv.iter().map(|v| v + f * tmax).collect(), mv.iter().map(|v| v - f * tmax).collect())
    };
    let ((i_hi, i_lo), (o_hi, o_lo)) = (band(0.05), band(0.5));
    let path = dir.join("time_overlay.svg");
    let y = format!("{} [{}]", m.name, m.unit);
    plot::draw_with_png(
        &path,
        &Chart {
            title: "Time history with the ISO/TS 18571 corridors (inner 5 %, outer 50 % of the peak)",
            x_label: "time [s]",
            y_label: &y,
            lines: vec![
                Line { label: "measured", x: t, y: mv },
                Line { label: "simulated", x: t, y: sv },
                Line { label: "inner corridor", x: t, y: &i_hi },
                Line { label: "", x: t, y: &i_lo },
                Line { label: "outer corridor", x: t, y: &o_hi },
                Line { label: "", x: t, y: &o_lo },
            ],
            scale: Scale::Linear,
            points: vec![],
        },
        png,
    )?;
    Ok(path)
}
