//! The pneumatic side of Li & McLean's trailing-arm air suspension: the ride-height
//! control valve's flow law (their eqs. 2-1 and 2-2), the transmission line between the
//! valve and the air springs (their §4, after Andersen, *The Analysis and Design of
//! Pneumatic Systems*, 1967) and the polytropic back-flow height (their eq. 4-5).
//!
//! The line is lumped: the air column's inertance `I = ρL/A` and its laminar resistance
//! in series, then the capacitance of the springs it feeds and of half its own volume,
//! `C = (N·V* + A·L/2) / (n·p)`, with `V* = (1 + kp/k)·V2` the paper's effective volume
//! of one spring. So `p2/p1 = 1 / (I·C·s² + R·C·s + 1)`. With `c² = n·R·T` the
//! inertance term is `(1/2 + N·V*/(A·L)) / β²`, `β = c/L`: the form of the paper's
//! coefficients, whose ratio for its two lines (145.5) this form gives (145.6) for
//! `N = 4` whatever the temperature: the four air springs of the tandem, 3200 kg each of
//! its 12.8 t, on one valve.
//!
//! The resistance is Poiseuille's `128·μ·L/(π·D⁴)` at low frequency; above it the
//! friction of an oscillating flow concentrates in a wall layer (Womersley number
//! `α = (D/2)·√(ω·ρ/μ)`), and the resistance at the line's natural frequency is taken as
//! Poiseuille's times `√(1 + α²/32)`, which joins the two asymptotes (1 for `α → 0`,
//! `α/(4√2)` for the Stokes layer, `α → ∞`).
//!
//! Pressures are gauge, as everywhere in the crate; the gas law takes them absolute.

use super::ATMOSPHERE_PA;

/// Specific gas constant of dry air, J/(kg·K).
pub const AIR_GAS_CONSTANT_J_KG_K: f64 = 287.05;
/// Dynamic viscosity of air, Pa·s (Li & McLean's value, about 20 °C).
pub const AIR_VISCOSITY_PA_S: f64 = 1.81e-5;

/// Where the valve's feedback link takes the ride height from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
pub enum Feedback {
    /// The trailing axle's arm only (most new-built prime movers; eq. 2-1).
    TrailingAxle,
    /// The mean of the two axles (the Haire linkage; eq. 2-2).
    MeanHeight,
}

/// A rotation-block ride-height control valve (Hendrickson type) and its linkage.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct HeightValve {
    /// Flow through the orifice port per degree of spindle rotation beyond the dead
    /// band, m³/s per degree (the paper's K).
    pub gain_m3_s_per_deg: f64,
    /// Half-width of the dead band, degrees (θdb): no flow within ±θdb.
    pub dead_band_deg: f64,
    /// Trailing arm: pivot to axle centre line, m (r1).
    pub arm_to_axle_m: f64,
    /// Trailing arm: pivot to the feedback link's point, m (ra).
    pub arm_to_feedback_m: f64,
    /// The valve's control arm, m (rv).
    pub valve_arm_m: f64,
    /// Which axle the link follows.
    pub feedback: Feedback,
}

impl HeightValve {
    /// The spindle's rotation, degrees, from the chassis's vertical displacement at the
    /// valve and the axles' (m, up positive, from the set ride height): positive when the
    /// chassis is high over the axle(s).
    pub fn angle_deg(&self, chassis_m: f64, leading_axle_m: f64, trailing_axle_m: f64) -> f64 {
        let followed = match self.feedback {
            Feedback::TrailingAxle => self.arm_to_feedback_m / self.arm_to_axle_m * trailing_axle_m,
            Feedback::MeanHeight => 0.5 * (leading_axle_m + trailing_axle_m),
        };
        (chassis_m - followed) / self.valve_arm_m * 180.0 / std::f64::consts::PI
    }

