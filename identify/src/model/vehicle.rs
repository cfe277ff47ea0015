//! Vehicle models of the seed papers.
//!
//! - [`QuarterCar`]: Li & McLean's 2-DoF trailing-arm axle (sprung mass on the air
//!   suspension, unsprung mass on the tyre), linear.
//! - [`Tandem`]: their grouped-axle model, two quarter cars where the trailing axle
//!   sees the leading axle's road after `spacing / speed`.
//! - [`HalfCar`]: Cai & Gu's 4-DoF half vehicle (body bounce and pitch, front and rear
//!   axle) on nonlinear air springs, with accelerations at three seats.
//!
//! Coordinates are displacements from static equilibrium, upward positive; pitch is
//! nose up. Suspension deflection is compression (axle towards body) positive.

use nalgebra::{DMatrix, DVector};

use super::airspring::{AirSpring, Charge};
use super::seat::Cushion;
use super::{G_M_S2, Mode, modes, rk4_step};

/// Li & McLean's quarter car.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct QuarterCar {
    /// Ms, kg.
    pub sprung_mass_kg: f64,
    /// Mu, kg.
    pub unsprung_mass_kg: f64,
    /// kt, N/m.
    pub tyre_stiffness_n_m: f64,
    /// kp, N/m.
    pub suspension_stiffness_n_m: f64,
    /// cp, N·s/m.
    pub suspension_damping_n_s_m: f64,
}

/// Time histories of a quarter car.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct QuarterCarResponse {
    /// Body displacement, m.
    pub body_disp_m: Vec<f64>,
    /// Axle displacement, m.
    pub axle_disp_m: Vec<f64>,
    /// Body acceleration, m/s².
    pub body_acc_m_s2: Vec<f64>,
    /// Axle acceleration, m/s².
    pub axle_acc_m_s2: Vec<f64>,
    /// Suspension deflection (axle minus body), m.
    pub deflection_m: Vec<f64>,
    /// Dynamic tyre force, N (add the static load for the total).
    pub tyre_force_n: Vec<f64>,
}

impl QuarterCar {
    /// The parameters of Li & McLean (Mu 800 kg, Ms 3200 kg, kt 0.81 MN/m, kp 125.6
    /// kN/m, cp 6013.62 N·s/m, i.e. 15 % damping on the suspension alone).
    pub fn li_mclean() -> QuarterCar {
        QuarterCar {
            sprung_mass_kg: 3200.0,
            unsprung_mass_kg: 800.0,
            tyre_stiffness_n_m: 810e3,
            suspension_stiffness_n_m: 125.6e3,
            suspension_damping_n_s_m: 6013.62,
        }
    }

    /// Mass, damping and stiffness matrices for `[z_body, z_axle]`.
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let (kp, cp, kt) = (self.suspension_stiffness_n_m, self.suspension_damping_n_s_m, self.tyre_stiffness_n_m);
        let m = DMatrix::from_row_slice(2, 2, &[self.sprung_mass_kg, 0.0, 0.0, self.unsprung_mass_kg]);
        let c = DMatrix::from_row_slice(2, 2, &[cp, -cp, -cp, cp]);
        let k = DMatrix::from_row_slice(2, 2, &[kp, -kp, -kp, kp + kt]);
        (m, c, k)
    }

    /// Body (about 0.9 Hz) and wheel-hop (about 5.5 Hz) modes.
    pub fn modes(&self) -> Vec<Mode> {
        let (m, c, k) = self.matrices();
        modes(&m, &c, &k)
    }

    /// Response to the road height under the tyre, sampled at `rate_hz`, from rest at
    /// static equilibrium. Each sample interval is integrated in `substeps` RK4 steps
    /// with the road interpolated linearly.
    pub fn simulate(&self, road_m: &[f64], rate_hz: f64, substeps: usize) -> QuarterCarResponse {
        let (m, c, k) = self.matrices();
        let kt = self.tyre_stiffness_n_m;
        let input = move |q: f64| DVector::from_vec(vec![0.0, kt * q]);
        let r = integrate_linear(&m, &c, &k, &input, road_m, rate_hz, substeps, DVector::zeros(2));
        let mut out = QuarterCarResponse::default();
        for (i, (x, a)) in r.iter().enumerate() {
            out.body_disp_m.push(x[0]);
            out.axle_disp_m.push(x[1]);
            out.body_acc_m_s2.push(a[0]);
            out.axle_acc_m_s2.push(a[1]);
            out.deflection_m.push(x[1] - x[0]);
            out.tyre_force_n.push(kt * (road_m[i] - x[1]));
        }
        out
    }

    /// Free decay from an initial body displacement (a drop or release test).
    pub fn free_decay(&self, body_offset_m: f64, rate_hz: f64, samples: usize) -> QuarterCarResponse {
        let (m, c, k) = self.matrices();
        // Static deflection of the tyre under the offset keeps the axle in equilibrium.
        let axle =
            body_offset_m * self.suspension_stiffness_n_m / (self.suspension_stiffness_n_m + self.tyre_stiffness_n_m);
        let x0 = DVector::from_vec(vec![body_offset_m, axle]);
        let r = integrate_linear(&m, &c, &k, &|_| DVector::zeros(2), &vec![0.0; samples], rate_hz, 8, x0);
        let mut out = QuarterCarResponse::default();
        for (x, a) in r {
            out.body_disp_m.push(x[0]);
            out.axle_disp_m.push(x[1]);
            out.body_acc_m_s2.push(a[0]);
            out.axle_acc_m_s2.push(a[1]);
            out.deflection_m.push(x[1] - x[0]);
            out.tyre_force_n.push(-self.tyre_stiffness_n_m * x[1]);
        }
        out
    }
}

