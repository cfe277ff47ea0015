//! The joint physical fit of a campaign: the air-spring model's shared parameters and
//! one initial pressure per test, by Levenberg–Marquardt on load and pressure together.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

use super::{RigTest, branches, poly_fit};
use crate::error::{IdentifyError, Result};
use crate::model::airspring::{AirSpring, Charge, central_difference};

/// Options of the joint physical fit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FitOptions {
    /// Height about which the area polynomial is centred, m.
    pub ref_height_m: f64,
    /// Block means per test (path order kept).
    pub points_per_test: usize,
    /// A test whose r.m.s. standardised residual exceeds this many times the
    /// campaign's median is flagged.
    pub test_flag_ratio: f64,
    /// A point whose standardised residual exceeds this is counted as disagreeing.
    pub point_flag_sigma: f64,
}

impl Default for FitOptions {
    fn default() -> FitOptions {
        FitOptions { ref_height_m: 0.3, points_per_test: 2000, test_flag_ratio: 3.0, point_flag_sigma: 5.0 }
    }
}

/// One estimated parameter.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Estimate {
    /// Its name.
    pub name: String,
    /// Its unit.
    pub unit: &'static str,
    /// Its value.
    pub value: f64,
    /// Its standard error (from the covariance at the solution).
    pub std_error: f64,
}

/// How one test agrees with the joint model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TestResidual {
    /// The test's name.
    pub test: String,
    /// Its fitted initial gauge pressure, Pa.
    pub initial_pressure_pa: f64,
    /// Load r.m.s. residual, N.
    pub load_rms_n: f64,
    /// Pressure r.m.s. residual, Pa.
    pub pressure_rms_pa: f64,
    /// Points beyond `point_flag_sigma` standardised residuals.
    pub outlier_points: usize,
    /// Much worse than the campaign's median (three tests or more).
    pub flagged: bool,
}

/// The joint physical fit of a campaign.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PhysicalFit {
    /// The fitted spring.
    pub spring: AirSpring,
    /// Shared parameters, then one initial pressure per test.
    pub parameters: Vec<Estimate>,
    /// Correlation matrix of the shared parameters (same order as `parameters`).
    pub correlation: Vec<Vec<f64>>,
    /// Per test, how it agrees.
    pub tests: Vec<TestResidual>,
    /// Load r.m.s. residual over all tests, N.
    pub load_rms_n: f64,
    /// Pressure r.m.s. residual over all tests, Pa.
    pub pressure_rms_pa: f64,
    /// Residual evaluations the solver made.
    pub iterations: usize,
    /// Reduced points fitted (per channel).
    pub points: usize,
    /// What to be careful about (correlated parameters, one speed, flagged tests).
    pub warnings: Vec<String>,
}

impl PhysicalFit {
    /// The charge of test `i` (its fitted initial pressure at its first height).
    pub fn charge(&self, i: usize, first_height_m: f64) -> Charge {
        self.spring.charge(self.tests[i].initial_pressure_pa, first_height_m)
    }
}

/// Test data reduced to block means along the path.
struct Reduced {
    /// Each block's sample range (a turn is a block of one).
    ranges: Vec<(usize, usize)>,
    height: Vec<f64>,
    velocity: Vec<f64>,
    load: Vec<f64>,
    pressure: Vec<f64>,
}

