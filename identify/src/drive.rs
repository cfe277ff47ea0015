//! Drive-file iteration (time-waveform replication, the method behind MTS RPC): the
//! drive that makes a rig reproduce a target response, found by correcting the drive
//! with the inverse of the rig's frequency response until the error is small.
//!
//! With `H(f)` the rig's FRF from drive to response (estimated from a random drive,
//! [`crate::spectral::frf`]), the first drive is `d₀ = H⁻¹ T` and each next one
//! `d ← d + g H⁻¹ (T − r)` with a gain `g` below one, all in the band and on the FFT
//! of the whole record (the drive is periodic in the record's length, as an RPC
//! drive played in a loop is). `H⁻¹` is not applied where the coherence says the FRF
//! is not known (below `min_coherence`) or where |H| is below a thousandth of its
//! largest value in the band: those bins keep their drive. Out of the band a drive
//! keeps what it has (for a drive in the target's own quantity, the target's content:
//! a displacement-controlled rig follows a slow command).
//!
//! The error measure is the normalised r.m.s. error in the band:
//! `‖band(T − r)‖ / ‖band(T)‖`, with `band` a brick-wall filter on the same FFT.

use num_complex::Complex64;
use rustfft::FftPlanner;

use crate::error::{IdentifyError, Result, check_finite, check_rate};

pub mod mimo;

/// The inverse of a rig's FRF over a band, ready to turn an error into a drive
/// correction.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseFrf {
    freq_hz: Vec<f64>,
    h: Vec<Complex64>,
    usable: Vec<bool>,
    band_hz: (f64, f64),
}

impl InverseFrf {
    /// From an FRF's frequencies, response and coherence; the band the iteration
    /// corrects in, and the least coherence where the FRF is trusted (0.5 is usual).
    pub fn new(
        freq_hz: &[f64],
        h: &[Complex64],
        coherence: &[f64],
        band_hz: (f64, f64),
        min_coherence: f64,
    ) -> Result<InverseFrf> {
        let bad = |why: String| IdentifyError::NotFound { what: "drive iteration", why };
        if freq_hz.len() < 2 || h.len() != freq_hz.len() || coherence.len() != freq_hz.len() {
            return Err(bad(format!(
                "the FRF has {} frequencies, {} responses and {} coherences: they must be equal and at least two",
                freq_hz.len(),
                h.len(),
                coherence.len()
            )));
        }
        let (lo, hi) = band_hz;
        if !(lo >= 0.0 && hi > lo && hi <= freq_hz[freq_hz.len() - 1]) {
            return Err(bad(format!(
                "the band {lo}-{hi} Hz must rise and lie within the FRF's 0-{} Hz",
                freq_hz[freq_hz.len() - 1]
            )));
        }
        if let Some(i) = h.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("the FRF is not finite at {} Hz", freq_hz[i])));
        }
        let in_band = |f: f64| (lo..=hi).contains(&f);
        let peak = freq_hz.iter().zip(h).filter(|(f, _)| in_band(**f)).fold(0.0f64, |m, (_, v)| m.max(v.norm()));
        let usable: Vec<bool> =
            h.iter().zip(coherence).map(|(v, g)| *g >= min_coherence && v.norm() > 1e-3 * peak).collect();
        if !freq_hz.iter().zip(&usable).any(|(f, u)| *u && in_band(*f)) {
            return Err(bad(format!(
                "the FRF's coherence is below {min_coherence} everywhere in {lo}-{hi} Hz: identify the rig again with \
                 a stronger drive"
            )));
        }
        Ok(InverseFrf { freq_hz: freq_hz.to_vec(), h: h.to_vec(), usable, band_hz })
    }

    /// The band corrected in, Hz.
    pub fn band_hz(&self) -> (f64, f64) {
        self.band_hz
    }

    /// The FRF at `f` by linear interpolation of its real and imaginary parts, or
    /// `None` where it is not trusted or out of the band.
    fn at(&self, f: f64) -> Option<Complex64> {
        if !(self.band_hz.0..=self.band_hz.1).contains(&f) {
            return None;
        }
        let k = self.freq_hz.partition_point(|x| *x < f);
        if k == 0 {
            return self.usable[0].then_some(self.h[0]);
        }
        if k >= self.freq_hz.len() {
            return None;
        }
        if !(self.usable[k - 1] && self.usable[k]) {
            return None;
        }
        let u = (f - self.freq_hz[k - 1]) / (self.freq_hz[k] - self.freq_hz[k - 1]);
        Some(self.h[k - 1] * (1.0 - u) + self.h[k] * u)
    }

    /// The drive correction `H⁻¹ e` of an error sampled at `rate_hz`, in the band,
    /// scaled by `gain`; zero out of the band and where the FRF is not trusted.
    pub fn correction(&self, error: &[f64], rate_hz: f64, gain: f64) -> Result<Vec<f64>> {
        check(error, rate_hz)?;
        Ok(filter(error, rate_hz, |f| self.at(f).map(|h| gain / h)))
    }

    /// The first drive for `target`: `H⁻¹ T` in the band; out of it the target's own
    /// content when `passthrough` (a drive in the target's quantity), else nothing.
    pub fn initial_drive(&self, target: &[f64], rate_hz: f64, passthrough: bool) -> Result<Vec<f64>> {
        check(target, rate_hz)?;
        let (lo, hi) = self.band_hz;
        Ok(filter(target, rate_hz, |f| match self.at(f) {
            Some(h) => Some(1.0 / h),
            None if passthrough && !(lo..=hi).contains(&f) => Some(Complex64::new(1.0, 0.0)),
            None => None,
        }))
    }
}