/// Li & McLean's tandem: two identical quarter cars, the trailing axle excited by the
/// same road `spacing_m / speed` later (1295.4 mm, 0.047 s at 100 km/h).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Tandem {
    /// Each axle's quarter car.
    pub axle: QuarterCar,
    /// Axle spacing, m.
    pub spacing_m: f64,
}

impl Tandem {
    /// Li & McLean's parameters: 1295.4 mm spacing.
    pub fn li_mclean() -> Tandem {
        Tandem { axle: QuarterCar::li_mclean(), spacing_m: 1.2954 }
    }

    /// The trailing axle's delay at `speed_m_s`, s.
    pub fn delay_s(&self, speed_m_s: f64) -> f64 {
        self.spacing_m / speed_m_s
    }

    /// Leading and trailing axle responses to the road under each.
    pub fn simulate(
        &self,
        lead_road_m: &[f64],
        trail_road_m: &[f64],
        rate_hz: f64,
        substeps: usize,
    ) -> [QuarterCarResponse; 2] {
        [self.axle.simulate(lead_road_m, rate_hz, substeps), self.axle.simulate(trail_road_m, rate_hz, substeps)]
    }
}

/// Cai & Gu's half vehicle. Their figure with the numbers is missing from the seed
/// text, so the defaults ([`HalfCar::city_bus`]) are this project's: a 12 m city bus
/// side, on the SRI1R230a air spring model.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct HalfCar {
    /// Sprung mass of the half body, kg.
    pub body_mass_kg: f64,
    /// Pitch inertia of the half body, kg·m².
    pub pitch_inertia_kg_m2: f64,
    /// Distance from the centre of gravity forward to the front axle, m (a).
    pub front_axle_m: f64,
    /// Distance from the centre of gravity back to the rear axle, m (b).
    pub rear_axle_m: f64,
    /// Front unsprung mass, kg.
    pub front_unsprung_kg: f64,
    /// Rear unsprung mass, kg.
    pub rear_unsprung_kg: f64,
    /// Front tyre stiffness, N/m.
    pub front_tyre_n_m: f64,
    /// Rear tyre stiffness, N/m.
    pub rear_tyre_n_m: f64,
    /// Front damper, N·s/m.
    pub front_damping_n_s_m: f64,
    /// Rear damper, N·s/m.
    pub rear_damping_n_s_m: f64,
    /// The air spring on each corner.
    pub spring: AirSpring,
    /// Air springs on the front axle (this side).
    pub front_springs: usize,
    /// Air springs on the rear axle (this side).
    pub rear_springs: usize,
    /// Ride height the levelling valves hold, m.
    pub design_height_m: f64,
    /// Seats by their distance forward of the centre of gravity, m: driver (left
    /// front), left seat above the rear axle, left rear seat.
    pub seats_m: [f64; 3],
    /// The seats' cushion with its occupant, between the floor and the seat pan's
    /// accelerometer (vertical only). The body's equations do not see it: an
    /// occupant's 70 kg is not fed back into a 6 t half body.
    #[serde(default = "Cushion::bus_seat")]
    pub seat: Cushion,
    /// Multiplies the air springs' force change from static (1 for the spring as it
    /// is): a model with a wrong spring rate, for validation tests.
    pub spring_rate_scale: f64,
}

