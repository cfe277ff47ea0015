//! Frequency response of a two-degree-of-freedom model driven by white noise, against
//! its closed form: the H1 estimate inside its confidence circle at the rate the
//! circle promises, and the modes of an LSCF fit within 0.5 % (frequency) and 5 %
//! (damping) of the model's eigenvalues.
//!
//! The model (masses 1 and 0.5 kg; springs 4000 N/m to ground and 2000 N/m between;
//! damping proportional to stiffness, C = K/400) is discretised exactly for a force
//! held over each sample (zero-order hold: `Ad = e^(AT)`), so its discrete poles are
//! `e^(λT)` of the continuous ones and its discrete FRF has a closed form,
//! `C (e^(jωT) I − Ad)⁻¹ Bd`.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

use std::f64::consts::PI;

use identify::modal::{ModalOptions, lscf};
use identify::spectral::{self, Welch};
use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

const FS: f64 = 128.0;

struct Model {
    a: DMatrix<f64>,
    ad: DMatrix<f64>,
    bd: DVector<f64>,
}

fn model() -> Model {
    let m = DMatrix::from_row_slice(2, 2, &[1.0, 0.0, 0.0, 0.5]);
    let k = DMatrix::from_row_slice(2, 2, &[6000.0, -2000.0, -2000.0, 2000.0]);
    let c = &k / 400.0;
    let mi = m.try_inverse().unwrap();
    let (ak, ac) = (-&mi * &k, -&mi * &c);
    let a = DMatrix::from_fn(4, 4, |i, j| match (i < 2, j < 2) {
        (true, true) => 0.0,
        (true, false) => f64::from(u8::from(j - 2 == i)),
        (false, true) => ak[(i - 2, j)],
        (false, false) => ac[(i - 2, j - 2)],
    });
    let b = DVector::from_column_slice(&[0.0, 0.0, mi[(0, 0)], 0.0]);
    let ad = (&a / FS).exp();
    let bd = a.clone().try_inverse().unwrap() * (&ad - DMatrix::identity(4, 4)) * b;
    Model { a, ad, bd }
}

/// Displacement of the first mass over the force, discrete and exact.
fn discrete_frf(md: &Model, f_hz: f64) -> Complex64 {
    let z = Complex64::from_polar(1.0, 2.0 * PI * f_hz / FS);
    let lhs = DMatrix::from_fn(4, 4, |i, j| {
        Complex64::new(if i == j { 1.0 } else { 0.0 }, 0.0) * z - Complex64::new(md.ad[(i, j)], 0.0)
    });
    let rhs = md.bd.map(|v| Complex64::new(v, 0.0));
    lhs.lu().solve(&rhs).unwrap()[0]
}

fn eigen(md: &Model) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> =
        md.a.complex_eigenvalues()
            .iter()
            .filter(|l| l.im > 0.0)
            .map(|l| (l.norm() / (2.0 * PI), -l.re / l.norm()))
            .collect();
    out.sort_by(|a, b| a.0.total_cmp(&b.0));
    out
}

