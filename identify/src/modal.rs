//! Modes of a free decay seen by several signals at once: frequencies, damping ratios
//! and mode shapes by the Eigensystem Realization Algorithm (ERA: Juang & Pappa, "An
//! eigensystem realization algorithm for modal parameter identification and model
//! reduction", J. Guidance 8(5), 1985, 620–627), with a stabilisation check over model
//! orders so that noise modes are not reported.
//!
//! A free decay is `y(k) = C Aᵏ x₀`: the samples after the last excitation are the
//! Markov parameters of a system whose input was the initial state. ERA stacks them in
//! a block Hankel matrix `H₀` (and `H₁`, one sample later), takes the SVD
//! `H₀ = U Σ Vᵀ`, and for a model order `n` keeps the `n` largest singular values:
//! `A = Σₙ^-½ Uₙᵀ H₁ Vₙ Σₙ^-½`. The eigenvalues `z` of `A` are the discrete poles;
//! `λ = ln(z)·fs` gives `fn = |λ|/2π` and `ζ = −Re λ / |λ|`. The mode shapes are the
//! complex residues of each pole in each signal, fitted by linear least squares on all
//! the order's poles at once (the least-squares complex exponential step).
//!
//! Two modes 8 % apart with ζ = 0.2 overlap completely in one signal's spectrum: one
//! signal sees their sum, which is why the single-signal time-history method of the
//! seed paper ([`crate::natfreq::free_decay`]) reports one frequency between them.
//! Several signals with different mixes of the modes (seats ahead of and behind the
//! pitch axis) separate them.
//!
//! Stabilisation: the model is computed for every even order from 2 to `max_order`. A
//! pole is stable when the next order has a pole within `freq_tol` in frequency,
//! `damping_tol` in damping (both relative) and `mac_min` in modal assurance criterion
//! (shape correlation). A physical mode is stable over many orders; a noise mode moves.
//! Each reported mode is the median over the orders where it is stable, and its
//! scatter the standard deviation over those orders: how much the answer depends on a
//! choice the data does not settle. It is not a confidence interval for noise.

use std::f64::consts::PI;

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};
use num_complex::Complex64;

use crate::error::{IdentifyError, Result, check_finite, check_rate};
use crate::natfreq::lowpass_zero_phase;

mod lscf;
pub use lscf::{FrfModal, lscf};

/// Options of the modal identification.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModalOptions {
    /// Modes are reported in this band, Hz.
    pub band_hz: (f64, f64),
    /// How many modes to report: the stable ones in the band that carry the most of
    /// the decay's energy.
    pub modes: usize,
    /// Zero-phase low-pass before decimation, Hz; `None`: twice the band's top.
    pub lowpass_hz: Option<f64>,
    /// Highest model order (states; two per mode). Orders above what the record
    /// supports are not tried.
    pub max_order: usize,
    /// A mode must be stable over at least this many orders.
    pub min_stable_orders: usize,
    /// Stability: relative change of frequency to the next order.
    pub freq_tol: f64,
    /// Stability: relative change of damping ratio to the next order.
    pub damping_tol: f64,
    /// Stability: lowest modal assurance criterion to the next order's shape.
    pub mac_min: f64,
    /// Use the whole record as the decay. Otherwise the decay starts at the peak of
    /// the last excursion of at least half the largest amplitude (a drop test's rear
    /// axle comes down after the front) and ends where the signals' r.m.s. amplitude,
    /// each relative to its own largest value, has fallen below 3 % of that peak's.
    pub whole_record: bool,
}

impl Default for ModalOptions {
    fn default() -> ModalOptions {
        ModalOptions {
            band_hz: (0.5, 3.0),
            modes: 2,
            lowpass_hz: None,
            max_order: 40,
            min_stable_orders: 5,
            freq_tol: 0.01,
            damping_tol: 0.05,
            mac_min: 0.95,
            whole_record: false,
        }
    }
}

/// One signal's part in a mode.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ShapeEntry {
    /// Amplitude relative to the signal that moves most in this mode (1 there), in
    /// the signals' own units.
    pub amplitude: f64,
    /// Phase relative to that signal, degrees in (−180, 180]: near 0 moves with it,
    /// near ±180 against it.
    pub phase_deg: f64,
}

/// One identified mode.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct ModalMode {
    /// Undamped natural frequency |λ|/2π, Hz (median over the stable orders).
    pub natural_freq_hz: f64,
    /// Its standard error from the output-error fit, Hz (the noise's share of
    /// uncertainty; NaN when the fit failed and ERA's value stands).
    pub natural_freq_se_hz: f64,
    /// Its spread over the stable orders (standard deviation), Hz: the model order's
    /// share.
    pub natural_freq_spread_hz: f64,
    /// Damped frequency Im λ / 2π, Hz.
    pub damped_freq_hz: f64,
    /// Damping ratio −Re λ / |λ| (median over the stable orders).
    pub damping_ratio: f64,
    /// Its standard error from the output-error fit.
    pub damping_ratio_se: f64,
    /// Its spread over the stable orders.
    pub damping_ratio_spread: f64,
    /// Per signal, in the order given.
    pub shape: Vec<ShapeEntry>,
    /// Orders at which the mode is stable.
    pub stable_orders: Vec<usize>,
    /// Energy of this mode's part of the fit over the decay's (signals at unit
    /// r.m.s.): near 1 for a mode that is the whole decay; modes that partly cancel
    /// each other can each exceed 1.
    pub energy_share: f64,
}

