//! Least-squares polynomials and the per-test empirical fits of load and pressure
//! against height.

use nalgebra::{DMatrix, DVector};

use super::{Backbone, RigTest, backbone, loop_area_j};
use crate::error::{IdentifyError, Result, check_finite};

/// A least-squares polynomial `y = Σ c_k (x − x0)^k`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PolyFit {
    /// The expansion point (the mean of x).
    pub x0: f64,
    /// c_0, c_1, ...
    pub coefficients: Vec<f64>,
    /// Coefficient of determination.
    pub r_squared: f64,
    /// R.m.s. residual, in y's unit.
    pub rms_residual: f64,
}

impl PolyFit {
    /// The polynomial at x.
    pub fn eval(&self, x: f64) -> f64 {
        self.coefficients.iter().rev().fold(0.0, |acc, c| acc * (x - self.x0) + c)
    }
}

/// Polynomial fit of `y` against `x` about the mean of `x` (well conditioned).
pub fn poly_fit(x: &[f64], y: &[f64], degree: usize) -> Result<PolyFit> {
    check_finite("polynomial fit x", x)?;
    check_finite("polynomial fit y", y)?;
    if x.len() != y.len() {
        return Err(IdentifyError::LengthMismatch { what: "polynomial fit", left: x.len(), right: y.len() });
    }
    if x.len() <= degree {
        return Err(IdentifyError::BadParameter {
            what: "polynomial fit",
            name: "degree",
            value: degree as f64,
            why: "it needs more points than the degree",
        });
    }
    let x0 = x.iter().sum::<f64>() / x.len() as f64;
    let a = DMatrix::from_fn(x.len(), degree + 1, |i, k| (x[i] - x0).powi(k as i32));
    if a.iter().any(|v| !v.is_finite()) || !x0.is_finite() {
        return Err(IdentifyError::BadParameter {
            what: "polynomial fit",
            name: "x range",
            value: x.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            why: "powers of x overflow; express x in a unit that keeps it near 1 (e.g. m, not nm)",
        });
    }
    let b = DVector::from_column_slice(y);
    let c = a.clone().svd(true, true).solve(&b, 1e-12).map_err(|e| IdentifyError::NotFound {
        what: "polynomial fit",
        why: format!("the least-squares solve failed ({e}); are all x equal?"),
    })?;
    let r = &b - &a * &c;
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let ss_tot: f64 = y.iter().map(|v| (v - mean).powi(2)).sum();
    Ok(PolyFit {
        x0,
        coefficients: c.iter().copied().collect(),
        r_squared: if ss_tot > 0.0 { 1.0 - r.norm_squared() / ss_tot } else { 1.0 },
        rms_residual: (r.norm_squared() / y.len() as f64).sqrt(),
    })
}

/// Empirical per-test fits: load and pressure against height.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct EmpiricalFit {
    /// The test's name.
    pub test: String,
    /// Load against height.
    pub load: PolyFit,
    /// Pressure against height.
    pub pressure: PolyFit,
    /// Hysteresis loop energy per cycle, J.
    pub loop_area_j: Option<f64>,
    /// Loading and unloading branches and their mean on 1 mm height bins.
    pub backbone: Backbone,
}

/// Load and pressure polynomials of `degree`, the loop and the backbone of one test.
pub fn empirical_fit(test: &RigTest, degree: usize) -> Result<EmpiricalFit> {
    test.check()?;
    Ok(EmpiricalFit {
        test: test.name.clone(),
        load: poly_fit(&test.height_m, &test.load_n, degree)?,
        pressure: poly_fit(&test.height_m, &test.pressure_pa, degree)?,
        loop_area_j: loop_area_j(&test.height_m, &test.load_n)?,
        backbone: backbone(&test.height_m, &test.load_n, 1e-3)?,
    })
}
