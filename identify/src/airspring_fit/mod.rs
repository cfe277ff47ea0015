//! Air-spring identification from MTS rig tests, one concern per module:
//!
//! - [`branches`](mod@branches): loading and unloading branches, hysteresis loops, the backbone;
//! - [`polynomial`]: least-squares polynomials and the per-test empirical fits;
//! - [`physical`]: the joint physical fit of a campaign;
//! - [`table`]: the effective area from a load table, load capacity and stiffness tables;
//! - [`dynamic`]: dynamic stiffness and loss angle from sinusoidal tests.
//!
//! The physical model is [`crate::model::airspring::AirSpring`]; the joint fit
//! estimates its shared parameters (area polynomial, volume, polytropic exponent,
//! Berg friction, viscous term) and one initial pressure per test by
//! Levenberg–Marquardt on load and pressure residuals together, each scaled by its own
//! noise level. Long records are reduced to block means along the path first (at most
//! [`FitOptions::points_per_test`] per test), which keeps the branch order the friction
//! model needs and makes the fit independent of the sample count.

pub mod branches;
pub mod dynamic;
pub mod physical;
pub mod polynomial;
pub mod table;

pub use branches::*;
pub use dynamic::*;
pub use physical::*;
pub use polynomial::*;
pub use table::*;

use crate::error::{IdentifyError, Result, check_finite, check_rate};

/// One rig test: height, load and gauge pressure sampled together.
#[derive(Debug, Clone, PartialEq)]
pub struct RigTest {
    /// The test's name (its file's stem), for results and messages.
    pub name: String,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Spring height, m.
    pub height_m: Vec<f64>,
    /// Load on the spring, N.
    pub load_n: Vec<f64>,
    /// Gauge pressure in the spring, Pa.
    pub pressure_pa: Vec<f64>,
}

