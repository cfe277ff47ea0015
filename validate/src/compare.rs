//! `bellows compare`: one measured signal against one simulated signal, every metric.
//!
//! The pair is compared over the overlap of their time ranges, on the measured
//! signal's time base (the simulated one linearly interpolated onto it). ISO/TS 18571
//! is computed on both resampled to 10 kHz, as the standard assumes; its time warping
//! makes it suited to transients, so windows longer than 2 s at 10 kHz are refused for
//! it (the spectral and statistical metrics are given for any length). An optional
//! time shift by cross-correlation is off by default, since ISO 18571's phase score
//! exists to measure it.

use std::path::PathBuf;

use identify::spectral::{self, Welch};
use identify::weighting::{Filter, Weighting};
use serde::Serialize;

use crate::analyze::{Signal, Window, load};
use crate::metrics::{self, Errors, Iso18571, Iso18571Params};
use crate::plot::{self, Chart, Line, Scale};
use crate::{Result, ValidateError};

/// The rate ISO/TS 18571 assumes, Hz.
pub const ISO18571_RATE_HZ: f64 = 10_000.0;
/// The most samples (at 10 kHz) the ISO rating is computed for.
pub const ISO18571_MAX_SAMPLES: usize = 20_000;

#[derive(Debug, Clone)]
pub struct CompareConfig {
    pub measured: PathBuf,
    pub simulated: PathBuf,
    pub signal: String,
    /// The simulated signal's name, when it differs.
    pub sim_signal: Option<String>,
    pub window: Window,
    /// Shift the simulation by the lag of maximum cross-correlation before comparing.
    pub align: bool,
    pub plot_dir: Option<PathBuf>,
}

/// One one-third-octave band of both spectra.
#[derive(Debug, Clone, Serialize)]
pub struct BandLevel {
    pub centre_hz: f64,
    /// Band power in dB re (1e-6 unit)² (for accelerations in m/s², the Leq reference).
    pub measured_db: f64,
    pub simulated_db: f64,
    pub difference_db: f64,
}

#[derive(Debug, Clone, Serialize)]
pub struct CompareReport {
    pub measured: Signal,
    pub simulated: Signal,
    /// The compared window, s since the measured recording's start.
    pub start_s: f64,
    pub end_s: f64,
    pub rate_hz: f64,
    pub samples: usize,
    /// Applied shift of the simulation, s (only with `align`).
    pub shift_s: Option<f64>,
    pub errors: Errors,
    pub max_abs_difference: f64,
    pub iso18571: Option<Iso18571>,
    /// What was done for ISO 18571, or why it was not computed.
    pub iso18571_note: String,
    /// Wk-weighted Leq of each and the difference (accelerations in m/s² only).
    pub leq_db: Option<[f64; 3]>,
    /// Spectral peak between 0.5 and 3 Hz of each and the deviation, % (records of
    /// 10 s or more).
    pub natural_freq_hz: Option<[f64; 3]>,
    pub bands: Vec<BandLevel>,
    pub warnings: Vec<String>,
    pub plots: Vec<PathBuf>,
}

/// `sig` at time `t` (s since its recording's start), linearly interpolated.
fn at(sig: &Signal, t: f64) -> f64 {
    let u = (t - sig.start_s) * sig.rate_hz;
    let i = (u.floor().max(0.0) as usize).min(sig.samples.saturating_sub(2));
    let f = (u - i as f64).clamp(0.0, 1.0);
    sig.values[i] * (1.0 - f) + sig.values[(i + 1).min(sig.samples - 1)] * f
}

fn resample(sig: &Signal, start: f64, rate: f64, n: usize, shift: f64) -> Vec<f64> {
    (0..n).map(|k| at(sig, start + k as f64 / rate + shift)).collect()
}

