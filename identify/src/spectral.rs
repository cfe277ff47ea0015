//! Spectra by Welch's method: auto- and cross-spectral densities, frequency response
//! functions (H1, H2, Hv) with coherence and confidence bands, and interpolated peaks.
//!
//! Conventions are scipy.signal's (`welch`, `csd`, `coherence`), so results can be
//! checked against it: a periodic window (Hann unless another [`Taper`] is chosen),
//! constant (mean) detrend per segment, density scaling `1 / (fs · Σw²)`, one-sided
//! spectra with every bin but DC and Nyquist doubled, and `Pxy = mean(conj(X) · Y)`.
//!
//! Estimators of the response of a single input `x` to an output `y` (Bendat & Piersol,
//! *Random Data*, 4th ed., 2010, §9.1–9.2; Shin & Hammond, *Fundamentals of Signal
//! Processing for Sound and Vibration Engineers*, 2008, §9.2): `H1 = Pxy/Pxx` is
//! unbiased by noise on the output, `H2 = Pyy/Pyx` by noise on the input, and `Hv`
//! (total least squares with equal noise on both, in their own units) lies between
//! them. The confidence band of `H1` is Goodman's circle, exact for Gaussian data:
//! `|H − Ĥ| ≤ |Ĥ|·√((α^(−1/(m−1)) − 1)(1 − γ²)/γ²)` with probability `1 − α`, `m` the
//! independent averages (Bendat & Piersol eq. 9.95 with the F quantile of 2 and
//! `2m − 2` degrees of freedom in closed form). Overlapping segments are not
//! independent: `m` is the segments' count divided by `1 + 2 Σ ρ(j)²`, `ρ(j)` the
//! window's correlation with itself `j` steps on (Welch 1967; 0.95 of the segments for a
//! Hann window at 50 % overlap).

use std::f64::consts::PI;
use std::sync::Arc;

use num_complex::Complex64;
use rustfft::{Fft, FftPlanner};

use crate::error::{IdentifyError, Result, check_finite, check_rate};

pub mod mimo;

/// The window each segment is multiplied by, periodic ("DFT-even") as
/// `scipy.signal.get_window` makes them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Taper {
    /// Hann: `0.5 − 0.5 cos(2πi/n)`; low leakage, for random excitation.
    #[default]
    Hann,
    /// Hamming: `0.54 − 0.46 cos(2πi/n)`.
    Hamming,
    /// Rectangular (no window): for periodic excitation whole in each segment, and
    /// transients that die out within it.
    Boxcar,
}

impl Taper {
    /// The `n` coefficients.
    pub fn coefficients(self, n: usize) -> Vec<f64> {
        let c = |i: usize| (2.0 * PI * i as f64 / n as f64).cos();
        match self {
            Taper::Hann => (0..n).map(|i| 0.5 - 0.5 * c(i)).collect(),
            Taper::Hamming => (0..n).map(|i| 0.54 - 0.46 * c(i)).collect(),
            Taper::Boxcar => vec![1.0; n],
        }
    }
}

/// How to cut a record into segments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Welch {
    /// Samples per segment; the frequency resolution is `rate / segment_len`.
    pub segment_len: usize,
    /// Samples shared by neighbouring segments (scipy's default is half a segment).
    pub overlap: usize,
    /// The window of each segment.
    pub taper: Taper,
}

impl Welch {
    /// Segments of `segment_len` samples with 50 % overlap and a Hann window.
    pub fn new(segment_len: usize) -> Welch {
        Welch { segment_len, overlap: segment_len / 2, taper: Taper::Hann }
    }

    /// The same segments overlapping by `fraction` of their length (rounded down),
    /// windowed by `taper`; a fraction outside `[0, 1)` is refused.
    pub fn with(self, fraction: f64, taper: Taper) -> Result<Welch> {
        if !(0.0..1.0).contains(&fraction) {
            return Err(IdentifyError::BadParameter {
                what: "Welch spectrum",
                name: "overlap",
                value: fraction,
                why: "the overlap is a fraction of a segment, from 0 up to (not including) 1",
            });
        }
        Ok(Welch { overlap: (fraction * self.segment_len as f64).floor() as usize, taper, ..self })
    }

    /// The number of independent averages that `segments` overlapping segments are
    /// worth for the variance of a spectral estimate: `segments / (1 + 2 Σ ρ(j)²)`,
    /// `ρ(j)` the window's normalised overlap with itself `j` steps on (Welch 1967).
    pub fn effective_averages(&self, segments: usize) -> f64 {
        let w = self.taper.coefficients(self.segment_len);
        let power: f64 = w.iter().map(|v| v * v).sum();
        let step = (self.segment_len - self.overlap).max(1);
        let mut sum = 0.0;
        let mut j = 1;
        while j * step < self.segment_len && j < segments {
            let shift = j * step;
            let rho: f64 = w[shift..].iter().zip(&w).map(|(a, b)| a * b).sum::<f64>() / power;
            sum += (1.0 - j as f64 / segments as f64) * rho * rho;
            j += 1;
        }
        segments as f64 / (1.0 + 2.0 * sum)
    }