impl RigTest {
    fn check(&self) -> Result<()> {
        check_rate("rig test", self.rate_hz)?;
        check_finite("rig test height", &self.height_m)?;
        check_finite("rig test load", &self.load_n)?;
        check_finite("rig test pressure", &self.pressure_pa)?;
        let n = self.height_m.len();
        for len in [self.load_n.len(), self.pressure_pa.len()] {
            if len != n {
                return Err(IdentifyError::LengthMismatch { what: "rig test", left: n, right: len });
            }
        }
        if n < 10 {
            return Err(IdentifyError::TooShort {
                what: "rig test",
                samples: n,
                rate_hz: self.rate_hz,
                seconds: n as f64 / self.rate_hz,
                needed_s: 10.0 / self.rate_hz,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::airspring::AirSpring;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    /// Triangle sweep of `amp` about `h0` at `speed` m/s, starting downwards.
    fn sweep(h0: f64, amp: f64, speed: f64, rate: f64, samples: usize) -> Vec<f64> {
        let period = 4.0 * amp / speed;
        (0..samples)
            .map(|i| {
                let u = (i as f64 / rate / period).fract();
                let tri = if u < 0.25 {
                    -4.0 * u
                } else if u < 0.75 {
                    -2.0 + 4.0 * u
                } else {
                    4.0 - 4.0 * u
                };
                h0 + amp * tri
            })
            .collect()
    }

    fn campaign(truth: &AirSpring, seed: u64, samples: usize) -> Vec<RigTest> {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
        let (nl, np, nh) =
            (Normal::new(0.0, 20.0).unwrap(), Normal::new(0.0, 300.0).unwrap(), Normal::new(0.0, 2e-5).unwrap());
        let rate = 1024.0;
        let mut tests = Vec::new();
        for (j, h0) in [0.300, 0.320, 0.340].into_iter().enumerate() {
            for p0 in [0.3e6, 0.5e6, 0.8e6] {
                // Two sweep speeds so the viscous term is seen.
                let speed = if j == 1 { 0.05 } else { 0.01 };
                let h = sweep(h0, 0.05, speed, rate, samples);
                let (load, pressure) = truth.simulate(truth.charge(p0, h[0]), &h, rate);
                tests.push(RigTest {
                    name: format!("{:.0}kPa_{:.0}mm", p0 / 1e3, h0 * 1e3),
                    rate_hz: rate,
                    height_m: h.iter().map(|v| v + nh.sample(&mut rng)).collect(),
                    load_n: load.iter().map(|v| v + nl.sample(&mut rng)).collect(),
                    pressure_pa: pressure.iter().map(|v| v + np.sample(&mut rng)).collect(),
                });
            }
        }
        tests
    }

    fn truth() -> AirSpring {
        AirSpring { polytropic_n: 1.1, ..AirSpring::sri1r230a() }
    }

    /// Nine synthetic tests from known parameters with seeded sensor noise: every
    /// shared parameter is recovered, within three standard errors for the elastic
    /// ones, and the errors are small enough to matter (n to ±0.02, the volume to ±2 %).
    #[test]
    fn joint_fit_recovers_known_parameters() {
        let t = truth();
        let tests = campaign(&t, 1, 100_000);
        let fit = fit_physical(&tests, FitOptions::default()).unwrap();
        let want = [
            t.area_m2[0],
            t.area_m2[1],
            t.area_m2[2],
            t.area_m2[3],
            t.ref_volume_m3,
            t.polytropic_n,
            t.friction_max_n,
            t.friction_x2_m,
            t.viscous_n_s_m,
        ];
        // Statistical error bars (noise only) plus the block reduction's own systematic
        // error, under 1 % of each value (measured over seeds 1 to 4: the viscous term
        // is the worst at 0.6 to 0.9 %).
        for (e, w) in fit.parameters.iter().zip(want) {
            let bound = 3.0 * e.std_error + 0.01 * w.abs();
            assert!((e.value - w).abs() <= bound, "{}: {} ± {} vs true {w}", e.name, e.value, e.std_error);
        }
        let within_3se =
            fit.parameters.iter().zip(want).filter(|(e, w)| (e.value - w).abs() <= 3.0 * e.std_error).count();
        assert!(within_3se >= 6, "only {within_3se} of 9 within 3 standard errors: {:?}", fit.parameters);
        let get = |n: &str| fit.parameters.iter().find(|e| e.name == n).unwrap().clone();
        assert!(get("polytropic_n").std_error < 0.02, "{:?}", get("polytropic_n"));
        assert!(get("ref_volume").std_error / t.ref_volume_m3 < 0.02, "{:?}", get("ref_volume"));
        assert!(get("friction_max").std_error / t.friction_max_n < 0.1, "{:?}", get("friction_max"));
        assert!(fit.load_rms_n < 25.0 && fit.pressure_rms_pa < 400.0, "{fit:?}");
        assert!(fit.tests.iter().all(|t| !t.flagged), "{:?}", fit.tests);
    }

    /// A test with a pressure transducer offset by 15 kPa is flagged, the others not.
    #[test]
    fn a_faulty_test_is_flagged() {
        let mut tests = campaign(&truth(), 2, 20_000);
        for p in tests[4].pressure_pa.iter_mut() {
            *p += 15e3;
        }
        let fit = fit_physical(&tests, FitOptions::default()).unwrap();
        let flagged: Vec<&str> = fit.tests.iter().filter(|t| t.flagged).map(|t| t.test.as_str()).collect();
        assert_eq!(flagged, vec![tests[4].name.as_str()], "{:?}", fit.tests);
        assert!(fit.warnings.iter().any(|w| w.contains(&tests[4].name)));
    }

    /// Branches, loop area and backbone of a test: the loop area matches the friction
    /// model's dissipation (≈ 4·Ff·amplitude less the Berg transitions) and the
    /// backbone lies between the branches.
    #[test]
    fn branches_loop_and_backbone() {
        let s = AirSpring { viscous_n_s_m: 0.0, ..truth() };
        let rate = 1024.0;
        let h = sweep(0.32, 0.05, 0.02, rate, 4 * 10 * 1024 + 1);
        let (load, _) = s.simulate(s.charge(0.5e6, h[0]), &h, rate);
        let b = branches(&h).unwrap();
        assert!(b.len() >= 8, "{b:?}");
        assert_eq!(b[0].kind, BranchKind::Loading);
        assert!(b.windows(2).all(|w| w[0].kind != w[1].kind));
        let area = loop_area_j(&h, &load).unwrap().unwrap();
        // The gas force is conservative, so a whole cycle's area is the friction's
        // alone: ∮ F_f dx over the second cycle, and below ideal Coulomb friction.
        let mut f = crate::model::airspring::BergFriction::new(s.friction_max_n, s.friction_x2_m);
        let ff: Vec<f64> = h.iter().map(|&x| f.force_n(-x)).collect();
        let inner = &b[1..b.len() - 1];
        let friction_work = inner
            .chunks_exact(2)
            .map(|c| (c[0].start..c[1].end).map(|i| 0.5 * (ff[i] + ff[i + 1]) * (h[i] - h[i + 1])).sum::<f64>())
            .sum::<f64>()
            / (inner.len() / 2) as f64;
        assert!((area / friction_work - 1.0).abs() < 1e-3, "{area} J vs {friction_work} J");
        assert!(area < 4.0 * s.friction_max_n * 0.05);
        let bb = backbone(&h, &load, 0.002).unwrap();
        for k in 0..bb.height_m.len() {
            assert!(bb.loading_n[k] > bb.unloading_n[k], "loading above unloading at {}", bb.height_m[k]);
        }
        let mid = bb.height_m.iter().position(|&x| (x - 0.32).abs() < 0.002).unwrap();
        let elastic = s.elastic_force_n(s.charge(0.5e6, h[0]), bb.height_m[mid]);
        assert!((bb.backbone_n[mid] - elastic).abs() < 0.2 * s.friction_max_n);
    }

    /// Sinusoidal test of a Kelvin element (k, c): |K*| = √(k² + (cω)²), loss angle
    /// atan(cω/k), from noisy samples.
    #[test]
    fn dynamic_stiffness_of_a_kelvin_element() {
        let (k, c, rate) = (150e3, 3000.0, 1024.0);
        let mut rng = rand_pcg::Pcg64::seed_from_u64(9);
        let noise = Normal::new(0.0, 5.0).unwrap();
        for f in [0.5, 2.0, 8.0] {
            let w = 2.0 * std::f64::consts::PI * f;
            let n = (12.0 / f * rate) as usize;
            let x: Vec<f64> = (0..n).map(|i| 0.005 * (w * i as f64 / rate).sin()).collect();
            let load: Vec<f64> = (0..n)
                .map(|i| {
                    let t = i as f64 / rate;
                    k * 0.005 * (w * t).sin() + c * 0.005 * w * (w * t).cos() + 1e4 + noise.sample(&mut rng)
                })
                .collect();
            let d = dynamic_stiffness(&x, &load, rate, f, 1).unwrap();
            let mag = (k * k + (c * w).powi(2)).sqrt();
            assert!((d.magnitude_n_m / mag - 1.0).abs() < 1e-3, "{f} Hz: {d:?}");
            assert!((d.loss_angle_rad - (c * w / k).atan()).abs() < 1e-3, "{f} Hz: {d:?}");
            assert_eq!(d.cycles, 11);
        }
    }

    #[test]
    fn bad_input_is_a_clear_error() {
        let t = RigTest {
            name: "x".into(),
            rate_hz: 1024.0,
            height_m: vec![0.3; 100],
            load_n: vec![1.0; 99],
            pressure_pa: vec![1.0; 100],
        };
        assert!(matches!(fit_physical(&[t], FitOptions::default()), Err(IdentifyError::LengthMismatch { .. })));
        assert!(matches!(fit_physical(&[], FitOptions::default()), Err(IdentifyError::Empty { .. })));
        let mut t = RigTest {
            name: "x".into(),
            rate_hz: 1024.0,
            height_m: vec![0.3; 100],
            load_n: vec![1.0; 100],
            pressure_pa: vec![1.0; 100],
        };
        t.load_n[3] = f64::NAN;
        assert!(matches!(fit_physical(&[t], FitOptions::default()), Err(IdentifyError::NonFinite { index: 3, .. })));
        assert!(dynamic_stiffness(&[0.0; 10], &[0.0; 10], 100.0, 1.0, 1).is_err());
    }
}
