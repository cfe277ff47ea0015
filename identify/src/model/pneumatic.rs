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
//! For levelling, a line's steady flow is isothermal compressible pipe flow with a
//! smooth tube's friction and the isothermal choking limit
//! ([`Line::steady_mass_flow_kg_s`]); [`Levelling`] is a spring on a rig in load
//! control whose air follows a [`LevellingValve`]'s opening times that flow.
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

    /// Steady mass flow of air through the line, kg/s, from `up_pa` to `down_pa` (gauge;
    /// negative when the flow goes the other way), the gas at `temperature_k`: isothermal
    /// compressible flow in a smooth tube, `p1² − p2² = G²·R·T·(f·L/D + 2·ln(p1/p2))` in
    /// absolute pressures with `G = ṁ/A`, and the Darcy friction factor of
    /// [`smooth_tube_friction`]. When `p2` is below the pressure at which the exit
    /// reaches the isothermal limit (`G·√(R·T) = p_exit`, Mach 1/√γ), the flow is choked
    /// and does not depend on `p2`.
    pub fn steady_mass_flow_kg_s(&self, up_pa: f64, down_pa: f64, temperature_k: f64) -> f64 {
        if down_pa > up_pa {
            return -self.steady_mass_flow_kg_s(down_pa, up_pa, temperature_k);
        }
        let (p1, p2) = (up_pa + ATMOSPHERE_PA, down_pa + ATMOSPHERE_PA);
        if !(p2 > 0.0 && p1 > p2) {
            return 0.0;
        }
        let rt = AIR_GAS_CONSTANT_J_KG_K * temperature_k;
        let (d, l) = (self.inner_diameter_m, self.length_m);
        let friction = |g: f64| smooth_tube_friction(g * d / AIR_VISCOSITY_PA_S) * l / d;
        // The residual of the flow equation with the exit at `p_exit`; it grows with G.
        let residual =
            |g: f64, p_exit: f64| g * g * rt * (friction(g) + 2.0 * (p1 / p_exit).ln()) - (p1 * p1 - p_exit * p_exit);
        let bisect = |f: &dyn Fn(f64) -> f64, hi: f64| {
            let (mut lo, mut hi) = (0.0, hi);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if f(mid) < 0.0 { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        };
        let g_max = p1 / rt.sqrt();
        let g = bisect(&|g| residual(g, p2), g_max);
        let g = if g * rt.sqrt() <= p2 {
            g
        } else {
            // Choked: the exit pressure is G·√(RT) itself.
            bisect(&|g| residual(g, (g * rt.sqrt()).max(1e-9)), g_max)
        };
        g * self.area_m2()
    }
}

/// Darcy friction factor of a hydraulically smooth tube at Reynolds number `re`: the
/// larger of the laminar `64/Re` and Haaland's `1/√f = −1.8·lg(6.9/Re)` (Haaland 1983,
/// within 2 % of Colebrook from 4000 to 10⁸), which makes it continuous through the
/// transition (they cross near Re 1400).
pub fn smooth_tube_friction(re: f64) -> f64 {
    let re = re.max(1e-9);
    let turbulent = (-1.8 * (6.9 / re).log10()).powi(-2);
    (64.0 / re).max(if re > 6.9 { turbulent } else { 0.0 })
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

/// A levelling valve with its lever, as trailer and bus valves are specified: a dead
/// angle either side of the ride position, then an opening that grows with the lever's
/// angle until it is full at the end of the operating range.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LevellingValve {
    /// Dead angle either side of the ride position, degrees.
    pub dead_band_deg: f64,
    /// Lever angle at which the valve is fully open, degrees.
    pub full_open_deg: f64,
    /// Lever length: the valve's spindle to the link, m.
    pub lever_m: f64,
}

impl LevellingValve {
    /// The data of a trailer levelling valve of the rotary kind (BPW ECO Tronic EBS
    /// manual §5.2.3, an air suspension valve with zero-point adjustment: dead angle 2°
    /// at 7-8 bar, operating range 45°), on a 180 mm lever (the example of Haldex's
    /// trailer application guide, levelling valve with height limitation).
    pub fn trailer() -> LevellingValve {
        LevellingValve { dead_band_deg: 2.0, full_open_deg: 45.0, lever_m: 0.18 }
    }

