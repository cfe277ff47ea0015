//! Modes from frequency response functions by the least-squares complex-frequency
//! method (LSCF, the common-denominator form: Guillaume, Verboven, Vanlanduit, Van der
//! Auweraer & Peeters, "A poly-reference implementation of the least-squares complex
//! frequency-domain estimator", IMAC XXI, 2003), with the stabilisation of
//! [`super::era`].
//!
//! Every FRF `H_o(ω)` is modelled as `B_o(Ω)/A(Ω)` with one denominator, polynomials in
//! `Ω = e^(jωΔt)` (Δt = 1/(2 f_top), so the band fills the upper half circle and the
//! basis is well conditioned whatever the sample rate). The linearised error
//! `B_o(Ω_k) − H_o(ω_k)·A(Ω_k)`, squared and summed over the band's bins, is minimised
//! with the numerators eliminated (the reduced normal equations `M = Σ_o T_o − S_oᵀ
//! R⁻¹ S_o`) and `A` monic. The roots `z` of `A` are the poles, `λ = ln(z)/Δt`. Each
//! order's residues then come from a linear least-squares fit of the poles' modal terms
//! `R/(jω − λ) + R*/(jω − λ*)` with a constant (the modes above the band) and a term in
//! `1/ω²` (those below): the least-squares frequency-domain step (LSFD). A mode's
//! shape over the FRFs is its residues; its energy share is the height of its term at
//! resonance, `|R|/|Re λ|`, over the FRF's largest magnitude in the band.

use std::f64::consts::PI;

use nalgebra::DMatrix;
use num_complex::Complex64;

use super::{ModalMode, ModalOptions, Pole, StabilisationPoint, select};
use crate::error::{IdentifyError, Result};

/// Modes of a set of FRFs on one frequency grid.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct FrfModal {
    /// Reported modes, by frequency (no standard errors: NaN; the spread over the
    /// stable orders is the model order's share).
    pub modes: Vec<ModalMode>,
    /// Highest order computed.
    pub max_order: usize,
    /// Bins fitted.
    pub bins: usize,
    /// Every in-band pole of every order.
    pub stabilisation: Vec<StabilisationPoint>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// Modes of the FRFs `frfs` (each on `freq_hz`) in `opts.band_hz`, orders 2 to
