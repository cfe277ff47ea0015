//! Air-spring identification from MTS rig tests: branches, hysteresis loops,
//! empirical fits, the joint physical fit of a campaign, the load-capacity table and
//! dynamic stiffness from sinusoidal tests.
//!
//! The physical model is [`crate::model::airspring::AirSpring`]; the joint fit
//! estimates its shared parameters (area polynomial, volume, polytropic exponent,
//! Berg friction, viscous term) and one initial pressure per test by
//! Levenberg–Marquardt on load and pressure residuals together, each scaled by its own
//! noise level. Long records are reduced to block means along the path first (at most
//! [`FitOptions::points_per_test`] per test), which keeps the branch order the friction
//! model needs and makes the fit independent of the sample count.

use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::{DMatrix, DVector, Dyn, Owned};

use crate::error::{IdentifyError, Result, check_finite, check_rate};
use crate::model::G_M_S2;
use crate::model::airspring::{AirSpring, Charge, central_difference};
use crate::natfreq::turning_points;

/// One rig test: height, load and gauge pressure sampled together.
#[derive(Debug, Clone, PartialEq)]
pub struct RigTest {
    pub name: String,
    pub rate_hz: f64,
    pub height_m: Vec<f64>,
    pub load_n: Vec<f64>,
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

/// Direction of a branch: loading compresses the spring (height falls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum BranchKind {
    Loading,
    Unloading,
}

/// A monotone stretch of a test between two turning points of the height.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Branch {
    pub kind: BranchKind,
    /// Sample range `[start, end]`.
    pub start: usize,
    pub end: usize,
    pub from_height_m: f64,
    pub to_height_m: f64,
}

/// Split a height history into loading and unloading branches. Turns smaller than
/// `1 %` of the height range (sensor noise) are not turns.
pub fn branches(height_m: &[f64]) -> Result<Vec<Branch>> {
    check_finite("branches", height_m)?;
    let (lo, hi) = height_m.iter().fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    let mut turns = vec![0];
    turns.extend(turning_points(height_m, 0.01 * (hi - lo)));
    turns.push(height_m.len() - 1);
    turns.dedup();
    Ok(turns
        .windows(2)
        .filter(|w| w[1] > w[0])
        .map(|w| {
            let (a, b) = (height_m[w[0]], height_m[w[1]]);
            Branch {
                kind: if b < a { BranchKind::Loading } else { BranchKind::Unloading },
                start: w[0],
                end: w[1],
                from_height_m: a,
                to_height_m: b,
            }
        })
        .collect())
}

/// Hysteresis loop: energy dissipated per cycle, J, as ∮ F dx with x the compression,
/// averaged over the whole cycles (a loading and an unloading branch) of the test.
/// Height and load must pair sample for sample.
fn check_pair(what: &'static str, height_m: &[f64], load_n: &[f64]) -> Result<()> {
    check_finite(what, load_n)?;
    if height_m.len() != load_n.len() {
        return Err(IdentifyError::LengthMismatch { what, left: height_m.len(), right: load_n.len() });
    }
    Ok(())
}

pub fn loop_area_j(height_m: &[f64], load_n: &[f64]) -> Result<Option<f64>> {
    check_pair("loop area", height_m, load_n)?;
    let b = branches(height_m)?;
    let work = |br: &Branch| -> f64 {
        (br.start..br.end).map(|i| 0.5 * (load_n[i] + load_n[i + 1]) * (height_m[i] - height_m[i + 1])).sum()
    };
    // Whole cycles run from a turn to the next turn of the same kind: leave out the
    // partial branches at the start and end of the record.
    let inner = if b.len() > 2 { &b[1..b.len() - 1] } else { &b[..0] };
    let whole: Vec<f64> = inner.chunks_exact(2).map(|w| work(&w[0]) + work(&w[1])).collect();
    Ok(if whole.is_empty() { None } else { Some(whole.iter().sum::<f64>() / whole.len() as f64) })
}

/// The backbone curve (mean of the loading and unloading branches) and the loop width,
/// on height bins of `bin_m`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Backbone {
    pub height_m: Vec<f64>,
    pub loading_n: Vec<f64>,
    pub unloading_n: Vec<f64>,
    pub backbone_n: Vec<f64>,
}

pub fn backbone(height_m: &[f64], load_n: &[f64], bin_m: f64) -> Result<Backbone> {
    check_pair("backbone", height_m, load_n)?;
    if !(bin_m.is_finite() && bin_m > 0.0) {
        return Err(IdentifyError::BadParameter {
            what: "backbone",
            name: "bin_m",
            value: bin_m,
            why: "it must be positive",
        });
    }
    let b = branches(height_m)?;
    let (lo, hi) = height_m.iter().fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    // Bounded before the cast: a wild height range must not overflow the bin count.
    let bins = ((hi - lo) / bin_m).floor().clamp(0.0, 99_999.0) as usize + 1;
    let mut acc = vec![[0.0f64; 4]; bins]; // sum loading, count, sum unloading, count
    for br in &b {
        for i in br.start..=br.end {
            let k = (((height_m[i] - lo) / bin_m) as usize).min(bins - 1);
            let o = if br.kind == BranchKind::Loading { 0 } else { 2 };
            acc[k][o] += load_n[i];
            acc[k][o + 1] += 1.0;
        }
    }
    let mut out = Backbone { height_m: vec![], loading_n: vec![], unloading_n: vec![], backbone_n: vec![] };
    for (k, a) in acc.iter().enumerate() {
        if a[1] > 0.0 && a[3] > 0.0 {
            let (l, u) = (a[0] / a[1], a[2] / a[3]);
            out.height_m.push(lo + (k as f64 + 0.5) * bin_m);
            out.loading_n.push(l);
            out.unloading_n.push(u);
            out.backbone_n.push(0.5 * (l + u));
        }
    }
    Ok(out)
}

