//! Drive iteration for a rig with several actuators: the drives `d` (one per actuator)
//! that make the responses `r` (one per control channel, as many or more) reproduce
//! the targets `T`, with the rig's FRF matrix `H` (responses × drives,
//! [`crate::spectral::mimo`]). As for one channel, on the FFT of the whole record and
//! in the band: `d₀ = H⁺ T`, then `d ← d + g H⁺ (T − r)`, with `H⁺` the inverse of `H`
//! (its least-squares pseudo-inverse where there are more responses than drives).
//!
//! A bin is not corrected where the FRF matrix has no estimate (coherent drives), where
//! a response's multiple coherence is below `min_coherence`, or where `H` is nearly
//! singular (its condition number above [`MAX_CONDITION`]): there `H⁺` would turn noise
//! into large drives. Those bins keep their drive.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use super::{back, check, forward};
use crate::error::{IdentifyError, Result};
use crate::spectral::mimo::FrfMatrix;

/// Above this condition number of `H` a bin is not corrected.
pub const MAX_CONDITION: f64 = 1e3;

/// The inverse of a rig's FRF matrix over a band.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseFrfMatrix {
    freq_hz: Vec<f64>,
    h: Vec<Option<DMatrix<Complex64>>>,
    band_hz: (f64, f64),
    drives: usize,
    responses: usize,
}

impl InverseFrfMatrix {
    /// From an FRF matrix (responses × drives); the band corrected in and the least
    /// multiple coherence of every response where the matrix is trusted.
    pub fn new(m: &FrfMatrix, band_hz: (f64, f64), min_coherence: f64) -> Result<InverseFrfMatrix> {
        let bad = |why: String| IdentifyError::NotFound { what: "multi-channel drive iteration", why };
        let Some(first) = m.h1.iter().flatten().next() else {
            return Err(bad("the FRF matrix has no estimate at any frequency: the drives were coherent".into()));
        };
        let (responses, drives) = first.shape();
        if responses < drives {
            return Err(bad(format!(
                "{drives} drives and {responses} responses: a drive per response at most (more drives than \
                 responses have no single solution)"
            )));
        }
        let top = m.freq_hz.last().copied().unwrap_or(0.0);
        let (lo, hi) = band_hz;
        if !(lo >= 0.0 && hi > lo && hi <= top) {
            return Err(bad(format!("the band {lo}-{hi} Hz must rise and lie within the FRF's 0-{top} Hz")));
        }
        let h: Vec<Option<DMatrix<Complex64>>> =
            m.h1.iter()
                .zip(&m.coherence)
                .map(|(h, g)| {
                    let h = h.as_ref().filter(|h| h.iter().all(|v| v.is_finite()))?;
                    let sv = h.singular_values();
                    let trusted =
                        g.iter().all(|g| *g >= min_coherence) && sv.min() > 0.0 && sv.max() / sv.min() <= MAX_CONDITION;
                    trusted.then(|| h.clone())
                })
                .collect();
        if !m.freq_hz.iter().zip(&h).any(|(f, h)| h.is_some() && (lo..=hi).contains(f)) {
            return Err(bad(format!(
                "no frequency in {lo}-{hi} Hz has a trusted FRF matrix (multiple coherence {min_coherence} or more, \
                 condition number {MAX_CONDITION} or less): identify again with stronger, uncorrelated drives"
            )));
        }
        Ok(InverseFrfMatrix { freq_hz: m.freq_hz.clone(), h, band_hz, drives, responses })
    }

    /// Drives (actuators) and responses (control channels).
    pub fn shape(&self) -> (usize, usize) {
        (self.drives, self.responses)
    }

    /// `H⁺` at `f`, from `H` interpolated linearly between the two bins about it, or
    /// `None` where it is not trusted or out of the band.
    fn inverse_at(&self, f: f64) -> Option<DMatrix<Complex64>> {
        if !(self.band_hz.0..=self.band_hz.1).contains(&f) {
            return None;
        }
        let k = self.freq_hz.partition_point(|x| *x < f);
        let h = if k == 0 {
            self.h[0].clone()?
        } else {
            let (a, b) = (self.h[k - 1].as_ref()?, self.h.get(k)?.as_ref()?);
            let u = (f - self.freq_hz[k - 1]) / (self.freq_hz[k] - self.freq_hz[k - 1]);
            a * Complex64::new(1.0 - u, 0.0) + b * Complex64::new(u, 0.0)
        };
        if self.drives == self.responses { h.try_inverse() } else { h.pseudo_inverse(0.0).ok() }
    }

