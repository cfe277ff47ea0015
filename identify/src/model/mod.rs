//! Physical models of the seed papers, the source of truth for the simulator
//! (`datasets::sim`), for identification and for validation.
//!
//! - [`airspring`]: polytropic air spring with height-dependent effective area and
//!   volume, Berg friction and viscous hysteresis.
//! - [`vehicle`]: the 2-DoF quarter car and the tandem axle of Li & McLean, the 4-DoF
//!   half vehicle of Cai & Gu; linear modal analysis and fixed-step integration.
//! - [`road`]: ISO 8608 random profiles, the triangular pulse, a step.
//! - [`ride`]: a ride test's road, the half vehicle's motion over it and its
//!   accelerometer channels.
//! - [`pneumatic`]: Li & McLean's ride-height valve, transmission lines and back-flow
//!   height.
//! - [`seat`]: a seat cushion with its occupant, one vertical mode.
//! - [`servo`]: a servo-hydraulic actuator in displacement control (valve, oil
//!   column, moving mass) against a specimen.
//!
//! Pure numerics like the rest of the crate: parameters in, time series out.

pub mod airspring;
pub mod pneumatic;
pub mod ride;
pub mod road;
pub mod seat;
pub mod servo;
pub mod vehicle;

use nalgebra::{DMatrix, DVector};

/// Standard atmosphere, Pa: air-spring pressures are gauge, the gas law is absolute.
pub const ATMOSPHERE_PA: f64 = 101_325.0;
/// Standard gravity, m/s².
pub const G_M_S2: f64 = 9.806_65;

/// One vibration mode of a linear model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Mode {
    /// Undamped natural frequency |λ| / 2π.
    pub natural_freq_hz: f64,
    /// Damped frequency Im(λ) / 2π: what a free decay oscillates at.
    pub damped_freq_hz: f64,
    /// ζ = −Re(λ) / |λ|.
    pub damping_ratio: f64,
}

/// Modes of `M ẍ + C ẋ + K x = 0` from the eigenvalues of its first-order form,
/// underdamped modes only, sorted by frequency.
pub fn modes(m: &DMatrix<f64>, c: &DMatrix<f64>, k: &DMatrix<f64>) -> Vec<Mode> {
    let n = m.nrows();
    let minv = m.clone().try_inverse().expect("mass matrix is positive definite");
    let mut a = DMatrix::zeros(2 * n, 2 * n);
    a.view_mut((0, n), (n, n)).copy_from(&DMatrix::identity(n, n));
    a.view_mut((n, 0), (n, n)).copy_from(&(-&minv * k));
    a.view_mut((n, n), (n, n)).copy_from(&(-&minv * c));
    let mut out: Vec<Mode> = a
        .complex_eigenvalues()
        .iter()
        .filter(|l| l.im > 1e-9)
        .map(|l| Mode {
            natural_freq_hz: l.norm() / (2.0 * std::f64::consts::PI),
            damped_freq_hz: l.im / (2.0 * std::f64::consts::PI),
            damping_ratio: -l.re / l.norm(),
        })
        .collect();
    out.sort_by(|a, b| a.natural_freq_hz.total_cmp(&b.natural_freq_hz));
    out
}

/// A system `ẏ = f(t, y)` advanced with the classical fourth-order Runge–Kutta method.
/// Fixed steps keep the output on the sample grid the sensors would give.
pub(crate) fn rk4_step(f: &mut impl FnMut(f64, &DVector<f64>) -> DVector<f64>, t: f64, y: &mut DVector<f64>, dt: f64) {
    let k1 = f(t, y);
    let k2 = f(t + dt / 2.0, &(&*y + &k1 * (dt / 2.0)));
    let k3 = f(t + dt / 2.0, &(&*y + &k2 * (dt / 2.0)));
    let k4 = f(t + dt, &(&*y + &k3 * dt));
    *y += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (dt / 6.0);
}