    /// The shortest segment that resolves `resolution_hz` at `rate_hz`: a body mode at
    /// 1.2 Hz needs about 0.05 Hz (20 s segments), which scipy's default 256 samples do
    /// not give (5 Hz bins at 1280 Hz).
    pub fn for_resolution(rate_hz: f64, resolution_hz: f64) -> Result<Welch> {
        check_rate("Welch spectrum", rate_hz)?;
        if !(resolution_hz.is_finite() && resolution_hz > 0.0 && resolution_hz < rate_hz / 2.0) {
            return Err(IdentifyError::BadParameter {
                what: "Welch spectrum",
                name: "resolution_hz",
                value: resolution_hz,
                why: "it must be positive and below half the sample rate",
            });
        }
        // Rounding in a rate from time stamps (100.000000001 Hz) must not add a sample.
        Ok(Welch::new((rate_hz / resolution_hz * (1.0 - 1e-9)).ceil() as usize))
    }

    fn check(&self, what: &'static str, samples: usize, rate_hz: f64) -> Result<()> {
        check_rate(what, rate_hz)?;
        if self.segment_len < 2 || self.overlap >= self.segment_len {
            return Err(IdentifyError::BadParameter {
                what,
                name: "segment_len",
                value: self.segment_len as f64,
                why: "a segment needs at least 2 samples and more samples than its overlap",
            });
        }
        if samples < self.segment_len {
            return Err(IdentifyError::TooShort {
                what,
                samples,
                rate_hz,
                seconds: samples as f64 / rate_hz,
                needed_s: self.segment_len as f64 / rate_hz,
            });
        }
        Ok(())
    }

    /// Number of whole segments in `samples` (a partial tail segment is not used).
    pub fn segments(&self, samples: usize) -> usize {
        if samples < self.segment_len {
            0
        } else {
            (samples - self.segment_len) / (self.segment_len - self.overlap) + 1
        }
    }
}

/// A one-sided real spectrum: density in (unit)²/Hz at each frequency.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Spectrum {
    /// Frequencies, Hz, from 0.
    pub freq_hz: Vec<f64>,
    /// Density, (unit)²/Hz.
    pub density: Vec<f64>,
    /// Segments averaged (the estimate's variance falls as 1/segments).
    pub segments: usize,
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
}

impl Spectrum {
    /// Power between two frequencies (inclusive of the bins they fall in): the
    /// density integrated by the rectangle rule, in (unit)².
    pub fn band_power(&self, low_hz: f64, high_hz: f64) -> f64 {
        self.freq_hz
            .iter()
            .zip(&self.density)
            .filter(|(f, _)| **f >= low_hz && **f <= high_hz)
            .map(|(_, d)| d * self.resolution_hz)
            .sum()
    }

    /// Total power (the signal's variance, by Parseval).
    pub fn total_power(&self) -> f64 {
        self.density.iter().sum::<f64>() * self.resolution_hz
    }

    /// The largest value between `low_hz` and `high_hz`, see [`peak`].
    pub fn peak(&self, low_hz: f64, high_hz: f64) -> Option<Peak> {
        peak(&self.freq_hz, &self.density, low_hz, high_hz)
    }
}

/// Which estimate of a frequency response.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum FrfEstimator {
    /// `Pxy / Pxx`: unbiased by noise on the output (a load cell's, an accelerometer's).
    #[default]
    H1,
    /// `Pyy / Pyx`: unbiased by noise on the input.
    H2,
    /// Total least squares with equal noise on both (in their own units): between H1
    /// and H2.
    Hv,
}

/// Frequency response between an input and an output, with coherence.
#[derive(Debug, Clone, PartialEq)]
pub struct Frf {
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// H1 = Pxy / Pxx: unbiased by noise on the output.
    pub h1: Vec<Complex64>,
    /// H2 = Pyy / Pyx: unbiased by noise on the input.
    pub h2: Vec<Complex64>,
    /// Hv = (Pyy − Pxx + √((Pxx − Pyy)² + 4|Pxy|²)) / (2 Pyx).
    pub hv: Vec<Complex64>,
    /// γ² = |Pxy|² / (Pxx · Pyy), 0 to 1.
    pub coherence: Vec<f64>,
    /// Segments averaged.
    pub segments: usize,
    /// The independent averages they are worth ([`Welch::effective_averages`]).
    pub averages: f64,
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
}

impl Frf {
    /// The estimate asked for.
    pub fn estimate(&self, e: FrfEstimator) -> &[Complex64] {
        match e {
            FrfEstimator::H1 => &self.h1,
            FrfEstimator::H2 => &self.h2,
            FrfEstimator::Hv => &self.hv,
        }
    }

