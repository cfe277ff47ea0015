//! Road inputs: ISO 8608 random profiles, the triangular pulse of the pulse-input ride
//! test, and a step.
//!
//! ISO 8608: displacement PSD `Gd(n) = Gd(n0)·(n/n0)^(−w)`, n0 = 0.1 cycles/m,
//! waviness w = 2; class A is 16e-6 m³, each class up is four times the previous.
//! Profiles are sums of cosines on a grid of spatial frequencies `k/L` with random
//! phases, `z(x) = Σ √(2·Gd(n)·Δn)·cos(2πnx + φ)`, evaluated by one inverse FFT.

use std::f64::consts::PI;

use num_complex::Complex64;
use rustfft::FftPlanner;

/// ISO 8608 road class, A (smoothest) to H.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum RoadClass {
    /// Very good (motorway).
    A,
    /// Good (asphalt).
    B,
    /// Average.
    C,
    /// Poor.
    D,
    /// Very poor.
    E,
    /// Class F.
    F,
    /// Class G.
    G,
    /// Class H.
    H,
}

impl RoadClass {
    /// Geometric mean of the class, Gd(n0) in m³.
    pub fn gd_n0_m3(self) -> f64 {
        16e-6 * 4f64.powi(self as i32)
    }

    /// A class by its letter, either case.
    pub fn parse(s: &str) -> Option<RoadClass> {
        use RoadClass::*;
        Some(match s.trim().to_ascii_uppercase().as_str() {
            "A" => A,
            "B" => B,
            "C" => C,
            "D" => D,
            "E" => E,
            "F" => F,
            "G" => G,
            "H" => H,
            _ => return None,
        })
    }
}

/// Reference spatial frequency of ISO 8608, cycles/m.
pub const N0_CYCLES_M: f64 = 0.1;

/// A road height profile on a regular grid, heights in m.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    /// Grid spacing, m.
    pub spacing_m: f64,
    /// Heights on the grid, m.
    pub height_m: Vec<f64>,
}

impl Profile {
    /// An ISO 8608 profile of `length_m` at `spacing_m`, with spatial frequencies from
    /// `n_min` to `n_max` cycles/m (ISO 8608 suggests 0.011 to 2.83; a vehicle filters
    /// out the rest). `phases` draws φ for each component in order (uniform in
    /// [0, 2π)), so a seeded generator gives a repeatable road.
    pub fn iso8608(
        class: RoadClass,
        length_m: f64,
        spacing_m: f64,
        band_cycles_m: (f64, f64),
        mut phases: impl FnMut() -> f64,
    ) -> Profile {
        let n = ((length_m / spacing_m).ceil() as usize).next_power_of_two().max(2);
        let span = n as f64 * spacing_m;
        let dn = 1.0 / span;
        let mut spec = vec![Complex64::new(0.0, 0.0); n];
        for (k, s) in spec.iter_mut().enumerate().take(n / 2).skip(1) {
            let f = k as f64 * dn;
            if f < band_cycles_m.0 || f > band_cycles_m.1 {
                continue;
            }
            let amp = (2.0 * class.gd_n0_m3() * (f / N0_CYCLES_M).powi(-2) * dn).sqrt();
            *s = Complex64::from_polar(amp, phases());
        }
        // Σ A cos(2π k j / N + φ) is the real part of the inverse DFT's sum.
        FftPlanner::new().plan_fft_inverse(n).process(&mut spec);
        let keep = ((length_m / spacing_m).ceil() as usize + 1).min(n);
        Profile { spacing_m, height_m: spec.iter().take(keep).map(|c| c.re).collect() }
    }

    /// A flat road with one symmetric triangular bump of `height_m` over `length_m`,
    /// starting at `at_m`.
    pub fn triangular_pulse(total_m: f64, spacing_m: f64, at_m: f64, height_m: f64, length_m: f64) -> Profile {
        let n = (total_m / spacing_m).ceil() as usize + 1;
        let h = (0..n)
            .map(|i| {
                let u = (i as f64 * spacing_m - at_m) / length_m;
                if (0.0..=1.0).contains(&u) { height_m * (1.0 - (2.0 * u - 1.0).abs()) } else { 0.0 }
            })
            .collect();
        Profile { spacing_m, height_m: h }
    }

    /// Height at distance `x_m`, linearly interpolated; level with the first or last
    /// point beyond the ends (an axle behind the start stands on the road's start).
    pub fn at(&self, x_m: f64) -> f64 {
        let u = x_m / self.spacing_m;
        let last = self.height_m.len().saturating_sub(1);
        if self.height_m.is_empty() || u.is_nan() {
            return 0.0;
        }
        if u <= 0.0 {
            return self.height_m[0];
        }
        if u >= last as f64 {
            return self.height_m[last];
        }
        let i = u.floor() as usize;
        let f = u - i as f64;
        self.height_m[i] * (1.0 - f) + self.height_m[i + 1] * f
    }

    /// The road under an axle `behind_m` behind the front one, for a vehicle at
    /// `speed_m_s` sampled at `rate_hz`.
    pub fn under_axle(&self, speed_m_s: f64, rate_hz: f64, samples: usize, behind_m: f64) -> Vec<f64> {
        (0..samples).map(|i| self.at(speed_m_s * i as f64 / rate_hz - behind_m)).collect()
    }