    /// The lever's angle, degrees, for a spring `above_m` above its ride height.
    pub fn angle_deg(&self, above_m: f64) -> f64 {
        (above_m / self.lever_m).atan().to_degrees()
    }

    /// The opening, from −1 (exhausting, fully open) to 1 (filling, fully open):
    /// filling when the spring is below its ride height, zero within the dead angle,
    /// proportional to the angle beyond it.
    pub fn opening(&self, angle_deg: f64) -> f64 {
        let beyond = (angle_deg.abs() - self.dead_band_deg) / (self.full_open_deg - self.dead_band_deg);
        -angle_deg.signum() * beyond.clamp(0.0, 1.0)
    }
}

/// A levelled air spring on a rig in load control: the rig's load on the spring, the
/// valve turned by the spring's height, air from a supply through a line when it fills
/// and to the atmosphere through the same line when it exhausts. The valve's ports are
/// taken as wider than the line, so that the fully open valve passes the line's steady
/// flow ([`Line::steady_mass_flow_kg_s`]) and a partly open one its opening's share: no
/// valve flow data were found, and Li & McLean's point is that the capillary line is
/// what limits the flow.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Levelling {
    /// The spring.
    pub spring: super::airspring::AirSpring,
    /// The valve.
    pub valve: LevellingValve,
    /// The line from the valve to the spring.
    pub line: Line,
    /// Supply (reservoir) pressure, Pa gauge.
    pub supply_pa: f64,
    /// The ride height the valve holds, m.
    pub ride_height_m: f64,
    /// Temperature of the air in the line, K.
    pub temperature_k: f64,
}

/// A levelled spring's time histories.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LevellingResponse {
    /// Height, m.
    pub height_m: Vec<f64>,
    /// Gauge pressure, Pa.
    pub pressure_pa: Vec<f64>,
    /// Mass flow into the spring, kg/s (negative: exhausting).
    pub mass_flow_kg_s: Vec<f64>,
    /// Air in the spring, kg.
    pub air_mass_kg: Vec<f64>,
    /// Whether the load pushed the spring to a height limit (it would sit on its
    /// bump stop or hang on its rebound strap): the height is held there.
    pub at_limit: bool,
}

impl Levelling {
    /// Li & McLean's capillary line from an 828 kPa (120 psi) reservoir to one SRI1R230a
    /// spring at `ride_height_m`, through the [`LevellingValve::trailer`] valve, at 20 °C.
    pub fn rig(ride_height_m: f64) -> Levelling {
        Levelling {
            spring: super::airspring::AirSpring::sri1r230a(),
            valve: LevellingValve::trailer(),
            line: Line::li_mclean_capillary(),
            supply_pa: 828e3,
            ride_height_m,
            temperature_k: 293.15,
        }
    }

    /// The spring's height under `load_n`, m, with `charge`: where its elastic force
    /// carries the load, by bisection between `limits_m`; the nearer limit, and `false`,
    /// when no height in them does. Friction is left out: the rig's load control is
    /// quasi-static.
    fn height_for(&self, charge: super::airspring::Charge, load_n: f64, limits_m: (f64, f64)) -> (f64, bool) {
        let f = |h: f64| self.spring.elastic_force_n(charge, h) - load_n;
        let (mut lo, mut hi) = limits_m;
        if f(lo) < 0.0 {
            return (lo, false);
        }
        if f(hi) > 0.0 {
            return (hi, false);
        }
        for _ in 0..100 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        (0.5 * (lo + hi), true)
    }

