//! The air spring: a closed polytropic gas volume acting on an effective area, plus
//! Berg's friction and a viscous term for the hysteresis between loading and
//! unloading.
//!
//! - Effective area `Ae(h) = a0 + a1·d + a2·d² + a3·d³`, `d = h − h_ref`: a diaphragm
//!   spring's area grows as it is compressed (the SRI1R230a of Cai & Gu: about
//!   0.020 m² at 415 mm, 0.068 m² at 175 mm, from their Table 1).
//! - Volume `V(h) = V_ref + ∫ Ae dh`: by virtual work, `dV/dh = Ae` for a membrane
//!   that stores no energy, so the area and the volume cannot disagree.
//! - Gas: `p_abs · V^n` constant for a closed spring; `n` is 1 (isothermal, slow) to
//!   1.4 (adiabatic, fast). Pressures outside are gauge (what a transducer on the rig
//!   reads); the gas law uses absolute pressure ([`ATMOSPHERE_PA`]).
//! - Load on the rig: `F = p_gauge·Ae + F_friction + c·ẋ`, compression positive, with
//!   `x = −h` the compression.
//!
//! Static stiffness `k = −dF/dh = n·p_abs·Ae²/V − p_gauge·dAe/dh`.

use super::{ATMOSPHERE_PA, G_M_S2};

/// Parameters of one air spring (specimen) that stay fixed across a test campaign.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct AirSpring {
    /// Height at which the area polynomial is centred, m.
    pub ref_height_m: f64,
    /// Effective area coefficients `[a0 m², a1 m²/m, a2 m²/m², a3 m²/m³]` about
    /// `ref_height_m`.
    pub area_m2: [f64; 4],
    /// Gas volume at `ref_height_m`, m³ (bellows plus any auxiliary reservoir).
    pub ref_volume_m3: f64,
    /// Polytropic exponent n.
    pub polytropic_n: f64,
    /// Berg friction: the force the friction tends to far from a reversal, N.
    pub friction_max_n: f64,
    /// Berg friction: displacement from zero friction to half of the maximum, m.
    pub friction_x2_m: f64,
    /// Viscous coefficient, N·s/m.
    pub viscous_n_s_m: f64,
}

impl AirSpring {
    /// Bellows' model of the SRI1R230a diaphragm spring of Cai & Gu: area fitted to
    /// their Table 1 (loads at 0.3/0.5/0.8 MPa from 175 to 415 mm; cubic, largest error
    /// 8.5 %, without the table's one outlier), volume chosen so that a mass on the spring sits near 1.25 Hz
    /// (1.24 to 1.29 Hz from 0.8 to 0.3 MPa at 300 mm), as the paper's bus does, friction about 1 % of a mid load,
    /// and a viscous term that keeps the loss factor near 0.05 to 0.15 up to 10 Hz.
    /// The volume and the hysteresis terms are this project's choice, not the paper's.
    pub fn sri1r230a() -> AirSpring {
        AirSpring {
            ref_height_m: 0.300,
            area_m2: [0.0350, -0.1085, 0.5305, -6.115],
            ref_volume_m3: 0.018,
            polytropic_n: 1.4,
            friction_max_n: 180.0,
            friction_x2_m: 0.002,
            viscous_n_s_m: 150.0,
        }
    }

    /// Effective area at height `h`, m².
    pub fn area_m2(&self, height_m: f64) -> f64 {
        let d = height_m - self.ref_height_m;
        let [a0, a1, a2, a3] = self.area_m2;
        a0 + d * (a1 + d * (a2 + d * a3))
    }

    /// dAe/dh, m²/m.
    pub fn area_slope(&self, height_m: f64) -> f64 {
        let d = height_m - self.ref_height_m;
        let [_, a1, a2, a3] = self.area_m2;
        a1 + d * (2.0 * a2 + d * 3.0 * a3)
    }