fn reduce(t: &RigTest, points: usize) -> Reduced {
    let n = t.height_m.len();
    let block = n.div_ceil(points.max(1)).max(1);
    let vel: Vec<f64> = (0..n).map(|i| central_difference(&t.height_m, i, t.rate_hz)).collect();
    let mut out = Reduced { ranges: vec![], height: vec![], velocity: vec![], load: vec![], pressure: vec![] };
    let mut push = |a: usize, b: usize| {
        out.ranges.push((a, b));
        let m = |x: &[f64]| x[a..b].iter().sum::<f64>() / (b - a) as f64;
        out.height.push(m(&t.height_m));
        out.velocity.push(m(&vel));
        out.load.push(m(&t.load_n));
        out.pressure.push(m(&t.pressure_pa));
    };
    // Blocks never straddle a turn of the height, and each turn is a point of its own,
    // so the friction model sees the reversals where they were.
    // Turns are found on a 9-sample moving average: on the raw heights the extreme
    // sample is picked *because* its noise points outwards, which would bias every
    // reversal the friction model sees.
    let smooth: Vec<f64> = (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(4), (i + 5).min(n));
            t.height_m[a..b].iter().sum::<f64>() / (b - a) as f64
        })
        .collect();
    let mut turns: Vec<usize> = vec![0];
    if let Ok(b) = branches(&smooth) {
        turns.extend(b.iter().map(|br| br.end));
    }
    turns.push(n - 1);
    turns.dedup();
    for w in turns.windows(2) {
        let (a, b) = (w[0], w[1]);
        push(a, a + 1);
        let mut i = a + 1;
        while i < b {
            let j = (i + block).min(b);
            push(i, j);
            i = j;
        }
    }
    push(n - 1, n);
    out
}

/// Points per block at which the friction is evaluated.
const SUBSTEPS: usize = 8;

/// Number of shared parameters: a0..a3, V_ref, n, Ff,max, x2, c.
const SHARED: usize = 9;
const NAMES: [(&str, &str); SHARED] = [
    ("area_a0", "m²"),
    ("area_a1", "m²/m"),
    ("area_a2", "m²/m²"),
    ("area_a3", "m²/m³"),
    ("ref_volume", "m³"),
    ("polytropic_n", "1"),
    ("friction_max", "N"),
    ("friction_x2", "m"),
    ("viscous", "N·s/m"),
];

fn spring_of(p: &DVector<f64>, ref_height_m: f64) -> AirSpring {
    AirSpring {
        ref_height_m,
        area_m2: [p[0], p[1], p[2], p[3]],
        ref_volume_m3: p[4],
        polytropic_n: p[5],
        friction_max_n: p[6].abs(),
        friction_x2_m: p[7].abs().max(1e-7),
        viscous_n_s_m: p[8],
    }
}

struct Campaign<'a> {
    tests: &'a [Reduced],
    ref_height_m: f64,
    /// Noise scales of load and pressure residuals.
    sigma: (f64, f64),
    p: DVector<f64>,
}