    /// `scale · H⁺ x` on the records' FFT, per bin in the band; bins not trusted are 0.
    fn apply(&self, x: &[&[f64]], rate_hz: f64, scale: f64) -> Result<Vec<Vec<f64>>> {
        if x.len() != self.responses {
            return Err(IdentifyError::NotFound {
                what: "multi-channel drive iteration",
                why: format!("{} records given for the rig's {} responses", x.len(), self.responses),
            });
        }
        let n = x[0].len();
        for r in x {
            check(r, rate_hz)?;
            if r.len() != n {
                return Err(IdentifyError::LengthMismatch {
                    what: "multi-channel drive iteration",
                    left: n,
                    right: r.len(),
                });
            }
        }
        let spectra: Vec<Vec<Complex64>> = x.iter().map(|r| forward(r)).collect();
        let mut out = vec![vec![Complex64::new(0.0, 0.0); n]; self.drives];
        for k in 0..=n / 2 {
            let Some(inv) = self.inverse_at(k as f64 * rate_hz / n as f64) else { continue };
            let v = DVector::from_iterator(self.responses, spectra.iter().map(|s| s[k]));
            let d = inv * v * Complex64::new(scale, 0.0);
            for (o, d) in out.iter_mut().zip(d.iter()) {
                o[k] = *d;
            }
        }
        Ok(out.into_iter().map(back).collect())
    }

    /// The first drives for `targets` (one per response): `H⁺ T` in the band, nothing
    /// out of it.
    pub fn initial_drive(&self, targets: &[&[f64]], rate_hz: f64) -> Result<Vec<Vec<f64>>> {
        self.apply(targets, rate_hz, 1.0)
    }