fn simulate(md: &Model, seconds: f64, noise_m: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let force = Normal::new(0.0, 10.0).unwrap();
    let noise = Normal::new(0.0, noise_m.max(1e-300)).unwrap();
    let n = (seconds * FS) as usize;
    let mut x = DVector::zeros(4);
    let (mut u, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for _ in 0..n {
        let f = force.sample(&mut rng);
        u.push(f);
        y.push(x[0] + noise.sample(&mut rng));
        x = &md.ad * x + &md.bd * f;
    }
    (u, y)
}

#[test]
fn two_dof_driven_by_noise() {
    let md = model();
    let want = eigen(&md);
    // The displacement's r.m.s. is about 1.2 mm; the sensor's noise 0.02 mm.
    let (u, y) = simulate(&md, 800.0, 2e-5, 2631);
    let welch = Welch::for_resolution(FS, 0.0625).unwrap();
    let frf = spectral::frf(&u, &y, FS, welch).unwrap();
    assert!(frf.averages > 0.9 * frf.segments as f64 && frf.averages < frf.segments as f64);
    // H1 against the closed form over 1-30 Hz: inside the 95 % circle at 95 % of the
    // bins (a binomial band about it for the ~460 bins), never far outside it.
    let mut inside = 0;
    let bins: Vec<usize> = (0..frf.freq_hz.len()).filter(|&k| (1.0..=30.0).contains(&frf.freq_hz[k])).collect();
    for &k in &bins {
        let truth = discrete_frf(&md, frf.freq_hz[k]);
        let r = frf.relative_radius(k, 0.95) * frf.h1[k].norm();
        let miss = (frf.h1[k] - truth).norm();
        inside += usize::from(miss <= r);
        assert!(miss < 3.0 * r, "{} Hz: |H1 − H| {miss:e} against a radius of {r:e}", frf.freq_hz[k]);
    }
    let share = inside as f64 / bins.len() as f64;
    eprintln!("{inside} of {} bins inside the 95 % circle ({share:.3})", bins.len());
    assert!((0.92..=0.985).contains(&share), "{share:.3} of the bins inside the 95 % circle");
    // H2 and Hv agree with H1 where the coherence is high.
    for &k in &bins {
        if frf.coherence[k] > 0.99 {
            assert!((frf.h2[k] / frf.h1[k] - 1.0).norm() < 0.02);
            let hv = frf.hv[k].norm();
            assert!(hv >= frf.h1[k].norm() * (1.0 - 1e-12) && hv <= frf.h2[k].norm() * (1.0 + 1e-12));
        }
    }
    let opts = ModalOptions { band_hz: (2.0, 25.0), modes: 2, max_order: 32, ..ModalOptions::default() };
    let fit = lscf(&frf.freq_hz, &[&frf.h1], Some(&frf.coherence), &opts).unwrap();
    assert_eq!(fit.modes.len(), 2, "{:?}", fit.warnings);
    for (got, (f, z)) in fit.modes.iter().zip(&want) {
        eprintln!("{:.4} Hz ζ {:.4} against {f:.4} Hz ζ {z:.4}", got.natural_freq_hz, got.damping_ratio);
        let (df, dz) = (got.natural_freq_hz / f - 1.0, got.damping_ratio / z - 1.0);
        assert!(df.abs() < 0.005, "{:.4} Hz against the model's {f:.4} Hz ({:+.2} %)", got.natural_freq_hz, df * 100.0);
        assert!(dz.abs() < 0.05, "ζ {:.4} against the model's {z:.4} ({:+.1} %)", got.damping_ratio, dz * 100.0);
    }
}

/// Noise on the input biases H1 low by the coherence and leaves H2 unbiased
/// (Bendat & Piersol §9.1.4): with input noise of a third of the force's r.m.s., H1
/// is 1/(1 + 1/9) of the truth away from resonance and H2 within 3 %.
#[test]
fn input_noise_biases_h1_not_h2() {
    let md = model();
    let (mut u, y) = simulate(&md, 400.0, 0.0, 4970);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(18571);
    let noise = Normal::new(0.0, 10.0 / 3.0).unwrap();
    u.iter_mut().for_each(|v| *v += noise.sample(&mut rng));
    let frf = spectral::frf(&u, &y, FS, Welch::for_resolution(FS, 0.125).unwrap()).unwrap();
    for f in [3.0, 10.0, 20.0] {
        let k = (f / frf.resolution_hz).round() as usize;
        let truth = discrete_frf(&md, frf.freq_hz[k]);
        let (h1, h2) = (frf.h1[k].norm() / truth.norm(), frf.h2[k].norm() / truth.norm());
        assert!((h1 / 0.9 - 1.0).abs() < 0.05, "{f} Hz: |H1|/|H| = {h1:.3}, want 0.9");
        assert!((h2 - 1.0).abs() < 0.05, "{f} Hz: |H2|/|H| = {h2:.3}, want 1");
    }
}