/// A pole of one model order, for the stabilisation diagram.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct StabilisationPoint {
    /// Model order (states).
    pub order: usize,
    /// Natural frequency, Hz.
    pub natural_freq_hz: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
    /// Stable to the next order.
    pub stable: bool,
}

/// The modal identification's result.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Modal {
    /// Reported modes, by frequency.
    pub modes: Vec<ModalMode>,
    /// Start of the decay analysed, s from the first sample.
    pub start_s: f64,
    /// Its end, s from the first sample.
    pub end_s: f64,
    /// Rate after decimation, Hz.
    pub analysis_rate_hz: f64,
    /// Low-pass corner used, Hz.
    pub lowpass_hz: f64,
    /// Highest order computed.
    pub max_order: usize,
    /// Every in-band pole of every order.
    pub stabilisation: Vec<StabilisationPoint>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone)]
struct Pole {
    order: usize,
    freq_hz: f64,
    damped_hz: f64,
    zeta: f64,
    /// Residue per (normalised) signal.
    shape: Vec<Complex64>,
    /// Standard errors of the output-error fit (NaN where the order was not refined).
    freq_se_hz: f64,
    zeta_se: f64,
    /// Share of the fitted energy.
    energy: f64,
    stable: bool,
}

/// Modes of the free decay in `signals` (one slice per signal, all sampled together
/// at `rate_hz`).
pub fn era(signals: &[&[f64]], rate_hz: f64, opts: &ModalOptions) -> Result<Modal> {
    const WHAT: &str = "modal identification";
    check_rate(WHAT, rate_hz)?;
    let Some(first) = signals.first() else {
        return Err(IdentifyError::NotFound { what: WHAT, why: "no signals given".into() });
    };
    for s in signals {
        check_finite(WHAT, s)?;
        if s.len() != first.len() {
            return Err(IdentifyError::LengthMismatch { what: WHAT, left: first.len(), right: s.len() });
        }
    }
    let (lo, hi) = opts.band_hz;
    if !(lo >= 0.0 && hi > lo && hi < rate_hz / 2.0) {
        return Err(IdentifyError::BadParameter {
            what: WHAT,
            name: "band_hz (top)",
            value: hi,
            why: "the band must be ascending, from 0 Hz up, with its top below half the sample rate",
        });
    }
    if opts.modes == 0 {
        return Err(IdentifyError::BadParameter {
            what: WHAT,
            name: "modes",
            value: 0.0,
            why: "ask for one mode or more",
        });
    }
    let lowpass_hz = opts.lowpass_hz.unwrap_or(2.0 * hi).min(0.45 * rate_hz);
    if lowpass_hz <= hi {
        return Err(IdentifyError::BadParameter {
            what: WHAT,
            name: "lowpass_hz",
            value: lowpass_hz,
            why: "it must lie above the band's top, or it cuts the modes",
        });
    }
    // Low-pass, then keep about four samples per period of the corner frequency.
    let step = ((rate_hz / (4.0 * lowpass_hz)).floor() as usize).max(1);
    let fs = rate_hz / step as f64;
    let mut y: Vec<Vec<f64>> = Vec::with_capacity(signals.len());
    for s in signals {
        let f = lowpass_zero_phase(s, rate_hz, lowpass_hz)?;
        y.push(f.iter().step_by(step).copied().collect());
    }
    let len = y[0].len();
    // The low-pass rings after a sharp event (an impact, a release); that ringing is
    // the response of a linear filter too, so the fit models it with the order's
    // out-of-band poles rather than losing the decay's strongest part to it.
    let (start, end) = if opts.whole_record { (0, len) } else { decay_window(&y, fs, lo.max(0.1)) };
    let n = end - start;
    let m = y.len();
    // Offsets: the level each signal settles at (the last fifth of the decay), so a
    // displacement that ends away from zero does not need a state of its own.
    let mut scale = Vec::with_capacity(m);
    for (i, ch) in y.iter_mut().enumerate() {
        let tail = &ch[end - (n / 5).max(1)..end];
        let offset = tail.iter().sum::<f64>() / tail.len() as f64;
        let w = &mut ch[start..end];
        w.iter_mut().for_each(|v| *v -= offset);
        let rms = (w.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        if rms <= 0.0 || !rms.is_finite() {
            return Err(IdentifyError::NotFound {
                what: WHAT,
                why: format!("signal {} of those given does not move in the decay", i + 1),
            });
        }
        w.iter_mut().for_each(|v| *v /= rms);
        scale.push(rms);
    }
    let data: Vec<&[f64]> = y.iter().map(|ch| &ch[start..end]).collect();
    let matrix = DMatrix::from_fn(n, m, |k, ch| data[ch][k]);
    // Block Hankel matrices: p block rows of m signals, q columns.
    let p = n.div_ceil(3);
    let q = n.saturating_sub(p + 1);
    let max_order = opts.max_order.min((p * m).min(q) / 2) & !1;
    let needed = 2 * opts.modes + 2 * opts.min_stable_orders;
    if max_order < needed.max(4) {
        // Rows p·m and columns q must both hold twice the highest order.
        let samples_needed = 3 * needed.max(4) + 2;
        return Err(IdentifyError::TooShort {
            what: WHAT,
            samples: n * step,
            rate_hz,
            seconds: n as f64 / fs,
            needed_s: samples_needed as f64 / fs,
        });
    }
    let hankel = |shift: usize| {
        DMatrix::from_fn(p * m, q, |r, c| {
            let (block, ch) = (r / m, r % m);
            data[ch][block + c + shift]
        })
    };
    let h0 = hankel(0);
    let h1 = hankel(1);
    let svd = h0.svd(true, true);
    let (u, v_t) = (svd.u.expect("asked for U"), svd.v_t.expect("asked for V"));
    let sv = svd.singular_values;
    // Singular values come sorted by nalgebra only after `sort_by_singular_values`; do it by index.
    let mut idx: Vec<usize> = (0..sv.len()).collect();
    idx.sort_by(|&a, &b| sv[b].total_cmp(&sv[a]));
    let mut orders: Vec<Vec<Pole>> = Vec::new();
    for order in (2..=max_order).step_by(2) {
        let keep = &idx[..order];
        if sv[keep[order - 1]] <= f64::MIN_POSITIVE {
            break;
        }
        let un = DMatrix::from_fn(p * m, order, |r, c| u[(r, keep[c])]);
        let vn = DMatrix::from_fn(q, order, |r, c| v_t[(keep[c], r)]);
        let sinv = DMatrix::from_fn(order, order, |r, c| if r == c { 1.0 / sv[keep[r]].sqrt() } else { 0.0 });
        let a = &sinv * un.transpose() * &h1 * vn * &sinv;
        let z: Vec<Complex64> =
            a.complex_eigenvalues().iter().map(|c| Complex64::new(c.re, c.im)).filter(|c| c.im >= 0.0).collect();
        let raw = poles(order, &z, fs, &matrix);
        orders.push(refine(raw, (lo, hi), fs, &matrix));
    }
    let (modes, stabilisation, warnings) = select(
        &mut orders,
        opts,
        &scale,
        max_order,
        "use a longer decay, or give the window of the decay (its start and end)",
    )?;
    Ok(Modal {
        modes,
        start_s: (start * step) as f64 / rate_hz,
        end_s: ((end - 1) * step) as f64 / rate_hz,
        analysis_rate_hz: fs,
        lowpass_hz,
        max_order,
        stabilisation,
        warnings,
    })
}

/// Mark each pole stable to the next order, collect the in-band ones for the
/// stabilisation diagram, group the stable ones into modes and report the most
/// energetic `opts.modes` of those stable over enough orders (by frequency).
fn select(
    orders: &mut [Vec<Pole>],
    opts: &ModalOptions,
    scale: &[f64],
    max_order: usize,
    hint: &str,
) -> Result<(Vec<ModalMode>, Vec<StabilisationPoint>, Vec<String>)> {
    const WHAT: &str = "modal identification";
    let (lo, hi) = opts.band_hz;
    // Stability to the next order.
    for k in 0..orders.len().saturating_sub(1) {
        let (now, next) = orders.split_at_mut(k + 1);
        for pole in now[k].iter_mut() {
            pole.stable = next[0].iter().any(|o| {
                (o.freq_hz / pole.freq_hz - 1.0).abs() < opts.freq_tol
                    && (o.zeta / pole.zeta - 1.0).abs() < opts.damping_tol
                    && mac(&pole.shape, &o.shape) >= opts.mac_min
            });
        }
    }
    let in_band = |p: &Pole| p.freq_hz >= lo && p.freq_hz <= hi;
    let stabilisation: Vec<StabilisationPoint> = orders
        .iter()
        .flatten()
        .filter(|p| in_band(p))
        .map(|p| StabilisationPoint {
            order: p.order,
            natural_freq_hz: p.freq_hz,
            damping_ratio: p.zeta,
            stable: p.stable,
        })
        .collect();
    let clusters = cluster(orders.iter().flatten().filter(|p| p.stable && in_band(p)).collect(), opts);
    let mut modes: Vec<(usize, ModalMode)> = clusters
        .into_iter()
        .filter(|c| c.len() >= opts.min_stable_orders)
        .map(|c| (c.len(), summarise(&c, scale)))
        .collect();
    // The most energetic of the stable ones: a nonlinear response's harmonics and the
    // noise can be stable over many orders too, but carry little of the decay.
    modes.sort_by(|a, b| b.1.energy_share.total_cmp(&a.1.energy_share));
    let mut warnings = Vec::new();
    if modes.len() < opts.modes {
        warnings.push(format!(
            "{} asked for, {} stable in {:.2}-{:.2} Hz over orders 2 to {max_order}: the record may be too short or \
             too noisy, or the modes are not in the band",
            count(opts.modes),
            count(modes.len()),
            lo,
            hi
        ));
    }
    let mut modes: Vec<ModalMode> = modes.into_iter().take(opts.modes).map(|(_, m)| m).collect();
    modes.sort_by(|a, b| a.natural_freq_hz.total_cmp(&b.natural_freq_hz));
    if modes.is_empty() {
        return Err(IdentifyError::NotFound {
            what: WHAT,
            why: format!(
                "no mode in {lo:.2}-{hi:.2} Hz is stable over {} model orders (2 to {max_order}); check the band, \
                 {hint}",
                opts.min_stable_orders
            ),
        });
    }
    Ok((modes, stabilisation, warnings))
}

fn count(n: usize) -> String {
    if n == 1 { "1 mode".into() } else { format!("{n} modes") }
}

/// The decay in the low-passed, decimated signals, each relative to its own largest
/// value: from the peak of the last excursion of their mean square to at least a
/// quarter of its largest (half the amplitude), to the last sample where that mean
/// square is above (3 %)² of its value at the start (the signals' r.m.s. amplitude at
/// 3 % of it), and at least three periods of the band's bottom when the record has
/// them.
fn decay_window(y: &[Vec<f64>], fs: f64, lowest_hz: f64) -> (usize, usize) {
    let len = y[0].len();
    let peaks: Vec<f64> = y.iter().map(|ch| ch.iter().fold(0.0f64, |m, v| m.max(v.abs()))).collect();
    // Each signal relative to its own largest value, so no one signal's units dominate.
    let e = |k: usize| -> f64 {
        y.iter().zip(&peaks).map(|(ch, pk)| if *pk > 0.0 { (ch[k] / pk).powi(2) } else { 0.0 }).sum::<f64>()
            / y.len() as f64
    };
    let energy: Vec<f64> = (0..len).map(e).collect();
    let top = energy.iter().fold(0.0f64, |m, v| m.max(*v));
    let Some(mut start) = energy.iter().rposition(|v| *v >= 0.25 * top) else {
        return (0, len);
    };
    while start > 0 && energy[start - 1] >= energy[start] {
        start -= 1;
    }
    let floor = 0.03f64.powi(2) * energy[start];
    let last = energy.iter().rposition(|v| *v >= floor).unwrap_or(len - 1);
    let min_len = (3.0 * fs / lowest_hz).ceil() as usize;
    let end = (last + 1).max(start + min_len).min(len);
    (start, end)
}

/// The least-squares basis of decaying discrete poles over `n` samples: for a complex
/// pole the columns Re zᵏ and −Im zᵏ (so that y = Re(R zᵏ) with R = a + ib), for a
/// real one zᵏ. The second value says which pole and part each column is.
fn basis(z: &[Complex64], n: usize) -> (DMatrix<f64>, Vec<(usize, bool)>) {
    let mut cols: Vec<(usize, bool)> = Vec::new();
    for (i, zi) in z.iter().enumerate() {
        cols.push((i, false));
        if zi.im > 1e-12 {
            cols.push((i, true));
        }
    }
    let b = DMatrix::from_fn(n, cols.len(), |k, c| {
        let (i, imag) = cols[c];
        let zk = z[i].powu(k as u32);
        if imag { -zk.im } else { zk.re }
    });
    (b, cols)
}

/// Residues of `z` in every signal, the fit's residual, and the basis.
fn residues(z: &[Complex64], data: &DMatrix<f64>) -> Option<Residues> {
    let (basis, cols) = basis(z, data.nrows());
    let coef = basis.clone().svd(true, true).solve(data, 1e-12).ok()?;
    let residual = data - &basis * &coef;
    Some(Residues { basis, cols, coef, residual })
}

struct Residues {
    basis: DMatrix<f64>,
    cols: Vec<(usize, bool)>,
    coef: DMatrix<f64>,
    residual: DMatrix<f64>,
}

impl Residues {
    /// The complex residue of complex pole `i` in every signal, and its share of the
    /// energy of `data`.
    fn of(&self, i: usize, total: f64) -> (Vec<Complex64>, f64) {
        let re = self.cols.iter().position(|c| *c == (i, false)).expect("column of the pole");
        let shape =
            (0..self.coef.ncols()).map(|ch| Complex64::new(self.coef[(re, ch)], self.coef[(re + 1, ch)])).collect();
        let part = self.basis.columns(re, 2) * self.coef.rows(re, 2);
        (shape, part.iter().map(|v| v * v).sum::<f64>() / total)
    }
}

fn pole_of(order: usize, z: Complex64, fs: f64, shape: Vec<Complex64>, energy: f64) -> Pole {
    Pole::of_lambda(order, z.ln() * fs, shape, energy)
}

impl Pole {
    /// The pole of continuous eigenvalue `lambda` (rad/s), not yet refined or marked
    /// stable.
    fn of_lambda(order: usize, lambda: Complex64, shape: Vec<Complex64>, energy: f64) -> Pole {
        Pole {
            order,
            freq_hz: lambda.norm() / (2.0 * PI),
            damped_hz: lambda.im / (2.0 * PI),
            zeta: -lambda.re / lambda.norm(),
            freq_se_hz: f64::NAN,
            zeta_se: f64::NAN,
            shape,
            energy,
            stable: false,
        }
    }
}

/// Poles of one order with their residues in every signal (least squares on all the
/// order's poles together).
fn poles(order: usize, z: &[Complex64], fs: f64, data: &DMatrix<f64>) -> Vec<Pole> {
    let decaying: Vec<Complex64> = z.iter().copied().filter(|z| z.norm() < 1.0 && z.norm() > 1e-6).collect();
    let Some(fit) = residues(&decaying, data) else {
        return vec![];
    };
    let total: f64 = data.iter().map(|v| v * v).sum();
    decaying
        .iter()
        .enumerate()
        .filter(|(_, z)| z.im > 1e-12)
        .map(|(i, z)| {
            let (shape, energy) = fit.of(i, total);
            pole_of(order, *z, fs, shape, energy)
        })
        .collect()
}

/// A mode's discrete pole from its natural frequency and damping ratio.
fn discrete(freq_hz: f64, zeta: f64, fs: f64) -> Complex64 {
    let w = 2.0 * PI * freq_hz;
    (Complex64::new(-zeta * w, w * (1.0 - zeta * zeta).sqrt()) / fs).exp()
}

/// The output-error fit of some modes' frequencies and damping ratios to every signal
/// at once (maximum likelihood for white measurement noise, which ERA's Hankel SVD is
/// not: noise biases it). The residues are linear and solved for at each step
/// (variable projection); `fixed` poles (the order's other poles that carry energy,
/// such as the low-pass's ringing) stay as they are, with their residues free.
struct OutputError<'a> {
    data: &'a DMatrix<f64>,
    fixed: &'a [Complex64],
    fs: f64,
    /// [f₁, ζ₁, f₂, ζ₂, ...]
    p: DVector<f64>,
}