    /// Gas volume at height `h`, m³.
    pub fn volume_m3(&self, height_m: f64) -> f64 {
        let d = height_m - self.ref_height_m;
        let [a0, a1, a2, a3] = self.area_m2;
        self.ref_volume_m3 + d * (a0 + d * (a1 / 2.0 + d * (a2 / 3.0 + d * a3 / 4.0)))
    }

    /// The gas charge that gives `gauge_pa` at `height_m`.
    pub fn charge(&self, gauge_pa: f64, height_m: f64) -> Charge {
        Charge { gas_constant: (gauge_pa + ATMOSPHERE_PA) * self.volume_m3(height_m).powf(self.polytropic_n) }
    }

    /// The charge that carries `load_n` statically at `height_m` (what the ride-height
    /// valve settles to), ignoring friction.
    pub fn charge_for_load(&self, load_n: f64, height_m: f64) -> Charge {
        self.charge(load_n / self.area_m2(height_m), height_m)
    }

    /// Gauge pressure at `height_m` for a closed spring, Pa.
    pub fn pressure_pa(&self, charge: Charge, height_m: f64) -> f64 {
        charge.gas_constant / self.volume_m3(height_m).powf(self.polytropic_n) - ATMOSPHERE_PA
    }

    /// Gas force `p_gauge · Ae`, N (compression positive).
    pub fn elastic_force_n(&self, charge: Charge, height_m: f64) -> f64 {
        self.pressure_pa(charge, height_m) * self.area_m2(height_m)
    }

    /// Static stiffness −dF/dh, N/m.
    pub fn stiffness_n_m(&self, charge: Charge, height_m: f64) -> f64 {
        let p = self.pressure_pa(charge, height_m);
        let a = self.area_m2(height_m);
        self.polytropic_n * (p + ATMOSPHERE_PA) * a * a / self.volume_m3(height_m) - p * self.area_slope(height_m)
    }

    /// The dynamic stiffness of the spring's linear part for a small motion about
    /// `height_m` at `freq_hz`: `K* = k + jωc`, the gas's stiffness at the spring's
    /// polytropic exponent and the viscous term; its magnitude is |K*| (N/m) and its
    /// argument the loss angle δ. The friction (rate-independent, amplitude-dependent:
    /// it stiffens a small motion and adds a loss of its own) is not in it.
    pub fn linear_dynamic_stiffness(&self, charge: Charge, height_m: f64, freq_hz: f64) -> num_complex::Complex64 {
        num_complex::Complex64::new(
            self.stiffness_n_m(charge, height_m),
            2.0 * std::f64::consts::PI * freq_hz * self.viscous_n_s_m,
        )
    }

    /// Natural frequency of the mass the spring carries statically at `height_m`, Hz:
    /// nearly constant with load for an air spring, since stiffness grows with pressure.
    pub fn natural_freq_hz(&self, charge: Charge, height_m: f64) -> f64 {
        let mass_kg = self.elastic_force_n(charge, height_m) / G_M_S2;
        (self.stiffness_n_m(charge, height_m) / mass_kg).sqrt() / (2.0 * std::f64::consts::PI)
    }

    /// Load and gauge pressure along a height history sampled at `rate_hz`, friction
    /// starting at zero. Velocity is the central difference of the heights.
    pub fn simulate(&self, charge: Charge, height_m: &[f64], rate_hz: f64) -> (Vec<f64>, Vec<f64>) {
        let mut friction = self.friction();
        let mut load = Vec::with_capacity(height_m.len());
        let mut pressure = Vec::with_capacity(height_m.len());
        for i in 0..height_m.len() {
            let h = height_m[i];
            let v_compress = -central_difference(height_m, i, rate_hz);
            let (l, p) = self.load_n(charge, h, v_compress, &mut friction);
            load.push(l);
            pressure.push(p);
        }
        (load, pressure)
    }

    /// The load and gauge pressure at `height_m` moving at `compress_m_s` (compression
    /// positive) after `friction`'s path: the gas's force, the friction and the viscous
    /// term. A new [`BergFriction`] for this spring is `self.friction()`.
    pub fn load_n(&self, charge: Charge, height_m: f64, compress_m_s: f64, friction: &mut BergFriction) -> (f64, f64) {
        let p = self.pressure_pa(charge, height_m);
        (p * self.area_m2(height_m) + friction.force_n(-height_m) + self.viscous_n_s_m * compress_m_s, p)
    }