    /// The drives' correction `g H⁺ e` for the errors `e = T − r` (one per response).
    pub fn correction(&self, errors: &[&[f64]], rate_hz: f64, gain: f64) -> Result<Vec<Vec<f64>>> {
        self.apply(errors, rate_hz, gain)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::drive::{band_pass, nrmse};
    use crate::spectral::mimo::frf_matrix;
    use crate::spectral::{Taper, Welch};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// A coupled two-actuator "rig": each response is both drives through short FIR
    /// paths (the cross paths a third to two thirds of the direct ones), softened by a
    /// cubic term, plus a little noise.
    fn rig(d: &[Vec<f64>], seed: u64) -> Vec<Vec<f64>> {
        let paths: [[&[f64]; 2]; 2] = [[&[0.6, 0.3, 0.1], &[0.2, 0.3, 0.1]], [&[0.0, 0.4, 0.2], &[0.7, 0.2, 0.1]]];
        let fir = |h: &[f64], x: &[f64]| -> Vec<f64> {
            (0..x.len())
                .map(|n| h.iter().enumerate().filter(|(i, _)| *i <= n).map(|(i, c)| c * x[n - i]).sum())
                .collect()
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let noise = Normal::new(0.0, 1e-3).unwrap();
        (0..2)
            .map(|o| {
                let (a, b) = (fir(paths[o][0], &d[0]), fir(paths[o][1], &d[1]));
                // A softening cubic: the rig's gain depends on the level, so an FRF
                // identified at one level leaves an error at another.
                a.iter().zip(&b).map(|(a, b)| (a + b) - 0.05 * (a + b).powi(3) + noise.sample(&mut rng)).collect()
            })
            .collect()
    }

    fn white(seed: u64, n: usize) -> Vec<f64> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let d = Normal::new(0.0, 1.0).unwrap();
        (0..n).map(|_| d.sample(&mut rng)).collect()
    }

    /// Identify the coupled rig with two uncorrelated random drives, then reproduce two
    /// targets made by other drives at another level: the matrix's first drives miss by
    /// a few per cent (the cubic), and by the sixth play both are under 0.5 %;
    /// inverting each channel on its own (ignoring the cross paths) leaves an error of
    /// tens of per cent.
    #[test]
    fn reproduces_two_coupled_targets() {
        let (rate, n, band) = (256.0, 1 << 15, (1.0, 100.0));
        let drives = vec![white(1, n), white(2, n)];
        let resp = rig(&drives, 3);
        let welch = Welch::new(512).with(0.5, Taper::Hann).unwrap();
        let m = frf_matrix(&[&drives[0], &drives[1]], &[&resp[0], &resp[1]], rate, welch).unwrap();
        let inv = InverseFrfMatrix::new(&m, band, 0.5).unwrap();
        assert_eq!(inv.shape(), (2, 2));
        // The targets: what the rig does with two other (band-limited) drives.
        let road: Vec<Vec<f64>> = [4, 5].iter().map(|s| band_pass(&white(*s, n), rate, band).unwrap()).collect();
        let target = rig(&road, 6);
        let t: Vec<&[f64]> = target.iter().map(Vec::as_slice).collect();
        let err =
            |r: &[Vec<f64>]| -> Vec<f64> { (0..2).map(|o| nrmse(&target[o], &r[o], rate, band).unwrap()).collect() };
        // Iterate: play, measure, correct with a gain of 0.8.
        let mut d = inv.initial_drive(&t, rate).unwrap();
        let mut errors: Vec<Vec<f64>> = Vec::new();
        for play in 0..6 {
            let r = rig(&d, 7 + play);
            errors.push(err(&r));
            let e: Vec<Vec<f64>> = (0..2).map(|o| target[o].iter().zip(&r[o]).map(|(a, b)| a - b).collect()).collect();
            let corr = inv.correction(&[&e[0], &e[1]], rate, 0.8).unwrap();
            d.iter_mut().zip(&corr).for_each(|(d, c)| d.iter_mut().zip(c).for_each(|(d, c)| *d += c));
        }
        // Each channel inverted alone: the direct paths' H11 and H22 only.
        let diagonal: Vec<Vec<f64>> = (0..2)
            .map(|o| {
                let single = crate::drive::InverseFrf::new(
                    &m.freq_hz,
                    &m.h1
                        .iter()
                        .map(|h| h.as_ref().map_or(Complex64::new(0.0, 0.0), |h| h[(o, o)]))
                        .collect::<Vec<_>>(),
                    &vec![1.0; m.freq_hz.len()],
                    band,
                    0.5,
                )
                .unwrap();
                single.initial_drive(&target[o], rate, false).unwrap()
            })
            .collect();
        let alone = err(&rig(&diagonal, 10));
        eprintln!("error per play {errors:.4?}; each channel inverted alone {alone:.4?}");
        // The first drive misses by the cubic's level dependence, and each play does
        // better.
        assert!(errors[0].iter().all(|e| *e > 0.01 && *e < 0.1), "first play {:?}", errors[0]);
        for w in errors.windows(2) {
            assert!(w[1].iter().zip(&w[0]).all(|(b, a)| b < a), "the error did not fall: {errors:?}");
        }
        assert!(errors[5].iter().all(|e| *e < 0.005), "sixth play {:?}", errors[5]);
        assert!(alone.iter().all(|e| *e > 0.2), "alone {alone:?}");
    }

    /// More drives than responses, records that do not fit, coherent drives: refused.
    #[test]
    fn refusals() {
        let (rate, n) = (256.0, 8192);
        let welch = Welch::new(256);
        let x = white(1, n);
        let y = white(2, n);
        let m = frf_matrix(&[&x, &y], &[&x], rate, welch).unwrap();
        assert!(InverseFrfMatrix::new(&m, (1.0, 50.0), 0.5).unwrap_err().to_string().contains("2 drives and 1"));
        let twice: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
        let m = frf_matrix(&[&x, &twice], &[&x, &y], rate, welch).unwrap();
        assert!(InverseFrfMatrix::new(&m, (1.0, 50.0), 0.5).unwrap_err().to_string().contains("coherent"));
        let m = frf_matrix(&[&x, &y], &[&x, &y], rate, welch).unwrap();
        let inv = InverseFrfMatrix::new(&m, (1.0, 50.0), 0.5).unwrap();
        assert!(inv.initial_drive(&[&x], rate).is_err());
        assert!(matches!(inv.initial_drive(&[&x, &y[..100]], rate), Err(IdentifyError::LengthMismatch { .. })));
        assert!(InverseFrfMatrix::new(&m, (1.0, 500.0), 0.5).is_err());
    }
}