impl Campaign<'_> {
    fn rows(&self) -> usize {
        self.tests.iter().map(|t| 2 * t.height.len()).sum()
    }

    /// Block means of the Berg friction along test `i`'s path. The path inside a block
    /// is the straight line between its edges (a turn's own height, or between two
    /// blocks the point their means interpolate to at the boundary), walked in
    /// [`SUBSTEPS`] points: the friction is strongly curved just after a reversal, so
    /// one point per block would bias it, while the raw samples would let sensor noise
    /// fake reversals.
    fn friction(&self, p: &DVector<f64>, i: usize) -> Vec<f64> {
        let t = &self.tests[i];
        let s = spring_of(p, self.ref_height_m);
        let mut f = crate::model::airspring::BergFriction::new(s.friction_max_n, s.friction_x2_m);
        let h = &t.height;
        let n = h.len();
        let len = |k: usize| (t.ranges[k].1 - t.ranges[k].0) as f64;
        let edge = |k: usize| -> f64 {
            // Boundary between blocks k and k + 1.
            if len(k) == 1.0 {
                h[k]
            } else if len(k + 1) == 1.0 {
                h[k + 1]
            } else {
                h[k] + (h[k + 1] - h[k]) * len(k) / (len(k) + len(k + 1))
            }
        };
        (0..n)
            .map(|k| {
                if len(k) == 1.0 {
                    return f.force_n(-h[k]);
                }
                let from = if k > 0 { edge(k - 1) } else { h[k] };
                let to = if k + 1 < n { edge(k) } else { h[k] };
                (0..SUBSTEPS)
                    .map(|j| f.force_n(-(from + (to - from) * (j as f64 + 0.5) / SUBSTEPS as f64)))
                    .sum::<f64>()
                    / SUBSTEPS as f64
            })
            .collect()
    }

    /// Standardised residuals of test `i` into `out` (load then pressure per point),
    /// with the friction block means given when they are known for these parameters.
    fn test_residuals(&self, p: &DVector<f64>, i: usize, out: &mut [f64], friction: Option<&[f64]>) {
        let t = &self.tests[i];
        let s = spring_of(p, self.ref_height_m);
        let charge = s.charge(p[SHARED + i], t.height[0]);
        let own;
        let friction = match friction {
            Some(f) => f,
            None => {
                own = self.friction(p, i);
                &own
            }
        };
        for k in 0..t.height.len() {
            let h = t.height[k];
            let v = s.volume_m3(h);
            if v.is_nan() || v <= 0.0 {
                out[2 * k] = 1e6;
                out[2 * k + 1] = 1e6;
                continue;
            }
            let pr = s.pressure_pa(charge, h);
            let load = pr * s.area_m2(h) + friction[k] - s.viscous_n_s_m * t.velocity[k];
            out[2 * k] = (load - t.load[k]) / self.sigma.0;
            out[2 * k + 1] = (pr - t.pressure[k]) / self.sigma.1;
        }
    }

    fn offsets(&self) -> Vec<usize> {
        let mut o = vec![0];
        for t in self.tests {
            o.push(o[o.len() - 1] + 2 * t.height.len());
        }
        o
    }

    fn all_residuals(&self, p: &DVector<f64>) -> DVector<f64> {
        let mut r = DVector::zeros(self.rows());
        let o = self.offsets();
        for i in 0..self.tests.len() {
            self.test_residuals(p, i, &mut r.as_mut_slice()[o[i]..o[i + 1]], None);
        }
        r
    }
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for Campaign<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, p: &DVector<f64>) {
        self.p.copy_from(p);
    }
    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }
    fn residuals(&self) -> Option<DVector<f64>> {
        Some(self.all_residuals(&self.p))
    }
    /// Central differences; a test's initial pressure moves only that test's rows.
    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let np = self.p.len();
        let o = self.offsets();
        let mut j = DMatrix::zeros(self.rows(), np);
        let mut plus = vec![0.0; self.rows()];
        let mut minus = vec![0.0; self.rows()];
        // The friction depends on two parameters only; reuse it for the other columns.
        let base: Vec<Vec<f64>> = (0..self.tests.len()).map(|i| self.friction(&self.p, i)).collect();
        for c in 0..np {
            let reuse = c != 6 && c != 7;
            let step = 1e-6 * self.p[c].abs().max(scale_floor(c));
            let (mut pp, mut pm) = (self.p.clone(), self.p.clone());
            pp[c] += step;
            pm[c] -= step;
            let tests: Vec<usize> = if c < SHARED { (0..self.tests.len()).collect() } else { vec![c - SHARED] };
            for i in tests {
                let f = reuse.then(|| base[i].as_slice());
                self.test_residuals(&pp, i, &mut plus[o[i]..o[i + 1]], f);
                self.test_residuals(&pm, i, &mut minus[o[i]..o[i + 1]], f);
                for r in o[i]..o[i + 1] {
                    j[(r, c)] = (plus[r] - minus[r]) / (2.0 * step);
                }
            }
        }
        Some(j)
    }
}

/// Typical magnitude of each parameter, for difference steps when it is near zero.
fn scale_floor(c: usize) -> f64 {
    match c {
        0..=3 => 1e-3,
        4 => 1e-3,
        5 => 1.0,
        6 => 10.0,
        7 => 1e-4,
        8 => 100.0,
        _ => 1e3,
    }
}