    /// Flow into the springs through the orifice port, m³/s: `K·(|θ| − θdb)` outside
    /// the dead band, filling when the chassis is low (θ < 0) and exhausting when it is
    /// high; none within it.
    pub fn flow_m3_s(&self, angle_deg: f64) -> f64 {
        let beyond = angle_deg.abs() - self.dead_band_deg;
        if beyond <= 0.0 { 0.0 } else { -angle_deg.signum() * self.gain_m3_s_per_deg * beyond }
    }
}

/// A pneumatic transmission line.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Line {
    /// Length, m.
    pub length_m: f64,
    /// Inner diameter, m.
    pub inner_diameter_m: f64,
}

impl Line {
    /// Li & McLean's capillary: 4.15 mm, 1.65 m.
    pub fn li_mclean_capillary() -> Line {
        Line { length_m: 1.65, inner_diameter_m: 4.15e-3 }
    }

    /// Li & McLean's orifice tube: 50.8 mm (2 in), 1.65 m.
    pub fn li_mclean_orifice() -> Line {
        Line { length_m: 1.65, inner_diameter_m: 50.8e-3 }
    }

    /// Bore area, m².
    pub fn area_m2(&self) -> f64 {
        std::f64::consts::PI * self.inner_diameter_m.powi(2) / 4.0
    }
}

/// What a line feeds: identical air springs at one pressure.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct SpringLoad {
    /// Air springs at the line's end.
    pub springs: f64,
    /// Volume of one at its set height, m³ (V2).
    pub spring_volume_m3: f64,
    /// Its stiffness, N/m (kp).
    pub spring_stiffness_n_m: f64,
    /// The stiffness in series with it, N/m (k; here the tyre's).
    pub connected_stiffness_n_m: f64,
    /// Its pressure, Pa gauge.
    pub pressure_pa: f64,
    /// Air temperature, K.
    pub temperature_k: f64,
    /// Polytropic exponent of the air's compression.
    pub polytropic_exponent: f64,
}

impl SpringLoad {
    /// Li & McLean's tandem: four 250 mm × 250 mm air springs (0.01227 m³) at 639.5 kPa
    /// (3200 kg each), kp 125.6 kN/m on a 0.81 MN/m tyre, n = 1.4; at 20 °C (the paper
    /// gives no temperature).
    pub fn li_mclean() -> SpringLoad {
        SpringLoad {
            springs: 4.0,
            spring_volume_m3: 0.01227,
            spring_stiffness_n_m: 125.6e3,
            connected_stiffness_n_m: 0.81e6,
            pressure_pa: 639.5e3,
            temperature_k: 293.15,
            polytropic_exponent: 1.4,
        }
    }

    /// One spring's effective volume `V* = (1 + kp/k)·V2`, m³.
    pub fn effective_volume_m3(&self) -> f64 {
        (1.0 + self.spring_stiffness_n_m / self.connected_stiffness_n_m) * self.spring_volume_m3
    }
}

/// A line's pressure response `p2/p1 = 1 / (a2·s² + a1·s + 1)`.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct LineResponse {
    /// Inertance of the air column, kg/m⁴.
    pub inertance_kg_m4: f64,
    /// Poiseuille resistance, Pa·s/m³.
    pub resistance_pa_s_m3: f64,
    /// Capacitance of the springs and half the line, m³/Pa.
    pub capacitance_m3_pa: f64,
    /// Womersley number at the natural frequency.
    pub womersley: f64,
    /// The resistance at the natural frequency over Poiseuille's.
    pub friction_factor: f64,
    /// s² coefficient, s².
    pub a2_s2: f64,
    /// s coefficient (with the friction at the natural frequency), s.
    pub a1_s: f64,
    /// Undamped natural frequency, rad/s.
    pub natural_freq_rad_s: f64,
    /// Damping ratio.
    pub damping_ratio: f64,
}