    /// The spring under the rig's `load_n` (sampled at `rate_hz`), starting with the
    /// charge that carries the first load at the ride height. The air's state follows
    /// the spring's polytropic exponent per unit mass, `p·(V/m)ⁿ` constant, so adding
    /// air of mass dm multiplies `p·Vⁿ` by `((m + dm)/m)ⁿ`; the mass flow is the valve's
    /// opening times the line's steady flow, integrated per sample. The spring's height
    /// stays within `limits_m`.
    pub fn simulate(&self, load_n: &[f64], rate_hz: f64, limits_m: (f64, f64)) -> LevellingResponse {
        let mut out = LevellingResponse::default();
        let Some(&first) = load_n.first() else { return out };
        let s = &self.spring;
        let c0 = s.charge_for_load(first, self.ride_height_m);
        let p0 = s.pressure_pa(c0, self.ride_height_m) + ATMOSPHERE_PA;
        let m0 = p0 * s.volume_m3(self.ride_height_m) / (AIR_GAS_CONSTANT_J_KG_K * self.temperature_k);
        let mut m = m0;
        let dt = 1.0 / rate_hz;
        for &load in load_n {
            let charge = super::airspring::Charge { gas_constant: c0.gas_constant * (m / m0).powf(s.polytropic_n) };
            let (h, inside) = self.height_for(charge, load, limits_m);
            out.at_limit |= !inside;
            let p = s.pressure_pa(charge, h);
            let opening = self.valve.opening(self.valve.angle_deg(h - self.ride_height_m));
            let flow = if opening == 0.0 {
                0.0
            } else if opening > 0.0 {
                opening * self.line.steady_mass_flow_kg_s(self.supply_pa, p, self.temperature_k).max(0.0)
            } else {
                opening * self.line.steady_mass_flow_kg_s(p, 0.0, self.temperature_k).max(0.0)
            };
            out.height_m.push(h);
            out.pressure_pa.push(p);
            out.mass_flow_kg_s.push(flow);
            out.air_mass_kg.push(m);
            m = (m + flow * dt).max(1e-12);
        }
        out
    }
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

    /// A long, fine line at a small pressure difference is laminar: the flow is the
    /// compressible Poiseuille flow `ṁ = π·D⁴·(p1² − p2²) / (256·μ·L·R·T)`.
    #[test]
    fn a_laminar_line_passes_poiseuilles_flow() {
        let line = Line { length_m: 10.0, inner_diameter_m: 0.5e-3 };
        let t = 293.15;
        let got = line.steady_mass_flow_kg_s(1000.0, 0.0, t);
        let (p1, p2) = (ATMOSPHERE_PA + 1000.0, ATMOSPHERE_PA);
        let want = std::f64::consts::PI * 0.5e-3f64.powi(4) * (p1 * p1 - p2 * p2)
            / (256.0 * AIR_VISCOSITY_PA_S * 10.0 * AIR_GAS_CONSTANT_J_KG_K * t);
        let re = got / line.area_m2() * 0.5e-3 / AIR_VISCOSITY_PA_S;
        assert!(re < 100.0, "laminar: Re {re}");
        assert!((got / want - 1.0).abs() < 1e-3, "{got} against {want}");
        assert_eq!(line.steady_mass_flow_kg_s(0.0, 1000.0, t), -got);
    }

    /// Haaland's smooth-tube friction against Colebrook's equation, solved here by
    /// fixed-point iteration: within 2 % from Re 10⁴ to 10⁷; 64/Re when laminar.
    #[test]
    fn the_friction_factor_is_colebrooks() {
        for re in [1e4, 3e4, 1e5, 1e6, 1e7] {
            let mut f = 0.02f64;
            for _ in 0..100 {
                f = (-2.0 * (2.51 / (re * f.sqrt())).log10()).powi(-2);
            }
            let got = smooth_tube_friction(re);
            assert!((got / f - 1.0).abs() < 0.02, "Re {re}: {got} against Colebrook's {f}");
        }
        assert!((smooth_tube_friction(500.0) - 0.128).abs() < 1e-12);
    }