/// Names of the three seats, in the order of `HalfCar::seats_m`.
pub const SEATS: [&str; 3] = ["front", "above_rear_axle", "rear"];

/// Time histories of the half vehicle.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct HalfCarResponse {
    /// Body vertical acceleration at the centre of gravity, m/s².
    pub body_acc_m_s2: Vec<f64>,
    /// Body pitch acceleration, rad/s².
    pub pitch_acc_rad_s2: Vec<f64>,
    /// Vertical acceleration of the floor at the three seats, m/s² (the seat pans
    /// move through their cushions: `ride::seat_pans`).
    pub floor_acc_m_s2: [Vec<f64>; 3],
    /// Front and rear axle vertical acceleration.
    pub axle_acc_m_s2: [Vec<f64>; 2],
    /// Front and rear suspension compression from design height.
    pub deflection_m: [Vec<f64>; 2],
    /// Front and rear air-spring gauge pressure.
    pub pressure_pa: [Vec<f64>; 2],
    /// Front and rear dynamic tyre force (add the static load for the total), N; it
    /// never falls below minus the static load: the wheel lifts off instead.
    pub tyre_force_n: [Vec<f64>; 2],
    /// Static tyre loads, N.
    pub tyre_static_n: [f64; 2],
}

impl HalfCar {
    /// A 12 m city bus, one side: 6 t sprung, wheelbase 5.8 m, one SRI1R230a per side
    /// in front and two at the rear, body modes near 1.2 to 1.4 Hz (Cai & Gu measured
    /// 1.28 Hz on theirs).
    pub fn city_bus() -> HalfCar {
        HalfCar {
            body_mass_kg: 6000.0,
            pitch_inertia_kg_m2: 6000.0 * 2.4 * 2.4,
            front_axle_m: 3.4,
            rear_axle_m: 2.4,
            front_unsprung_kg: 450.0,
            rear_unsprung_kg: 800.0,
            front_tyre_n_m: 900e3,
            rear_tyre_n_m: 1800e3,
            front_damping_n_s_m: 9000.0,
            rear_damping_n_s_m: 13000.0,
            spring: AirSpring::sri1r230a(),
            front_springs: 1,
            rear_springs: 2,
            design_height_m: 0.275,
            seats_m: [3.9, -2.4, -4.6],
            seat: Cushion::bus_seat(),
            spring_rate_scale: 1.0,
        }
    }

    fn wheelbase_m(&self) -> f64 {
        self.front_axle_m + self.rear_axle_m
    }

    /// Static load on one front and one rear spring, N.
    pub fn static_spring_loads_n(&self) -> [f64; 2] {
        let w = self.body_mass_kg * G_M_S2;
        let l = self.wheelbase_m();
        [w * self.rear_axle_m / l / self.front_springs as f64, w * self.front_axle_m / l / self.rear_springs as f64]
    }

    /// Charges that carry the static loads at design height.
    pub fn charges(&self) -> [Charge; 2] {
        let [f, r] = self.static_spring_loads_n();
        [self.spring.charge_for_load(f, self.design_height_m), self.spring.charge_for_load(r, self.design_height_m)]
    }

    /// Compression direction vectors g with δ = g·x for `x = [zc, θ, z_front, z_rear]`.
    fn deflection_vectors(&self) -> [[f64; 4]; 2] {
        [[-1.0, -self.front_axle_m, 1.0, 0.0], [-1.0, self.rear_axle_m, 0.0, 1.0]]
    }