/// `opts.max_order` (poles; two per mode). `weights` (one per bin, such as the
/// coherence) weight each bin's error; `None` weighs all alike. The free-decay
/// options `lowpass_hz` and `whole_record` do not apply.
pub fn lscf(freq_hz: &[f64], frfs: &[&[Complex64]], weights: Option<&[f64]>, opts: &ModalOptions) -> Result<FrfModal> {
    const WHAT: &str = "modal fit of an FRF";
    if frfs.is_empty() {
        return Err(IdentifyError::NotFound { what: WHAT, why: "no FRF given".into() });
    }
    for len in frfs.iter().map(|h| h.len()).chain(weights.map(|w| w.len())) {
        if len != freq_hz.len() {
            return Err(IdentifyError::LengthMismatch { what: WHAT, left: freq_hz.len(), right: len });
        }
    }
    let (lo, hi) = opts.band_hz;
    if !(lo >= 0.0 && hi > lo) {
        return Err(IdentifyError::BadParameter {
            what: WHAT,
            name: "band_hz",
            value: hi,
            why: "the band must be ascending, from 0 Hz up",
        });
    }
    let bins: Vec<usize> = (0..freq_hz.len())
        .filter(|&k| {
            freq_hz[k] >= lo
                && freq_hz[k] <= hi
                && freq_hz[k] > 0.0
                && frfs.iter().all(|h| h[k].re.is_finite() && h[k].im.is_finite())
                && weights.is_none_or(|w| w[k].is_finite() && w[k] > 0.0)
        })
        .collect();
    let max_order = opts.max_order.min(bins.len().saturating_sub(2)) & !1;
    let needed = (2 * opts.modes + 2 * opts.min_stable_orders).max(4);
    if max_order < needed {
        return Err(IdentifyError::NotFound {
            what: WHAT,
            why: format!(
                "{} usable bins in {lo:.2}-{hi:.2} Hz allow orders up to {max_order}, and {} modes stable over {} \
                 orders need {needed}: use a finer resolution or a wider band",
                bins.len(),
                opts.modes,
                opts.min_stable_orders
            ),
        });
    }
    let f_top = bins.iter().map(|&k| freq_hz[k]).fold(0.0, f64::max);
    let dt = 1.0 / (2.0 * f_top);
    let omega: Vec<f64> = bins.iter().map(|&k| 2.0 * PI * freq_hz[k]).collect();
    let w: Vec<f64> = bins.iter().map(|&k| weights.map_or(1.0, |w| w[k])).collect();
    let h: Vec<Vec<Complex64>> = frfs.iter().map(|f| bins.iter().map(|&k| f[k]).collect()).collect();
    // Ω_k^j for j = 0..=max_order.
    let powers: Vec<Vec<Complex64>> = omega
        .iter()
        .map(|o| (0..=max_order).map(|j| Complex64::from_polar(1.0, o * dt * j as f64)).collect())
        .collect();
    let size = max_order + 1;
    // R_ij = Re Σ w conj(Ω^i) Ω^j, S_o,ij = −Re Σ w conj(Ω^i) H Ω^j, T_o,ij = Re Σ w |H|² conj(Ω^i) Ω^j.
    let mut r = DMatrix::<f64>::zeros(size, size);
    let mut s_o = vec![DMatrix::<f64>::zeros(size, size); h.len()];
    let mut t_o = vec![DMatrix::<f64>::zeros(size, size); h.len()];
    for (k, p) in powers.iter().enumerate() {
        for i in 0..size {
            for j in 0..size {
                let g = p[i].conj() * p[j] * w[k];
                r[(i, j)] += g.re;
                for (o, ho) in h.iter().enumerate() {
                    s_o[o][(i, j)] -= (g * ho[k]).re;
                    t_o[o][(i, j)] += g.re * ho[k].norm_sqr();
                }
            }
        }
    }
    let peak: Vec<f64> = h.iter().map(|ho| ho.iter().map(|v| v.norm()).fold(0.0, f64::max)).collect();
    let mut orders: Vec<Vec<Pole>> = Vec::new();
    for order in (2..=max_order).step_by(2) {
        let n = order + 1;
        let Some(r_inv) = r.view((0, 0), (n, n)).into_owned().try_inverse() else {
            break;
        };
        let mut m = DMatrix::<f64>::zeros(n, n);
        for (s, t) in s_o.iter().zip(&t_o) {
            let s = s.view((0, 0), (n, n));
            m += t.view((0, 0), (n, n)) - s.transpose() * &r_inv * s;
        }
        // A monic: a_order = 1, M[..order, ..order] a = −M[..order, order].
        let lhs = m.view((0, 0), (order, order)).into_owned();
        let rhs = -m.view((0, order), (order, 1)).into_owned();
        let Some(a) = lhs.lu().solve(&rhs) else {
            continue;
        };
        let companion = DMatrix::from_fn(order, order, |i, j| {
            if i == 0 {
                -a[order - 1 - j]
            } else if i == j + 1 {
                1.0
            } else {
                0.0
            }
        });
        let roots: Vec<Complex64> =
            companion.complex_eigenvalues().iter().map(|c| Complex64::new(c.re, c.im)).collect();
        let lambdas: Vec<Complex64> = roots
            .iter()
            .filter(|z| z.im > 1e-12 && z.norm() < 1.0 && z.norm() > 1e-9)
            .map(|z| z.ln() / dt)
            .filter(|l| l.re < 0.0)
            .collect();
        orders.push(residues(order, &lambdas, &omega, &h, &peak));
    }
    let scale = vec![1.0; frfs.len()];
    let (modes, stabilisation, warnings) =
        select(&mut orders, opts, &scale, max_order, "use a finer resolution, more averages or a wider band")?;
    Ok(FrfModal { modes, max_order, bins: bins.len(), stabilisation, warnings })
}

