//! Frequency weightings of ISO 2631-1:1997 (as GB/T 4970-2009 applies them) and BS 6841,
//! in their analogue definition (ISO 8041-1:2017, Table 2 and its formulas).
//!
//! `W(s) = Hh · Hl · Ht · Hs` with `s = j2πf`:
//! - band-limiting high-pass `Hh = 1 / (1 + ω1/(Q1 s) + (ω1/s)²)`,
//! - band-limiting low-pass `Hl = 1 / (1 + s/(Q2 ω2) + (s/ω2)²)`, `Q1 = Q2 = 1/√2`,
//! - acceleration-velocity transition `Ht = K (1 + s/ω3) / (1 + s/(Q4 ω4) + (s/ω4)²)`,
//! - upward step `Hs = (1 + s/(Q5 ω5) + (s/ω5)²) / (1 + s/(Q6 ω6) + (s/ω6)²) · (ω5/ω6)²`.
//!
//! A corner the standard leaves out makes its factor 1. This is the reference that the
//! digital (sampled) weighting filters are measured against.

use std::f64::consts::{FRAC_1_SQRT_2, PI};

use num_complex::Complex64;

/// The weightings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Weighting {
    /// Vertical (z), seated, standing and recumbent; feet.
    Wk,
    /// Horizontal (x, y).
    Wd,
    /// Seat back, x.
    Wc,
    /// Rotation.
    We,
    /// Head, recumbent, vertical.
    Wj,
    /// Motion sickness.
    Wf,
    /// BS 6841 / ISO 2631-4 vertical (rail).
    Wb,
}

/// Corner frequencies (Hz), quality factors and gain of one weighting.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Params {
    /// Band-limiting high-pass corner, Hz.
    pub f1: f64,
    /// Band-limiting low-pass corner, Hz.
    pub f2: f64,
    /// Acceleration-velocity transition zero, Hz.
    pub f3: Option<f64>,
    /// Acceleration-velocity transition pole (f4, Q4).
    pub f4: Option<(f64, f64)>,
    /// (f5, Q5, f6, Q6)
    pub step: Option<(f64, f64, f64, f64)>,
    /// Gain.
    pub k: f64,
}

impl Weighting {
    /// Every weighting.
    pub const ALL: [Weighting; 7] =
        [Weighting::Wk, Weighting::Wd, Weighting::Wc, Weighting::We, Weighting::Wj, Weighting::Wf, Weighting::Wb];

    /// ISO 8041-1:2017 Table 2 (Wb: BS 6841).
    pub fn params(self) -> Params {
        use Weighting::*;
        let p = |f1, f2, f3, f4, step, k| Params { f1, f2, f3, f4, step, k };
        match self {
            Wk => p(0.4, 100.0, Some(12.5), Some((12.5, 0.63)), Some((2.37, 0.91, 3.35, 0.91)), 1.0),
            Wd => p(0.4, 100.0, Some(2.0), Some((2.0, 0.63)), None, 1.0),
            Wc => p(0.4, 100.0, Some(8.0), Some((8.0, 0.63)), None, 1.0),
            We => p(0.4, 100.0, Some(1.0), Some((1.0, 0.63)), None, 1.0),
            Wj => p(0.4, 100.0, None, None, Some((3.75, 0.91, 5.32, 0.91)), 1.0),
            Wf => p(0.08, 0.63, None, Some((0.25, 0.86)), Some((0.0625, 0.80, 0.10, 0.80)), 1.0),
            Wb => p(0.4, 100.0, Some(16.0), Some((16.0, 0.55)), Some((2.5, 0.9, 4.0, 0.95)), 1.024),
        }
    }

    /// The complex response at `freq_hz`.
    pub fn response(self, freq_hz: f64) -> Complex64 {
        let p = self.params();
        let s = Complex64::new(0.0, 2.0 * PI * freq_hz);
        let w = |f: f64| 2.0 * PI * f;
        let one = Complex64::new(1.0, 0.0);
        let (w1, w2) = (w(p.f1), w(p.f2));
        let hh = one / (one + w1 / (FRAC_1_SQRT_2 * s) + (w1 / s).powi(2));
        let hl = one / (one + s / (FRAC_1_SQRT_2 * w2) + (s / w2).powi(2));
        let ht = match p.f4 {
            Some((f4, q4)) => {
                let num = p.f3.map_or(one, |f3| one + s / w(f3));
                p.k * num / (one + s / (q4 * w(f4)) + (s / w(f4)).powi(2))
            }
            None => Complex64::new(p.k, 0.0),
        };
        let hs = match p.step {
            Some((f5, q5, f6, q6)) => {
                let (w5, w6) = (w(f5), w(f6));
                (one + s / (q5 * w5) + (s / w5).powi(2)) / (one + s / (q6 * w6) + (s / w6).powi(2)) * (w5 / w6).powi(2)
            }
            None => one,
        };
        hh * hl * ht * hs
    }