    /// Matrices linearised about design height (air-spring stiffness from the gas law).
    pub fn matrices(&self) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
        let charges = self.charges();
        let ks = [
            self.spring_rate_scale
                * self.front_springs as f64
                * self.spring.stiffness_n_m(charges[0], self.design_height_m),
            self.spring_rate_scale
                * self.rear_springs as f64
                * self.spring.stiffness_n_m(charges[1], self.design_height_m),
        ];
        let cs = [self.front_damping_n_s_m, self.rear_damping_n_s_m];
        let m = DMatrix::from_diagonal(&DVector::from_vec(vec![
            self.body_mass_kg,
            self.pitch_inertia_kg_m2,
            self.front_unsprung_kg,
            self.rear_unsprung_kg,
        ]));
        let mut k = DMatrix::zeros(4, 4);
        let mut c = DMatrix::zeros(4, 4);
        for (g, (kk, cc)) in self.deflection_vectors().iter().zip(ks.iter().zip(cs)) {
            let g = DVector::from_row_slice(g);
            k += &g * g.transpose() * *kk;
            c += &g * g.transpose() * cc;
        }
        k[(2, 2)] += self.front_tyre_n_m;
        k[(3, 3)] += self.rear_tyre_n_m;
        (m, c, k)
    }

    /// Linearised modes: body bounce and pitch near 1 to 1.5 Hz, axle hop near 6 to 9 Hz.
    pub fn modes(&self) -> Vec<Mode> {
        let (m, c, k) = self.matrices();
        modes(&m, &c, &k)
    }

    /// Response to the road under the front and rear axles (the rear usually the front
    /// delayed by wheelbase / speed), with the nonlinear air springs. `initial` lets a
    /// free-decay test start displaced (`[zc, θ, z_front, z_rear]`).
    pub fn simulate(
        &self,
        front_road_m: &[f64],
        rear_road_m: &[f64],
        rate_hz: f64,
        substeps: usize,
        initial: [f64; 4],
    ) -> HalfCarResponse {
        let charges = self.charges();
        let statics = self.static_spring_loads_n();
        let gs = self.deflection_vectors();
        let mass = [self.body_mass_kg, self.pitch_inertia_kg_m2, self.front_unsprung_kg, self.rear_unsprung_kg];
        let counts = [self.front_springs as f64, self.rear_springs as f64];
        let damping = [self.front_damping_n_s_m, self.rear_damping_n_s_m];
        let tyres = [self.front_tyre_n_m, self.rear_tyre_n_m];
        // Static tyre loads: the tyre pushes, it cannot pull, so the dynamic tyre force
        // never goes below minus these (the wheel leaves the road).
        let tyre_static = [
            statics[0] * counts[0] + self.front_unsprung_kg * G_M_S2,
            statics[1] * counts[1] + self.rear_unsprung_kg * G_M_S2,
        ];
        let spring = self.spring;
        let scale = self.spring_rate_scale;
        let h0 = self.design_height_m;
        // State y = [x (4), ẋ (4)]; road heights interpolated inside the sample step.
        let accel = |y: &DVector<f64>, q: [f64; 2]| -> ([f64; 4], [f64; 2]) {
            let mut force = [0.0; 4];
            let mut pressure = [0.0; 2];
            for s in 0..2 {
                let g = gs[s];
                let defl: f64 = (0..4).map(|j| g[j] * y[j]).sum();
                let rate: f64 = (0..4).map(|j| g[j] * y[4 + j]).sum();
                pressure[s] = spring.pressure_pa(charges[s], h0 - defl);
                let f = scale * counts[s] * (spring.elastic_force_n(charges[s], h0 - defl) - statics[s])
                    + damping[s] * rate;
                for j in 0..4 {
                    force[j] -= f * g[j];
                }
            }
            force[2] += (tyres[0] * (q[0] - y[2])).max(-tyre_static[0]);
            force[3] += (tyres[1] * (q[1] - y[3])).max(-tyre_static[1]);
            ([force[0] / mass[0], force[1] / mass[1], force[2] / mass[2], force[3] / mass[3]], pressure)
        };
        let n = front_road_m.len().min(rear_road_m.len());
        let dt = 1.0 / (rate_hz * substeps.max(1) as f64);
        let mut y = DVector::zeros(8);
        for j in 0..4 {
            y[j] = initial[j];
        }
        let mut out = HalfCarResponse { tyre_static_n: tyre_static, ..HalfCarResponse::default() };
        for i in 0..n {
            let (a, p) = accel(&y, [front_road_m[i], rear_road_m[i]]);
            out.body_acc_m_s2.push(a[0]);
            out.pitch_acc_rad_s2.push(a[1]);
            for (s, x) in self.seats_m.iter().enumerate() {
                out.floor_acc_m_s2[s].push(a[0] + x * a[1]);
            }
            out.axle_acc_m_s2[0].push(a[2]);
            out.axle_acc_m_s2[1].push(a[3]);
            for s in 0..2 {
                out.deflection_m[s].push((0..4).map(|j| gs[s][j] * y[j]).sum());
                out.pressure_pa[s].push(p[s]);
                let q = [front_road_m[i], rear_road_m[i]][s];
                out.tyre_force_n[s].push((tyres[s] * (q - y[2 + s])).max(-tyre_static[s]));
            }
            if i + 1 == n {
                break;
            }
            let (q0, q1) = ([front_road_m[i], rear_road_m[i]], [front_road_m[i + 1], rear_road_m[i + 1]]);
            let t0 = i as f64 / rate_hz;
            let mut f = |t: f64, y: &DVector<f64>| {
                let u = ((t - t0) * rate_hz).clamp(0.0, 1.0);
                let q = [q0[0] + u * (q1[0] - q0[0]), q0[1] + u * (q1[1] - q0[1])];
                let (a, _) = accel(y, q);
                let mut d = DVector::zeros(8);
                for j in 0..4 {
                    d[j] = y[4 + j];
                    d[4 + j] = a[j];
                }
                d
            };
            for s in 0..substeps.max(1) {
                rk4_step(&mut f, t0 + s as f64 * dt, &mut y, dt);
            }
        }
        out
    }
}