    /// The spring's friction at rest, for [`AirSpring::load_n`].
    pub fn friction(&self) -> BergFriction {
        BergFriction::new(self.friction_max_n, self.friction_x2_m)
    }
}

/// Polytropic exponent of the gas in a stroke of period `period_s`: heat flows out of
/// the gas in a slow stroke (isothermal, n → 1) but not in a fast one (adiabatic, 1.4);
/// a first-order blend with a thermal time constant of about 2 s for a spring of this
/// size.
pub fn polytropic_for_period(period_s: f64) -> f64 {
    let tau_s = 2.0;
    let x = 2.0 * std::f64::consts::PI * tau_s / period_s;
    1.0 + 0.4 * x * x / (1.0 + x * x)
}

/// Gas temperature after a polytropic change from `t0_k` at absolute pressure
/// `p0_abs_pa` to `p_abs_pa`: T = T0 (p/p0)^((n-1)/n).
pub fn polytropic_temperature_k(t0_k: f64, p0_abs_pa: f64, p_abs_pa: f64, n: f64) -> f64 {
    t0_k * (p_abs_pa / p0_abs_pa).powf((n - 1.0) / n)
}

/// Temperature of `air_mass_kg` of air at absolute pressure `p_abs_pa` in
/// `volume_m3`, by the ideal gas law T = pV/(mR).
pub fn gas_temperature_k(p_abs_pa: f64, volume_m3: f64, air_mass_kg: f64) -> f64 {
    p_abs_pa * volume_m3 / (air_mass_kg * super::pneumatic::AIR_GAS_CONSTANT_J_KG_K)
}

/// Derivative of a sampled series at `i` (one-sided at the ends).
pub fn central_difference(x: &[f64], i: usize, rate_hz: f64) -> f64 {
    let n = x.len();
    if n < 2 {
        0.0
    } else if i == 0 {
        (x[1] - x[0]) * rate_hz
    } else if i >= n - 1 {
        (x[n - 1] - x[n - 2]) * rate_hz
    } else {
        (x[i + 1] - x[i - 1]) * rate_hz / 2.0
    }
}

/// The amount of gas in a closed spring, as `p_abs · V^n` (Pa·m^(3n)).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Charge {
    /// `p_abs · V^n`, Pa·m^(3n).
    pub gas_constant: f64,
}

/// Berg's smooth friction law (Berg 1997): after each reversal at `(x_s, F_s)` the
/// force approaches ±`max` along a hyperbola that reaches half way from zero in `x2`.
/// Rate independent, with memory of the last reversal only.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BergFriction {
    max_n: f64,
    x2_m: f64,
    /// Last reversal point and the force there.
    xs: f64,
    fs: f64,
    /// +1 moving to larger x, −1 to smaller, 0 before the first move.
    dir: f64,
    last: Option<(f64, f64)>,
}

impl BergFriction {
    /// Friction of at most `max_n` that reaches half of it after `x2_m` of travel from rest.
    pub fn new(max_n: f64, x2_m: f64) -> BergFriction {
        BergFriction { max_n, x2_m, xs: 0.0, fs: 0.0, dir: 0.0, last: None }
    }

    /// Friction force at displacement `x` (compression positive) after the previous
    /// calls' path.
    pub fn force_n(&mut self, x: f64) -> f64 {
        let Some((x_prev, f_prev)) = self.last else {
            self.xs = x;
            self.last = Some((x, 0.0));
            return 0.0;
        };
        let step = x - x_prev;
        if step != 0.0 {
            let dir = step.signum();
            if dir != self.dir {
                self.xs = x_prev;
                self.fs = f_prev;
                self.dir = dir;
            }
        }
        let f = self.law(x);
        self.last = Some((x, f));
        f
    }