/// The lumped line feeding `load` (module docs).
pub fn line_response(line: &Line, load: &SpringLoad) -> LineResponse {
    let p_abs = load.pressure_pa + ATMOSPHERE_PA;
    let rho = p_abs / (AIR_GAS_CONSTANT_J_KG_K * load.temperature_k);
    let area = line.area_m2();
    let inertance = rho * line.length_m / area;
    let resistance =
        128.0 * AIR_VISCOSITY_PA_S * line.length_m / (std::f64::consts::PI * line.inner_diameter_m.powi(4));
    let volume = load.springs * load.effective_volume_m3() + area * line.length_m / 2.0;
    let capacitance = volume / (load.polytropic_exponent * p_abs);
    let a2 = inertance * capacitance;
    let wn = 1.0 / a2.sqrt();
    let womersley = line.inner_diameter_m / 2.0 * (wn * rho / AIR_VISCOSITY_PA_S).sqrt();
    let friction_factor = (1.0 + womersley * womersley / 32.0).sqrt();
    let a1 = resistance * friction_factor * capacitance;
    LineResponse {
        inertance_kg_m4: inertance,
        resistance_pa_s_m3: resistance,
        capacitance_m3_pa: capacitance,
        womersley,
        friction_factor,
        a2_s2: a2,
        a1_s: a1,
        natural_freq_rad_s: wn,
        damping_ratio: a1 / (2.0 * a2.sqrt()),
    }
}

impl LineResponse {
    /// The second-order response of coefficients `a2`, `a1` (as the paper writes its
    /// eqs. 4-2 and 4-3), with the resistance's parts left unknown.
    pub fn of_coefficients(a2_s2: f64, a1_s: f64) -> LineResponse {
        LineResponse {
            inertance_kg_m4: f64::NAN,
            resistance_pa_s_m3: f64::NAN,
            capacitance_m3_pa: f64::NAN,
            womersley: f64::NAN,
            friction_factor: f64::NAN,
            a2_s2,
            a1_s,
            natural_freq_rad_s: 1.0 / a2_s2.sqrt(),
            damping_ratio: a1_s / (2.0 * a2_s2.sqrt()),
        }
    }

    /// `|p2/p1|` at `omega_rad_s`.
    pub fn gain(&self, omega_rad_s: f64) -> f64 {
        let re = 1.0 - self.a2_s2 * omega_rad_s * omega_rad_s;
        let im = self.a1_s * omega_rad_s;
        1.0 / re.hypot(im)
    }

    /// The frequency of the gain's peak, rad/s, when it has one (ζ < 1/√2).
    pub fn peak_rad_s(&self) -> Option<f64> {
        let z = self.damping_ratio;
        (z < std::f64::consts::FRAC_1_SQRT_2).then(|| self.natural_freq_rad_s * (1.0 - 2.0 * z * z).sqrt())
    }

    /// The response to a unit step of `p1` at `t_s` (underdamped, critically damped or
    /// overdamped).
    pub fn step(&self, t_s: f64) -> f64 {
        if t_s <= 0.0 {
            return 0.0;
        }
        let (w, z) = (self.natural_freq_rad_s, self.damping_ratio);
        if z < 1.0 - 1e-9 {
            let wd = w * (1.0 - z * z).sqrt();
            1.0 - (-z * w * t_s).exp() * ((wd * t_s).cos() + z * w / wd * (wd * t_s).sin())
        } else if z <= 1.0 + 1e-9 {
            1.0 - (-w * t_s).exp() * (1.0 + w * t_s)
        } else {
            let r = (z * z - 1.0).sqrt();
            let (s1, s2) = (-w * (z - r), -w * (z + r));
            1.0 + (s2 * (s1 * t_s).exp() - s1 * (s2 * t_s).exp()) / (s1 - s2)
        }
    }