/// `M ẍ + C ẋ + K x = input(q)` from `x0` at rest, sampled: per sample, displacements
/// and accelerations.
#[allow(clippy::too_many_arguments)]
fn integrate_linear(
    m: &DMatrix<f64>,
    c: &DMatrix<f64>,
    k: &DMatrix<f64>,
    input: &dyn Fn(f64) -> DVector<f64>,
    road: &[f64],
    rate_hz: f64,
    substeps: usize,
    x0: DVector<f64>,
) -> Vec<(DVector<f64>, DVector<f64>)> {
    let n = m.nrows();
    let minv = m.clone().try_inverse().expect("mass matrix is positive definite");
    let accel = |y: &DVector<f64>, q: f64| -> DVector<f64> {
        let x = y.rows(0, n);
        let v = y.rows(n, n);
        &minv * (input(q) - c * v - k * x)
    };
    let mut y = DVector::zeros(2 * n);
    y.rows_mut(0, n).copy_from(&x0);
    let dt = 1.0 / (rate_hz * substeps.max(1) as f64);
    let mut out = Vec::with_capacity(road.len());
    for i in 0..road.len() {
        out.push((y.rows(0, n).into_owned(), accel(&y, road[i])));
        if i + 1 == road.len() {
            break;
        }
        let (q0, q1, t0) = (road[i], road[i + 1], i as f64 / rate_hz);
        let mut f = |t: f64, y: &DVector<f64>| {
            let u = ((t - t0) * rate_hz).clamp(0.0, 1.0);
            let a = accel(y, q0 + u * (q1 - q0));
            let mut d = DVector::zeros(2 * n);
            d.rows_mut(0, n).copy_from(&y.rows(n, n));
            d.rows_mut(n, n).copy_from(&a);
            d
        };
        for s in 0..substeps.max(1) {
            rk4_step(&mut f, t0 + s as f64 * dt, &mut y, dt);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    /// Li & McLean: 15 % suspension damping, body resonance "about 6 rad/s". The 2-DoF
    /// eigenvalues against the closed form of the undamped system,
    /// ω² = (b ∓ √(b² − 4·Ms·Mu·kp·kt)) / (2·Ms·Mu), b = kp·(Ms + Mu) + kt·Ms.
    #[test]
    fn quarter_car_modes_match_the_closed_form() {
        let q = QuarterCar::li_mclean();
        let undamped = QuarterCar { suspension_damping_n_s_m: 0.0, ..q };
        let (ms, mu, kp, kt) = (q.sprung_mass_kg, q.unsprung_mass_kg, q.suspension_stiffness_n_m, q.tyre_stiffness_n_m);
        let b = kp * (ms + mu) + kt * ms;
        let disc = (b * b - 4.0 * ms * mu * kp * kt).sqrt();
        let w = [((b - disc) / (2.0 * ms * mu)).sqrt(), ((b + disc) / (2.0 * ms * mu)).sqrt()];
        let modes = undamped.modes();
        for (mode, w) in modes.iter().zip(w) {
            assert!((mode.natural_freq_hz - w / (2.0 * PI)).abs() < 1e-9, "{mode:?} vs {w} rad/s");
        }
        let body = q.modes()[0];
        assert!((5.5..6.5).contains(&(body.natural_freq_hz * 2.0 * PI)), "{body:?}");
        let zeta = q.suspension_damping_n_s_m / (2.0 * (kp * ms).sqrt());
        assert!((zeta - 0.15).abs() < 0.001, "{zeta}");
    }

    /// The integrator against the eigenvalue: a free decay's body displacement follows
    /// the damped mode, checked by the zero crossings' spacing.
    #[test]
    fn free_decay_oscillates_at_the_damped_frequency() {
        let q = QuarterCar::li_mclean();
        let rate = 1280.0;
        let r = q.free_decay(0.05, rate, 10 * 1280);
        let x = &r.body_disp_m;
        let crossings: Vec<f64> = (1..x.len())
            .filter(|&i| x[i - 1] > 0.0 && x[i] <= 0.0)
            .map(|i| (i - 1) as f64 + x[i - 1] / (x[i - 1] - x[i]))
            .collect();
        let period = (crossings[2] - crossings[1]) / rate;
        let want = q.modes()[0].damped_freq_hz;
        assert!((1.0 / period / want - 1.0).abs() < 0.01, "{} Hz vs {want} Hz", 1.0 / period);
    }

    /// Static equilibrium holds: a flat road leaves the half car at rest, and the
    /// linearised modes sit where a bus's do.
    #[test]
    fn half_car_rests_and_has_bus_modes() {
        let h = HalfCar::city_bus();
        let r = h.simulate(&[0.0; 1000], &[0.0; 1000], 1280.0, 2, [0.0; 4]);
        assert!(r.body_acc_m_s2.iter().all(|a| a.abs() < 1e-9));
        let p = r.pressure_pa[0][0];
        assert!((0.3e6..0.8e6).contains(&p), "front spring at {p} Pa");
        let modes = h.modes();
        assert_eq!(modes.len(), 4);
        assert!((1.0..1.6).contains(&modes[0].natural_freq_hz), "{modes:?}");
        assert!((1.0..1.8).contains(&modes[1].natural_freq_hz), "{modes:?}");
        assert!(modes[2].natural_freq_hz > 5.0, "{modes:?}");
    }

    /// A 120 mm bump at 60 km/h throws the front wheel off the road: the dynamic tyre
    /// force reaches minus the static load and stays there while the wheel is in the
    /// air, never pulling; a 10 mm bump keeps the wheel on the road.
    #[test]
    fn wheels_lift_off_instead_of_pulling() {
        let h = HalfCar::city_bus();
        let (fs, v) = (1280.0, 60.0 / 3.6);
        for (height, lifts) in [(0.12, true), (0.01, false)] {
            let road = crate::model::road::Profile::triangular_pulse(40.0, 0.005, 5.0, height, 0.4);
            let n = (2.0 * fs) as usize;
            let r = h.simulate(&road.under_axle(v, fs, n, 0.0), &road.under_axle(v, fs, n, 5.8), fs, 2, [0.0; 4]);
            let min = r.tyre_force_n[0].iter().cloned().fold(f64::MAX, f64::min);
            let at_limit = r.tyre_force_n[0].iter().filter(|f| **f <= -r.tyre_static_n[0] + 1e-6).count();
            assert!(min >= -r.tyre_static_n[0] - 1e-6, "{min}");
            assert_eq!(at_limit > 0, lifts, "{height} m: {at_limit} samples in the air, min {min}");
        }
    }

    /// The tandem delay of Li & McLean: 1295.4 mm at 100 km/h is 0.047 s; over a bump
    /// the trailing axle's response is the leading one's, that much later (the speed
    /// is chosen so the delay is a whole 64 samples).
    #[test]
    fn tandem_delay() {
        let t = Tandem::li_mclean();
        assert!((t.delay_s(100.0 / 3.6) - 0.0466).abs() < 0.0005);
        let fs = 1280.0;
        let v = t.spacing_m * fs / 64.0;
        let road = crate::model::road::Profile::triangular_pulse(200.0, 0.005, 10.0, 0.03, 0.5);
        let n = 4000;
        let [lead, trail] = t.simulate(&road.under_axle(v, fs, n, 0.0), &road.under_axle(v, fs, n, t.spacing_m), fs, 2);
        let peak = lead.body_acc_m_s2.iter().fold(0.0f64, |m, a| m.max(a.abs()));
        assert!(peak > 0.1, "the bump moves the body: {peak}");
        for k in 0..n - 64 {
            assert!((trail.body_acc_m_s2[k + 64] - lead.body_acc_m_s2[k]).abs() < 1e-6 * peak, "sample {k}");
        }
    }
}