/// First guesses from the data: area from load/pressure, volume and exponent by a
/// scan of the volume with the exponent regressed per candidate, friction from the
/// load not explained by p·Ae.
fn initial_guess(tests: &[Reduced], ref_height_m: f64) -> Result<DVector<f64>> {
    let (mut hs, mut ae) = (Vec::new(), Vec::new());
    for t in tests {
        for k in 0..t.height.len() {
            if t.pressure[k] > 20e3 {
                hs.push(t.height[k]);
                ae.push(t.load[k] / t.pressure[k]);
            }
        }
    }
    if hs.len() < 8 {
        return Err(IdentifyError::NotFound {
            what: "air-spring fit",
            why: "fewer than 8 points with a gauge pressure above 20 kPa; is the pressure channel in Pa?".into(),
        });
    }
    let area = poly_fit(&hs, &ae, 3)?;
    // Re-centre the polynomial from the mean height to ref_height_m.
    let a: Vec<f64> = {
        let d = ref_height_m - area.x0;
        let c = &area.coefficients;
        vec![
            c[0] + d * (c[1] + d * (c[2] + d * c[3])),
            c[1] + d * (2.0 * c[2] + d * 3.0 * c[3]),
            c[2] + d * 3.0 * c[3],
            c[3],
        ]
    };
    let mut best = (f64::MAX, 0.02, 1.2);
    for step in 0..200 {
        let vref = 0.002 * 1.03f64.powi(step);
        let s = AirSpring {
            ref_height_m,
            area_m2: [a[0], a[1], a[2], a[3]],
            ref_volume_m3: vref,
            polytropic_n: 1.0,
            friction_max_n: 0.0,
            friction_x2_m: 1e-3,
            viscous_n_s_m: 0.0,
        };
        // ln p_abs = c_i − n ln V: one slope across tests, an intercept per test.
        let (mut sxy, mut sxx, mut ok) = (0.0, 0.0, true);
        let mut per_test = Vec::new();
        for t in tests {
            let lv: Vec<f64> =
                t.height.iter().map(|&h| s.volume_m3(h)).map(|v| if v > 0.0 { v.ln() } else { f64::NAN }).collect();
            if lv.iter().any(|v| v.is_nan()) {
                ok = false;
                break;
            }
            let lp: Vec<f64> = t.pressure.iter().map(|p| (p + crate::model::ATMOSPHERE_PA).max(1.0).ln()).collect();
            let (mx, my) = (mean(&lv), mean(&lp));
            for k in 0..lv.len() {
                sxy += (lv[k] - mx) * (lp[k] - my);
                sxx += (lv[k] - mx).powi(2);
            }
            per_test.push((lv, lp, mx, my));
        }
        if !ok || sxx == 0.0 {
            continue;
        }
        let n = -sxy / sxx;
        let ssr: f64 = per_test
            .iter()
            .map(|(lv, lp, mx, my)| (0..lv.len()).map(|k| (lp[k] - my + n * (lv[k] - mx)).powi(2)).sum::<f64>())
            .sum();
        if ssr < best.0 {
            best = (ssr, vref, n);
        }
    }
    let resid: Vec<f64> = tests
        .iter()
        .flat_map(|t| {
            (0..t.height.len()).map(|k| {
                let d = t.height[k] - ref_height_m;
                t.load[k] - t.pressure[k] * (a[0] + d * (a[1] + d * (a[2] + d * a[3])))
            })
        })
        .map(f64::abs)
        .collect();
    let mut p = vec![a[0], a[1], a[2], a[3], best.1, best.2.clamp(0.9, 1.6), mean(&resid).max(1.0), 1e-3, 0.0];
    p.extend(tests.iter().map(|t| t.pressure[0]));
    Ok(DVector::from_vec(p))
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (s, n) = x.fold((0.0, 0usize), |(s, n), v| (s + v * v, n + 1));
    (s / n.max(1) as f64).sqrt()
}