impl OutputError<'_> {
    fn poles(&self, p: &DVector<f64>) -> Option<Vec<Complex64>> {
        let mut z = Vec::with_capacity(p.len() / 2 + self.fixed.len());
        for m in p.as_slice().chunks(2) {
            let (f, zeta) = (m[0], m[1]);
            if !(f > 0.0 && f < self.fs / 2.0 && zeta > 0.0 && zeta < 0.95) {
                return None;
            }
            z.push(discrete(f, zeta, self.fs));
        }
        z.extend_from_slice(self.fixed);
        Some(z)
    }

    fn residual(&self, p: &DVector<f64>) -> Option<DVector<f64>> {
        let fit = residues(&self.poles(p)?, self.data)?;
        Some(DVector::from_column_slice(fit.residual.as_slice()))
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for OutputError<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p.copy_from(p);
    }
    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        self.residual(&self.p)
    }
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let rows = self.data.len();
        let mut j = DMatrix::zeros(rows, self.p.len());
        for c in 0..self.p.len() {
            let h = 1e-6 * self.p[c].abs().max(1e-3);
            let (mut up, mut down) = (self.p.clone(), self.p.clone());
            up[c] += h;
            down[c] -= h;
            let d = (self.residual(&up)? - self.residual(&down)?) / (2.0 * h);
            j.set_column(c, &d);
        }
        Some(j)
    }
}