    /// Li & McLean's capillary from the 828 kPa reservoir into a spring at 639.5 kPa
    /// is turbulent; its flow solves the isothermal pipe-flow equation with Colebrook's
    /// friction (iterated here on the flow) within 1 %, and is not choked.
    #[test]
    fn the_capillary_fills_at_its_turbulent_flow() {
        let line = Line::li_mclean_capillary();
        let t = 293.15;
        let got = line.steady_mass_flow_kg_s(828e3, 639.5e3, t);
        let (p1, p2) = (828e3 + ATMOSPHERE_PA, 639.5e3 + ATMOSPHERE_PA);
        let rt = AIR_GAS_CONSTANT_J_KG_K * t;
        let (d, l) = (line.inner_diameter_m, line.length_m);
        let mut g = 100.0f64;
        for _ in 0..200 {
            let re = g * d / AIR_VISCOSITY_PA_S;
            let mut f = 0.02f64;
            for _ in 0..50 {
                f = (-2.0 * (2.51 / (re * f.sqrt())).log10()).powi(-2);
            }
            g = ((p1 * p1 - p2 * p2) / (rt * (f * l / d + 2.0 * (p1 / p2).ln()))).sqrt();
        }
        let want = g * line.area_m2();
        assert!((got / want - 1.0).abs() < 0.01, "{got} kg/s against {want}");
        assert!(g * rt.sqrt() < p2, "not choked");
        let re = got / line.area_m2() * d / AIR_VISCOSITY_PA_S;
        assert!(re > 1e5, "turbulent: Re {re}");
    }

    /// Exhausting a spring at 639.5 kPa to the atmosphere chokes the capillary: the
    /// flow does not change with the downstream pressure, and the exit is at the
    /// isothermal limit above the atmosphere's.
    #[test]
    fn an_exhausting_line_chokes() {
        let line = Line::li_mclean_capillary();
        let t = 293.15;
        let to_air = line.steady_mass_flow_kg_s(639.5e3, 0.0, t);
        let to_less = line.steady_mass_flow_kg_s(639.5e3, -50e3, t);
        assert!((to_air / to_less - 1.0).abs() < 1e-9, "{to_air} {to_less}");
        let exit_pa = to_air / line.area_m2() * (AIR_GAS_CONSTANT_J_KG_K * t).sqrt();
        assert!(exit_pa > ATMOSPHERE_PA, "the exit at {exit_pa} Pa absolute");
        // Unchoked below the choking pressure's downstream side: more back pressure, less flow.
        assert!(line.steady_mass_flow_kg_s(639.5e3, 400e3, t) < to_air);
    }

    #[test]
    fn the_levelling_valve_opens_beyond_its_dead_angle() {
        let v = LevellingValve::trailer();
        assert_eq!(v.opening(v.angle_deg(-0.006)), 0.0, "6 mm low is inside 2° on 180 mm (6.29 mm)");
        assert!(v.opening(v.angle_deg(-0.007)) > 0.0 && v.opening(v.angle_deg(0.007)) < 0.0);
        assert!((v.opening(-23.5) - 0.5).abs() < 1e-12, "half open half way through 2° to 45°");
        assert_eq!(v.opening(-60.0), 1.0);
        assert_eq!(v.opening(60.0), -1.0);
    }

    /// A rig in load control adds 30 % to an isothermal spring's load, holds it, then
    /// takes it off. Each time the valve brings the spring back to the edge of its dead
    /// band (6.29 mm from the ride height on a 180 mm lever) and nearly stops; the air it has
    /// then is the gas law's `p·V/(R·T)` for the load at that height, which checks the
    /// integrated flow against the state it should reach.
    #[test]
    fn levelling_brings_the_spring_back_to_its_dead_band() {
        let mut rig = Levelling::rig(0.32);
        rig.spring.polytropic_n = 1.0;
        let s = rig.spring;
        let l0 = 0.5e6 * s.area_m2(0.32);
        let fs = 100.0;
        let load: Vec<f64> = (0..(125.0 * fs) as usize)
            .map(|i| {
                let t = i as f64 / fs;
                if (5.0..65.0).contains(&t) { 1.3 * l0 } else { l0 }
            })
            .collect();
        let r = rig.simulate(&load, fs, (0.175, 0.425));
        assert!(!r.at_limit);
        assert!((r.height_m[100] - 0.32).abs() < 1e-9 && r.mass_flow_kg_s[100] == 0.0);
        let band = 0.18 * 2f64.to_radians().tan();
        let gas_law = |i: usize| {
            let h = r.height_m[i];
            (load[i] / s.area_m2(h) + ATMOSPHERE_PA) * s.volume_m3(h) / (AIR_GAS_CONSTANT_J_KG_K * rig.temperature_k)
        };
        let peak = r.mass_flow_kg_s.iter().fold(0.0f64, |m, f| m.max(f.abs()));
        for (end, side) in [((64.9 * fs) as usize, -1.0), ((124.9 * fs) as usize, 1.0)] {
            // The opening closes as the band's edge nears, so the spring creeps up to it.
            let off = (r.height_m[end] - 0.32) * side;
            assert!(off > band - 1e-6 && off < band + 2e-4, "{} mm from the ride height", off * 1e3);
            assert!(r.mass_flow_kg_s[end].abs() < 0.01 * peak, "{} kg/s", r.mass_flow_kg_s[end]);
            assert!((r.air_mass_kg[end] / gas_law(end) - 1.0).abs() < 1e-6, "{} {}", r.air_mass_kg[end], gas_law(end));
        }
        // The step compressed it far beyond the band first, and it filled from the line.
        let lowest = r.height_m.iter().cloned().fold(f64::MAX, f64::min);
        assert!(lowest < 0.32 - 3.0 * band, "{lowest}");
        assert!(r.mass_flow_kg_s.iter().cloned().fold(0.0, f64::max) > 0.0);
    }