    /// The radius of the confidence circle about H1 at bin `k`, relative to |H1|, that
    /// holds the true response with probability `level` (0.95): Goodman's, see the
    /// module's notes. Infinite where the coherence is 0, and with fewer than two
    /// averages.
    pub fn relative_radius(&self, k: usize, level: f64) -> f64 {
        let g = self.coherence[k].clamp(0.0, 1.0);
        let m = self.averages;
        if g <= 0.0 || m <= 1.0 {
            return f64::INFINITY;
        }
        let alpha = 1.0 - level;
        ((alpha.powf(-1.0 / (m - 1.0)) - 1.0) * (1.0 - g) / g).sqrt()
    }
}

/// An interpolated spectral peak.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Peak {
    /// Interpolated frequency, Hz.
    pub freq_hz: f64,
    /// Interpolated density.
    pub value: f64,
    /// The bin the maximum fell in, before interpolation.
    pub bin: usize,
}

/// The largest value of `values` with `low_hz <= f <= high_hz`, its frequency refined by
/// a parabola through the logarithms of the three bins around it (exact for a
/// Gaussian-shaped peak, and close for the Hann window's main lobe). A maximum on the
/// edge of the range, or with a zero neighbour, is returned unrefined.
pub fn peak(freq_hz: &[f64], values: &[f64], low_hz: f64, high_hz: f64) -> Option<Peak> {
    let n = freq_hz.len().min(values.len());
    let (freq_hz, values) = (&freq_hz[..n], &values[..n]);
    let (bin, &value) = freq_hz
        .iter()
        .zip(values)
        .enumerate()
        .filter(|(_, (f, v))| **f >= low_hz && **f <= high_hz && v.is_finite())
        .map(|(i, (_, v))| (i, v))
        .max_by(|a, b| a.1.total_cmp(b.1))?;
    let mut out = Peak { freq_hz: freq_hz[bin], value, bin };
    if bin == 0 || bin + 1 >= values.len() || freq_hz[bin - 1] < low_hz || freq_hz[bin + 1] > high_hz {
        return Some(out);
    }
    let (a, b, c) = (values[bin - 1], value, values[bin + 1]);
    if a <= 0.0 || c <= 0.0 {
        return Some(out);
    }
    let (la, lb, lc) = (a.ln(), b.ln(), c.ln());
    let denom = la - 2.0 * lb + lc;
    if denom < 0.0 {
        let p = 0.5 * (la - lc) / denom;
        out.freq_hz += p * (freq_hz[bin + 1] - freq_hz[bin]);
        out.value = (lb - 0.25 * (la - lc) * p).exp();
    }
    Some(out)
}

/// Frequency of a periodic signal from its upward mean crossings (interpolated),
/// for sinusoidal test programs too short for a fine spectrum: `None` with fewer than
/// two crossings.
pub fn crossing_frequency(x: &[f64], rate_hz: f64) -> Result<Option<f64>> {
    check_finite("crossing frequency", x)?;
    check_rate("crossing frequency", rate_hz)?;
    let mean = x.iter().sum::<f64>() / x.len() as f64;
    let range = x.iter().fold(0.0f64, |m, v| m.max((v - mean).abs()));
    // A Schmitt trigger at ±10 % of the range: a cycle counts once the signal has gone
    // below the low threshold and then above the high one, and its time is the last
    // mean crossing in between (noise near the mean makes several; the last is the
    // one the rise belongs to).
    let (lo, hi) = (mean - 0.1 * range, mean + 0.1 * range);
    let (mut armed, mut candidate) = (false, None);
    let mut times = Vec::new();
    for i in 1..x.len() {
        if x[i] < lo {
            armed = true;
            candidate = None;
        }
        if armed && x[i - 1] < mean && x[i] >= mean {
            candidate = Some((i - 1) as f64 + (mean - x[i - 1]) / (x[i] - x[i - 1]));
        }
        if armed && x[i] > hi {
            if let Some(t) = candidate.take() {
                times.push(t);
            }
            armed = false;
        }
    }
    Ok(match times.as_slice() {
        [first, .., last] if last > first => Some((times.len() - 1) as f64 * rate_hz / (last - first)),
        _ => None,
    })
}

/// Welch auto-spectral density of `x`.
pub fn psd(x: &[f64], rate_hz: f64, welch: Welch) -> Result<Spectrum> {
    check_finite("PSD input", x)?;
    welch.check("PSD", x.len(), rate_hz)?;
    let mut est = Estimator::new(welch, rate_hz);
    let mut acc = vec![0.0; est.bins()];
    for start in est.starts(x.len()) {
        let s = est.transform(&x[start..start + welch.segment_len]);
        for (a, v) in acc.iter_mut().zip(s) {
            *a += v.norm_sqr();
        }
    }
    let segments = welch.segments(x.len());
    let density = est.scale(acc.into_iter(), segments).collect();
    Ok(Spectrum { freq_hz: est.freqs(), density, segments, resolution_hz: rate_hz / welch.segment_len as f64 })
}

/// Welch auto-spectral density computed as the samples arrive, in memory of one
/// segment: the same segments, in the same order, as [`psd`] on the whole record, so
/// the result is the same to the last bit.
pub struct PsdStream {
    welch: Welch,
    est: Estimator,
    acc: Vec<f64>,
    pending: Vec<f64>,
    samples: usize,
    segments: usize,
}