/// The order's in-band poles that carry at least 1 % of the decay, refined together
/// by the output-error fit, with standard errors from its Jacobian (the residual's
/// variance, inflated by its correlation time: the low-passed noise is not white).
/// The order's other poles with 0.5 % or more stay fixed in the fit. When the fit
/// fails, the order keeps ERA's poles.
fn refine(raw: Vec<Pole>, band: (f64, f64), fs: f64, data: &DMatrix<f64>) -> Vec<Pole> {
    let order = raw.first().map_or(0, |p| p.order);
    let (cand, other): (Vec<&Pole>, Vec<&Pole>) =
        raw.iter().partition(|p| p.freq_hz >= band.0 && p.freq_hz <= band.1 && p.energy >= 0.01);
    if cand.is_empty() {
        return raw;
    }
    let fixed: Vec<Complex64> =
        other.iter().filter(|p| p.energy >= 0.005).map(|p| discrete(p.freq_hz, p.zeta, fs)).collect();
    let start = DVector::from_iterator(2 * cand.len(), cand.iter().flat_map(|p| [p.freq_hz, p.zeta]));
    let problem = OutputError { data, fixed: &fixed, fs, p: start };
    let (problem, report) = LevenbergMarquardt::new().with_patience(100).minimize(problem);
    if !report.termination.was_successful() {
        return raw;
    }
    let (Some(z), Some(jac)) = (problem.poles(&problem.p), problem.jacobian()) else {
        return raw;
    };
    let Some(fit) = residues(&z, data) else {
        return raw;
    };
    let total: f64 = data.iter().map(|v| v * v).sum();
    let linear = fit.cols.len() * data.ncols();
    let dof = data.len().saturating_sub(problem.p.len() + linear).max(1);
    let variance = fit.residual.iter().map(|v| v * v).sum::<f64>() / dof as f64;
    let cov = (jac.transpose() * &jac).try_inverse().map(|inv| inv * (variance * correlation_time(&fit.residual)));
    let mut out: Vec<Pole> = Vec::new();
    for (k, zk) in z.iter().take(cand.len()).enumerate() {
        let (shape, energy) = fit.of(k, total);
        let mut pole = pole_of(order, *zk, fs, shape, energy);
        if let Some(cov) = &cov {
            pole.freq_se_hz = cov[(2 * k, 2 * k)].max(0.0).sqrt();
            pole.zeta_se = cov[(2 * k + 1, 2 * k + 1)].max(0.0).sqrt();
        }
        // Two candidates that converged onto one mode: keep the stronger.
        if let Some(twin) = out
            .iter_mut()
            .find(|o| (o.freq_hz / pole.freq_hz - 1.0).abs() < 1e-3 && (o.zeta / pole.zeta - 1.0).abs() < 1e-2)
        {
            if pole.energy > twin.energy {
                *twin = pole;
            }
            continue;
        }
        out.push(pole);
    }
    out.extend(other.into_iter().cloned());
    out
}

