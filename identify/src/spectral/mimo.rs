//! The frequency-response matrix of a system with several inputs and outputs (a rig
//! with two actuators, a vehicle on four posters), by Welch averaging of the spectral
//! matrices on the segments and windows of [`super::CsdStream`]:
//!
//! `H₁(f) = G_yx(f) G_xx(f)⁻¹`, with `G_xx = E[X Xᴴ]` (inputs × inputs) and
//! `G_yx = E[Y Xᴴ]` (outputs × inputs), Bendat & Piersol, *Random Data* (4th ed.,
//! 2010), §7.3. With one input it is the single-channel H1. The inputs may be
//! correlated (each actuator's drive feels the other's through the specimen) as long as
//! they are not coherent: the condition number of `G_xx` says how near that is, and a
//! bin where it passes [`MAX_CONDITION`] has no estimate. The multiple coherence of
//! output `i`, `γ²ᵢ = (G_yx G_xx⁻¹ G_xy)ᵢᵢ / G_yyᵢᵢ`, is the share of its power the
//! inputs explain (§7.3.3).

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::{Estimator, Welch};
use crate::{IdentifyError, Result};

/// Above this condition number of the inputs' spectral matrix a bin is left out: the
/// inputs are as good as coherent there, and `G_xx⁻¹` amplifies the noise by as much.
pub const MAX_CONDITION: f64 = 1e6;

/// The FRF matrix over frequency.
#[derive(Debug, Clone, PartialEq)]
pub struct FrfMatrix {
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// H₁ per bin, outputs × inputs; `None` where the inputs are as good as coherent.
    pub h1: Vec<Option<DMatrix<Complex64>>>,
    /// Multiple coherence per bin and output, 0 to 1 (0 where `h1` is `None`).
    pub coherence: Vec<Vec<f64>>,
    /// Condition number of the inputs' spectral matrix per bin (infinite where it is
    /// singular).
    pub condition: Vec<f64>,
    /// Segments averaged.
    pub segments: usize,
    /// The segmenting used.
    pub welch: Welch,
}

impl FrfMatrix {
    /// `H[output][input]` at bin `k`.
    pub fn at(&self, k: usize, output: usize, input: usize) -> Option<Complex64> {
        self.h1.get(k)?.as_ref().map(|h| h[(output, input)])
    }
}

/// The spectral matrices of several inputs and outputs, computed as the samples arrive
/// in the memory of one segment of each.
pub struct FrfMatrixStream {
    est: Estimator,
    welch: Welch,
    inputs: usize,
    outputs: usize,
    /// Per bin, `Σ X Xᴴ` (inputs × inputs), `Σ Y Xᴴ` (outputs × inputs), `Σ |Y|²`.
    gxx: Vec<DMatrix<Complex64>>,
    gyx: Vec<DMatrix<Complex64>>,
    gyy: Vec<Vec<f64>>,
    pending: Vec<Vec<f64>>,
    spectra: Vec<Vec<Complex64>>,
    samples: usize,
    segments: usize,
}

impl std::fmt::Debug for FrfMatrixStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FrfMatrixStream")
            .field("inputs", &self.inputs)
            .field("outputs", &self.outputs)
            .field("samples", &self.samples)
            .finish()
    }
}

impl FrfMatrixStream {
    /// A stream of `inputs` and `outputs` signals at `rate_hz`, cut as `welch` says.
    pub fn new(inputs: usize, outputs: usize, rate_hz: f64, welch: Welch) -> Result<FrfMatrixStream> {
        if inputs == 0 || outputs == 0 {
            return Err(IdentifyError::NotFound {
                what: "FRF matrix",
                why: format!("{inputs} inputs and {outputs} outputs: give one of each at least"),
            });
        }
        welch.check("FRF matrix", welch.segment_len, rate_hz)?;
        let est = Estimator::new(welch, rate_hz);
        let n = est.bins();
        let zero = Complex64::new(0.0, 0.0);
        Ok(FrfMatrixStream {
            gxx: vec![DMatrix::from_element(inputs, inputs, zero); n],
            gyx: vec![DMatrix::from_element(outputs, inputs, zero); n],
            gyy: vec![vec![0.0; outputs]; n],
            pending: vec![Vec::with_capacity(2 * welch.segment_len); inputs + outputs],
            spectra: vec![Vec::new(); inputs + outputs],
            est,
            welch,
            inputs,
            outputs,
            samples: 0,
            segments: 0,
        })
    }