impl std::fmt::Debug for PsdStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PsdStream").field("welch", &self.welch).field("samples", &self.samples).finish()
    }
}

impl PsdStream {
    /// A stream at `rate_hz` cut as `welch` says.
    pub fn new(rate_hz: f64, welch: Welch) -> Result<PsdStream> {
        // Check the segmenting as `psd` does, as if a whole segment had arrived.
        welch.check("PSD", welch.segment_len, rate_hz)?;
        let est = Estimator::new(welch, rate_hz);
        Ok(PsdStream {
            acc: vec![0.0; est.bins()],
            pending: Vec::with_capacity(2 * welch.segment_len),
            welch,
            est,
            samples: 0,
            segments: 0,
        })
    }

    /// Take the next samples. A NaN or infinite one is refused with its index in the
    /// whole record.
    pub fn push(&mut self, x: &[f64]) -> Result<()> {
        if let Some(i) = x.iter().position(|v| !v.is_finite()) {
            return Err(IdentifyError::NonFinite { what: "PSD input", index: self.samples + i, value: x[i] });
        }
        self.samples += x.len();
        let (len, step) = (self.welch.segment_len, self.welch.segment_len - self.welch.overlap);
        let mut rest = x;
        while !rest.is_empty() {
            let take = (len - self.pending.len()).min(rest.len());
            self.pending.extend_from_slice(&rest[..take]);
            rest = &rest[take..];
            if self.pending.len() == len {
                let s = self.est.transform(&self.pending);
                for (a, v) in self.acc.iter_mut().zip(s) {
                    *a += v.norm_sqr();
                }
                self.segments += 1;
                self.pending.drain(..step);
            }
        }
        Ok(())
    }

    /// Samples taken so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The density of everything pushed (a partial last segment is not used, as in
    /// [`psd`]).
    pub fn finish(self) -> Result<Spectrum> {
        if self.samples == 0 {
            return Err(IdentifyError::Empty { what: "PSD input" });
        }
        self.welch.check("PSD", self.samples, self.est.rate_hz)?;
        let density = self.est.scale(self.acc.iter().copied(), self.segments).collect();
        Ok(Spectrum {
            freq_hz: self.est.freqs(),
            density,
            segments: self.segments,
            resolution_hz: self.est.rate_hz / self.welch.segment_len as f64,
        })
    }
}

/// The cross-correlation sums of two equally long signals, by FFT:
/// `out[n − 1 + s] = Σᵢ a[i]·b[i + s]` for every shift `s` in `−(n − 1)..n` (the sum over
/// the overlap; `s > 0`: `b` lags). The rounding is that of an FFT of the next power of
/// two above 2n, about 1e-15 of `‖a‖·‖b‖` per sum.
pub fn cross_correlation(a: &[f64], b: &[f64]) -> Result<Vec<f64>> {
    check_finite("cross-correlation", a)?;
    check_finite("cross-correlation", b)?;
    if a.len() != b.len() {
        return Err(IdentifyError::LengthMismatch { what: "cross-correlation", left: a.len(), right: b.len() });
    }
    let n = a.len();
    let len = (2 * n).next_power_of_two();
    let mut planner = FftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(len);
    let spectrum = |x: &[f64]| {
        let mut v: Vec<Complex64> = x.iter().map(|r| Complex64::new(*r, 0.0)).collect();
        v.resize(len, Complex64::new(0.0, 0.0));
        fwd.process(&mut v);
        v
    };
    let (fa, fb) = (spectrum(a), spectrum(b));
    let mut x: Vec<Complex64> = fa.iter().zip(&fb).map(|(p, q)| p.conj() * q).collect();
    planner.plan_fft_inverse(len).process(&mut x);
    // x[s] holds the sum for shift s, x[len − s] for shift −s.
    let at = |k: usize| x[k].re / len as f64;
    Ok((0..2 * n - 1)
        .map(|i| {
            let s = i as i64 - (n as i64 - 1);
            if s >= 0 { at(s as usize) } else { at(len - s.unsigned_abs() as usize) }
        })
        .collect())
}

/// Auto- and cross-spectral densities of two signals, on the bins of [`Spectrum`].
#[derive(Debug, Clone, PartialEq)]
pub struct CrossSpectra {
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// Input auto-spectrum.
    pub pxx: Vec<f64>,
    /// Output auto-spectrum.
    pub pyy: Vec<f64>,
    /// `Pxy = mean(conj(X) · Y)`, scaled as the auto-spectra.
    pub pxy: Vec<Complex64>,
    /// The segmenting used.
    pub welch: Welch,
    /// Segments averaged.
    pub segments: usize,
    /// Sample rate, Hz.
    pub rate_hz: f64,
}