/// 1 + 2 Σ ρₖ of the residual (mean over signals, lags up to the first that is not
/// positive): how many samples one independent one is worth.
fn correlation_time(r: &DMatrix<f64>) -> f64 {
    let mut tau = 0.0;
    for ch in r.column_iter() {
        let var: f64 = ch.iter().map(|v| v * v).sum();
        let mut t = 1.0;
        if var > 0.0 {
            for lag in 1..ch.len() / 4 {
                let rho = (lag..ch.len()).map(|k| ch[k] * ch[k - lag]).sum::<f64>() / var;
                if rho <= 0.0 {
                    break;
                }
                t += 2.0 * rho;
            }
        }
        tau += t;
    }
    tau / r.ncols() as f64
}

/// Modal assurance criterion of two complex shapes, 0 (unrelated) to 1 (the same).
fn mac(a: &[Complex64], b: &[Complex64]) -> f64 {
    let ab: Complex64 = a.iter().zip(b).map(|(x, y)| x.conj() * y).sum();
    let aa: f64 = a.iter().map(|x| x.norm_sqr()).sum();
    let bb: f64 = b.iter().map(|x| x.norm_sqr()).sum();
    if aa == 0.0 || bb == 0.0 { 0.0 } else { ab.norm_sqr() / (aa * bb) }
}