    /// Near the dead band's edge the refilling is a first-order approach, whose rate
    /// follows from linearising the parts, independently of the simulation: the air
    /// the load needs at height h, `m(h) = (L/A(h) + p_atm)·V(h)/(R·T)`, so
    /// `dm/dh = (−L·A'/A² ·V + (L/A + p_atm)·A)/(R·T)`; the valve's flow per degree
    /// beyond the band, the line's full flow over 43°; the lever's degrees per metre at
    /// the edge, `180/π · cos²(θdb)/lever`. The excess over the band then decays as
    /// `exp(−k·t)` with `k = (flow per degree)·(degrees per metre) / |dm/dh|`; fitted to
    /// the simulated excess between 1 and 0.05 mm, the rate agrees within 1 % (0.2 % today).
    #[test]
    fn the_last_millimetres_follow_the_linearised_rate() {
        let mut rig = Levelling::rig(0.32);
        rig.spring.polytropic_n = 1.0;
        let s = rig.spring;
        let l1 = 1.3 * 0.5e6 * s.area_m2(0.32);
        let fs = 100.0;
        let load: Vec<f64> = (0..(200.0 * fs) as usize).map(|i| if i < 100 { l1 / 1.3 } else { l1 }).collect();
        let r = rig.simulate(&load, fs, (0.175, 0.425));
        let v = rig.valve;
        let band = v.lever_m * v.dead_band_deg.to_radians().tan();
        let edge = 0.32 - band;
        let rt = AIR_GAS_CONSTANT_J_KG_K * rig.temperature_k;
        let (a, da, vol) = (s.area_m2(edge), s.area_slope(edge), s.volume_m3(edge));
        let dm_dh = (-l1 * da / (a * a) * vol + (l1 / a + ATMOSPHERE_PA) * a) / rt;
        let p_edge = l1 / a;
        let per_deg = rig.line.steady_mass_flow_kg_s(rig.supply_pa, p_edge, rig.temperature_k)
            / (v.full_open_deg - v.dead_band_deg);
        let deg_per_m = 180.0 / std::f64::consts::PI * v.dead_band_deg.to_radians().cos().powi(2) / v.lever_m;
        let want = per_deg * deg_per_m / dm_dh.abs();
        // The simulated excess below the band's edge, on a log scale, against time.
        let pts: Vec<(f64, f64)> = r
            .height_m
            .iter()
            .enumerate()
            .map(|(i, h)| (i as f64 / fs, edge - h))
            .filter(|(t, e)| *t > 2.0 && *e < 1e-3 && *e > 5e-5)
            .map(|(t, e)| (t, e.ln()))
            .collect();
        assert!(pts.len() > 100, "{} points", pts.len());
        let n = pts.len() as f64;
        let (mt, me) = (pts.iter().map(|p| p.0).sum::<f64>() / n, pts.iter().map(|p| p.1).sum::<f64>() / n);
        let slope = pts.iter().map(|(t, e)| (t - mt) * (e - me)).sum::<f64>()
            / pts.iter().map(|(t, _)| (t - mt).powi(2)).sum::<f64>();
        assert!((-slope / want - 1.0).abs() < 0.01, "simulated rate {} /s, linearised {want} /s", -slope);
    }
}