impl CrossSpectra {
    /// H1, H2, Hv and the coherence.
    pub fn frf(&self) -> Frf {
        let tiny = f64::MIN_POSITIVE;
        let (pxx, pyy, pxy) = (&self.pxx, &self.pyy, &self.pxy);
        let h1 = pxy.iter().zip(pxx).map(|(c, a)| c / a.max(tiny)).collect();
        let h2 = pxy.iter().zip(pyy).map(|(c, b)| Complex64::new(*b, 0.0) / c.conj()).collect();
        let hv = pxy
            .iter()
            .zip(pxx.iter().zip(pyy))
            .map(|(c, (a, b))| {
                // Two forms of one value, each without cancellation on its side: the
                // spectra of a force and a displacement differ by ten orders.
                let root = ((a - b) * (a - b) + 4.0 * c.norm_sqr()).sqrt();
                if a >= b { 2.0 * c / (a - b + root) } else { Complex64::new(b - a + root, 0.0) / (2.0 * c.conj()) }
            })
            .collect();
        let coherence =
            pxy.iter().zip(pxx.iter().zip(pyy)).map(|(c, (a, b))| c.norm_sqr() / (a * b).max(tiny)).collect();
        Frf {
            freq_hz: self.freq_hz.clone(),
            h1,
            h2,
            hv,
            coherence,
            segments: self.segments,
            averages: self.welch.effective_averages(self.segments),
            resolution_hz: self.rate_hz / self.welch.segment_len as f64,
        }
    }
}

/// Welch cross-spectral density with the auto-spectra of both signals.
pub fn csd(x: &[f64], y: &[f64], rate_hz: f64, welch: Welch) -> Result<CrossSpectra> {
    if x.len() != y.len() {
        return Err(IdentifyError::LengthMismatch { what: "FRF", left: x.len(), right: y.len() });
    }
    check_finite("FRF input", x)?;
    check_finite("FRF output", y)?;
    welch.check("FRF", x.len(), rate_hz)?;
    let mut s = CsdStream::new(rate_hz, welch)?;
    s.push(x, y)?;
    s.finish()
}

/// Frequency response from `input` to `output` (H1, H2, Hv) and their coherence.
pub fn frf(input: &[f64], output: &[f64], rate_hz: f64, welch: Welch) -> Result<Frf> {
    Ok(csd(input, output, rate_hz, welch)?.frf())
}

/// Cross-spectra computed as the samples arrive, in the memory of one segment of
/// each signal: the same segments in the same order as [`csd`] on the whole records.
pub struct CsdStream {
    welch: Welch,
    est: Estimator,
    pxx: Vec<f64>,
    pyy: Vec<f64>,
    pxy: Vec<Complex64>,
    pending: [Vec<f64>; 2],
    fx: Vec<Complex64>,
    samples: usize,
    segments: usize,
}

impl std::fmt::Debug for CsdStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CsdStream").field("welch", &self.welch).field("samples", &self.samples).finish()
    }
}

impl CsdStream {
    /// A stream at `rate_hz` cut as `welch` says.
    pub fn new(rate_hz: f64, welch: Welch) -> Result<CsdStream> {
        welch.check("FRF", welch.segment_len, rate_hz)?;
        let est = Estimator::new(welch, rate_hz);
        let n = est.bins();
        Ok(CsdStream {
            pxx: vec![0.0; n],
            pyy: vec![0.0; n],
            pxy: vec![Complex64::new(0.0, 0.0); n],
            pending: [Vec::with_capacity(2 * welch.segment_len), Vec::with_capacity(2 * welch.segment_len)],
            fx: vec![Complex64::new(0.0, 0.0); n],
            welch,
            est,
            samples: 0,
            segments: 0,
        })
    }

    /// Take the next samples of the input `x` and the output `y`, as many of each;
    /// a NaN or infinite one is refused with its index in the whole record.
    pub fn push(&mut self, x: &[f64], y: &[f64]) -> Result<()> {
        if x.len() != y.len() {
            return Err(IdentifyError::LengthMismatch { what: "FRF", left: x.len(), right: y.len() });
        }
        for (what, v) in [("FRF input", x), ("FRF output", y)] {
            if let Some(i) = v.iter().position(|v| !v.is_finite()) {
                return Err(IdentifyError::NonFinite { what, index: self.samples + i, value: v[i] });
            }
        }
        self.samples += x.len();
        let (len, step) = (self.welch.segment_len, self.welch.segment_len - self.welch.overlap);
        let mut at = 0;
        while at < x.len() {
            let take = (len - self.pending[0].len()).min(x.len() - at);
            self.pending[0].extend_from_slice(&x[at..at + take]);
            self.pending[1].extend_from_slice(&y[at..at + take]);
            at += take;
            if self.pending[0].len() == len {
                self.fx.copy_from_slice(self.est.transform(&self.pending[0]));
                let fy = self.est.transform(&self.pending[1]);
                for (k, (x, y)) in self.fx.iter().zip(fy).enumerate() {
                    self.pxx[k] += x.norm_sqr();
                    self.pyy[k] += y.norm_sqr();
                    self.pxy[k] += x.conj() * y;
                }
                self.segments += 1;
                self.pending.iter_mut().for_each(|p| drop(p.drain(..step)));
            }
        }
        Ok(())
    }