/// Stable poles grouped into modes: sorted by frequency, a new group where the gap to
/// the previous pole exceeds twice the frequency tolerance or the shape differs; at
/// most one pole per order in a group (the one nearest the group's median).
fn cluster<'a>(mut stable: Vec<&'a Pole>, opts: &ModalOptions) -> Vec<Vec<&'a Pole>> {
    stable.sort_by(|a, b| a.freq_hz.total_cmp(&b.freq_hz));
    let mut groups: Vec<Vec<&Pole>> = Vec::new();
    for p in stable {
        match groups.last_mut() {
            Some(g)
                if p.freq_hz / g[g.len() - 1].freq_hz - 1.0 < 2.0 * opts.freq_tol
                    && mac(&p.shape, &g[g.len() - 1].shape) >= opts.mac_min =>
            {
                g.push(p)
            }
            _ => groups.push(vec![p]),
        }
    }
    groups
        .into_iter()
        .map(|g| {
            let med = median(&mut g.iter().map(|p| p.freq_hz).collect::<Vec<_>>());
            let mut orders: Vec<usize> = g.iter().map(|p| p.order).collect();
            orders.sort_unstable();
            orders.dedup();
            orders
                .into_iter()
                .filter_map(|o| {
                    g.iter()
                        .filter(|p| p.order == o)
                        .min_by(|a, b| (a.freq_hz - med).abs().total_cmp(&(b.freq_hz - med).abs()))
                        .copied()
                })
                .collect()
        })
        .collect()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

