//! Natural frequency and damping of a body mode.
//!
//! - [`free_decay`]: the time-history method of Cai & Gu: low-pass at 20 Hz (zero
//!   phase), find the decay after the largest excursion, period between successive
//!   peaks gives the damped frequency, the logarithmic decrement of peak-to-peak
//!   amplitudes gives ζ, and `fn = fd / √(1 − ζ²)`.
//! - [`spectral()`]: Welch spectrum of a record (random road), interpolated peak; with
//!   an input measured too (axle below the body), the FRF and an SDOF fit of its
//!   transmissibility for frequency and damping, which holds when damping is large and
//!   the peak is broad.

use std::f64::consts::PI;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{Dyn, Owned, U2, Vector2};

use crate::error::{IdentifyError, Result, check_finite, check_rate};
use crate::spectral::{self, Welch};
use crate::weighting::Biquad;

/// Options of the time-history method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DecayOptions {
    /// Low-pass corner before peak picking, Hz (Cai & Gu: 20 Hz).
    pub lowpass_hz: f64,
    /// Peaks smaller than this fraction of the first peak-to-peak swing end the decay
    /// (noise takes over below it).
    pub floor_fraction: f64,
    /// Fewest whole cycles for a result.
    pub min_cycles: usize,
}

impl Default for DecayOptions {
    fn default() -> DecayOptions {
        DecayOptions { lowpass_hz: 20.0, floor_fraction: 0.05, min_cycles: 1 }
    }
}

/// Result of the time-history method.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Decay {
    /// Where the decay starts and ends, s from the first sample.
    pub start_s: f64,
    /// End of the decay, s from the first sample.
    pub end_s: f64,
    /// Times of the maxima used, s.
    pub peak_times_s: Vec<f64>,
    /// Peak-to-peak swing of each half cycle used.
    pub swings: Vec<f64>,
    /// Mean damped frequency of the cycles used, Hz.
    pub damped_freq_hz: f64,
    /// Spread (standard deviation) of the cycle-by-cycle frequency, Hz.
    pub damped_freq_std_hz: f64,
    /// Mean logarithmic decrement per cycle.
    pub log_decrement: f64,
    /// ζ from the decrement.
    pub damping_ratio: f64,
    /// Undamped natural frequency fd / √(1 − ζ²).
    pub natural_freq_hz: f64,
    /// Whole cycles used.
    pub cycles: usize,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// Zero-phase Butterworth low-pass (4th order, run forward and backward, so 8th order
/// in magnitude and no delay), with odd reflection at both ends against start-up
/// transients, as scipy's `filtfilt`.
pub fn lowpass_zero_phase(x: &[f64], rate_hz: f64, cutoff_hz: f64) -> Result<Vec<f64>> {
    check_finite("low-pass input", x)?;
    check_rate("low-pass", rate_hz)?;
    if !(cutoff_hz > 0.0 && cutoff_hz < rate_hz / 2.0) {
        return Err(IdentifyError::BadParameter {
            what: "low-pass",
            name: "cutoff_hz",
            value: cutoff_hz,
            why: "it must be between 0 and half the sample rate",
        });
    }
    let sections = butterworth_lowpass4(rate_hz, cutoff_hz);
    let pad = (3.0 * rate_hz / cutoff_hz).ceil() as usize;
    let pad = pad.min(x.len().saturating_sub(1));
    let (first, last) = (x[0], x[x.len() - 1]);
    let mut ext: Vec<f64> = Vec::with_capacity(x.len() + 2 * pad);
    ext.extend((1..=pad).rev().map(|i| 2.0 * first - x[i]));
    ext.extend_from_slice(x);
    ext.extend((1..=pad).map(|i| 2.0 * last - x[x.len() - 1 - i]));
    for _pass in 0..2 {
        let mut s = sections.clone();
        // Start each section at its steady state for the first sample.
        let x0 = ext[0];
        for sec in s.iter_mut() {
            sec.settle(x0);
        }
        for v in ext.iter_mut() {
            *v = s.iter_mut().fold(*v, |acc, sec| sec.step(acc));
        }
        ext.reverse();
    }
    Ok(ext[pad..pad + x.len()].to_vec())
}