    /// |W(f)|, the weighting factor.
    pub fn factor(self, freq_hz: f64) -> f64 {
        self.response(freq_hz).norm()
    }
}

/// One second-order section `(b0 + b1 z⁻¹ + b2 z⁻²) / (1 + a1 z⁻¹ + a2 z⁻²)`, run in
/// transposed direct form II.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    /// Numerator b0, b1, b2.
    pub b: [f64; 3],
    /// Denominator a1, a2 (a0 = 1).
    pub a: [f64; 2],
    z: [f64; 2],
}

impl Biquad {
    /// Bilinear transform (s = 2 fs (1 − z⁻¹)/(1 + z⁻¹), no pre-warping) of
    /// `(n0 + n1 s + n2 s²) / (d0 + d1 s + d2 s²)`.
    fn bilinear(n: [f64; 3], d: [f64; 3], sample_rate_hz: f64) -> Biquad {
        let k = 2.0 * sample_rate_hz;
        let t = |c: [f64; 3]| {
            [c[0] + c[1] * k + c[2] * k * k, 2.0 * c[0] - 2.0 * c[2] * k * k, c[0] - c[1] * k + c[2] * k * k]
        };
        let (nb, da) = (t(n), t(d));
        Biquad { b: [nb[0] / da[0], nb[1] / da[0], nb[2] / da[0]], a: [da[1] / da[0], da[2] / da[0]], z: [0.0; 2] }
    }

    /// [`Biquad::bilinear`] for the crate's other filters.
    pub(crate) fn from_analog(n: [f64; 3], d: [f64; 3], sample_rate_hz: f64) -> Biquad {
        Biquad::bilinear(n, d, sample_rate_hz)
    }

    /// Put the state where a constant input `x` would have left it.
    pub fn settle(&mut self, x: f64) {
        let y = x * (self.b[0] + self.b[1] + self.b[2]) / (1.0 + self.a[0] + self.a[1]);
        self.z = [y - self.b[0] * x, self.b[2] * x - self.a[1] * y];
    }

    #[inline]
    /// Filter one sample.
    pub fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.z[0];
        self.z[0] = self.b[1] * x - self.a[0] * y + self.z[1];
        self.z[1] = self.b[2] * x - self.a[1] * y;
        y
    }
}

/// A weighting as a digital filter: the analogue sections, each bilinear-transformed
/// at the sample rate. Without pre-warping the error grows towards Nyquist: at 1280 Hz,
/// |W| is within 0.1 % of the analogue definition below 20 Hz and 2.1 % low at 80 Hz.
#[derive(Debug, Clone, PartialEq)]
pub struct Filter {
    sections: Vec<Biquad>,
}

impl Filter {
    /// `None` when the sample rate is not finite and positive, or too low for the
    /// weighting's upper band limit (the bilinear map needs f2 below Nyquist).
    pub fn new(w: Weighting, sample_rate_hz: f64) -> Option<Filter> {
        let p = w.params();
        if !(sample_rate_hz.is_finite() && sample_rate_hz > 2.0 * p.f2) {
            return None;
        }
        let om = |f: f64| 2.0 * PI * f;
        let (w1, w2) = (om(p.f1), om(p.f2));
        let q = FRAC_1_SQRT_2;
        let mut sections = vec![
            Biquad::bilinear([0.0, 0.0, 1.0], [w1 * w1, w1 / q, 1.0], sample_rate_hz),
            Biquad::bilinear([1.0, 0.0, 0.0], [1.0, 1.0 / (q * w2), 1.0 / (w2 * w2)], sample_rate_hz),
        ];
        match p.f4 {
            Some((f4, q4)) => {
                let w4 = om(f4);
                let n1 = p.f3.map_or(0.0, |f3| p.k / om(f3));
                sections.push(Biquad::bilinear(
                    [p.k, n1, 0.0],
                    [1.0, 1.0 / (q4 * w4), 1.0 / (w4 * w4)],
                    sample_rate_hz,
                ));
            }
            None if p.k != 1.0 => sections.push(Biquad::bilinear([p.k, 0.0, 0.0], [1.0, 0.0, 0.0], sample_rate_hz)),
            None => {}
        }
        if let Some((f5, q5, f6, q6)) = p.step {
            let (w5, w6) = (om(f5), om(f6));
            let g = (w5 / w6).powi(2);
            sections.push(Biquad::bilinear(
                [g, g / (q5 * w5), g / (w5 * w5)],
                [1.0, 1.0 / (q6 * w6), 1.0 / (w6 * w6)],
                sample_rate_hz,
            ));
        }
        Some(Filter { sections })
    }