/// A least-squares polynomial `y = Σ c_k (x − x0)^k`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PolyFit {
    pub x0: f64,
    pub coefficients: Vec<f64>,
    pub r_squared: f64,
    pub rms_residual: f64,
}

impl PolyFit {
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
    pub test: String,
    pub load: PolyFit,
    pub pressure: PolyFit,
    pub loop_area_j: Option<f64>,
    /// Loading and unloading branches and their mean on 1 mm height bins.
    pub backbone: Backbone,
}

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
    pub name: String,
    pub unit: &'static str,
    pub value: f64,
    pub std_error: f64,
}

/// How one test agrees with the joint model.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TestResidual {
    pub test: String,
    pub initial_pressure_pa: f64,
    pub load_rms_n: f64,
    pub pressure_rms_pa: f64,
    /// Points beyond `point_flag_sigma` standardised residuals.
    pub outlier_points: usize,
    pub flagged: bool,
}

/// The joint physical fit of a campaign.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PhysicalFit {
    pub spring: AirSpring,
    pub parameters: Vec<Estimate>,
    /// Correlation matrix of the shared parameters (same order as `parameters`).
    pub correlation: Vec<Vec<f64>>,
    pub tests: Vec<TestResidual>,
    pub load_rms_n: f64,
    pub pressure_rms_pa: f64,
    pub iterations: usize,
    pub points: usize,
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
    let p0 = initial_guess(&reduced, opts.ref_height_m)?;
    let load_scale = rms(reduced.iter().flat_map(|t| t.load.iter().copied())).max(1.0) * 0.01;
    let pressure_scale = rms(reduced.iter().flat_map(|t| t.pressure.iter().copied())).max(1.0) * 0.01;
    let mut problem =
        Campaign { tests: &reduced, ref_height_m: opts.ref_height_m, sigma: (load_scale, pressure_scale), p: p0 };
    let mut iterations = 0;
    // Pass 1 with nominal scales, pass 2 with the scales the residuals show, so the
    // covariance reflects each channel's real scatter.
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
    let p = problem.p.clone();
    let r = problem.all_residuals(&p);
    let j = problem.jacobian().expect("jacobian");
    let dof = (r.len() as f64 - p.len() as f64).max(1.0);
    let s2 = r.norm_squared() / dof;
    let mut warnings = Vec::new();
    let cov = match (j.transpose() * &j).try_inverse() {
        Some(c) => c * s2,
        None => {
            warnings.push("the parameters are not all identifiable from these tests (singular normal matrix)".into());
            DMatrix::from_element(p.len(), p.len(), f64::NAN)
        }
    };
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
    // The viscous term is told apart from friction only by speed: both flip with the
    // direction of motion. Sweeps all at one speed leave it to the reversals alone.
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
    // Per-test agreement.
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
    let tests_out: Vec<TestResidual> = tests
        .iter()
        .zip(&per)
        .enumerate()
        .map(|(i, (t, &(l, pr, std, outliers)))| TestResidual {
            test: t.name.clone(),
            initial_pressure_pa: p[SHARED + i],
            load_rms_n: l,
            pressure_rms_pa: pr,
            outlier_points: outliers,
            flagged: tests.len() >= 3 && std > opts.test_flag_ratio * median,
        })
        .collect();
    for t in tests_out.iter().filter(|t| t.flagged) {
        warnings.push(format!(
            "test {} disagrees with the campaign's model (load r.m.s. {:.0} N, pressure r.m.s. {:.0} Pa): \
             check its sensors and set-up",
            t.test, t.load_rms_n, t.pressure_rms_pa
        ));
    }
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

/// One row of a load table: height, gauge pressure at that height, load.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LoadPoint {
    pub height_m: f64,
    pub pressure_pa: f64,
    pub load_n: f64,
}

/// The effective area fitted to a load table alone (like Table 1 of Cai & Gu), with
/// the rows that disagree flagged.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TableFit {
    /// `Ae(h) = Σ a_k (h − ref)^k`, m².
    pub area: PolyFit,
    pub area_std_error: Vec<f64>,
    /// Relative residual of each row's load, in input order.
    pub relative_residuals: Vec<f64>,
    /// Rows whose residual is beyond 3.5 robust standard deviations (median absolute
    /// deviation), refitted without them.
    pub flagged_rows: Vec<usize>,
}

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
    pub heights_m: Vec<f64>,
    pub pressures_pa: Vec<f64>,
    pub load_kg: Vec<Vec<f64>>,
    pub stiffness_n_m: Vec<Vec<f64>>,
    pub natural_freq_hz: Vec<Vec<f64>>,
}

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

