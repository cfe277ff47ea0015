//! A servo-hydraulic actuator in displacement control: the dynamics between a rig's
//! command and its specimen's motion, which a drive that equals its target does not
//! get through unchanged (drive-file iteration exists because of them).
//!
//! The chain, as Merritt models a valve-controlled piston (H. E. Merritt, *Hydraulic
//! Control Systems*, Wiley 1967, ch. 5 and 8) and Thayer the servovalve (W. J. Thayer,
//! *Transfer functions for Moog servovalves*, Moog Technical Bulletin 103, 1965):
//!
//! - a **position loop**: the controller opens the valve in proportion to the error
//!   between the command and the actuator's LVDT, `u = K_p (x_cmd − x)`, clamped to the
//!   spool's travel (±1 of rated flow); `K_v = K_p Q_r / A` is the loop's velocity
//!   constant, 1/s. The controller's slow integral term, which holds the static load,
//!   is not modelled: the leakage acts on the load pressure's change from the start.
//! - a **servovalve** of second order (natural frequency and damping ratio), whose
//!   spool gives the orifice flow `Q_r u_v √((p_s − sgn(u_v) P) / p_s)` (Merritt
//!   eq. 5-8 for a critically centred four-way valve, `Q_r` its flow with the whole
//!   supply across it): a loaded actuator gets less flow pushing against its load than
//!   pulling back, so the rig's gain depends on the direction of motion, the one
//!   nonlinearity here a linear FRF cannot hold;
//! - the **oil column**: the load pressure from the compressibility of the oil in both
//!   chambers and hoses, `(V_t / 4β) dP/dt = Q − A ẋ − K_ce (P − P₀)`; with the moving
//!   mass `m` it resonates at `ω_h = √(4βA² / (V_t m))`, damped by `K_ce`:
//!   `ζ_h = (K_ce / A) √(β m / V_t)` (Merritt eq. 6-52 and 6-53);
//! - the **piston**, with the rod, load cell and fixture, against the specimen's force
//!   `m ẍ = A (P − P₀) − (F(x, ẋ) − F₀)`, the specimen evaluated inside the
//!   integration (an air spring with its friction state).
//!
//! Pure numerics: parameters in, states out; the simulator (`datasets::sim`) drives it.

use std::f64::consts::PI;

use num_complex::Complex64;

/// The actuator, valve and loop (see the module).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct ServoActuator {
    /// Piston area, m² (the force rating over the supply pressure).
    pub piston_area_m2: f64,
    /// Oil volume under compression, both chambers and the hoses to the manifold, m³.
    pub oil_volume_m3: f64,
    /// Effective bulk modulus of the oil with its hoses, Pa.
    pub bulk_modulus_pa: f64,
    /// Piston, rod, load cell and fixture, kg.
    pub moving_mass_kg: f64,
    /// Total flow-pressure coefficient (valve and leakage), m³/(s·Pa).
    pub leakage_m3_s_pa: f64,
    /// The valve's rated flow at full spool, m³/s.
    pub rated_flow_m3_s: f64,
    /// The valve's natural frequency (90° phase lag), Hz.
    pub valve_freq_hz: f64,
    /// The valve's damping ratio.
    pub valve_damping: f64,
    /// The position loop's velocity constant `K_p Q_r / A`, 1/s.
    pub loop_gain_1_s: f64,
    /// Supply pressure, Pa (the force the actuator can hold is `A · p_s`).
    pub supply_pa: f64,
}