    /// The 10 % to 90 % rise time of the step response, s.
    pub fn rise_time_s(&self) -> f64 {
        // The first crossing of each level, on a grid fine against the response's
        // fastest time scale, refined by bisection.
        let dt = 1e-3 / self.natural_freq_rad_s;
        let first = |level: f64| {
            let mut t = 0.0;
            while self.step(t + dt) < level {
                t += dt;
            }
            let (mut lo, mut hi) = (t, t + dt);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if self.step(mid) < level { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        };
        first(0.9) - first(0.1)
    }

    /// The step response's overshoot over its final value (0 when not underdamped).
    pub fn overshoot(&self) -> f64 {
        let z = self.damping_ratio;
        if z >= 1.0 { 0.0 } else { (-std::f64::consts::PI * z / (1.0 - z * z).sqrt()).exp() }
    }
}

/// The height at which an air spring compressed too fast for air to leave it through
/// the line (a polytropic process, `p·Vⁿ` constant, with a constant effective area so
/// that `V ∝ h`) reaches the supply pressure: `h_b = h_s·(p_s/p_b)^(1/n)`, with the
/// absolute pressures of `static_pa` and `supply_pa` (gauge). Below it the valve, if
/// open, lets air out of the spring instead of in.
pub fn backflow_height_m(set_height_m: f64, static_pa: f64, supply_pa: f64, polytropic_exponent: f64) -> f64 {
    set_height_m * ((static_pa + ATMOSPHERE_PA) / (supply_pa + ATMOSPHERE_PA)).powf(1.0 / polytropic_exponent)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve(feedback: Feedback) -> HeightValve {
        HeightValve {
            gain_m3_s_per_deg: 2e-4,
            dead_band_deg: 1.5,
            arm_to_axle_m: 0.6,
            arm_to_feedback_m: 0.9,
            valve_arm_m: 0.15,
            feedback,
        }
    }

    #[test]
    fn the_valve_flows_beyond_its_dead_band_only() {
        let v = valve(Feedback::TrailingAxle);
        // Chassis 10 mm low over a still axle: θ = −0.01/0.15 rad = −3.8197°.
        let theta = v.angle_deg(-0.01, 0.0, 0.0);
        assert!((theta + 3.819_718_6).abs() < 1e-6, "{theta}");
        // Fills at K·(3.8197 − 1.5) m³/s.
        assert!((v.flow_m3_s(theta) - 2e-4 * 2.319_718_6).abs() < 1e-10);
        assert!(v.flow_m3_s(-theta) < 0.0, "a high chassis exhausts");
        assert_eq!(v.flow_m3_s(1.4), 0.0);
        assert_eq!(v.flow_m3_s(-1.5), 0.0);
        // The trailing arm's lever: the link at 0.9 m of an arm whose axle is at
        // 0.6 m moves 1.5 times the axle, so an axle 10 mm up reads as the chassis
        // 15 mm low.
        assert!((v.angle_deg(0.0, 0.0, 0.01) + 1.5 * 3.819_718_6).abs() < 1e-6);
        // A bump under the leading axle moves no valve that follows the trailing one.
        assert_eq!(v.angle_deg(0.0, 0.05, 0.0), 0.0);
    }

    #[test]
    fn mean_height_feedback_halves_the_loop_gain() {
        // Eq. 2-2 against eq. 2-1 with the link over the axle (ra = r1): one axle
        // moved turns the valve half as far.
        let trailing = HeightValve { arm_to_feedback_m: 0.6, ..valve(Feedback::TrailingAxle) };
        let mean = HeightValve { arm_to_feedback_m: 0.6, ..valve(Feedback::MeanHeight) };
        let ratio = mean.angle_deg(0.0, 0.0, 0.02) / trailing.angle_deg(0.0, 0.0, 0.02);
        assert!((ratio - 0.5).abs() < 1e-12, "{ratio}");
        assert!(mean.angle_deg(0.0, 0.02, 0.0) != 0.0, "the leading axle moves it too");
    }

    /// The lumped line against the exact first mode of a lossless distributed line
    /// closed by a volume V: `x·tan x = A·L/V` with `x = ω·L/c` (the wave equation in the
    /// column; a textbook result independent of the lumped model).
    #[test]
    fn the_lumped_line_has_the_distributed_lines_first_mode() {
        let load = SpringLoad::li_mclean();
        for line in [Line::li_mclean_capillary(), Line::li_mclean_orifice()] {
            let r = line_response(&line, &load);
            let c = (load.polytropic_exponent * AIR_GAS_CONSTANT_J_KG_K * load.temperature_k).sqrt();
            let ratio = line.area_m2() * line.length_m / (load.springs * load.effective_volume_m3());
            let (mut lo, mut hi) = (1e-9, std::f64::consts::FRAC_PI_2 - 1e-9);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if mid * mid.tan() < ratio { lo = mid } else { hi = mid }
            }
            let exact = lo * c / line.length_m;
            let rel = r.natural_freq_rad_s / exact - 1.0;
            assert!(rel.abs() < 0.01, "{line:?}: lumped {} rad/s, exact {exact} rad/s", r.natural_freq_rad_s);
        }
    }