/// Fourth-order Butterworth low-pass as two bilinear sections, pre-warped so the
/// −3 dB point is exactly at `cutoff_hz`.
fn butterworth_lowpass4(rate_hz: f64, cutoff_hz: f64) -> Vec<Biquad> {
    let wc = 2.0 * rate_hz * (PI * cutoff_hz / rate_hz).tan();
    [0.541_196_100_146_197, 1.306_562_964_876_376_6]
        .iter()
        .map(|&q| Biquad::from_analog([1.0, 0.0, 0.0], [1.0, 1.0 / (q * wc), 1.0 / (wc * wc)], rate_hz))
        .collect()
}

/// The time-history method on a free decay (drop, release or step test) in `x`.
pub fn free_decay(x: &[f64], rate_hz: f64, opts: DecayOptions) -> Result<Decay> {
    check_finite("free decay", x)?;
    if x.iter().all(|v| *v == x[0]) {
        return Err(IdentifyError::NotFound { what: "free decay", why: "the signal is constant".into() });
    }
    let y = lowpass_zero_phase(x, rate_hz, opts.lowpass_hz)?;
    // Extrema with hysteresis: a turn counts only after the signal has come back by
    // more than `noise` from it, so ripple on a slow swing is not a peak.
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let range = y.iter().fold(0.0f64, |m, v| m.max((v - mean).abs()));
    let extrema = turning_points(&y, 0.01 * range);
    // The decay starts at the largest swing between neighbouring extrema.
    let swings: Vec<f64> = extrema.windows(2).map(|w| (y[w[1]] - y[w[0]]).abs()).collect();
    let Some((start, &first_swing)) = swings.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)) else {
        return Err(IdentifyError::NotFound {
            what: "free decay",
            why: "no oscillation in the record (fewer than two turning points)".into(),
        });
    };
    let mut used = vec![swings[start]];
    let mut end = start + 1;
    // Swings must keep falling (by the decay, or at least not grow by more than 10 %
    // when two close modes beat), and stay above the noise floor.
    while end < swings.len()
        && swings[end] >= opts.floor_fraction * first_swing
        && swings[end] < 1.1 * used[used.len() - 1]
    {
        used.push(swings[end]);
        end += 1;
    }
    // Turning points from extrema[start] to extrema[end]; times refined by parabola.
    // The first is left out of the timing: the release (a step or a drop) distorts the
    // first half cycle, and the low-pass moves that turn.
    let times: Vec<f64> = extrema[start + 1..=end].iter().map(|&i| refine(&y, i) / rate_hz).collect();
    let half_cycles = times.len().saturating_sub(1);
    let cycles = half_cycles / 2;
    if cycles < opts.min_cycles {
        return Err(IdentifyError::NotFound {
            what: "free decay",
            why: format!(
                "only {cycles} whole cycle(s) above {:.0} % of the first swing; \
                 need {} (is the damping very high, or the record a forced response?)",
                opts.floor_fraction * 100.0,
                opts.min_cycles
            ),
        });
    }
    // Periods from turning points two apart (max to max, min to min) for the spread;
    // the frequency from the least-squares slope of turn time against half-cycle index.
    let freqs: Vec<f64> = times.windows(3).map(|w| 1.0 / (w[2] - w[0])).collect();
    let slope = {
        let k = times.len() as f64;
        let xm = (k - 1.0) / 2.0;
        let tm = times.iter().sum::<f64>() / k;
        let (sxy, sxx) = times.iter().enumerate().fold((0.0, 0.0), |(a, b), (i, t)| {
            let dx = i as f64 - xm;
            (a + dx * (t - tm), b + dx * dx)
        });
        sxy / sxx
    };
    let damped = 1.0 / (2.0 * slope);
    let fmean = freqs.iter().sum::<f64>() / freqs.len() as f64;
    let fstd = (freqs.iter().map(|f| (f - fmean).powi(2)).sum::<f64>() / freqs.len() as f64).sqrt();
    // Swings decay by e^(−δ/2) per half cycle: least-squares slope of ln(swing).
    let ln: Vec<f64> = used.iter().map(|s| s.ln()).collect();
    let k = ln.len() as f64;
    let xm = (k - 1.0) / 2.0;
    let ym = ln.iter().sum::<f64>() / k;
    let (sxy, sxx) = ln.iter().enumerate().fold((0.0, 0.0), |(sxy, sxx), (i, y)| {
        let dx = i as f64 - xm;
        (sxy + dx * (y - ym), sxx + dx * dx)
    });
    let delta = -2.0 * sxy / sxx;
    let zeta = delta / (4.0 * PI * PI + delta * delta).sqrt();
    let mut warnings = Vec::new();
    if fstd > 0.05 * damped {
        warnings.push(format!(
            "cycle frequencies spread by {:.1} % (nonlinear spring, a second mode, or noise)",
            100.0 * fstd / damped
        ));
    }
    if cycles < 2 {
        warnings.push(format!(
            "only {cycles} whole cycle above the noise floor: the frequency rests on one period; a lighter-damped \
             test or the spectral method gives more"
        ));
    }
    if zeta > 0.3 {
        warnings.push(format!("damping ratio {zeta:.2} is high: few cycles; the spectral SDOF fit may be better"));
    }
    Ok(Decay {
        start_s: refine(&y, extrema[start]) / rate_hz,
        end_s: times[times.len() - 1],
        peak_times_s: times.iter().step_by(2).copied().collect(),
        swings: used,
        damped_freq_hz: damped,
        damped_freq_std_hz: fstd,
        log_decrement: delta,
        damping_ratio: zeta,
        natural_freq_hz: damped / (1.0 - zeta * zeta).sqrt(),
        cycles,
        warnings,
    })
}