    /// Take the next samples of every input and output, as many of each; a NaN or
    /// infinite one is refused with its index in the whole record.
    pub fn push(&mut self, inputs: &[&[f64]], outputs: &[&[f64]]) -> Result<()> {
        if inputs.len() != self.inputs || outputs.len() != self.outputs {
            return Err(IdentifyError::NotFound {
                what: "FRF matrix",
                why: format!(
                    "{} inputs and {} outputs pushed to a stream of {} and {}",
                    inputs.len(),
                    outputs.len(),
                    self.inputs,
                    self.outputs
                ),
            });
        }
        let all: Vec<&[f64]> = inputs.iter().chain(outputs).copied().collect();
        let n = all[0].len();
        if let Some(other) = all.iter().find(|s| s.len() != n) {
            return Err(IdentifyError::LengthMismatch { what: "FRF matrix", left: n, right: other.len() });
        }
        for (c, v) in all.iter().enumerate() {
            if let Some(i) = v.iter().position(|v| !v.is_finite()) {
                let what = if c < self.inputs { "FRF matrix input" } else { "FRF matrix output" };
                return Err(IdentifyError::NonFinite { what, index: self.samples + i, value: v[i] });
            }
        }
        self.samples += n;
        let (len, step) = (self.welch.segment_len, self.welch.segment_len - self.welch.overlap);
        let mut at = 0;
        while at < n {
            let take = (len - self.pending[0].len()).min(n - at);
            for (p, s) in self.pending.iter_mut().zip(&all) {
                p.extend_from_slice(&s[at..at + take]);
            }
            at += take;
            if self.pending[0].len() == len {
                self.segment();
                self.pending.iter_mut().for_each(|p| drop(p.drain(..step)));
            }
        }
        Ok(())
    }

    fn segment(&mut self) {
        for (s, p) in self.spectra.iter_mut().zip(&self.pending) {
            s.clear();
            s.extend_from_slice(self.est.transform(p));
        }
        let (x, y) = self.spectra.split_at(self.inputs);
        for k in 0..self.est.bins() {
            let gxx = &mut self.gxx[k];
            for i in 0..self.inputs {
                for j in 0..self.inputs {
                    gxx[(i, j)] += x[i][k] * x[j][k].conj();
                }
            }
            let gyx = &mut self.gyx[k];
            for o in 0..self.outputs {
                for j in 0..self.inputs {
                    gyx[(o, j)] += y[o][k] * x[j][k].conj();
                }
                self.gyy[k][o] += y[o][k].norm_sqr();
            }
        }
        self.segments += 1;
    }

    /// Samples of each signal taken so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// The FRF matrix of everything pushed (a partial last segment is not used).
    pub fn finish(self) -> Result<FrfMatrix> {
        if self.samples == 0 {
            return Err(IdentifyError::Empty { what: "FRF matrix input" });
        }
        self.welch.check("FRF matrix", self.samples, self.est.rate_hz)?;
        // The density's scale cancels in H and γ²: the sums are used as they are.
        let mut h1 = Vec::with_capacity(self.gxx.len());
        let mut coherence = Vec::with_capacity(self.gxx.len());
        let mut condition = Vec::with_capacity(self.gxx.len());
        for ((gxx, gyx), gyy) in self.gxx.iter().zip(&self.gyx).zip(&self.gyy) {
            // G_xx is Hermitian and positive semi-definite: its singular values are its
            // eigenvalues.
            let sv = gxx.singular_values();
            let (hi, lo) = (sv.max(), sv.min());
            let cond = if lo > 0.0 { hi / lo } else { f64::INFINITY };
            condition.push(cond);
            let inverse = (cond <= MAX_CONDITION).then(|| gxx.clone().try_inverse()).flatten();
            match inverse {
                Some(inv) => {
                    let h = gyx * inv;
                    // (H G_xy)ᵢᵢ = (G_yx G_xx⁻¹ G_xy)ᵢᵢ, real for a Hermitian G_xx.
                    let explained = &h * gyx.adjoint();
                    coherence.push(
                        (0..self.outputs)
                            .map(|o| if gyy[o] > 0.0 { (explained[(o, o)].re / gyy[o]).clamp(0.0, 1.0) } else { 0.0 })
                            .collect(),
                    );
                    h1.push(Some(h));
                }
                None => {
                    coherence.push(vec![0.0; self.outputs]);
                    h1.push(None);
                }
            }
        }
        Ok(FrfMatrix {
            freq_hz: self.est.freqs(),
            h1,
            coherence,
            condition,
            segments: self.segments,
            welch: self.welch,
        })
    }
}