    /// The road as a tyre of contact length `contact_m` feels it: the profile averaged
    /// over the contact patch centred under the axle (the flat-plank approximation of
    /// tyre enveloping: a bump shorter than the patch is spread over it and lowered, a
    /// wave much longer than it passes unchanged). A contact of 0 is [`Profile::under_axle`].
    pub fn under_tyre(&self, speed_m_s: f64, rate_hz: f64, samples: usize, behind_m: f64, contact_m: f64) -> Vec<f64> {
        // Points across the patch at the profile's own spacing (at least 2).
        let k = ((contact_m / self.spacing_m).ceil() as usize).max(1) + 1;
        (0..samples)
            .map(|i| {
                let x = speed_m_s * i as f64 / rate_hz - behind_m;
                if contact_m <= 0.0 {
                    return self.at(x);
                }
                // The trapezoidal mean over [x − c/2, x + c/2].
                let step = contact_m / (k - 1) as f64;
                let ends = 0.5 * (self.at(x - contact_m / 2.0) + self.at(x + contact_m / 2.0));
                let inner: f64 = (1..k - 1).map(|j| self.at(x - contact_m / 2.0 + j as f64 * step)).sum();
                (ends + inner) / (k - 1) as f64
            })
            .collect()
    }

    /// Length of the profile, m.
    pub fn length_m(&self) -> f64 {
        (self.height_m.len().saturating_sub(1)) as f64 * self.spacing_m
    }
}

/// Uniform phase in [0, 2π) from a raw 64-bit random number.
pub fn phase_from_u64(r: u64) -> f64 {
    (r >> 11) as f64 / (1u64 << 53) as f64 * 2.0 * PI
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::{Welch, psd};

    /// The generated profile's own PSD (Welch, in space) follows Gd(n0)·(n/n0)^−2 for
    /// class C, and its variance matches the integral of the PSD over the band.
    #[test]
    fn iso8608_profile_has_its_class_spectrum() {
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            phase_from_u64(state)
        };
        let (dx, band) = (0.05, (0.01, 5.0));
        let p = Profile::iso8608(RoadClass::C, 20_000.0, dx, band, &mut next);
        let s = psd(&p.height_m, 1.0 / dx, Welch::new(4096)).unwrap();
        for n in [0.05, 0.1, 0.5, 1.0, 2.0] {
            let (lo, hi) = (n / 1.26, n * 1.26);
            let measured = s.band_power(lo, hi) / (hi - lo);
            let want = RoadClass::C.gd_n0_m3() * (n / N0_CYCLES_M).powi(-2);
            // Geometric mean over the band of a n^-2 law: Gd(n0)·n0²/(lo·hi).
            let want_band = RoadClass::C.gd_n0_m3() * N0_CYCLES_M.powi(2) / (lo * hi);
            assert!((measured / want_band - 1.0).abs() < 0.2, "n = {n}: {measured:e} vs {want:e}");
        }
        let var = p.height_m.iter().map(|h| h * h).sum::<f64>() / p.height_m.len() as f64;
        let want = RoadClass::C.gd_n0_m3() * N0_CYCLES_M.powi(2) * (1.0 / band.0 - 1.0 / band.1);
        assert!((var / want - 1.0).abs() < 0.1, "variance {var:e} vs {want:e}");
        assert!((RoadClass::A.gd_n0_m3() - 16e-6).abs() < 1e-12 && (RoadClass::D.gd_n0_m3() - 1024e-6).abs() < 1e-12);
    }

    #[test]
    fn pulse_and_interpolation() {
        let p = Profile::triangular_pulse(10.0, 0.01, 5.0, 0.06, 0.4);
        assert!((p.at(5.2) - 0.06).abs() < 1e-9);
        assert!((p.at(5.1) - 0.03).abs() < 1e-9);
        assert_eq!(p.at(4.0), 0.0);
        assert_eq!(p.at(-1.0), 0.0);
        let step = Profile { spacing_m: 1.0, height_m: vec![0.5, 0.0] };
        assert_eq!((step.at(-3.0), step.at(9.0)), (0.5, 0.0), "level beyond the ends");
        let under = p.under_axle(10.0, 100.0, 100, 0.0);
        assert!((under[52] - 0.06).abs() < 1e-9);
    }

    #[test]
    fn a_tyre_envelops_a_short_bump_and_rides_a_long_wave() {
        // A 60 mm × 0.4 m triangle under a 0.4 m patch: centred, the patch averages the
        // whole triangle, area 0.012 m² over 0.4 m = 30 mm; the area under the path is
        // kept (the mean's integral equals the bump's).
        let p = Profile::triangular_pulse(10.0, 0.001, 5.0, 0.06, 0.4);
        let t = p.under_tyre(1.0, 1000.0, 10_000, 0.0, 0.4);
        assert!((t[5200] - 0.03).abs() < 1e-6, "{}", t[5200]);
        let area: f64 = t.iter().sum::<f64>() * 1e-3;
        assert!((area - 0.012).abs() < 1e-6, "{area}");
        assert!(t[4801] > 0.0 && t[4799] == 0.0, "the patch meets the bump 0.2 m early");
        // A 20 m wave under a 0.25 m patch: the mean of a sine over c is
        // sinc(c/λ) times it, 0.99872 here.
        let wave = Profile {
            spacing_m: 0.01,
            height_m: (0..5000).map(|i| (2.0 * std::f64::consts::PI * i as f64 * 0.01 / 20.0).sin()).collect(),
        };
        let t = wave.under_tyre(1.0, 100.0, 4000, 0.0, 0.25);
        let x = std::f64::consts::PI * 0.25 / 20.0;
        let sinc = x.sin() / x;
        assert!((t[1500] - sinc * (2.0 * std::f64::consts::PI * 15.0 / 20.0).sin()).abs() < 1e-5);
        assert_eq!(wave.under_tyre(1.0, 100.0, 10, 0.0, 0.0), wave.under_axle(1.0, 100.0, 10, 0.0));
    }
}