impl ServoActuator {
    /// A 50 kN actuator on a 21 MPa supply (MTS 244.22 class: 2.38e-3 m² of piston,
    /// 150 mm of stroke) with a three-stage valve of 250 L/min at the whole supply
    /// (140 L/min at the 6.9 MPa drop valves are rated at; MTS 256 class) of 100 Hz
    /// at 90° and damping 0.7, 0.8 L of oil under compression (both chambers, 0.36 L,
    /// and the hoses and manifold) at an effective bulk modulus of 1.4 GPa (a mineral
    /// oil's 1.6-1.8 GPa lowered by hose compliance and entrained air, Merritt §2.6),
    /// 60 kg moving and a loop tuned to 60 1/s: a position bandwidth near 10 Hz, an oil
    /// column near 130 Hz damped at ζ_h 0.1. These are stated values of a plausible
    /// air-spring rig, not a datasheet's: a real rig's come from its own FRF
    /// (`bellows drive identify`).
    pub fn rig_50kn() -> ServoActuator {
        let area = 2.38e-3;
        let (beta, volume, mass) = (1.4e9, 0.8e-3, 60.0);
        let zeta_h = 0.1;
        ServoActuator {
            piston_area_m2: area,
            oil_volume_m3: volume,
            bulk_modulus_pa: beta,
            moving_mass_kg: mass,
            leakage_m3_s_pa: zeta_h * area / (beta * mass / volume).sqrt(),
            rated_flow_m3_s: 250e-3 / 60.0,
            valve_freq_hz: 100.0,
            valve_damping: 0.7,
            loop_gain_1_s: 60.0,
            supply_pa: 21e6,
        }
    }

    /// The oil column's natural frequency with the moving mass, Hz.
    pub fn oil_column_hz(&self) -> f64 {
        let a = self.piston_area_m2;
        (4.0 * self.bulk_modulus_pa * a * a / (self.oil_volume_m3 * self.moving_mass_kg)).sqrt() / (2.0 * PI)
    }

    /// The oil column's damping ratio from the flow-pressure coefficient.
    pub fn oil_column_damping(&self) -> f64 {
        self.leakage_m3_s_pa / self.piston_area_m2
            * (self.bulk_modulus_pa * self.moving_mass_kg / self.oil_volume_m3).sqrt()
    }

    /// The controller's gain, spool travel (of ±1) per metre of error.
    pub fn proportional_gain_1_m(&self) -> f64 {
        self.loop_gain_1_s * self.piston_area_m2 / self.rated_flow_m3_s
    }

    /// The linear model's response from command to displacement at `freq_hz` with a
    /// specimen of stiffness `k_n_m` and damping `c_n_s_m`, the spool inside its travel
    /// and the load pressure small beside the supply (the valve's flow gain `Q_r` in
    /// both directions):
    /// `X/X_c = A Q_r G_v K_p / ((m s² + c s + k)(V_t s / 4β + K_ce) + A² s + A Q_r G_v K_p)`.
    pub fn closed_loop(&self, freq_hz: f64, k_n_m: f64, c_n_s_m: f64) -> Complex64 {
        let s = Complex64::new(0.0, 2.0 * PI * freq_hz);
        let wv = 2.0 * PI * self.valve_freq_hz;
        let gv = wv * wv / (s * s + 2.0 * self.valve_damping * wv * s + wv * wv);
        let a = self.piston_area_m2;
        let open = a * self.rated_flow_m3_s * gv * self.proportional_gain_1_m();
        let d = s * self.oil_volume_m3 / (4.0 * self.bulk_modulus_pa) + self.leakage_m3_s_pa;
        open / ((s * s * self.moving_mass_kg + s * c_n_s_m + k_n_m) * d + s * a * a + open)
    }

    /// The actuator at rest at `x_m` holding a specimen's `force_n`.
    pub fn at_rest(&self, x_m: f64, force_n: f64) -> ServoState {
        ServoState {
            x_m,
            v_m_s: 0.0,
            dp_pa: 0.0,
            spool: 0.0,
            spool_rate: 0.0,
            force0_n: force_n,
            p0_pa: force_n / self.piston_area_m2,
            peak_spool: 0.0,
        }
    }
}

/// The actuator's state between steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ServoState {
    /// Displacement (compression positive), m.
    pub x_m: f64,
    /// Velocity, m/s.
    pub v_m_s: f64,
    /// Load pressure's change from rest, Pa.
    pub dp_pa: f64,
    /// Spool position, of ±1.
    pub spool: f64,
    spool_rate: f64,
    force0_n: f64,
    p0_pa: f64,
    /// The largest |spool| commanded so far (1: the valve saturated).
    pub peak_spool: f64,
}