/// Indices of alternating maxima and minima, each confirmed by a retreat of more than
/// `hysteresis` from it.
pub(crate) fn turning_points(y: &[f64], hysteresis: f64) -> Vec<usize> {
    let mut out = Vec::new();
    let (mut hi, mut lo) = (0usize, 0usize);
    let mut dir = 0i8; // 1 seeking a maximum, −1 a minimum
    for i in 1..y.len() {
        if y[i] > y[hi] {
            hi = i;
        }
        if y[i] < y[lo] {
            lo = i;
        }
        match dir {
            0 if y[hi] - y[i] > hysteresis && hi > lo => {
                out.push(hi);
                dir = -1;
                lo = i;
            }
            0 if y[i] - y[lo] > hysteresis && lo > hi => {
                out.push(lo);
                dir = 1;
                hi = i;
            }
            1 if y[hi] - y[i] > hysteresis => {
                out.push(hi);
                dir = -1;
                lo = i;
            }
            -1 if y[i] - y[lo] > hysteresis => {
                out.push(lo);
                dir = 1;
                hi = i;
            }
            _ => {}
        }
    }
    out
}

/// Sub-sample position of the extremum at `i` by a parabola through three samples.
fn refine(y: &[f64], i: usize) -> f64 {
    if i == 0 || i + 1 >= y.len() {
        return i as f64;
    }
    let (a, b, c) = (y[i - 1], y[i], y[i + 1]);
    let d = a - 2.0 * b + c;
    if d == 0.0 { i as f64 } else { i as f64 + 0.5 * (a - c) / d }
}