/// The FRF matrix from `inputs` to `outputs` (whole records of one length).
pub fn frf_matrix(inputs: &[&[f64]], outputs: &[&[f64]], rate_hz: f64, welch: Welch) -> Result<FrfMatrix> {
    let mut s = FrfMatrixStream::new(inputs.len(), outputs.len(), rate_hz, welch)?;
    s.push(inputs, outputs)?;
    s.finish()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spectral::{Taper, frf};
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    use std::f64::consts::PI;

    /// An FIR filter's output and its exact frequency response.
    fn fir(h: &[f64], x: &[f64]) -> Vec<f64> {
        (0..x.len()).map(|n| h.iter().enumerate().filter(|(i, _)| *i <= n).map(|(i, c)| c * x[n - i]).sum()).collect()
    }
    fn fir_response(h: &[f64], f: f64, rate: f64) -> Complex64 {
        h.iter().enumerate().map(|(n, c)| c * Complex64::from_polar(1.0, -2.0 * PI * f * n as f64 / rate)).sum()
    }
    fn noise(seed: u64, n: usize, sd: f64) -> Vec<f64> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let d = Normal::new(0.0, sd).unwrap();
        (0..n).map(|_| d.sample(&mut rng)).collect()
    }
    fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
        a.iter().zip(b).map(|(a, b)| a + b).collect()
    }

    /// Two inputs, two outputs through four short FIR filters (each response known in
    /// closed form), the second input partly the first's (correlation 0.45): the matrix
    /// recovers all four within 1 % where the single-channel H1 of output 1 on input 1
    /// is off by the cross path; with output noise the multiple coherence is the
    /// signal's share of the power.
    #[test]
    fn recovers_a_known_two_by_two_system_with_correlated_inputs() {
        let (rate, n) = (256.0, 1 << 17);
        let paths: [[&[f64]; 2]; 2] = [[&[1.0, 0.5, 0.25], &[0.0, 0.8, -0.3]], [&[0.3, -0.6, 0.2, 0.1], &[1.2, 0.4]]];
        let u1 = noise(1, n, 1.0);
        let u2 = add(&noise(2, n, 1.0), &u1.iter().map(|v| 0.5 * v).collect::<Vec<_>>());
        let y: Vec<Vec<f64>> = (0..2).map(|o| add(&fir(paths[o][0], &u1), &fir(paths[o][1], &u2))).collect();
        let welch = Welch::new(512).with(0.5, Taper::Hann).unwrap();
        let m = frf_matrix(&[&u1, &u2], &[&y[0], &y[1]], rate, welch).unwrap();
        let mut worst: f64 = 0.0;
        for k in 1..m.freq_hz.len() - 1 {
            let f = m.freq_hz[k];
            for (o, row) in paths.iter().enumerate() {
                for (i, h) in row.iter().enumerate() {
                    let exact = fir_response(h, f, rate);
                    let est = m.at(k, o, i).unwrap_or_else(|| panic!("no estimate at {f} Hz"));
                    worst = worst.max((est - exact).norm() / exact.norm().max(0.1));
                }
                assert!(m.coherence[k][o] > 0.999, "{f} Hz: γ² {}", m.coherence[k][o]);
            }
            assert!(m.condition[k] < 10.0, "{f} Hz: condition {}", m.condition[k]);
        }
        eprintln!("2 x 2, correlated inputs: worst relative error {worst:.2e}");
        assert!(worst < 0.01, "worst relative error {worst}");
        // The single-channel H1 of output 1 on input 1 also carries the cross path
        // through the inputs' correlation: H11 + H12·G21/G11 = H11 + 0.5·H12.
        let single = frf(&u1, &y[0], rate, welch).unwrap();
        let k = single.freq_hz.iter().position(|f| *f >= 40.0).unwrap();
        let (h11, h12) = (fir_response(paths[0][0], 40.0, rate), fir_response(paths[0][1], 40.0, rate));
        assert!((single.h1[k] - (h11 + 0.5 * h12)).norm() < 0.02 * (h11 + 0.5 * h12).norm());
        assert!((single.h1[k] - h11).norm() > 0.2 * h11.norm());

        // Output noise of a known level: γ² = S_signal / (S_signal + S_noise), with the
        // signal's spectrum from the exact responses and the inputs' (white, unit and
        // 1.25 variance, 0.5 covariance).
        let sd = 0.5;
        let noisy = add(&y[0], &noise(3, n, sd));
        let m = frf_matrix(&[&u1, &u2], &[&noisy], rate, welch).unwrap();
        let mut err: f64 = 0.0;
        for k in 1..m.freq_hz.len() - 1 {
            let f = m.freq_hz[k];
            let (a, b) = (fir_response(paths[0][0], f, rate), fir_response(paths[0][1], f, rate));
            let signal = a.norm_sqr() + 1.25 * b.norm_sqr() + 2.0 * 0.5 * (a * b.conj()).re;
            let expected = signal / (signal + sd * sd);
            err = err.max((m.coherence[k][0] - expected).abs());
        }
        eprintln!("multiple coherence against the noise's share: worst {err:.4}");
        assert!(err < 0.03, "multiple coherence off by {err}");
    }

    /// One input: the matrix is the single-channel H1, to rounding.
    #[test]
    fn one_input_is_the_single_channel_h1() {
        let (rate, n) = (100.0, 20_000);
        let x = noise(7, n, 1.0);
        let y = add(&fir(&[0.4, 0.3, -0.2], &x), &noise(8, n, 0.1));
        let welch = Welch::new(256).with(0.5, Taper::Hann).unwrap();
        let m = frf_matrix(&[&x], &[&y], rate, welch).unwrap();
        let s = frf(&x, &y, rate, welch).unwrap();
        assert_eq!(m.segments, s.segments);
        for k in 1..s.freq_hz.len() {
            let h = m.at(k, 0, 0).unwrap();
            assert!((h - s.h1[k]).norm() <= 1e-12 * s.h1[k].norm(), "bin {k}");
            assert!((m.coherence[k][0] - s.coherence[k]).abs() < 1e-12, "bin {k}");
        }
    }

    /// Coherent inputs (the second a copy of the first) have no estimate, and say so
    /// by the condition number; a stream refuses what does not fit it.
    #[test]
    fn coherent_inputs_and_bad_pushes() {
        let (rate, n) = (100.0, 4096);
        let x = noise(9, n, 1.0);
        let twice: Vec<f64> = x.iter().map(|v| 2.0 * v).collect();
        let welch = Welch::new(256);
        let m = frf_matrix(&[&x, &twice], &[&x], rate, welch).unwrap();
        assert!(m.h1.iter().skip(1).all(Option::is_none));
        assert!(m.condition.iter().skip(1).all(|c| *c > MAX_CONDITION));
        let mut s = FrfMatrixStream::new(2, 1, rate, welch).unwrap();
        assert!(s.push(&[&x], &[&x]).is_err());
        assert!(matches!(s.push(&[&x, &x[..10]], &[&x]), Err(IdentifyError::LengthMismatch { .. })));
        let mut bad = x.clone();
        bad[100] = f64::NAN;
        assert!(matches!(s.push(&[&x, &x], &[&bad]), Err(IdentifyError::NonFinite { index: 100, .. })));
        assert!(FrfMatrixStream::new(0, 1, rate, welch).is_err());
        // Streamed in uneven pieces, the same as whole.
        let y = fir(&[0.5, 0.5], &x);
        let z = noise(10, n, 1.0);
        let whole = frf_matrix(&[&x, &z], &[&y], rate, welch).unwrap();
        let mut s = FrfMatrixStream::new(2, 1, rate, welch).unwrap();
        for (a, b) in [(0, 1000), (1000, 1003), (1003, n)] {
            s.push(&[&x[a..b], &z[a..b]], &[&y[a..b]]).unwrap();
        }
        assert_eq!(s.finish().unwrap(), whole);
    }
}
