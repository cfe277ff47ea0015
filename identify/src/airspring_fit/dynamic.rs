//! Dynamic stiffness |K*| and loss angle from sinusoidal tests (ISO 10846-1 style).

use nalgebra::{DMatrix, DVector};

use crate::error::{IdentifyError, Result, check_finite, check_rate};

/// Dynamic stiffness from a sinusoidal test (ISO 10846-1 style): first harmonics of
/// force and displacement over whole cycles.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DynamicStiffness {
    /// The test frequency, Hz.
    pub freq_hz: f64,
    /// Displacement amplitude of the first harmonic, m.
    pub amplitude_m: f64,
    /// |K*| = |F1| / |X1|, N/m.
    pub magnitude_n_m: f64,
    /// arg F1 − arg X1, rad.
    pub loss_angle_rad: f64,
    /// tan of the loss angle.
    pub loss_factor: f64,
    /// Whole cycles analysed.
    pub cycles: usize,
}

/// `compression_m` is the displacement into the spring (compression positive) and
/// `load_n` the force, both at `rate_hz`; the test frequency is `freq_hz`. The first
/// `skip_cycles` whole cycles (start-up) are left out.
pub fn dynamic_stiffness(
    compression_m: &[f64],
    load_n: &[f64],
    rate_hz: f64,
    freq_hz: f64,
    skip_cycles: usize,
) -> Result<DynamicStiffness> {
    check_finite("dynamic stiffness displacement", compression_m)?;
    check_finite("dynamic stiffness load", load_n)?;
    check_rate("dynamic stiffness", rate_hz)?;
    if compression_m.len() != load_n.len() {
        return Err(IdentifyError::LengthMismatch {
            what: "dynamic stiffness",
            left: compression_m.len(),
            right: load_n.len(),
        });
    }
    if !(freq_hz > 0.0 && freq_hz < rate_hz / 2.0) {
        return Err(IdentifyError::BadParameter {
            what: "dynamic stiffness",
            name: "freq_hz",
            value: freq_hz,
            why: "it must be positive and below half the sample rate",
        });
    }
    let per_cycle = rate_hz / freq_hz;
    let total = (compression_m.len() as f64 / per_cycle).floor() as usize;
    if total <= skip_cycles {
        return Err(IdentifyError::TooShort {
            what: "dynamic stiffness",
            samples: compression_m.len(),
            rate_hz,
            seconds: compression_m.len() as f64 / rate_hz,
            needed_s: (skip_cycles + 1) as f64 / freq_hz,
        });
    }
    let cycles = total - skip_cycles;
    let start = (skip_cycles as f64 * per_cycle).round() as usize;
    let end = ((total as f64) * per_cycle).round() as usize;
    let harmonic = |x: &[f64]| -> num_complex::Complex64 {
        // Least squares of x = m + a cos + b sin over the window; X1 = a − j b.
        let w = 2.0 * std::f64::consts::PI * freq_hz / rate_hz;
        let a = DMatrix::from_fn(end - start, 3, |i, k| {
            let ph = w * (start + i) as f64;
            [1.0, ph.cos(), ph.sin()][k]
        });
        let y = DVector::from_column_slice(&x[start..end]);
        let c = a.svd(true, true).solve(&y, 1e-12).unwrap_or_else(|_| DVector::zeros(3));
        num_complex::Complex64::new(c[1], -c[2])
    };
    let (x1, f1) = (harmonic(compression_m), harmonic(load_n));
    let k = f1 / x1;
    Ok(DynamicStiffness {
        freq_hz,
        amplitude_m: x1.norm(),
        magnitude_n_m: k.norm(),
        loss_angle_rad: k.arg(),
        loss_factor: k.arg().tan(),
        cycles,
    })
}