pub fn compare(c: &CompareConfig) -> Result<CompareReport> {
    let m = load(&c.measured, &c.signal, &c.window)?;
    let s = load(&c.simulated, c.sim_signal.as_deref().unwrap_or(&c.signal), &c.window)?;
    let data = |message: String| ValidateError::Data { path: c.simulated.clone(), signal: s.name.clone(), message };
    let (m_end, s_end) =
        (m.start_s + (m.samples - 1) as f64 / m.rate_hz, s.start_s + (s.samples - 1) as f64 / s.rate_hz);
    let (start, end) = (m.start_s.max(s.start_s), m_end.min(s_end));
    if end - start < 10.0 / m.rate_hz {
        return Err(data(format!(
            "the signals overlap for {:.4} s only, under 10 samples (measured {:.3}-{:.3} s, simulated \
             {:.3}-{:.3} s): both need a common time origin and a window longer than that",
            (end - start).max(0.0),
            m.start_s,
            m_end,
            s.start_s,
            s_end
        )));
    }
    let mut warnings = Vec::new();
    if !m.unit.is_empty() && !s.unit.is_empty() && m.unit != s.unit {
        warnings.push(format!("units differ: measured in `{}`, simulated in `{}`", m.unit, s.unit));
    }
    let rate = m.rate_hz;
    let n = ((end - start) * rate).floor() as usize + 1;
    let mv = resample(&m, start, rate, n, 0.0);
    let mut shift_s = None;
    let mut sv = resample(&s, start, rate, n, 0.0);
    if c.align {
        // Lag of maximum cross-correlation, up to a fifth of the window.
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
        let shift = best as f64 / rate;
        sv = resample(&s, start, rate, n, shift);
        shift_s = Some(shift);
    }
    let errors = metrics::errors(&mv, &sv, rate).ok_or_else(|| data("fewer than 2 samples in the overlap".into()))?;
    let max_abs_difference = mv.iter().zip(&sv).fold(0.0f64, |a, (x, y)| a.max((x - y).abs()));
    // ISO/TS 18571 at 10 kHz.
    let n_iso = ((end - start) * ISO18571_RATE_HZ).floor() as usize + 1;
    let (iso18571, iso18571_note) = if n_iso > ISO18571_MAX_SAMPLES {
        (
            None,
            format!(
                "not computed: {:.2} s is {n_iso} samples at 10 kHz, and its time warping costs about 0.2 N² \
                 (ISO/TS 18571 is meant for transients: pick a window of at most {:.1} s around one with \
                 --start/--end); the spectral and statistical metrics cover long records",
                end - start,
                ISO18571_MAX_SAMPLES as f64 / ISO18571_RATE_HZ
            ),
        )
    } else {
        let shift = shift_s.unwrap_or(0.0);
        let mi = resample(&m, start, ISO18571_RATE_HZ, n_iso, 0.0);
        let si = resample(&s, start, ISO18571_RATE_HZ, n_iso, shift);
        (
            metrics::iso18571(&mi, &si, &Iso18571Params::default()),
            format!(
                "both signals resampled (linear) from {rate:.0} Hz to 10 kHz over {n_iso} samples, as the standard assumes"
            ),
        )
    };
    // Weighted level (vertical Wk) for accelerations.
    let is_acc = |u: &str| matches!(u, "m/s^2" | "m/s²" | "m/s2");
    let leq_db = if is_acc(&m.unit) && Filter::new(Weighting::Wk, rate).is_some() && n as f64 / rate >= 1.0 {
        let leq = |x: &[f64]| {
            let mean = x.iter().sum::<f64>() / x.len() as f64;
            let centred: Vec<f64> = x.iter().map(|v| v - mean).collect();
            let w = Filter::new(Weighting::Wk, rate).expect("checked").apply(&centred);
            identify::comfort::leq_db(identify::comfort::aw(&w).unwrap_or(0.0))
        };
        let (a, b) = (leq(&mv), leq(&sv));
        Some([a, b, b - a])
    } else {
        None
    };
    // Spectra: one-third-octave band levels and the body-mode peak.
    let secs = n as f64 / rate;
    let resolution = if secs >= 20.0 { 0.1 } else { (4.0 / secs).max(rate / n as f64) };
    let mut bands = Vec::new();
    let mut natural_freq_hz = None;
    let mut plots = Vec::new();
    if let Ok(welch) = Welch::for_resolution(rate, resolution)
        && let (Ok(pm), Ok(ps)) = (spectral::psd(&mv, rate, welch), spectral::psd(&sv, rate, welch))
    {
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
            std::fs::create_dir_all(dir).map_err(|e| ValidateError::Io {
                path: dir.clone(),
                action: "cannot create",
                message: e.to_string(),
            })?;
            let path = dir.join("psd_overlay.svg");
            let y = format!("PSD [({})²/Hz]", if m.unit.is_empty() { "1" } else { &m.unit });
            plot::draw(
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
                },
            )?;
            plots.push(path);
        }
    }
    if let Some(dir) = &c.plot_dir {
        std::fs::create_dir_all(dir).map_err(|e| ValidateError::Io {
            path: dir.clone(),
            action: "cannot create",
            message: e.to_string(),
        })?;
        let t: Vec<f64> = (0..n).map(|k| start + k as f64 / rate).collect();
        let tmax = mv.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        let band = |f: f64| -> (Vec<f64>, Vec<f64>) {
            (mv.iter().map(|v| v + f * tmax).collect(), mv.iter().map(|v| v - f * tmax).collect())
        };
        let ((i_hi, i_lo), (o_hi, o_lo)) = (band(0.05), band(0.5));
        let path = dir.join("time_overlay.svg");
        let y = format!("{} [{}]", m.name, m.unit);
        plot::draw(
            &path,
            &Chart {
                title: "Time history with the ISO/TS 18571 corridors (inner 5 %, outer 50 % of the peak)",
                x_label: "time [s]",
                y_label: &y,
                lines: vec![
                    Line { label: "measured", x: &t, y: &mv },
                    Line { label: "simulated", x: &t, y: &sv },
                    Line { label: "inner corridor", x: &t, y: &i_hi },
                    Line { label: "", x: &t, y: &i_lo },
                    Line { label: "outer corridor", x: &t, y: &o_hi },
                    Line { label: "", x: &t, y: &o_lo },
                ],
                scale: Scale::Linear,
            },
        )?;
        plots.push(path);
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
        bands,
        warnings,
        plots,
    })
}