/// Spectral estimate of a mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct SpectralMode {
    /// Interpolated peak of the response PSD in the search band.
    pub peak_freq_hz: f64,
    /// Frequency resolution, Hz.
    pub resolution_hz: f64,
    /// Welch segments averaged.
    pub segments: usize,
    /// From the SDOF fit of the transmissibility, when the input was given.
    pub sdof: Option<SdofFit>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// Base-excited SDOF `T(f) = (1 + j2ζr) / (1 − r² + j2ζr)`, r = f/fn, fitted to |H1|.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SdofFit {
    /// Undamped natural frequency, Hz.
    pub natural_freq_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// Standard errors from the fit's covariance.
    pub natural_freq_se_hz: f64,
    /// Its standard error.
    pub damping_ratio_se: f64,
    /// R² of |T| over the fitted band.
    pub r_squared: f64,
    /// Band fitted, Hz.
    pub band_hz: (f64, f64),
}

/// Natural frequency from the spectrum of `response` (and, with `input`, an SDOF fit
/// of the FRF input → response) between `band_hz`, at resolution `resolution_hz`.
pub fn spectral(
    response: &[f64],
    input: Option<&[f64]>,
    rate_hz: f64,
    band_hz: (f64, f64),
    resolution_hz: f64,
) -> Result<SpectralMode> {
    let welch = Welch::for_resolution(rate_hz, resolution_hz)?;
    let s = spectral::psd(response, rate_hz, welch)?;
    let p = s.peak(band_hz.0, band_hz.1).ok_or_else(|| IdentifyError::NotFound {
        what: "spectral natural frequency",
        why: format!("no spectrum between {} and {} Hz", band_hz.0, band_hz.1),
    })?;
    let mut warnings = Vec::new();
    if s.segments < 8 {
        warnings.push(format!(
            "only {} segment(s) averaged: the PSD is noisy; a longer record or a coarser resolution helps",
            s.segments
        ));
    }
    if p.freq_hz - band_hz.0 < 2.0 * s.resolution_hz || band_hz.1 - p.freq_hz < 2.0 * s.resolution_hz {
        warnings.push(format!("the peak ({:.3} Hz) is at the edge of the search band", p.freq_hz));
    }
    let sdof = match input {
        None => None,
        Some(u) => {
            let r = spectral::frf(u, response, rate_hz, welch)?;
            Some(fit_sdof(&r.freq_hz, &r.h1.iter().map(|h| h.norm()).collect::<Vec<_>>(), &r.coherence, p.freq_hz)?)
        }
    };
    Ok(SpectralMode { peak_freq_hz: p.freq_hz, resolution_hz: s.resolution_hz, segments: s.segments, sdof, warnings })
}

fn transmissibility(f: f64, fn_hz: f64, zeta: f64) -> f64 {
    let r = f / fn_hz;
    let num = 1.0 + (2.0 * zeta * r).powi(2);
    let den = (1.0 - r * r).powi(2) + (2.0 * zeta * r).powi(2);
    (num / den).sqrt()
}

struct Sdof<'a> {
    f: &'a [f64],
    mag: &'a [f64],
    w: &'a [f64],
    p: Vector2<f64>,
}

impl LeastSquaresProblem<f64, Dyn, U2> for Sdof<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, U2>;
    type ParameterStorage = Owned<f64, U2>;

    fn set_params(&mut self, p: &Vector2<f64>) {
        self.p = *p;
    }
    fn params(&self) -> Vector2<f64> {
        self.p
    }
    fn residuals(&self) -> Option<nalgebra::DVector<f64>> {
        let (fn_hz, zeta) = (self.p[0], self.p[1]);
        if !(fn_hz > 0.0 && zeta > 0.0) {
            return None;
        }
        Some(nalgebra::DVector::from_iterator(
            self.f.len(),
            (0..self.f.len()).map(|i| self.w[i] * (transmissibility(self.f[i], fn_hz, zeta) - self.mag[i])),
        ))
    }
    fn jacobian(&self) -> Option<nalgebra::OMatrix<f64, Dyn, U2>> {
        let (fn_hz, zeta) = (self.p[0], self.p[1]);
        let mut j = nalgebra::OMatrix::<f64, Dyn, U2>::zeros(self.f.len());
        for i in 0..self.f.len() {
            let (hf, hz) = (1e-7 * fn_hz, 1e-7 * zeta.max(1e-3));
            j[(i, 0)] = self.w[i]
                * (transmissibility(self.f[i], fn_hz + hf, zeta) - transmissibility(self.f[i], fn_hz - hf, zeta))
                / (2.0 * hf);
            j[(i, 1)] = self.w[i]
                * (transmissibility(self.f[i], fn_hz, zeta + hz) - transmissibility(self.f[i], fn_hz, zeta - hz))
                / (2.0 * hz);
        }
        Some(j)
    }
}