/// The order's poles with their residues in every FRF (LSFD with a constant and a
/// `1/ω²` residual term), and each one's energy share.
fn residues(order: usize, lambdas: &[Complex64], omega: &[f64], h: &[Vec<Complex64>], peak: &[f64]) -> Vec<Pole> {
    let modes = lambdas.len();
    let cols = 2 * modes + 2;
    let rows = 2 * omega.len();
    // Columns: (Re R, Im R) per pole, the constant, the 1/ω² term; rows: Re, Im per bin.
    let basis = DMatrix::from_fn(rows, cols, |row, c| {
        let (k, imag) = (row / 2, row % 2 == 1);
        let jw = Complex64::new(0.0, omega[k]);
        let v = if c < 2 * modes {
            let l = lambdas[c / 2];
            let (a, b) = (1.0 / (jw - l), 1.0 / (jw - l.conj()));
            if c % 2 == 0 { a + b } else { Complex64::i() * (a - b) }
        } else if c == 2 * modes {
            Complex64::new(1.0, 0.0)
        } else {
            Complex64::new(-1.0 / (omega[k] * omega[k]), 0.0)
        };
        if imag { v.im } else { v.re }
    });
    let data = DMatrix::from_fn(rows, h.len(), |row, o| {
        let v = h[o][row / 2];
        if row % 2 == 1 { v.im } else { v.re }
    });
    let Ok(coef) = basis.svd(true, true).solve(&data, 1e-12) else {
        return vec![];
    };
    lambdas
        .iter()
        .enumerate()
        .map(|(i, l)| {
            let shape: Vec<Complex64> =
                (0..h.len()).map(|o| Complex64::new(coef[(2 * i, o)], coef[(2 * i + 1, o)])).collect();
            let energy =
                shape.iter().zip(peak).map(|(r, p)| r.norm() / -l.re / p.max(f64::MIN_POSITIVE)).fold(0.0, f64::max);
            Pole::of_lambda(order, *l, shape, energy)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DVector;

    /// The receptance of a chain of masses and springs to a force on the first mass,
    /// `[K − ω²M + jωC]⁻¹` column 0, for tests against the closed form.
    fn receptance(m: &DMatrix<f64>, c: &DMatrix<f64>, k: &DMatrix<f64>, omega: f64) -> Vec<Complex64> {
        let n = m.nrows();
        let z = DMatrix::from_fn(n, n, |i, j| Complex64::new(k[(i, j)] - omega * omega * m[(i, j)], omega * c[(i, j)]));
        let mut rhs = DVector::from_element(n, Complex64::new(0.0, 0.0));
        rhs[0] = Complex64::new(1.0, 0.0);
        z.lu().solve(&rhs).expect("a damped system is regular").iter().copied().collect()
    }

    /// A two-degree-of-freedom chain's receptance in closed form, noise-free: both
    /// modes come back within 1e-4 (frequency) and 1e-3 (damping) of the eigenvalues.
    /// Not exactly: a continuous rational function is not a rational one in
    /// `Ω = e^(jωΔt)`, and the extra poles of the higher orders only approximate the
    /// difference.
    #[test]
    fn closed_form_two_dof_modes_are_exact() {
        let (m, c, k) = two_dof();
        let want = eigen(&m, &c, &k);
        let freq_hz: Vec<f64> = (0..=400).map(|i| i as f64 * 0.05).collect();
        let h: Vec<Complex64> = freq_hz.iter().map(|f| receptance(&m, &c, &k, 2.0 * PI * f)[0]).collect();
        let opts = ModalOptions { band_hz: (0.2, 15.0), max_order: 24, ..ModalOptions::default() };
        let fit = lscf(&freq_hz, &[&h], None, &opts).unwrap();
        assert_eq!(fit.modes.len(), 2, "{:?}", fit.warnings);
        for (got, (f, z)) in fit.modes.iter().zip(want) {
            assert!((got.natural_freq_hz / f - 1.0).abs() < 1e-4, "{} Hz vs {f}", got.natural_freq_hz);
            assert!((got.damping_ratio / z - 1.0).abs() < 1e-3, "ζ {} vs {z}", got.damping_ratio);
        }
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let f = [0.0, 1.0, 2.0];
        let h = [Complex64::new(1.0, 0.0); 3];
        let e = lscf(&f, &[&h], None, &ModalOptions::default()).unwrap_err().to_string();
        assert!(e.contains("usable bins"), "{e}");
        assert!(lscf(&f, &[&h[..2]], None, &ModalOptions::default()).is_err());
        assert!(lscf(&f, &[], None, &ModalOptions::default()).is_err());
    }

    /// Masses 1 and 0.5 kg, springs 4000 N/m to ground and 2000 N/m between, dampers
    /// 2 and 1 N·s/m.
    fn two_dof() -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
        let k = DMatrix::from_row_slice(2, 2, &[6000.0, -2000.0, -2000.0, 2000.0]);
        let c = DMatrix::from_row_slice(2, 2, &[3.0, -1.0, -1.0, 1.0]);
        (m, c, k)
    }

    /// Natural frequencies (Hz) and damping ratios of `M ẍ + C ẋ + K x = 0` from the
    /// eigenvalues of its first-order form, by frequency.
    fn eigen(m: &DMatrix<f64>, c: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<(f64, f64)> {
        let n = m.nrows();
        let mi = m.clone().try_inverse().unwrap();
        let (a_k, a_c) = (-&mi * k, -&mi * c);
        let a = DMatrix::from_fn(2 * n, 2 * n, |i, j| match (i < n, j < n) {
            (true, true) => 0.0,
            (true, false) => f64::from(u8::from(j - n == i)),
            (false, true) => a_k[(i - n, j)],
            (false, false) => a_c[(i - n, j - n)],
        });
        let mut out: Vec<(f64, f64)> = a
            .complex_eigenvalues()
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| (l.norm() / (2.0 * PI), -l.re / l.norm()))
            .collect();
        out.sort_by(|a, b| a.0.total_cmp(&b.0));
        out
    }
}