    /// Filter one sample.
    #[inline]
    pub fn step(&mut self, x: f64) -> f64 {
        self.sections.iter_mut().fold(x, |v, s| s.step(v))
    }

    /// Filter a whole signal from rest.
    pub fn apply(&mut self, x: &[f64]) -> Vec<f64> {
        x.iter().map(|&v| self.step(v)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Steady-state gain of the digital filter for a sine, by least-squares fit of the
    /// output's last whole seconds to sin and cos at that frequency.
    fn digital_gain(w: Weighting, fs: f64, f: f64) -> f64 {
        let mut filt = Filter::new(w, fs).unwrap();
        let settle = (60.0 / f.min(1.0) * fs) as usize; // long enough for 0.1 Hz corners to settle
        let n = settle + (20.0 * fs) as usize;
        let (mut ss, mut sc) = (0.0, 0.0);
        let mut count = 0.0;
        for i in 0..n {
            let t = i as f64 / fs;
            let y = filt.step((2.0 * PI * f * t).sin());
            if i >= settle {
                ss += y * (2.0 * PI * f * t).sin();
                sc += y * (2.0 * PI * f * t).cos();
                count += 1.0;
            }
        }
        2.0 * (ss * ss + sc * sc).sqrt() / count
    }

    /// The digital Wk and Wd at 1280 Hz against their analogue definition (itself
    /// checked against ISO 8041-1 Annex B): the bilinear transform's known error is
    /// under 0.1 % below 20 Hz, 0.57 % low at 50 Hz and 2.1 % low at 80 Hz.
    #[test]
    fn digital_filter_follows_the_analogue_weighting() {
        // Sines of known amplitude through every weighting: the steady-state gain is the
        // analogue factor (Wf, for motion sickness, at a rate suited to its 0.08-0.63 Hz).
        for w in Weighting::ALL {
            let (fs, freqs): (f64, &[f64]) = match w {
                Weighting::Wf => (64.0, &[0.1, 0.2, 0.3, 0.5]),
                _ => (1280.0, &[0.5, 1.0, 2.0, 4.0, 8.0, 12.5, 16.0, 20.0]),
            };
            for &f in freqs {
                let (d, a) = (digital_gain(w, fs, f), w.factor(f));
                assert!((d - a).abs() / a < 1e-3, "{w:?} {f} Hz: digital {d:.5}, analogue {a:.5}");
            }
        }
        let low = |f: f64| 1.0 - digital_gain(Weighting::Wk, 1280.0, f) / Weighting::Wk.factor(f);
        assert!((0.004..0.008).contains(&low(50.0)), "50 Hz: {:.4}", low(50.0));
        assert!((0.018..0.024).contains(&low(80.0)), "80 Hz: {:.4}", low(80.0));
        assert!(Filter::new(Weighting::Wk, 150.0).is_none(), "below 2 f2 the map folds the band");
        assert!(Filter::new(Weighting::Wk, f64::NAN).is_none());
    }

    /// ISO 8041-1:2017 Annex B: weighting factors at the exact one-third-octave centres
    /// 10^(n/10) Hz (four significant digits, so agreement to 0.1 % is expected).
    #[test]
    fn factors_match_iso_8041_annex_b() {
        let cases = [
            (Weighting::Wk, 0, 0.4825),
            (Weighting::Wk, 6, 0.9648),
            (Weighting::Wk, 8, 1.054),
            (Weighting::Wk, 10, 0.9884),
            (Weighting::Wk, 12, 0.7743),
            (Weighting::Wk, 20, 0.08873),
            (Weighting::Wd, 0, 1.011),
            (Weighting::Wd, 6, 0.5143),
            (Weighting::Wd, 10, 0.2017),
            (Weighting::Wd, 20, 0.01414),
        ];
        for (w, n, want) in cases {
            let f = 10f64.powf(n as f64 / 10.0);
            let got = w.factor(f);
            assert!((got - want).abs() / want < 1e-3, "{w:?} at {f:.3} Hz: {got:.5}, ISO 8041-1 gives {want}");
        }
    }

    /// Asymptotes: every weighting falls away outside its band (the band-limiting
    /// filters are second order), and Wk passes about 1 in the 5-8 Hz range where
    /// people are most sensitive to vertical vibration.
    #[test]
    fn band_limits() {
        for w in Weighting::ALL {
            let p = w.params();
            assert!(w.factor(p.f1 / 100.0) < 1e-3, "{w:?} below band");
            assert!(w.factor(p.f2 * 100.0) < 1e-3, "{w:?} above band");
        }
        assert!((0.99..1.07).contains(&Weighting::Wk.factor(6.3)));
    }
}