fn std_dev(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// One mode from its stable poles; the shape is un-normalised to the signals' units.
fn summarise(group: &[&Pole], scale: &[f64]) -> ModalMode {
    let f: Vec<f64> = group.iter().map(|p| p.freq_hz).collect();
    let z: Vec<f64> = group.iter().map(|p| p.zeta).collect();
    let natural_freq_hz = median(&mut f.clone());
    let damping_ratio = median(&mut z.clone());
    let rep = group
        .iter()
        .min_by(|a, b| (a.freq_hz - natural_freq_hz).abs().total_cmp(&(b.freq_hz - natural_freq_hz).abs()))
        .expect("a group has a pole");
    let shape: Vec<Complex64> = rep.shape.iter().zip(scale).map(|(r, s)| r * s).collect();
    let reference = shape.iter().copied().max_by(|a, b| a.norm().total_cmp(&b.norm())).expect("a signal");
    let shape = shape
        .iter()
        .map(|r| {
            let rel = r / reference;
            let mut phase_deg = rel.arg().to_degrees();
            if phase_deg <= -180.0 {
                phase_deg += 360.0;
            }
            ShapeEntry { amplitude: rel.norm(), phase_deg }
        })
        .collect();
    ModalMode {
        natural_freq_hz,
        natural_freq_se_hz: rep.freq_se_hz,
        natural_freq_spread_hz: std_dev(&f),
        damped_freq_hz: rep.damped_hz,
        damping_ratio,
        damping_ratio_se: rep.zeta_se,
        damping_ratio_spread: std_dev(&z),
        shape,
        stable_orders: group.iter().map(|p| p.order).collect(),
        energy_share: rep.energy,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Two damped modes, each with its own shape over `shapes.len()` signals, plus
    /// white noise at `snr_db` against the record's r.m.s. over its first `decay_s`.
    fn two_modes(
        modes: [(f64, f64); 2],
        shapes: &[[f64; 2]],
        fs: f64,
        seconds: f64,
        snr_db: f64,
        seed: u64,
    ) -> Vec<Vec<f64>> {
        let n = (seconds * fs) as usize;
        let clean: Vec<Vec<f64>> = shapes
            .iter()
            .map(|sh| {
                (0..n)
                    .map(|i| {
                        let t = i as f64 / fs - 1.0;
                        if t < 0.0 {
                            return 0.0;
                        }
                        modes
                            .iter()
                            .zip(sh)
                            .map(|(&(f, z), a)| {
                                let w = 2.0 * PI * f;
                                a * (-z * w * t).exp() * (w * (1.0 - z * z).sqrt() * t).cos()
                            })
                            .sum()
                    })
                    .collect()
            })
            .collect();
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        clean
            .into_iter()
            .map(|ch| {
                // r.m.s. over the decay's first three seconds, where it is above the noise.
                let live = &ch[fs as usize..(4.0 * fs) as usize];
                let rms = (live.iter().map(|v| v * v).sum::<f64>() / live.len() as f64).sqrt();
                let noise = Normal::new(0.0, rms * 10f64.powf(-snr_db / 20.0)).expect("a positive deviation");
                ch.into_iter().map(|v| v + noise.sample(&mut rng)).collect()
            })
            .collect()
    }

    #[test]
    fn noise_free_modes_are_exact() {
        let modes = [(1.3, 0.2), (1.404, 0.15)];
        let shapes = [[1.0, 0.8], [1.0, -0.2], [1.0, -1.1]];
        let y = two_modes(modes, &shapes, 200.0, 10.0, 300.0, 1);
        let refs: Vec<&[f64]> = y.iter().map(|v| v.as_slice()).collect();
        let m = era(&refs, 200.0, &ModalOptions::default()).unwrap();
        assert_eq!(m.modes.len(), 2, "{m:#?}");
        for (got, want) in m.modes.iter().zip(modes) {
            assert!((got.natural_freq_hz / want.0 - 1.0).abs() < 1e-4, "{got:?} vs {want:?}");
            assert!((got.damping_ratio / want.1 - 1.0).abs() < 1e-3, "{got:?} vs {want:?}");
        }
        // Shapes: each signal's amplitude over the largest one's, in phase (0°) or in
        // opposition (180°) as the signs of the mixing say.
        for (k, mode) in m.modes.iter().enumerate() {
            let col: Vec<f64> = shapes.iter().map(|s| s[k]).collect();
            let big = col.iter().copied().max_by(|a, b| a.abs().total_cmp(&b.abs())).unwrap();
            for (got, want) in mode.shape.iter().zip(&col) {
                assert!((got.amplitude - (want / big).abs()).abs() < 1e-3, "mode {k}: {:?} vs {col:?}", mode.shape);
                let phase = if want / big > 0.0 { 0.0 } else { 180.0 };
                assert!((got.phase_deg.abs() - phase).abs() < 0.5, "mode {k}: {:?} vs {col:?}", mode.shape);
            }
        }
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let o = ModalOptions::default();
        let decay: Vec<f64> = (0..2560).map(|i| (-(i as f64) / 256.0).exp() * (i as f64 / 256.0 * 8.0).cos()).collect();
        let e = era(&[&decay, &decay[..2000]], 256.0, &o).unwrap_err();
        assert!(e.to_string().contains("2560 and 2000 samples"), "{e}");
        let mut nan = decay.clone();
        nan[77] = f64::NAN;
        let e = era(&[&decay, &nan], 256.0, &o).unwrap_err();
        assert!(e.to_string().contains("sample 77"), "{e}");
        let e = era(&[], 256.0, &o).unwrap_err();
        assert!(e.to_string().contains("no signals"), "{e}");
        let e = era(&[&decay, &[0.0; 2560]], 256.0, &o).unwrap_err();
        assert!(e.to_string().contains("signal 2") && e.to_string().contains("does not move"), "{e}");
        let e = era(&[&decay[..40]], 256.0, &o).unwrap_err();
        assert!(e.to_string().contains("shorter than"), "{e}");
        let e = era(&[&decay], 256.0, &ModalOptions { band_hz: (3.0, 1.0), ..o }).unwrap_err();
        assert!(e.to_string().contains("ascending"), "{e}");
        let e = era(&[&decay], 256.0, &ModalOptions { lowpass_hz: Some(2.0), ..o }).unwrap_err();
        assert!(e.to_string().contains("above the band"), "{e}");
    }

    /// The case: two modes 8 % apart, damping 0.15 to 0.25, white noise at
    /// 20 dB against each signal's r.m.s. over the first 3 s of the decay, at an
    /// accelerometer's 1280 Hz (the low-pass keeps the band's share of it); five
    /// signals mix the modes as three seats and two axles do. 5 damping pairs × 10
    /// seeds. Every estimate lies within three of its own standard errors of the
    /// truth, and those errors are under 5 % and 25 % (so the scatter estimate is
    /// honest and not a blanket), and at least 45 of the 50 cases meet
    /// 2 % in frequency and 15 % in damping for both modes. The misses are the hardest
    /// pairs (the upper mode damped 0.25), where the fit's standard error of the upper
    /// frequency is itself about 2 %: the noise's limit, not the method's.
    #[test]
    fn two_close_modes_in_noise() {
        let shapes = [[1.0, 0.9], [1.0, -0.3], [1.0, -1.2], [0.3, 0.5], [0.4, -0.6]];
        let (mut met, mut cases, mut worst) = (0, 0, (0.0f64, 0.0f64));
        for (z1, z2) in [(0.15, 0.25), (0.2, 0.2), (0.25, 0.15), (0.15, 0.15), (0.25, 0.25)] {
            let modes = [(1.3, z1), (1.3 * 1.08, z2)];
            for seed in 1..=10 {
                let y = two_modes(modes, &shapes, 1280.0, 8.0, 20.0, seed);
                let refs: Vec<&[f64]> = y.iter().map(|v| v.as_slice()).collect();
                let m = era(&refs, 1280.0, &ModalOptions::default()).unwrap();
                assert_eq!(m.modes.len(), 2, "{z1} {z2} seed {seed}: {m:#?}");
                let mut ok = true;
                for (got, want) in m.modes.iter().zip(modes) {
                    let (df, dz) = (got.natural_freq_hz - want.0, got.damping_ratio - want.1);
                    assert!(got.natural_freq_se_hz < 0.05 * want.0 && got.damping_ratio_se < 0.25 * want.1, "{got:?}");
                    assert!(df.abs() < 3.0 * got.natural_freq_se_hz, "{z1} {z2} seed {seed}: {got:?} vs {want:?}");
                    assert!(dz.abs() < 3.0 * got.damping_ratio_se, "{z1} {z2} seed {seed}: {got:?} vs {want:?}");
                    let (rf, rz) = ((df / want.0).abs(), (dz / want.1).abs());
                    worst = (worst.0.max(rf), worst.1.max(rz));
                    ok &= rf < 0.02 && rz < 0.15;
                }
                met += ok as usize;
                cases += 1;
            }
        }
        eprintln!("{met} of {cases} within 2 % and 15 %; worst {:.4} in frequency, {:.4} in damping", worst.0, worst.1);
        assert!(met >= 45, "{met} of {cases}");
    }

    /// The demo's drop test without the recorder: the half-car city bus rolls off a
    /// 60 mm block at 5 km/h (front axle at 1 s, rear 4.2 s later) with its nonlinear
    /// air springs and tyres that may lift; MEMS accelerometer noise (0.02 m/s² r.m.s.
    /// at 1280 Hz) on the three seats and two axles. ERA on the five signals gives both
    /// body modes of the linearised model's eigenvalues (an independent computation:
    /// matrices, not the time integration).
    #[test]
    fn half_car_drop_gives_both_body_modes() {
        use crate::model::ride::{Road, ride_motion, road_profile};
        use crate::model::vehicle::HalfCar;
        let bus = HalfCar::city_bus();
        let fs = 1280.0;
        let profile = road_profile(Road::Drop { height_m: 0.06 }, 5.0, 5.0 / 3.6 * 12.0 + 20.0, || 0.0);
        let r = ride_motion(&bus, &profile, 5.0, 12.0, fs);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(300);
        let noise = Normal::new(0.0, 0.02).unwrap();
        let signals: Vec<Vec<f64>> = r
            .floor_acc_m_s2
            .iter()
            .chain(&r.axle_acc_m_s2)
            .map(|s| s.iter().map(|v| v + noise.sample(&mut rng)).collect())
            .collect();
        let refs: Vec<&[f64]> = signals.iter().map(|v| v.as_slice()).collect();
        let m = era(&refs, fs, &ModalOptions::default()).unwrap();
        let want = bus.modes();
        assert_eq!(m.modes.len(), 2, "{m:#?}");
        for (got, want) in m.modes.iter().zip(&want[..2]) {
            assert!((got.natural_freq_hz / want.natural_freq_hz - 1.0).abs() < 0.02, "{got:?} vs {want:?}");
            assert!((got.damping_ratio / want.damping_ratio - 1.0).abs() < 0.15, "{got:?} vs {want:?}");
        }
    }
}