/// Dynamic stiffness from a sinusoidal test (ISO 10846-1 style): first harmonics of
/// force and displacement over whole cycles.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct DynamicStiffness {
    pub freq_hz: f64,
    /// Displacement amplitude of the first harmonic, m.
    pub amplitude_m: f64,
    /// |K*| = |F1| / |X1|, N/m.
    pub magnitude_n_m: f64,
    /// arg F1 − arg X1, rad.
    pub loss_angle_rad: f64,
    /// tan of the loss angle.
    pub loss_factor: f64,
    pub cycles: usize,
}

/// `compression_m` is the displacement into the spring (compression positive) and
/// `load_n` the force, both at `rate_hz`; the test frequency is `freq_hz`. The first
/// `skip_cycles` whole cycles (start-up) are left out.
pub fn dynamic_stiffness(
    compression_m: &[f64],
    load_n: &[f64],
    rate_hz: f64,
    freq_hz: f64,
    skip_cycles: usize,
) -> Result<DynamicStiffness> {
    check_finite("dynamic stiffness displacement", compression_m)?;
    check_finite("dynamic stiffness load", load_n)?;
    check_rate("dynamic stiffness", rate_hz)?;
    if compression_m.len() != load_n.len() {
        return Err(IdentifyError::LengthMismatch {
            what: "dynamic stiffness",
            left: compression_m.len(),
            right: load_n.len(),
        });
    }
    if !(freq_hz > 0.0 && freq_hz < rate_hz / 2.0) {
        return Err(IdentifyError::BadParameter {
            what: "dynamic stiffness",
            name: "freq_hz",
            value: freq_hz,
            why: "it must be positive and below half the sample rate",
        });
    }
    let per_cycle = rate_hz / freq_hz;
    let total = (compression_m.len() as f64 / per_cycle).floor() as usize;
    if total <= skip_cycles {
        return Err(IdentifyError::TooShort {
            what: "dynamic stiffness",
            samples: compression_m.len(),
            rate_hz,
            seconds: compression_m.len() as f64 / rate_hz,
            needed_s: (skip_cycles + 1) as f64 / freq_hz,
        });
    }
    let cycles = total - skip_cycles;
    let start = (skip_cycles as f64 * per_cycle).round() as usize;
    let end = ((total as f64) * per_cycle).round() as usize;
    let harmonic = |x: &[f64]| -> num_complex::Complex64 {
        // Least squares of x = m + a cos + b sin over the window; X1 = a − j b.
        let w = 2.0 * std::f64::consts::PI * freq_hz / rate_hz;
        let a = DMatrix::from_fn(end - start, 3, |i, k| {
            let ph = w * (start + i) as f64;
            [1.0, ph.cos(), ph.sin()][k]
        });
        let y = DVector::from_column_slice(&x[start..end]);
        let c = a.svd(true, true).solve(&y, 1e-12).unwrap_or_else(|_| DVector::zeros(3));
        num_complex::Complex64::new(c[1], -c[2])
    };
    let (x1, f1) = (harmonic(compression_m), harmonic(load_n));
    let k = f1 / x1;
    Ok(DynamicStiffness {
        freq_hz,
        amplitude_m: x1.norm(),
        magnitude_n_m: k.norm(),
        loss_angle_rad: k.arg(),
        loss_factor: k.arg().tan(),
        cycles,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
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

    /// Table 1 of Cai & Gu alone: the area fit flags exactly the one row that breaks the
    /// table's trend (240 mm, 0.5 MPa, 1350 kg), and the capacity table computed from the
    /// fit reproduces the other rows within 10 %.
    #[test]
    fn table_one_fit() {
        let table = crate::testdata::table_one();
        let pressures = [0.3e6, 0.5e6, 0.8e6];
        let rows: Vec<LoadPoint> = table
            .iter()
            .flat_map(|(h, loads)| {
                pressures.iter().zip(loads).map(|(&p, &kg)| LoadPoint {
                    height_m: *h,
                    pressure_pa: p,
                    load_n: kg * G_M_S2,
                })
            })
            .collect();
        let fit = fit_table(&rows, 3).unwrap();
        assert_eq!(fit.flagged_rows, vec![10], "{:?}", fit.relative_residuals);
        let heights: Vec<f64> = table.iter().map(|r| r.0).collect();
        let cap = load_capacity_kg(|h| fit.area.eval(h), &heights, &pressures);
        for (i, (_, loads)) in table.iter().enumerate() {
            for j in 0..3 {
                if i * 3 + j == 10 {
                    continue;
                }
                assert!(
                    (cap[i][j] / loads[j] - 1.0).abs() < 0.1,
                    "{} m, {} Pa: {:.0} vs {}",
                    heights[i],
                    pressures[j],
                    cap[i][j],
                    loads[j]
                );
            }
        }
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
