//! The effective area fitted to a load table (like Cai & Gu's Table 1), the load
//! capacity and the static stiffness and natural frequency tables.

use nalgebra::DMatrix;

use super::{PolyFit, poly_fit};
use crate::error::{IdentifyError, Result};
use crate::model::G_M_S2;
use crate::model::airspring::{AirSpring, Charge};

/// One row of a load table: height, gauge pressure at that height, load.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoadPoint {
    /// Height, m.
    pub height_m: f64,
    /// Gauge pressure, Pa.
    pub pressure_pa: f64,
    /// Load, N.
    pub load_n: f64,
}

/// The effective area fitted to a load table alone (like Table 1 of Cai & Gu), with
/// the rows that disagree flagged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TableFit {
    /// `Ae(h) = Σ a_k (h − ref)^k`, m².
    pub area: PolyFit,
    /// Standard errors of the area coefficients.
    pub area_std_error: Vec<f64>,
    /// Relative residual of each row's load, in input order.
    pub relative_residuals: Vec<f64>,
    /// Rows whose residual is beyond 3.5 robust standard deviations (median absolute
    /// deviation), refitted without them.
    pub flagged_rows: Vec<usize>,
}

/// Fit the effective area to a load table; rows far off the fit are flagged and left out.
pub fn fit_table(rows: &[LoadPoint], degree: usize) -> Result<TableFit> {
    let ok = |r: &LoadPoint| r.pressure_pa > 0.0 && r.height_m.is_finite() && r.load_n.is_finite();
    if let Some(i) = rows.iter().position(|r| !ok(r)) {
        return Err(IdentifyError::NotFound {
            what: "load table",
            why: format!("row {} has a non-positive pressure or a non-finite value", i + 1),
        });
    }
    let fit_rows = |keep: &[usize]| -> Result<(PolyFit, Vec<f64>)> {
        // Weighted so each row's *relative* load error counts equally: Ae = F/p.
        let x: Vec<f64> = keep.iter().map(|&i| rows[i].height_m).collect();
        let y: Vec<f64> = keep.iter().map(|&i| rows[i].load_n / rows[i].pressure_pa).collect();
        let f = poly_fit(&x, &y, degree)?;
        let se = poly_std_errors(&x, &y, &f);
        Ok((f, se))
    };
    let all: Vec<usize> = (0..rows.len()).collect();
    let (mut fit, mut se) = fit_rows(&all)?;
    let rel = |fit: &PolyFit| -> Vec<f64> {
        rows.iter().map(|r| r.pressure_pa * fit.eval(r.height_m) / r.load_n - 1.0).collect()
    };
    let mut flagged = Vec::new();
    // Drop the worst row while it stands out, then refit.
    loop {
        let keep: Vec<usize> = all.iter().copied().filter(|i| !flagged.contains(i)).collect();
        let res = rel(&fit);
        let mut abs: Vec<f64> = keep.iter().map(|&i| res[i].abs()).collect();
        abs.sort_by(f64::total_cmp);
        let mad = abs[abs.len() / 2] / 0.6745;
        let worst = keep.iter().copied().max_by(|&a, &b| res[a].abs().total_cmp(&res[b].abs()));
        match worst {
            Some(w) if mad > 0.0 && res[w].abs() > 3.5 * mad && keep.len() > degree + 3 => {
                flagged.push(w);
                let keep: Vec<usize> = all.iter().copied().filter(|i| !flagged.contains(i)).collect();
                (fit, se) = fit_rows(&keep)?;
            }
            _ => break,
        }
    }
    flagged.sort();
    Ok(TableFit { relative_residuals: rel(&fit), area: fit, area_std_error: se, flagged_rows: flagged })
}

fn poly_std_errors(x: &[f64], y: &[f64], f: &PolyFit) -> Vec<f64> {
    let k = f.coefficients.len();
    let a = DMatrix::from_fn(x.len(), k, |i, j| (x[i] - f.x0).powi(j as i32));
    let ssr: f64 = x.iter().zip(y).map(|(&x, &y)| (y - f.eval(x)).powi(2)).sum();
    let s2 = ssr / (x.len() as f64 - k as f64).max(1.0);
    match (a.transpose() * &a).try_inverse() {
        Some(c) => (0..k).map(|i| (c[(i, i)] * s2).sqrt()).collect(),
        None => vec![f64::NAN; k],
    }
}

/// Load capacity by height and pressure, in the layout of Cai & Gu's Table 1: the
/// static load `p · Ae(h)` when the spring is charged to `p` at height `h`, in kg.
pub fn load_capacity_kg(area_m2: impl Fn(f64) -> f64, heights_m: &[f64], pressures_pa: &[f64]) -> Vec<Vec<f64>> {
    heights_m.iter().map(|&h| pressures_pa.iter().map(|&p| p * area_m2(h) / G_M_S2).collect()).collect()
}

/// Static stiffness (N/m) and natural frequency of the carried mass (Hz) by height and
/// pressure, from a physical model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Characteristics {
    /// Heights of the rows, m.
    pub heights_m: Vec<f64>,
    /// Pressures of the columns, Pa.
    pub pressures_pa: Vec<f64>,
    /// Load capacity, kg, `[height][pressure]`.
    pub load_kg: Vec<Vec<f64>>,
    /// Static stiffness, N/m.
    pub stiffness_n_m: Vec<Vec<f64>>,
    /// Natural frequency of the carried mass, Hz.
    pub natural_freq_hz: Vec<Vec<f64>>,
}

/// Load, stiffness and natural frequency of `spring` charged to each pressure at each height.
pub fn characteristics(spring: &AirSpring, heights_m: &[f64], pressures_pa: &[f64]) -> Characteristics {
    let grid = |f: &dyn Fn(Charge, f64) -> f64| -> Vec<Vec<f64>> {
        heights_m.iter().map(|&h| pressures_pa.iter().map(|&p| f(spring.charge(p, h), h)).collect()).collect()
    };
    Characteristics {
        heights_m: heights_m.to_vec(),
        pressures_pa: pressures_pa.to_vec(),
        load_kg: load_capacity_kg(|h| spring.area_m2(h), heights_m, pressures_pa),
        stiffness_n_m: grid(&|c, h| spring.stiffness_n_m(c, h)),
        natural_freq_hz: grid(&|c, h| spring.natural_freq_hz(c, h)),
    }
}