    /// Samples of each signal taken so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The spectra of everything pushed (a partial last segment is not used).
    pub fn finish(self) -> Result<CrossSpectra> {
        if self.samples == 0 {
            return Err(IdentifyError::Empty { what: "FRF input" });
        }
        self.welch.check("FRF", self.samples, self.est.rate_hz)?;
        let n = self.est.bins();
        let segments = self.segments;
        let factors: Vec<f64> = self.est.scale(std::iter::repeat_n(1.0, n), segments).collect();
        Ok(CrossSpectra {
            freq_hz: self.est.freqs(),
            pxx: self.est.scale(self.pxx.iter().copied(), segments).collect(),
            pyy: self.est.scale(self.pyy.iter().copied(), segments).collect(),
            pxy: self.pxy.iter().zip(factors).map(|(v, f)| v * f).collect(),
            welch: self.welch,
            segments,
            rate_hz: self.est.rate_hz,
        })
    }
}

/// Windowed FFT of segments, shared by the auto- and cross-spectra.
struct Estimator {
    welch: Welch,
    rate_hz: f64,
    window: Vec<f64>,
    window_power: f64,
    fft: Arc<dyn Fft<f64>>,
    buf: Vec<Complex64>,
    scratch: Vec<Complex64>,
}

impl Estimator {
    fn new(welch: Welch, rate_hz: f64) -> Estimator {
        let n = welch.segment_len;
        let window = welch.taper.coefficients(n);
        let window_power = window.iter().map(|w| w * w).sum();
        let fft = FftPlanner::new().plan_fft_forward(n);
        let scratch = vec![Complex64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        Estimator { welch, rate_hz, window, window_power, fft, buf: vec![Complex64::new(0.0, 0.0); n], scratch }
    }

    fn bins(&self) -> usize {
        self.welch.segment_len / 2 + 1
    }

    fn freqs(&self) -> Vec<f64> {
        let df = self.rate_hz / self.welch.segment_len as f64;
        (0..self.bins()).map(|k| k as f64 * df).collect()
    }

    fn starts(&self, samples: usize) -> impl Iterator<Item = usize> + use<> {
        let step = self.welch.segment_len - self.welch.overlap;
        (0..self.welch.segments(samples)).map(move |i| i * step)
    }

    /// Mean-removed, windowed FFT of one segment; returns the one-sided bins.
    fn transform(&mut self, seg: &[f64]) -> &[Complex64] {
        let mean = seg.iter().sum::<f64>() / seg.len() as f64;
        for ((b, &v), w) in self.buf.iter_mut().zip(seg).zip(&self.window) {
            *b = Complex64::new((v - mean) * w, 0.0);
        }
        self.fft.process_with_scratch(&mut self.buf, &mut self.scratch);
        let bins = self.bins();
        &self.buf[..bins]
    }

    /// Density scaling, averaging over segments and the one-sided doubling.
    fn scale(&self, sums: impl Iterator<Item = f64>, segments: usize) -> impl Iterator<Item = f64> {
        let base = 1.0 / (self.rate_hz * self.window_power * segments as f64);
        let n = self.welch.segment_len;
        let last = self.bins() - 1;
        sums.enumerate().map(move |(k, v)| {
            let edge = k == 0 || (n.is_multiple_of(2) && k == last);
            v * base * if edge { 1.0 } else { 2.0 }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn sine(amp: f64, f: f64, fs: f64, n: usize, phase: f64) -> Vec<f64> {
        (0..n).map(|i| amp * (2.0 * PI * f * i as f64 / fs + phase).sin()).collect()
    }

    /// Hand-computed reference: a single segment of a cosine exactly on bin 4 of a
    /// 32-point periodic Hann window. X[4] = A·N/4 (the window's mean is 1/2, split
    /// over ±4), so the one-sided density is 2·(A·N/4)² / (fs·Σw²) with Σw² = 3N/8.
    #[test]
    fn cosine_on_a_bin_matches_the_closed_form() {
        let (n, fs, a) = (32usize, 64.0, 3.0);
        let x: Vec<f64> = (0..n).map(|i| a * (2.0 * PI * 4.0 * i as f64 / n as f64).cos()).collect();
        let s = psd(&x, fs, Welch { segment_len: n, overlap: 0, taper: Taper::Hann }).unwrap();
        let want = 2.0 * (a * n as f64 / 4.0).powi(2) / (fs * 3.0 * n as f64 / 8.0);
        assert!((s.density[4] - want).abs() / want < 1e-12, "{} vs {want}", s.density[4]);
        assert!((s.freq_hz[4] - 8.0).abs() < 1e-12);
        // The Hann main lobe leaks a quarter of the amplitude into each neighbour.
        assert!((s.density[3] / want - 0.25).abs() < 1e-12);
        assert!(s.density[10] < 1e-20 * want);
    }

    /// The FFT cross-correlation equals the direct sums over the overlap at every
    /// shift, to the FFT's rounding.
    #[test]
    fn cross_correlation_equals_the_direct_sums() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let noise = Normal::new(0.0, 1.0).unwrap();
        for n in [1usize, 2, 7, 64, 1000] {
            let a: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
            let b: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
            let x = cross_correlation(&a, &b).unwrap();
            assert_eq!(x.len(), 2 * n - 1);
            for s in -(n as i64 - 1)..n as i64 {
                let direct: f64 = (0..n as i64)
                    .filter(|i| (0..n as i64).contains(&(i + s)))
                    .map(|i| a[i as usize] * b[(i + s) as usize])
                    .sum();
                let got = x[(n as i64 - 1 + s) as usize];
                assert!((got - direct).abs() < 1e-12 * n as f64, "n {n} shift {s}: {got} vs {direct}");
            }
        }
        assert!(cross_correlation(&[1.0], &[1.0, 2.0]).is_err());
    }

    /// Streamed in chunks of random length, the density is [`psd`]'s on the whole
    /// record, bit for bit, with and without a partial last segment.
    #[test]
    fn streaming_psd_equals_the_in_memory_one() {
        use rand::RngExt;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4970);
        let noise = Normal::new(0.0, 0.5).unwrap();
        for (n, welch) in
            [(100_000, Welch::new(1024)), (54_321, Welch { segment_len: 1000, overlap: 300, taper: Taper::Hamming })]
        {
            let x: Vec<f64> = (0..n).map(|i| 2.0 + (0.01 * i as f64).sin() + noise.sample(&mut rng)).collect();
            let mut s = PsdStream::new(256.0, welch).unwrap();
            let mut at = 0;
            while at < n {
                let k = rng.random_range(1..3000).min(n - at);
                s.push(&x[at..at + k]).unwrap();
                at += k;
            }
            assert_eq!(s.finish().unwrap(), psd(&x, 256.0, welch).unwrap());
        }
        let mut s = PsdStream::new(256.0, Welch::new(512)).unwrap();
        s.push(&[0.0; 100]).unwrap();
        assert!(s.push(&[1.0, f64::INFINITY]).unwrap_err().to_string().contains("sample 101 is inf"));
        assert!(s.finish().unwrap_err().to_string().contains("100 samples"));
        assert!(PsdStream::new(256.0, Welch { segment_len: 8, overlap: 8, taper: Taper::Hann }).is_err());
    }

    /// White noise of variance σ²: flat density σ²/(fs/2) and total power σ², from a
    /// seeded generator.
    #[test]
    fn white_noise_is_flat_at_its_variance() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let sigma = 0.3;
        let normal = Normal::new(0.0, sigma).unwrap();
        let fs = 1280.0;
        let x: Vec<f64> = (0..400_000).map(|_| normal.sample(&mut rng)).collect();
        let s = psd(&x, fs, Welch::new(1024)).unwrap();
        let level = sigma * sigma / (fs / 2.0);
        let mid: Vec<f64> = s.density[10..500].to_vec();
        let mean = mid.iter().sum::<f64>() / mid.len() as f64;
        assert!((mean / level - 1.0).abs() < 0.01, "mean density {mean:e}, want {level:e}");
        assert!((s.total_power() / (sigma * sigma) - 1.0).abs() < 0.01);
        assert_eq!(s.segments, (400_000 - 1024) / 512 + 1);
    }

    /// FRF of a known filter (a two-tap average, H(f) = (1 + e^{-jωT})/2) recovered from
    /// white noise; coherence is 1 where no noise is added.
    #[test]
    fn frf_recovers_a_known_filter() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let normal = Normal::new(0.0, 1.0).unwrap();
        let fs = 100.0;
        let x: Vec<f64> = (0..50_000).map(|_| normal.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..x.len()).map(|i| 0.5 * (x[i] + if i > 0 { x[i - 1] } else { 0.0 })).collect();
        let r = frf(&x, &y, fs, Welch::new(256)).unwrap();
        for k in [5, 40, 100] {
            let w = 2.0 * PI * r.freq_hz[k] / fs;
            let want = (Complex64::new(1.0, 0.0) + Complex64::from_polar(1.0, -w)) * 0.5;
            assert!((r.h1[k] - want).norm() < 0.01, "bin {k}: H1 {} vs {want}", r.h1[k]);
            assert!((r.h2[k] - want).norm() < 0.01, "bin {k}: H2 {} vs {want}", r.h2[k]);
            assert!(r.coherence[k] > 0.99, "bin {k}: coherence {}", r.coherence[k]);
        }
    }