/// Joint physical fit of a campaign of rig tests (typically 3 pressures × 3 heights).
pub fn fit_physical(tests: &[RigTest], opts: FitOptions) -> Result<PhysicalFit> {
    if tests.is_empty() {
        return Err(IdentifyError::Empty { what: "air-spring fit (no tests)" });
    }
    for t in tests {
        t.check()?;
    }
    let reduced: Vec<Reduced> = tests.iter().map(|t| reduce(t, opts.points_per_test)).collect();
    let (problem, iterations) = solve(&reduced, &opts)?;
    let p = problem.p.clone();
    let r = problem.all_residuals(&p);
    let mut warnings = Vec::new();
    let cov = covariance(&problem, &r, &mut warnings);
    let se: Vec<f64> = (0..p.len()).map(|k| cov[(k, k)].max(0.0).sqrt()).collect();
    let mut parameters: Vec<Estimate> = NAMES
        .iter()
        .enumerate()
        .map(|(k, (name, unit))| Estimate {
            name: name.to_string(),
            unit,
            value: if k == 6 || k == 7 { p[k].abs() } else { p[k] },
            std_error: se[k],
        })
        .collect();
    parameters.extend(tests.iter().enumerate().map(|(i, t)| Estimate {
        name: format!("initial_pressure[{}]", t.name),
        unit: "Pa",
        value: p[SHARED + i],
        std_error: se[SHARED + i],
    }));
    let correlation = shared_correlation(&cov, &mut warnings);
    speed_warning(&reduced, &mut warnings);
    let tests_out = per_test(tests, &problem, &r, &opts, &mut warnings);
    Ok(PhysicalFit {
        spring: spring_of(&p, opts.ref_height_m),
        parameters,
        correlation,
        load_rms_n: rms(r.iter().step_by(2).copied()) * problem.sigma.0,
        pressure_rms_pa: rms(r.iter().skip(1).step_by(2).copied()) * problem.sigma.1,
        tests: tests_out,
        iterations,
        points: r.len() / 2,
        warnings,
    })
}

/// Levenberg–Marquardt in two passes: the first with nominal scales, the second with
/// the scales the residuals show, so the covariance reflects each channel's real
/// scatter. Returns the solved problem and the evaluations spent.
fn solve<'a>(reduced: &'a [Reduced], opts: &FitOptions) -> Result<(Campaign<'a>, usize)> {
    let p0 = initial_guess(reduced, opts.ref_height_m)?;
    let load_scale = rms(reduced.iter().flat_map(|t| t.load.iter().copied())).max(1.0) * 0.01;
    let pressure_scale = rms(reduced.iter().flat_map(|t| t.pressure.iter().copied())).max(1.0) * 0.01;
    let mut problem =
        Campaign { tests: reduced, ref_height_m: opts.ref_height_m, sigma: (load_scale, pressure_scale), p: p0 };
    let mut iterations = 0;
    for pass in 0..2 {
        let (solved, report) = LevenbergMarquardt::new().with_patience(200).minimize(problem);
        problem = solved;
        iterations += report.number_of_evaluations;
        if !report.termination.was_successful() {
            return Err(IdentifyError::NotFound {
                what: "air-spring fit",
                why: format!(
                    "the fit did not converge ({:?}); check units (m, N, Pa) and that each test moves",
                    report.termination
                ),
            });
        }
        let r = problem.all_residuals(&problem.p);
        let load_rms = rms(r.iter().step_by(2).copied()) * problem.sigma.0;
        let pressure_rms = rms(r.iter().skip(1).step_by(2).copied()) * problem.sigma.1;
        if pass == 0 {
            problem.sigma = (load_rms.max(1e-9), pressure_rms.max(1e-9));
        }
    }
    Ok((problem, iterations))
}