    #[test]
    fn the_capillary_is_slow_and_damped_the_orifice_fast_and_ringing() {
        let load = SpringLoad::li_mclean();
        let cap = line_response(&Line::li_mclean_capillary(), &load);
        let orf = line_response(&Line::li_mclean_orifice(), &load);
        // Poiseuille scales as D⁻⁴: (50.8/4.15)⁴.
        assert!((cap.resistance_pa_s_m3 / orf.resistance_pa_s_m3 - (50.8f64 / 4.15).powi(4)).abs() < 1e-6);
        assert!(cap.womersley < 4.0 && orf.womersley > 100.0, "{} {}", cap.womersley, orf.womersley);
        assert!(cap.damping_ratio > 0.3 && orf.damping_ratio < 0.05);
        assert!(orf.rise_time_s() < cap.rise_time_s() / 5.0);
        assert!(orf.overshoot() > 0.9 && cap.overshoot() < 0.25);
    }

    /// The closed-form step response against a Runge–Kutta integration of
    /// `a2·y'' + a1·y' + y = 1`, for each kind of damping.
    #[test]
    fn the_step_response_solves_its_equation() {
        for (a2, a1) in [(0.0566, 0.0099), (0.01, 0.2), (0.01, 0.4), (0.01, 1.0)] {
            let r = LineResponse::of_coefficients(a2, a1);
            let (mut y, mut v, dt) = (0.0f64, 0.0f64, 1e-5);
            let f = |y: f64, v: f64| (v, (1.0 - y - a1 * v) / a2);
            for k in 1..=200_000 {
                let (k1y, k1v) = f(y, v);
                let (k2y, k2v) = f(y + dt / 2.0 * k1y, v + dt / 2.0 * k1v);
                let (k3y, k3v) = f(y + dt / 2.0 * k2y, v + dt / 2.0 * k2v);
                let (k4y, k4v) = f(y + dt * k3y, v + dt * k3v);
                y += dt / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
                v += dt / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
                if k % 20_000 == 0 {
                    let t = k as f64 * dt;
                    assert!((r.step(t) - y).abs() < 1e-7, "a2 {a2} a1 {a1} t {t}: {} against {y}", r.step(t));
                }
            }
        }
        // An undamped oscillator's 10-90 % rise: from acos(0.9) to acos(0.1) over ω.
        let r = LineResponse::of_coefficients(0.01, 1e-12);
        let want = (0.1f64.acos() - 0.9f64.acos()) / 10.0;
        assert!((r.rise_time_s() - want).abs() < 1e-6, "{} {want}", r.rise_time_s());
    }

    #[test]
    fn backflow_follows_the_gas_law() {
        // Isothermal (n = 1): Boyle, h_b/h_s = p_s/p_b in absolute pressure.
        let h = backflow_height_m(0.25, 639.5e3, 828e3, 1.0);
        let want = 0.25 * (639.5e3 + ATMOSPHERE_PA) / (828e3 + ATMOSPHERE_PA);
        assert!((h - want).abs() < 1e-12);
        // Polytropic: p·hⁿ is the same at the set height and at the back-flow height.
        let h = backflow_height_m(0.25, 639.5e3, 828e3, 1.4);
        let before = (639.5e3 + ATMOSPHERE_PA) * 0.25f64.powf(1.4);
        let after = (828e3 + ATMOSPHERE_PA) * h.powf(1.4);
        assert!((before / after - 1.0).abs() < 1e-12);
        assert!((h - 0.212_63).abs() < 1e-5, "{h}");
    }
}