impl ServoState {
    /// Advance by `dt_s` towards `command_m` against the specimen's force
    /// `force(x, ẋ)`, N (called once per step, with the new position: a specimen with
    /// memory, such as friction, sees one path). Semi-implicit Euler; `dt_s` should be
    /// below a tenth of the fastest period (the oil column's).
    pub fn step(&mut self, a: &ServoActuator, command_m: f64, dt_s: f64, force: &mut impl FnMut(f64, f64) -> f64) {
        let wv = 2.0 * PI * a.valve_freq_hz;
        let demand = a.proportional_gain_1_m() * (command_m - self.x_m);
        self.peak_spool = self.peak_spool.max(demand.abs().min(1.0));
        let demand = demand.clamp(-1.0, 1.0);
        self.spool_rate += dt_s * (wv * wv * (demand - self.spool) - 2.0 * a.valve_damping * wv * self.spool_rate);
        self.spool = (self.spool + dt_s * self.spool_rate).clamp(-1.0, 1.0);
        let across = (a.supply_pa - self.spool.signum() * (self.p0_pa + self.dp_pa)).max(0.0);
        let valve = a.rated_flow_m3_s * self.spool * (across / a.supply_pa).sqrt();
        let flow = valve - a.leakage_m3_s_pa * self.dp_pa - a.piston_area_m2 * self.v_m_s;
        self.dp_pa += dt_s * 4.0 * a.bulk_modulus_pa / a.oil_volume_m3 * flow;
        let f = force(self.x_m, self.v_m_s) - self.force0_n;
        self.v_m_s += dt_s * (a.piston_area_m2 * self.dp_pa - f) / a.moving_mass_kg;
        self.x_m += dt_s * self.v_m_s;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The stated rig: oil column, damping and bandwidth as the docs give them.
    #[test]
    fn the_stated_rig() {
        let a = ServoActuator::rig_50kn();
        assert!((a.oil_column_hz() - 129.4).abs() < 0.5, "{}", a.oil_column_hz());
        assert!((a.oil_column_damping() - 0.1).abs() < 1e-12);
        // Near unity at low frequency, about −3 dB near 10 Hz with a 100 kN/m spring.
        let h = |f: f64| a.closed_loop(f, 1e5, 1e3);
        assert!((h(0.1).norm() - 1.0).abs() < 0.01, "{}", h(0.1));
        assert!((0.6..0.8).contains(&h(10.0).norm()), "{}", h(10.0).norm());
    }

    /// A linear spring: the integrated response to a sine is the closed form's, in
    /// gain and phase, after the start has decayed: within 1 % in the rig's band at the
    /// simulator's step (32 per 1024 Hz sample); above it the first-order method's lag
    /// shows (0.8° at 40 Hz), and a quarter of the step brings it back within 1 %.
    #[test]
    fn integration_matches_the_closed_form() {
        let a = ServoActuator::rig_50kn();
        let (k, c) = (1e5, 1e3);
        for (freq, per_sample) in [(2.0, 32.0), (15.0, 32.0), (25.0, 32.0), (40.0, 128.0)] {
            let dt = 1.0 / (1024.0 * per_sample);
            let mut s = a.at_rest(0.0, 0.0);
            let n = (2.0 / dt) as usize;
            let (mut re, mut im) = (0.0, 0.0);
            let tail = n / 2;
            for i in 0..n {
                let t = i as f64 * dt;
                let cmd = 1e-3 * (2.0 * PI * freq * t).sin();
                s.step(&a, cmd, dt, &mut |x, v| k * x + c * v);
                if i >= tail {
                    let tt = (i + 1) as f64 * dt;
                    re += s.x_m * (2.0 * PI * freq * tt).sin();
                    im += s.x_m * (2.0 * PI * freq * tt).cos();
                }
            }
            let m = (n - tail) as f64;
            let got = Complex64::new(re, im) * 2.0 / m / 1e-3;
            let want = a.closed_loop(freq, k, c);
            assert!((got - want).norm() < 0.01 * want.norm().max(0.1), "{freq} Hz: {got} vs {want}");
        }
    }
}