    fn law(&self, x: f64) -> f64 {
        if self.max_n <= 0.0 || self.x2_m <= 0.0 {
            return 0.0;
        }
        let alpha = (self.fs / self.max_n).clamp(-1.0, 1.0);
        let d = x - self.xs;
        if d >= 0.0 {
            self.fs + d / (self.x2_m * (1.0 - alpha) + d) * (self.max_n - self.fs)
        } else {
            self.fs + d / (self.x2_m * (1.0 + alpha) - d) * (self.max_n + self.fs)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The volume is the integral of the area, and the stiffness is −dF/dh (both by
    /// numerical differentiation of the closed-spring force).
    #[test]
    fn volume_and_stiffness_are_consistent() {
        let s = AirSpring::sri1r230a();
        let c = s.charge(0.5e6, 0.32);
        assert!((s.pressure_pa(c, 0.32) - 0.5e6).abs() < 1e-6);
        for h in [0.2, 0.275, 0.32, 0.4] {
            let e = 1e-6;
            let dv = (s.volume_m3(h + e) - s.volume_m3(h - e)) / (2.0 * e);
            assert!((dv - s.area_m2(h)).abs() < 1e-8);
            let k = -(s.elastic_force_n(c, h + e) - s.elastic_force_n(c, h - e)) / (2.0 * e);
            assert!((k / s.stiffness_n_m(c, h) - 1.0).abs() < 1e-6, "{h}: {k} vs {}", s.stiffness_n_m(c, h));
        }
    }

    /// "Nearly constant natural frequency": from 0.3 to 0.8 MPa the load grows by
    /// 2.7 times, the natural frequency changes by under 10 %.
    #[test]
    fn natural_frequency_is_nearly_constant_with_load() {
        let s = AirSpring::sri1r230a();
        let f: Vec<f64> = [0.3e6, 0.5e6, 0.8e6].iter().map(|&p| s.natural_freq_hz(s.charge(p, 0.3), 0.3)).collect();
        assert!(f.iter().all(|f| (1.1..1.5).contains(f)), "{f:?}");
        assert!((f[0] - f[2]).abs() / f[0] < 0.1, "{f:?}");
        // Adiabatic is stiffer than isothermal.
        let iso = AirSpring { polytropic_n: 1.0, ..s };
        assert!(iso.stiffness_n_m(iso.charge(0.5e6, 0.3), 0.3) < s.stiffness_n_m(s.charge(0.5e6, 0.3), 0.3));
    }

    /// Berg friction: from rest it reaches half its maximum after x2, tends to the
    /// maximum, and on reversal swings through zero towards −max, so a closed cycle
    /// dissipates energy (positive loop area).
    #[test]
    fn berg_friction_loop() {
        let mut f = BergFriction::new(100.0, 0.002);
        assert_eq!(f.force_n(0.0), 0.0);
        assert!((f.force_n(0.002) - 50.0).abs() < 1e-9);
        let far = f.force_n(0.2);
        assert!(far > 99.0 && far < 100.0);
        let back = f.force_n(0.2 - 0.002);
        assert!(back < far && back > 0.0, "{back}");
        assert!(f.force_n(0.0) < -95.0);
        // Loop area of a sine cycle of ±10 mm: ∮ F dx is positive and below the
        // 4·max·amplitude of ideal Coulomb friction, approaching it as x2 shrinks.
        let mut f = BergFriction::new(100.0, 0.0001);
        let xs: Vec<f64> =
            (0..=4000).map(|i| 0.01 * ((i as f64 / 1000.0 * std::f64::consts::PI / 2.0).sin())).collect();
        let mut area = 0.0;
        let mut prev = (xs[0], f.force_n(xs[0]));
        for &x in &xs[1..] {
            let fx = f.force_n(x);
            area += 0.5 * (fx + prev.1) * (x - prev.0);
            prev = (x, fx);
        }
        let coulomb = 4.0 * 100.0 * 0.01;
        assert!(area < coulomb && area > 0.85 * coulomb, "{area} J");
    }
}