    #[test]
    fn crossing_frequency_of_a_noisy_sine() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4);
        let n = Normal::new(0.0, 0.05).unwrap();
        let x: Vec<f64> =
            (0..10_240).map(|i| (2.0 * PI * 7.3 * i as f64 / 1024.0).sin() + n.sample(&mut rng)).collect();
        let f = crossing_frequency(&x, 1024.0).unwrap().unwrap();
        assert!((f - 7.3).abs() < 0.01, "{f}");
        assert_eq!(crossing_frequency(&[1.0, 2.0, 3.0], 10.0).unwrap(), None);
    }

    #[test]
    fn errors_say_what_is_wrong() {
        let x = vec![0.0; 100];
        let e = psd(&x, 1280.0, Welch::for_resolution(1280.0, 0.05).unwrap()).unwrap_err();
        assert!(matches!(e, IdentifyError::TooShort { needed_s, .. } if (needed_s - 20.0).abs() < 1e-9), "{e}");
        assert!(e.to_string().contains("20.000 s it needs"), "{e}");
        let mut bad = x.clone();
        bad[17] = f64::NAN;
        assert!(matches!(psd(&bad, 1280.0, Welch::new(32)), Err(IdentifyError::NonFinite { index: 17, .. })));
        assert!(matches!(frf(&x, &x[..50], 1280.0, Welch::new(32)), Err(IdentifyError::LengthMismatch { .. })));
        assert!(psd(&x, -1.0, Welch::new(32)).is_err());
        assert!(Welch::for_resolution(1280.0, 0.0).is_err());
    }

    /// Cross-spectra streamed in chunks of random length equal [`csd`]'s on the whole
    /// records bit for bit; Hv of a noise-free response is the response; Welch's
    /// equivalent averages are the textbook's for Hann at 50 % (ρ = 1/6: 1/(1 + 2/36))
    /// and all of them for disjoint rectangular segments.
    #[test]
    fn streaming_csd_and_the_estimators() {
        use rand::RngExt;
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let noise = Normal::new(0.0, 1.0).unwrap();
        let n = 40_000;
        let x: Vec<f64> = (0..n).map(|_| noise.sample(&mut rng)).collect();
        let y: Vec<f64> = (0..n).map(|i| x[i] - 0.6 * if i > 2 { x[i - 3] } else { 0.0 }).collect();
        let welch = Welch::new(500).with(0.75, Taper::Hamming).unwrap();
        assert_eq!(welch.overlap, 375);
        let mut s = CsdStream::new(200.0, welch).unwrap();
        let mut at = 0;
        while at < n {
            let k = rng.random_range(1..1500).min(n - at);
            s.push(&x[at..at + k], &y[at..at + k]).unwrap();
            at += k;
        }
        assert_eq!(s.finish().unwrap(), csd(&x, &y, 200.0, welch).unwrap());
        // A gain (no memory, so no leakage between segments) is recovered exactly.
        let y: Vec<f64> = x.iter().map(|v| -2.5 * v).collect();
        let r = frf(&x, &y, 200.0, Welch::new(256)).unwrap();
        for k in 1..128 {
            let want = Complex64::new(-2.5, 0.0);
            for h in [&r.h1, &r.h2, &r.hv] {
                assert!((h[k] - want).norm() < 1e-9, "bin {k}: {} vs {want}", h[k]);
            }
            assert!((r.coherence[k] - 1.0).abs() < 1e-9);
            assert!(r.relative_radius(k, 0.95) < 1e-4);
        }
        let hann = Welch::new(1024);
        assert!((hann.effective_averages(10_000) - 10_000.0 / (1.0 + 2.0 / 36.0)).abs() < 2.0);
        let boxcar = Welch::new(1024).with(0.0, Taper::Boxcar).unwrap();
        assert_eq!(boxcar.effective_averages(37), 37.0);
        assert!(Welch::new(64).with(1.0, Taper::Hann).is_err());
        let mut s = CsdStream::new(200.0, Welch::new(64)).unwrap();
        assert!(matches!(s.push(&x, &x[1..]), Err(IdentifyError::LengthMismatch { .. })));
    }

    proptest! {
        // A fixed seed, so a failure in CI reproduces (4,000 random-seed cases pass too).
        #![proptest_config(ProptestConfig {
            cases: 64,
            rng_seed: proptest::test_runner::RngSeed::Fixed(2026),
            ..ProptestConfig::default()
        })]

        /// A sine's PSD peak lies within one bin of its frequency, and its power
        /// (A²/2) is the spectrum's integral (Parseval), for any frequency at least
        /// 3 bins (3.75 Hz) from DC and away from Nyquist, any amplitude and phase.
        /// Closer to DC the Hann window's leakage from the negative-frequency image
        /// biases the power: +17 % at 2 Hz (1.6 bins), which a CI run drew.
        #[test]
        fn sine_peak_and_parseval(f in 4.0f64..600.0, amp in 0.01f64..100.0, phase in 0.0f64..std::f64::consts::TAU) {
            let fs = 1280.0;
            let welch = Welch::new(1024);
            let x = sine(amp, f, fs, 16 * 1024, phase);
            let s = psd(&x, fs, welch).unwrap();
            let p = s.peak(0.0, fs / 2.0).unwrap();
            prop_assert!((p.freq_hz - f).abs() <= s.resolution_hz, "peak {} Hz for {} Hz", p.freq_hz, f);
            let power = s.total_power();
            prop_assert!((power / (amp * amp / 2.0) - 1.0).abs() < 0.02, "power {} for amplitude {}", power, amp);
        }
    }
}