fn check(x: &[f64], rate_hz: f64) -> Result<()> {
    check_rate("drive iteration", rate_hz)?;
    check_finite("drive iteration", x)
}

/// `x` through the gain `g(f)` on the FFT of the whole record (`None`: zero).
fn filter(x: &[f64], rate_hz: f64, g: impl Fn(f64) -> Option<Complex64>) -> Vec<f64> {
    let n = x.len();
    let mut spec = forward(x);
    for (k, s) in spec.iter_mut().enumerate().take(n / 2 + 1) {
        *s *= g(k as f64 * rate_hz / n as f64).unwrap_or_default();
    }
    back(spec)
}

/// The FFT of a real record.
fn forward(x: &[f64]) -> Vec<Complex64> {
    let mut spec: Vec<Complex64> = x.iter().map(|v| Complex64::new(*v, 0.0)).collect();
    FftPlanner::new().plan_fft_forward(x.len()).process(&mut spec);
    spec
}

/// The real record whose spectrum's first half (bins 0 to n/2) is `spec`'s; the
/// second half is made its mirror.
fn back(mut spec: Vec<Complex64>) -> Vec<f64> {
    let n = spec.len();
    for k in 1..n.div_ceil(2) {
        spec[n - k] = spec[k].conj();
    }
    if n.is_multiple_of(2) && n > 0 {
        // The Nyquist bin of a real signal is real.
        spec[n / 2].im = 0.0;
    }
    FftPlanner::new().plan_fft_inverse(n).process(&mut spec);
    spec.iter().map(|c| c.re / n as f64).collect()
}

/// `x` with only its content in `band_hz` (a brick-wall filter on the record's FFT).
pub fn band_pass(x: &[f64], rate_hz: f64, band_hz: (f64, f64)) -> Result<Vec<f64>> {
    check(x, rate_hz)?;
    Ok(filter(x, rate_hz, |f| (band_hz.0..=band_hz.1).contains(&f).then_some(Complex64::new(1.0, 0.0))))
}

/// The normalised r.m.s. error of `response` against `target` in `band_hz`:
/// `‖band(T − r)‖ / ‖band(T)‖` over their common length.
pub fn nrmse(target: &[f64], response: &[f64], rate_hz: f64, band_hz: (f64, f64)) -> Result<f64> {
    let n = target.len().min(response.len());
    let err: Vec<f64> = target[..n].iter().zip(&response[..n]).map(|(t, r)| t - r).collect();
    let (e, t) = (band_pass(&err, rate_hz, band_hz)?, band_pass(&target[..n], rate_hz, band_hz)?);
    let ss = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>();
    let st = ss(&t);
    if st == 0.0 {
        return Err(IdentifyError::NotFound {
            what: "drive iteration",
            why: format!("the target has nothing in {}-{} Hz to reproduce", band_hz.0, band_hz.1),
        });
    }
    Ok((ss(&e) / st).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// A known linear "rig" (a first-order lag with a delay): the first drive
    /// `H⁻¹ T` through `H` gives back the target's band to rounding.
    #[test]
    fn the_inverse_undoes_a_known_response() {
        let rate = 256.0;
        let n = 4096;
        let h = |f: f64| Complex64::new(1.0, f / 8.0).inv() * Complex64::from_polar(1.0, -2.0 * PI * f * 0.01);
        let freq: Vec<f64> = (0..=512).map(|k| k as f64 * 0.25).collect();
        let hs: Vec<Complex64> = freq.iter().map(|f| h(*f)).collect();
        let inv = InverseFrf::new(&freq, &hs, &vec![1.0; freq.len()], (0.5, 25.0), 0.5).unwrap();
        // A target on the record's bins, inside the band.
        let target: Vec<f64> = (0..n)
            .map(|i| {
                let t = i as f64 / rate;
                (2.0 * PI * 1.0 * t).sin() + 0.3 * (2.0 * PI * 12.5 * t + 0.4).sin()
            })
            .collect();
        let drive = inv.initial_drive(&target, rate, false).unwrap();
        let response = filter(&drive, rate, |f| Some(h(f)));
        let e = nrmse(&target, &response, rate, (0.5, 25.0)).unwrap();
        assert!(e < 1e-4, "{e}");
        // The drive itself is not the target: the rig needs more at 12.5 Hz.
        assert!(nrmse(&target, &drive, rate, (0.5, 25.0)).unwrap() > 0.1);
    }

    #[test]
    fn nrmse_is_relative_and_bad_input_is_refused() {
        let t: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.1).sin()).collect();
        let r: Vec<f64> = t.iter().map(|v| 0.9 * v).collect();
        assert!((nrmse(&t, &r, 100.0, (0.5, 25.0)).unwrap() - 0.1).abs() < 1e-3);
        assert!(nrmse(&t, &[f64::NAN; 1000], 100.0, (0.5, 25.0)).is_err());
        assert!(InverseFrf::new(&[0.0, 1.0], &[Complex64::new(1.0, 0.0); 2], &[0.1, 0.1], (0.0, 1.0), 0.5).is_err());
    }
}