/// The parameters' covariance from the Jacobian at the solution (NaN, with a warning,
/// when the normal matrix is singular).
fn covariance(problem: &Campaign<'_>, r: &DVector<f64>, warnings: &mut Vec<String>) -> DMatrix<f64> {
    let n = problem.p.len();
    let j = problem.jacobian().expect("jacobian");
    let dof = (r.len() as f64 - n as f64).max(1.0);
    let s2 = r.norm_squared() / dof;
    match (j.transpose() * &j).try_inverse() {
        Some(c) => c * s2,
        None => {
            warnings.push("the parameters are not all identifiable from these tests (singular normal matrix)".into());
            DMatrix::from_element(n, n, f64::NAN)
        }
    }
}

/// Correlations of the shared parameters, with a warning for pairs the tests hardly
/// separate.
fn shared_correlation(cov: &DMatrix<f64>, warnings: &mut Vec<String>) -> Vec<Vec<f64>> {
    let correlation = (0..SHARED)
        .map(|a| (0..SHARED).map(|b| cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt()).collect())
        .collect::<Vec<Vec<f64>>>();
    for a in 0..SHARED {
        for b in a + 1..SHARED {
            let c: f64 = correlation[a][b];
            if c.abs() > 0.98 {
                warnings.push(format!(
                    "{} and {} are correlated ({c:.3}): these tests hardly separate them",
                    NAMES[a].0, NAMES[b].0
                ));
            }
        }
    }
    correlation
}

/// The viscous term is told apart from friction only by speed: both flip with the
/// direction of motion. Sweeps all at one speed leave it to the reversals alone.
fn speed_warning(reduced: &[Reduced], warnings: &mut Vec<String>) {
    let speeds: Vec<f64> = reduced
        .iter()
        .map(|t| {
            let mut v: Vec<f64> = t.velocity.iter().map(|v| v.abs()).collect();
            v.sort_by(f64::total_cmp);
            v[v.len() / 2]
        })
        .collect();
    let (vmin, vmax) = speeds.iter().fold((f64::MAX, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
    if vmax < 2.0 * vmin {
        warnings.push(format!(
            "every test ran at about the same speed ({:.1} to {:.1} mm/s): the viscous term is hardly separable \
             from friction and its value is not to be trusted; add sweeps at a second speed",
            vmin * 1e3,
            vmax * 1e3
        ));
    }
}

/// How each test agrees with the joint model; a test far worse than the median is
/// flagged (with three tests or more) and named in a warning.
fn per_test(
    tests: &[RigTest],
    problem: &Campaign<'_>,
    r: &DVector<f64>,
    opts: &FitOptions,
    warnings: &mut Vec<String>,
) -> Vec<TestResidual> {
    let o = problem.offsets();
    let per: Vec<(f64, f64, f64, usize)> = (0..tests.len())
        .map(|i| {
            let rs = &r.as_slice()[o[i]..o[i + 1]];
            let std = rms(rs.iter().copied());
            let outliers = rs.iter().filter(|v| v.abs() > opts.point_flag_sigma).count();
            (
                rms(rs.iter().step_by(2).copied()) * problem.sigma.0,
                rms(rs.iter().skip(1).step_by(2).copied()) * problem.sigma.1,
                std,
                outliers,
            )
        })
        .collect();
    let mut stds: Vec<f64> = per.iter().map(|p| p.2).collect();
    stds.sort_by(f64::total_cmp);
    let median = stds[stds.len() / 2];
    let out: Vec<TestResidual> = tests
        .iter()
        .zip(&per)
        .enumerate()
        .map(|(i, (t, &(l, pr, std, outliers)))| TestResidual {
            test: t.name.clone(),
            initial_pressure_pa: problem.p[SHARED + i],
            load_rms_n: l,
            pressure_rms_pa: pr,
            outlier_points: outliers,
            flagged: tests.len() >= 3 && std > opts.test_flag_ratio * median,
        })
        .collect();
    for t in out.iter().filter(|t| t.flagged) {
        warnings.push(format!(
            "test {} disagrees with the campaign's model (load r.m.s. {:.0} N, pressure r.m.s. {:.0} Pa): \
             check its sensors and set-up",
            t.test, t.load_rms_n, t.pressure_rms_pa
        ));
    }
    out
}