/// Fit fn and ζ to a transmissibility magnitude from 0.4·f0 to 2·f0 around the first
/// guess `f0`, weighted by coherence.
fn fit_sdof(freq_hz: &[f64], mag: &[f64], coherence: &[f64], f0: f64) -> Result<SdofFit> {
    let band = (0.4 * f0, 2.0 * f0);
    let idx: Vec<usize> = (0..freq_hz.len()).filter(|&i| freq_hz[i] >= band.0 && freq_hz[i] <= band.1).collect();
    if idx.len() < 5 {
        return Err(IdentifyError::NotFound {
            what: "SDOF fit",
            why: format!("fewer than 5 FRF bins between {:.2} and {:.2} Hz; use a finer resolution", band.0, band.1),
        });
    }
    let f: Vec<f64> = idx.iter().map(|&i| freq_hz[i]).collect();
    let m: Vec<f64> = idx.iter().map(|&i| mag[i]).collect();
    let w: Vec<f64> = idx.iter().map(|&i| coherence[i].clamp(0.0, 1.0).sqrt()).collect();
    // First guess of ζ from the peak height of the transmissibility, |T|max ≈ 1/(2ζ).
    let peak = m.iter().cloned().fold(0.0, f64::max);
    let z0 = (1.0 / (2.0 * peak.max(1.01))).clamp(0.02, 0.7);
    let problem = Sdof { f: &f, mag: &m, w: &w, p: Vector2::new(f0, z0) };
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    if !report.termination.was_successful() {
        return Err(IdentifyError::NotFound {
            what: "SDOF fit",
            why: format!("the fit did not converge ({:?})", report.termination),
        });
    }
    let p = problem.params();
    let r = problem.residuals().unwrap_or_else(|| nalgebra::DVector::zeros(f.len()));
    let j = problem.jacobian().unwrap_or_else(|| nalgebra::OMatrix::<f64, Dyn, U2>::zeros(f.len()));
    let dof = (f.len() as f64 - 2.0).max(1.0);
    let s2 = r.norm_squared() / dof;
    let cov = (j.transpose() * &j).try_inverse().map(|c| c * s2);
    let se = |k: usize| cov.as_ref().map_or(f64::NAN, |c| c[(k, k)].max(0.0).sqrt());
    let wm: f64 = m.iter().zip(&w).map(|(m, w)| w * m).sum::<f64>() / w.iter().sum::<f64>().max(1e-300);
    let ss_tot: f64 = m.iter().zip(&w).map(|(m, w)| (w * (m - wm)).powi(2)).sum();
    Ok(SdofFit {
        natural_freq_hz: p[0],
        damping_ratio: p[1],
        natural_freq_se_hz: se(0),
        damping_ratio_se: se(1),
        r_squared: 1.0 - r.norm_squared() / ss_tot.max(1e-300),
        band_hz: band,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::road::{Profile, RoadClass};
    use crate::model::vehicle::{HalfCar, QuarterCar};
    use rand::{RngExt, SeedableRng};
    use rand_distr::{Distribution, Normal};

    /// A damped sine of known fn and ζ plus noise: the time-history method gets both.
    #[test]
    fn decay_of_a_known_sdof() {
        let (fs, fn_hz, zeta) = (256.0, 1.25, 0.08);
        let fd = fn_hz * (1.0f64 - zeta * zeta).sqrt();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
        let noise = Normal::new(0.0, 0.002).unwrap();
        let x: Vec<f64> = (0..(20.0 * fs) as usize)
            .map(|i| {
                let t = i as f64 / fs - 2.0;
                let v = if t < 0.0 { 0.0 } else { (-zeta * 2.0 * PI * fn_hz * t).exp() * (2.0 * PI * fd * t).cos() };
                v + noise.sample(&mut rng)
            })
            .collect();
        let d = free_decay(&x, fs, DecayOptions::default()).unwrap();
        assert!((d.natural_freq_hz - fn_hz).abs() < 0.01, "{d:?}");
        assert!((d.damping_ratio - zeta).abs() < 0.005, "{d:?}");
        assert!(d.cycles >= 4, "{d:?}");
        // The release is a step; the 20 Hz low-pass rounds it by about one time constant.
        assert!((d.start_s - 2.0).abs() < 0.05, "{d:?}");
    }

    /// Li & McLean's quarter car released from 50 mm: the body's free decay gives the
    /// body mode's eigenvalue (frequency and damping).
    #[test]
    fn quarter_car_decay_matches_its_eigenvalue() {
        let q = QuarterCar::li_mclean();
        let fs = 1280.0;
        let r = q.free_decay(0.05, fs, 15 * 1280);
        let mode = q.modes()[0];
        let d = free_decay(&r.body_acc_m_s2, fs, DecayOptions::default()).unwrap();
        assert!((d.damped_freq_hz / mode.damped_freq_hz - 1.0).abs() < 0.01, "{d:?} vs {mode:?}");
        assert!((d.natural_freq_hz / mode.natural_freq_hz - 1.0).abs() < 0.02, "{d:?} vs {mode:?}");
        assert!((d.damping_ratio - mode.damping_ratio).abs() < 0.02, "{d:?} vs {mode:?}");
    }

    /// Li & McLean's quarter car on a class C road at 50 km/h. Body over axle is
    /// exactly a base-excited SDOF (fn = √(kp/Ms) = 0.997 Hz, ζ = cp / (2√(kp·Ms)) =
    /// 0.150), so the SDOF fit of the axle → body FRF must recover those; with light
    /// damping the body PSD peak sits at the damped body mode.
    #[test]
    fn quarter_car_random_road_spectral_mode() {
        let fs = 256.0;
        let v = 50.0 / 3.6;
        let secs = 400.0;
        let n = (secs * fs) as usize;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(42);
        let road =
            Profile::iso8608(RoadClass::C, v * secs + 10.0, 0.02, (0.011, 10.0), || rng.random::<f64>() * 2.0 * PI);
        let q = QuarterCar::li_mclean();
        let r = q.simulate(&road.under_axle(v, fs, n, 0.0), fs, 2);
        let m = spectral(&r.body_acc_m_s2, Some(&r.axle_acc_m_s2), fs, (0.5, 3.0), 0.05).unwrap();
        let fit = m.sdof.unwrap();
        let fn_want = (q.suspension_stiffness_n_m / q.sprung_mass_kg).sqrt() / (2.0 * PI);
        assert!((fit.natural_freq_hz / fn_want - 1.0).abs() < 0.02, "{fit:?} vs {fn_want}");
        assert!((fit.damping_ratio - 0.15).abs() < 0.01, "{fit:?}");
        assert!(fit.r_squared > 0.98, "{fit:?}");
        assert!(fit.natural_freq_se_hz < 0.01, "{fit:?}");

        let light = QuarterCar { suspension_damping_n_s_m: q.suspension_damping_n_s_m / 3.0, ..q };
        let r = light.simulate(&road.under_axle(v, fs, n, 0.0), fs, 2);
        let m = spectral(&r.body_acc_m_s2, None, fs, (0.5, 3.0), 0.05).unwrap();
        let mode = light.modes()[0];
        assert!((m.peak_freq_hz / mode.damped_freq_hz - 1.0).abs() < 0.04, "{m:?} vs {mode:?}");
        assert!(m.warnings.is_empty(), "{m:?}");
    }

    /// The half car released in its first (bounce) mode shape: the time-history method
    /// on the body acceleration gives the linearised eigenvalue, though the springs are
    /// the nonlinear gas law (small amplitude, so within 2 %).
    #[test]
    fn half_car_decay_matches_its_first_eigenvalue() {
        let h = HalfCar::city_bus();
        let (m, _, k) = h.matrices();
        // Undamped mode shapes: eigenvectors of M^-1/2 K M^-1/2.
        let mh = m.map(|v| if v > 0.0 { 1.0 / v.sqrt() } else { 0.0 });
        let eig = nalgebra::SymmetricEigen::new(&mh * &k * &mh);
        let first = (0..4).min_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b])).unwrap();
        let shape = &mh * eig.eigenvectors.column(first);
        let scale = 0.02 / shape[0];
        let x0 = [shape[0] * scale, shape[1] * scale, shape[2] * scale, shape[3] * scale];
        let fs = 1280.0;
        let flat = vec![0.0; 12 * 1280];
        let r = h.simulate(&flat, &flat, fs, 1, x0);
        let d = free_decay(&r.body_acc_m_s2, fs, DecayOptions::default()).unwrap();
        let mode = h.modes()[0];
        assert!((d.damped_freq_hz / mode.damped_freq_hz - 1.0).abs() < 0.02, "{d:?} vs {mode:?}");
        assert!((d.damping_ratio - mode.damping_ratio).abs() < 0.03, "{d:?} vs {mode:?}");
    }

    /// SDOF fit of an exact transmissibility recovers fn and ζ, even for heavy damping.
    #[test]
    fn sdof_fit_recovers_parameters() {
        for (fn_hz, zeta) in [(1.2, 0.1), (1.3, 0.35)] {
            let f: Vec<f64> = (1..400).map(|k| k as f64 * 0.01).collect();
            let mag: Vec<f64> = f.iter().map(|&f| transmissibility(f, fn_hz, zeta)).collect();
            let coh = vec![1.0; f.len()];
            let fit = fit_sdof(&f, &mag, &coh, fn_hz * 1.1).unwrap();
            assert!((fit.natural_freq_hz - fn_hz).abs() < 1e-6, "{fit:?}");
            assert!((fit.damping_ratio - zeta).abs() < 1e-6, "{fit:?}");
            assert!(fit.r_squared > 0.999999);
        }
    }

    #[test]
    fn lowpass_is_zero_phase_and_passes_dc() {
        let fs = 1280.0;
        let x: Vec<f64> = (0..12800).map(|i| 1.0 + (2.0 * PI * 1.0 * i as f64 / fs).sin()).collect();
        let y = lowpass_zero_phase(&x, fs, 20.0).unwrap();
        // 1 Hz passes unchanged and undelayed, DC too (mid-record, away from the ends).
        for i in (2000..10000).step_by(97) {
            assert!((y[i] - x[i]).abs() < 1e-3, "{i}: {} vs {}", y[i], x[i]);
        }
        let hf: Vec<f64> = (0..12800).map(|i| (2.0 * PI * 100.0 * i as f64 / fs).sin()).collect();
        let y = lowpass_zero_phase(&hf, fs, 20.0).unwrap();
        let peak = y[2000..10000].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        // Two passes of 4th order: (20/100)^8 ≈ 2.6e-6.
        assert!(peak < 1e-4, "{peak}");
        assert!(lowpass_zero_phase(&x, fs, 700.0).is_err());
    }

    #[test]
    fn no_decay_is_a_clear_error() {
        let e = free_decay(&[1.0; 1000], 256.0, DecayOptions::default()).unwrap_err();
        assert!(e.to_string().contains("constant"), "{e}");
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let ramp: Vec<f64> = (0..2560).map(|i| i as f64 * 0.01 + rng.random::<f64>() * 1e-4).collect();
        assert!(free_decay(&ramp, 256.0, DecayOptions::default()).is_err());
    }
}
