//! Durability: rainflow counting (ASTM E1049-85), Palmgren-Miner damage with a Basquin
//! S-N curve, damage-equivalent loads, and the range-mean, from-to and level-crossing
//! counts. Everything streams: [`Reversals`] turns samples into turning points and
//! [`Rainflow`] turning points into cycles as they arrive, holding only the residue
//! (the turning points not yet closed), so an eight-hour load channel costs its
//! residue, not its length.
//!
//! Conventions: a cycle's *range* is `|to − from|` (peak to valley), its *mean*
//! `(from + to) / 2`; the S-N curve is in ranges, `N(S) = C · S^(−m)`, so the damage of
//! `n` cycles of range `S` is `n · S^m / C` and the damage-equivalent range for `N_eq`
//! cycles is `(Σ n_i S_i^m / N_eq)^(1/m)` (`C` cancels).

use serde::{Deserialize, Serialize};

use crate::error::{IdentifyError, Result, check_finite};

/// Turning points of a signal, as it arrives: the first sample, every local peak and
/// valley (a plateau counts once), and at [`Reversals::finish`] the last sample.
#[derive(Debug, Clone, Default)]
pub struct Reversals {
    started: bool,
    /// The extreme of the current run, and its sample index.
    candidate: (f64, u64),
    /// +1 rising, −1 falling, 0 not known yet.
    direction: i8,
    index: u64,
}

impl Reversals {
    /// A detector with no samples yet.
    pub fn new() -> Reversals {
        Reversals::default()
    }

    /// One sample; `out(value, index)` gets each turning point it completes.
    #[inline]
    pub fn push(&mut self, x: f64, out: &mut impl FnMut(f64, u64)) {
        let i = self.index;
        self.index += 1;
        if !self.started {
            self.started = true;
            out(x, i);
            self.candidate = (x, i);
            return;
        }
        let (c, _) = self.candidate;
        match self.direction {
            0 => {
                if x != c {
                    self.direction = if x > c { 1 } else { -1 };
                    self.candidate = (x, i);
                }
            }
            1 if x >= c => {
                if x > c {
                    self.candidate = (x, i);
                }
            }
            -1 if x <= c => {
                if x < c {
                    self.candidate = (x, i);
                }
            }
            _ => {
                out(c, self.candidate.1);
                self.direction = -self.direction;
                self.candidate = (x, i);
            }
        }
    }

    /// The last turning point (the end of the last run), if the signal moved.
    pub fn finish(self, out: &mut impl FnMut(f64, u64)) {
        if self.direction != 0 {
            out(self.candidate.0, self.candidate.1);
        }
    }
}

/// How cycles are taken from the turning points.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Method {
    /// ASTM E1049-85 §5.4.4: three points at a time, the range that holds the starting
    /// point counted as a half cycle (the `rainflow` package's method).
    #[default]
    Astm,
    /// Four points at a time: the inner range is a cycle when neither neighbour is
    /// smaller (fatpack's method); the start is never special.
    FourPoint,
}

/// What is done with the residue, the turning points no cycle closed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
#[cfg_attr(feature = "clap", derive(clap::ValueEnum))]
pub enum Residue {
    /// Each of its ranges counts as a half cycle (ASTM E1049-85).
    #[default]
    HalfCycles,
    /// The record is taken as repeated: the residue followed by itself is counted four
    /// points at a time, which closes it into whole cycles (for a block played over and
    /// over on a rig).
    Repeat,
}

/// One counted cycle (or half cycle).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Cycle {
    /// The turning point it starts from.
    pub from: f64,
    /// The turning point it goes to.
    pub to: f64,
    /// 1 for a whole cycle, 0.5 for a half.
    pub count: f64,
    /// Sample index of the turning point that closed it (the later of its two).
    pub end_index: u64,
}

impl Cycle {
    /// Peak to valley.
    pub fn range(&self) -> f64 {
        (self.to - self.from).abs()
    }

    /// Midway.
    pub fn mean(&self) -> f64 {
        0.5 * (self.from + self.to)
    }
}

/// Rainflow counting of turning points as they arrive.
#[derive(Debug, Clone)]
pub struct Rainflow {
    method: Method,
    stack: Vec<(f64, u64)>,
    /// The most the stack held: the memory a count needs.
    pub max_residue: usize,
}

impl Rainflow {
    /// A counter with nothing counted.
    pub fn new(method: Method) -> Rainflow {
        Rainflow { method, stack: Vec::new(), max_residue: 0 }
    }

    /// One turning point; `out` gets every cycle it closes.
    pub fn push(&mut self, value: f64, index: u64, out: &mut impl FnMut(Cycle)) {
        self.stack.push((value, index));
        self.max_residue = self.max_residue.max(self.stack.len());
        match self.method {
            Method::Astm => self.close_three(out),
            Method::FourPoint => close_four(&mut self.stack, out),
        }
    }

    fn close_three(&mut self, out: &mut impl FnMut(Cycle)) {
        let s = &mut self.stack;
        while s.len() >= 3 {
            let n = s.len();
            let x = (s[n - 1].0 - s[n - 2].0).abs();
            let y = (s[n - 2].0 - s[n - 3].0).abs();
            if x < y {
                break;
            }
            if n == 3 {
                // Y holds the starting point: half a cycle, and the start moves on.
                out(Cycle { from: s[0].0, to: s[1].0, count: 0.5, end_index: s[1].1 });
                s.remove(0);
            } else {
                out(Cycle { from: s[n - 3].0, to: s[n - 2].0, count: 1.0, end_index: s[n - 2].1 });
                let last = s[n - 1];
                s.truncate(n - 3);
                s.push(last);
            }
        }
    }

    /// The turning points not closed yet.
    pub fn residue(&self) -> impl Iterator<Item = f64> + '_ {
        self.stack.iter().map(|p| p.0)
    }

    /// Count the residue as `residue` says; `out` gets its cycles.
    pub fn finish(self, residue: Residue, out: &mut impl FnMut(Cycle)) {
        let s = self.stack;
        match residue {
            Residue::HalfCycles => {
                for w in s.windows(2) {
                    out(Cycle { from: w[0].0, to: w[1].0, count: 0.5, end_index: w[1].1 });
                }
            }
            Residue::Repeat => {
                // The residue, then itself again, through the turning-point detector
                // (the seam may join two runs), counted four points at a time: what
                // closes is the repeated record's share. The end index of a cycle
                // closed in the second copy is where its points are in the first.
                let mut rev = Reversals::new();
                let mut points: Vec<(f64, u64)> = Vec::with_capacity(2 * s.len());
                let n = s.len() as u64;
                for p in s.iter().chain(s.iter()) {
                    rev.push(p.0, &mut |v, i| points.push((v, i)));
                }
                rev.finish(&mut |v, i| points.push((v, i)));
                let mut stack = Vec::new();
                for (v, i) in points {
                    let at = s[(i % n.max(1)) as usize].1;
                    stack.push((v, at));
                    close_four(&mut stack, out);
                }
            }
        }
    }
}

/// Four-point closing: while the inner range of the last four is no larger than
/// either neighbour, it is a cycle and its two points go.
fn close_four(s: &mut Vec<(f64, u64)>, out: &mut impl FnMut(Cycle)) {
    while s.len() >= 4 {
        let n = s.len();
        let (a, b, c, d) = (s[n - 4].0, s[n - 3].0, s[n - 2].0, s[n - 1].0);
        let inner = (c - b).abs();
        if inner <= (b - a).abs() && inner <= (d - c).abs() {
            out(Cycle { from: b, to: c, count: 1.0, end_index: s[n - 2].1.max(s[n - 3].1) });
            let last = s[n - 1];
            s.truncate(n - 3);
            s.push(last);
        } else {
            break;
        }
    }
}

/// Every cycle of a whole signal (see [`Rainflow`] for one that streams).
pub fn cycles(x: &[f64], method: Method, residue: Residue) -> Result<Vec<Cycle>> {
    check_finite("rainflow", x)?;
    let mut out = Vec::new();
    let mut rf = Rainflow::new(method);
    let mut rev = Reversals::new();
    for &v in x {
        rev.push(v, &mut |p, i| rf.push(p, i, &mut |c| out.push(c)));
    }
    rev.finish(&mut |p, i| rf.push(p, i, &mut |c| out.push(c)));
    rf.finish(residue, &mut |c| out.push(c));
    Ok(out)
}

/// A Basquin S-N curve in ranges: `N(S) = C · S^(−m)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SnCurve {
    /// The slope `m` (3 for welds, 5 for many steels and rubbers, 10 or more for
    /// composites).
    pub slope_m: f64,
    /// The intercept `C`: cycles to failure at a range of 1 (in the signal's unit).
    pub intercept: f64,
}

impl SnCurve {
    /// The curve through one point: `cycles` to failure at `range`.
    pub fn through(slope_m: f64, range: f64, cycles: f64) -> Result<SnCurve> {
        let bad = |name, value, why| IdentifyError::BadParameter { what: "S-N curve", name, value, why };
        if !(slope_m.is_finite() && slope_m > 0.0) {
            return Err(bad("slope_m", slope_m, "the slope must be a positive number"));
        }
        if !(range.is_finite() && range > 0.0) {
            return Err(bad("reference range", range, "a range to failure must be positive"));
        }
        if !(cycles.is_finite() && cycles > 0.0) {
            return Err(bad("reference cycles", cycles, "cycles to failure must be positive"));
        }
        Ok(SnCurve { slope_m, intercept: cycles * range.powf(slope_m) })
    }

    /// Cycles to failure at a range.
    pub fn cycles_to_failure(&self, range: f64) -> f64 {
        self.intercept * range.powf(-self.slope_m)
    }
}

/// An S-N curve given as points (a supplier's or a standard's table): cycles to
/// failure at each range, interpolated linearly in log S against log N, and beyond the
/// first and last points extended with the end segments' slopes (an endurance limit is
/// a last point far out, such as 1e12 cycles just below the limit's range).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SnTable {
    /// (range, cycles to failure), ranges ascending and cycles descending.
    pub points: Vec<(f64, f64)>,
}

impl SnTable {
    /// The table of `points` (range, cycles), in any order: at least two, each
    /// positive and finite, no range twice, fewer cycles at a larger range.
    pub fn new(mut points: Vec<(f64, f64)>) -> Result<SnTable> {
        let bad = |name, value, why| IdentifyError::BadParameter { what: "S-N table", name, value, why };
        if points.len() < 2 {
            return Err(bad("points", points.len() as f64, "an S-N table needs at least two (range, cycles) points"));
        }
        for &(s, n) in &points {
            if !(s.is_finite() && s > 0.0) {
                return Err(bad("range", s, "every range must be a positive number"));
            }
            if !(n.is_finite() && n > 0.0) {
                return Err(bad("cycles", n, "every number of cycles must be positive"));
            }
        }
        points.sort_by(|a, b| a.0.total_cmp(&b.0));
        for w in points.windows(2) {
            if w[1].0 == w[0].0 {
                return Err(bad("range", w[0].0, "a range is given twice"));
            }
            if w[1].1 >= w[0].1 {
                return Err(bad(
                    "cycles",
                    w[1].1,
                    "a larger range must fail in fewer cycles (the cycles must fall as the range grows)",
                ));
            }
        }
        Ok(SnTable { points })
    }

    /// Cycles to failure at `range` (infinite at a range of zero).
    pub fn cycles_to_failure(&self, range: f64) -> f64 {
        if range <= 0.0 {
            return f64::INFINITY;
        }
        let p = &self.points;
        let k = p.partition_point(|(s, _)| *s < range).clamp(1, p.len() - 1);
        let ((s0, n0), (s1, n1)) = (p[k - 1], p[k]);
        let u = (range.ln() - s0.ln()) / (s1.ln() - s0.ln());
        (n0.ln() + u * (n1.ln() - n0.ln())).exp()
    }
}

/// Damage and equivalent range accumulated over cycles, as they are counted.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct DamageSum {
    /// Σ n_i · S_i^m.
    pub sum_n_s_m: f64,
    /// Σ n_i.
    pub cycles: f64,
    /// The largest range.
    pub max_range: f64,
}

impl DamageSum {
    /// Add a cycle, for slope `m`; returns its `n·S^m`.
    #[inline]
    pub fn add(&mut self, c: &Cycle, slope_m: f64) -> f64 {
        let r = c.range();
        let d = c.count * r.powf(slope_m);
        self.sum_n_s_m += d;
        self.cycles += c.count;
        self.max_range = self.max_range.max(r);
        d
    }

    /// Palmgren-Miner damage on `curve` (1 is failure).
    pub fn damage(&self, curve: &SnCurve) -> f64 {
        self.sum_n_s_m / curve.intercept
    }

    /// The range that, repeated `n_eq` times, does the same damage (slope `m`).
    pub fn equivalent_range(&self, slope_m: f64, n_eq: f64) -> f64 {
        (self.sum_n_s_m / n_eq).powf(1.0 / slope_m)
    }
}

/// Counts binned by range and mean, by from and to, and level crossings, for a
/// signal whose values lie in `[low, high]`: bins of equal width across it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Matrices {
    /// Bin edges of the levels (from, to, mean, crossings), `bins + 1` of them.
    pub level_edges: Vec<f64>,
    /// Bin edges of the ranges, from 0 to `high − low`.
    pub range_edges: Vec<f64>,
    /// `range_mean[i][j]`: cycles of range bin `i` and mean bin `j`.
    pub range_mean: Vec<Vec<f64>>,
    /// `from_to[i][j]`: cycles from level bin `i` to level bin `j` (half cycles each
    /// way for a whole one).
    pub from_to: Vec<Vec<f64>>,
    /// Upward crossings of each inner level edge (`level_edges[1..bins]`), counted
    /// from the cycles: a cycle crosses every level between its two turning points
    /// once upwards.
    pub crossings: Vec<f64>,
    /// Time spent in each level bin, s (from the samples: [`Matrices::add_sample`]).
    pub time_at_level_s: Vec<f64>,
}

impl Matrices {
    /// Empty counts of `bins` bins over `[low, high]`.
    pub fn new(low: f64, high: f64, bins: usize) -> Result<Matrices> {
        if !(low.is_finite() && high.is_finite() && high > low) {
            return Err(IdentifyError::BadParameter {
                what: "rainflow matrix",
                name: "level span",
                value: high - low,
                why: "the signal must move (its largest value above its smallest)",
            });
        }
        if bins == 0 || bins > 1024 {
            return Err(IdentifyError::BadParameter {
                what: "rainflow matrix",
                name: "bins",
                value: bins as f64,
                why: "1 to 1024 bins",
            });
        }
        let edges = |a: f64, b: f64| (0..=bins).map(|k| a + (b - a) * k as f64 / bins as f64).collect::<Vec<_>>();
        Ok(Matrices {
            level_edges: edges(low, high),
            range_edges: edges(0.0, high - low),
            range_mean: vec![vec![0.0; bins]; bins],
            from_to: vec![vec![0.0; bins]; bins],
            crossings: vec![0.0; bins.saturating_sub(1)],
            time_at_level_s: vec![0.0; bins],
        })
    }

    fn bin(edges: &[f64], v: f64) -> usize {
        let n = edges.len() - 1;
        let f = (v - edges[0]) / (edges[n] - edges[0]) * n as f64;
        (f.floor().max(0.0) as usize).min(n - 1)
    }

    /// A sample that lasts `dt_s`, for the time at level.
    #[inline]
    pub fn add_sample(&mut self, v: f64, dt_s: f64) {
        let k = Self::bin(&self.level_edges, v);
        self.time_at_level_s[k] += dt_s;
    }

    /// Add a cycle.
    pub fn add(&mut self, c: &Cycle) {
        let (r, m) = (Self::bin(&self.range_edges, c.range()), Self::bin(&self.level_edges, c.mean()));
        self.range_mean[r][m] += c.count;
        let (f, t) = (Self::bin(&self.level_edges, c.from), Self::bin(&self.level_edges, c.to));
        if c.count >= 1.0 {
            self.from_to[f][t] += 0.5 * c.count;
            self.from_to[t][f] += 0.5 * c.count;
        } else {
            self.from_to[f][t] += c.count;
        }
        // A whole cycle goes up through each level between its points once; a half
        // cycle does when it rises.
        let (lo, hi) = (c.from.min(c.to), c.from.max(c.to));
        let up = if c.count >= 1.0 {
            c.count
        } else if c.to > c.from {
            2.0 * c.count
        } else {
            0.0
        };
        if up > 0.0 {
            for (k, e) in self.level_edges[1..self.level_edges.len() - 1].iter().enumerate() {
                if lo < *e && *e <= hi {
                    self.crossings[k] += up;
                }
            }
        }
    }
}

/// Fatigue damage from a one-sided PSD of a stationary Gaussian load, by three
/// spectral methods, as pseudo-damage per second on the same S-N curve in ranges as
/// the rainflow count (`C = 1`, slope `m`): multiplied by the record's length it is
/// comparable with [`DamageSum::sum_n_s_m`].
///
/// Moments are `m_i = ∫ (2πf)^i G(f) df` by the trapezoid rule over the PSD's own
/// frequencies; `ν₀ = √(m₂/m₀) / 2π` (mean upward zero crossings, Hz), `ν_p = √(m₄/m₂)
/// / 2π` (peaks, Hz), `α₁ = m₁/√(m₀m₂)`, `α₂ = m₂/√(m₀m₄)`. In amplitudes `s` (ranges
/// `S = 2s`, so a range curve `C·S^−m` is `C·2^−m·s^−m`):
/// - narrow band (Rayleigh peaks): `ν₀ (√(2m₀))^m Γ(1 + m/2)`;
/// - Dirlik (1985), the empirical mixture of an exponential and two Rayleigh densities;
/// - Tovo-Benasciutti (2005): `b·NB + (1 − b)·α₂^(m−1)·NB` with Benasciutti and Tovo's
///   weight `b` of `α₁`, `α₂`.
///
/// The formulas as in Zorman, Slavič and Boltežar, *Vibration fatigue by spectral
/// methods — a review with open-source support*, MSSP 2023 (FLife's).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SpectralDamage {
    /// Spectral moments m₀, m₁, m₂, m₄ (angular frequency).
    pub moments: [f64; 4],
    /// Mean upward zero-crossing rate, Hz.
    pub zero_crossings_hz: f64,
    /// Mean peak rate, Hz.
    pub peaks_hz: f64,
    /// Bandwidth parameters α₁, α₂ (1 for a narrow band).
    pub alpha1: f64,
    /// See `alpha1`.
    pub alpha2: f64,
    /// Pseudo-damage per second, narrow band.
    pub narrow_band: f64,
    /// Pseudo-damage per second, Dirlik.
    pub dirlik: f64,
    /// Pseudo-damage per second, Tovo-Benasciutti.
    pub tovo_benasciutti: f64,
}

/// [`SpectralDamage`] of a one-sided PSD (`freq_hz` ascending, `density` in unit²/Hz)
/// for S-N slope `slope_m`.
pub fn spectral_damage(freq_hz: &[f64], density: &[f64], slope_m: f64) -> Result<SpectralDamage> {
    check_finite("spectral fatigue PSD", density)?;
    check_finite("spectral fatigue frequencies", freq_hz)?;
    if freq_hz.len() != density.len() {
        return Err(IdentifyError::LengthMismatch {
            what: "spectral fatigue",
            left: freq_hz.len(),
            right: density.len(),
        });
    }
    if !(slope_m.is_finite() && slope_m > 0.0) {
        return Err(IdentifyError::BadParameter {
            what: "spectral fatigue",
            name: "slope_m",
            value: slope_m,
            why: "the slope must be a positive number",
        });
    }
    let moment = |i: i32| {
        let w = |k: usize| (2.0 * std::f64::consts::PI * freq_hz[k]).powi(i) * density[k];
        (1..freq_hz.len()).map(|k| 0.5 * (w(k) + w(k - 1)) * (freq_hz[k] - freq_hz[k - 1])).sum::<f64>()
    };
    let (m0, m1, m2, m4) = (moment(0), moment(1), moment(2), moment(4));
    if !(m0 > 0.0 && m2 > 0.0 && m4 > 0.0) {
        return Err(IdentifyError::NotFound {
            what: "spectral fatigue",
            why: "the PSD holds no power (its moments are zero): a signal that does not move".into(),
        });
    }
    let two_pi = 2.0 * std::f64::consts::PI;
    let nu0 = (m2 / m0).sqrt() / two_pi;
    let nup = (m4 / m2).sqrt() / two_pi;
    let alpha1 = m1 / (m0 * m2).sqrt();
    let alpha2 = m2 / (m0 * m4).sqrt();
    let k = slope_m;
    let gamma = libm::tgamma;
    // Amplitude damage rates for C = 1, then × 2^m for ranges.
    let nb = nu0 * (2.0 * m0).sqrt().powf(k) * gamma(1.0 + k / 2.0);
    let xm = (m1 / m0) * (m2 / m4).sqrt();
    let g1 = 2.0 * (xm - alpha2 * alpha2) / (1.0 + alpha2 * alpha2);
    let r = (alpha2 - xm - g1 * g1) / (1.0 - alpha2 - g1 + g1 * g1);
    let g2 = (1.0 - alpha2 - g1 + g1 * g1) / (1.0 - r);
    let g3 = 1.0 - g1 - g2;
    let q = 1.25 * (alpha2 - g3 - g2 * r) / g1;
    let dirlik = nup
        * m0.sqrt().powf(k)
        * (g1 * q.powf(k) * gamma(1.0 + k) + 2f64.sqrt().powf(k) * gamma(1.0 + k / 2.0) * (g2 * r.abs().powf(k) + g3));
    let b = (alpha1 - alpha2)
        * (1.112 * (1.0 + alpha1 * alpha2 - (alpha1 + alpha2)) * (2.11 * alpha2).exp() + (alpha1 - alpha2))
        / ((alpha2 - 1.0) * (alpha2 - 1.0));
    let tb = nb * (b + (1.0 - b) * alpha2.powf(k - 1.0));
    let ranges = 2f64.powf(k);
    Ok(SpectralDamage {
        moments: [m0, m1, m2, m4],
        zero_crossings_hz: nu0,
        peaks_hz: nup,
        alpha1,
        alpha2,
        narrow_band: nb * ranges,
        dirlik: dirlik * ranges,
        tovo_benasciutti: tb * ranges,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn counts(c: &[Cycle]) -> Vec<(f64, f64)> {
        let mut by: Vec<(f64, f64)> = Vec::new();
        for x in c {
            match by.iter_mut().find(|(r, _)| *r == x.range()) {
                Some(e) => e.1 += x.count,
                None => by.push((x.range(), x.count)),
            }
        }
        by.sort_by(|a, b| a.0.total_cmp(&b.0));
        by
    }

    /// ASTM E1049-85 §5.4.4, Fig. 6: the load sequence −2, 1, −3, 5, −1, 3, −4, 4,
    /// −2 counts as ranges 3 (½), 4 (1½), 6 (½), 8 (1) and 9 (½) (its Table 4).
    #[test]
    fn the_astm_example_counts_as_the_standard_does() {
        let x = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let c = cycles(&x, Method::Astm, Residue::HalfCycles).unwrap();
        assert_eq!(counts(&c), [(3.0, 0.5), (4.0, 1.5), (6.0, 0.5), (8.0, 1.0), (9.0, 0.5)]);
        // The same with samples between the turning points and a plateau.
        let dense = [-2.0, -0.5, 1.0, 1.0, -3.0, 0.0, 5.0, -1.0, 1.0, 3.0, -4.0, 4.0, 1.0, -2.0];
        assert_eq!(counts(&cycles(&dense, Method::Astm, Residue::HalfCycles).unwrap()), counts(&c));
        // Four points at a time: −1→3 is the one cycle that closes; the residue
        // −2, 1, −3, 5, −4, 4, −2 has six ranges, half cycles each, or closed by
        // repetition (by hand: −2→1, 4→−3, then −4→5) into three whole ones.
        let four = cycles(&x, Method::FourPoint, Residue::HalfCycles).unwrap();
        assert_eq!(four.iter().filter(|c| c.count == 1.0).count(), 1);
        assert_eq!(four.iter().map(|c| c.count).sum::<f64>(), 1.0 + 3.0);
        let repeated = cycles(&x, Method::FourPoint, Residue::Repeat).unwrap();
        assert!(repeated.iter().all(|c| c.count == 1.0));
        assert_eq!(counts(&repeated), [(3.0, 1.0), (4.0, 1.0), (7.0, 1.0), (9.0, 1.0)], "{repeated:?}");
    }

    #[test]
    fn damage_and_the_equivalent_range_follow_miner_and_basquin() {
        let curve = SnCurve::through(5.0, 100.0, 2e6).unwrap();
        assert!((curve.cycles_to_failure(100.0) - 2e6).abs() < 1e-3);
        assert!((curve.cycles_to_failure(50.0) - 2e6 * 32.0).abs() < 1e-3);
        let mut d = DamageSum::default();
        for (range, n) in [(100.0, 1e5), (50.0, 3.2e6)] {
            for _ in 0..10 {
                d.add(&Cycle { from: 0.0, to: range, count: n / 10.0, end_index: 0 }, 5.0);
            }
        }
        // 1e5 / 2e6 + 3.2e6 / 6.4e7 = 0.05 + 0.05.
        assert!((d.damage(&curve) - 0.1).abs() < 1e-12);
        // The range that, 2e5 times, does 0.1: 100 (as 2e5 / 2e6 = 0.1).
        assert!((d.equivalent_range(5.0, 2e5) - 100.0).abs() < 1e-9);
        assert!(SnCurve::through(0.0, 1.0, 1.0).is_err());
    }

    #[test]
    fn an_sn_table_of_a_basquin_curve_is_that_curve_and_extends_its_ends() {
        // Points on N = 2e6·(100/S)^5, given out of order: between and beyond them the
        // table is the curve itself (a straight line in log-log).
        let curve = SnCurve::through(5.0, 100.0, 2e6).unwrap();
        let pts = [400.0, 50.0, 100.0, 200.0].map(|s| (s, curve.cycles_to_failure(s))).to_vec();
        let t = SnTable::new(pts).unwrap();
        for s in [10.0, 50.0, 73.0, 100.0, 150.0, 399.0, 1000.0] {
            let (a, b) = (t.cycles_to_failure(s), curve.cycles_to_failure(s));
            assert!((a / b - 1.0).abs() < 1e-12, "{s}: {a} against {b}");
        }
        // A knee: slope 3 above 100, slope 5 below; half-way (in log) between 100 and
        // 50 the cycles are 2e6 · 2^(5/2).
        let t = SnTable::new(vec![(200.0, 2.5e5), (100.0, 2e6), (50.0, 6.4e7)]).unwrap();
        assert!((t.cycles_to_failure(200.0) - 2.5e5).abs() < 1e-6);
        assert!((t.cycles_to_failure(50f64.sqrt() * 10.0) / (2e6 * 2f64.powf(2.5)) - 1.0).abs() < 1e-12);
        assert_eq!(t.cycles_to_failure(0.0), f64::INFINITY);
        // Tables that cannot be a curve.
        assert!(SnTable::new(vec![(100.0, 1e6)]).is_err());
        assert!(SnTable::new(vec![(100.0, 1e6), (200.0, 2e6)]).is_err());
        assert!(SnTable::new(vec![(100.0, 1e6), (100.0, 2e6)]).is_err());
        assert!(SnTable::new(vec![(100.0, 1e6), (-1.0, 2e6)]).is_err());
        assert!(SnTable::new(vec![(100.0, f64::NAN), (50.0, 2e6)]).is_err());
    }

    #[test]
    fn the_matrices_hold_every_cycle_once() {
        let x = [-2.0, 1.0, -3.0, 5.0, -1.0, 3.0, -4.0, 4.0, -2.0];
        let c = cycles(&x, Method::Astm, Residue::HalfCycles).unwrap();
        let mut m = Matrices::new(-4.0, 5.0, 9).unwrap();
        for x in &c {
            m.add(x);
        }
        let total: f64 = m.range_mean.iter().flatten().sum();
        assert_eq!(total, 4.0);
        assert_eq!(m.from_to.iter().flatten().sum::<f64>(), 4.0);
        // Level 0.0 (edge 4 of −4..5 in steps of 1) is crossed upwards by −2→1, −3→5,
        // −1→3 and −4→4: four times.
        assert_eq!(m.level_edges[4], 0.0);
        assert_eq!(m.crossings[3], 4.0);
        // One second at each sample, by hand (the top bin holds 5 too).
        for v in x {
            m.add_sample(v, 1.0);
        }
        assert_eq!(m.time_at_level_s, [1.0, 1.0, 2.0, 1.0, 0.0, 1.0, 0.0, 1.0, 2.0]);
    }

    /// A narrow band at f: ν₀ = f, Rayleigh amplitudes of variance m₀, and for m = 2
    /// the mean S² of a Rayleigh range is E[(2s)²] = 4·2m₀, so NB = f·8·m₀ a second.
    #[test]
    fn narrow_band_damage_of_a_single_line_is_known() {
        // Five points of 25 (unit²/Hz) around 5 Hz, 0.005 Hz apart: by the trapezoid
        // rule m₀ = 25 × 0.005 × 5 = 0.625.
        let f: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.005).collect();
        let d: Vec<f64> = f.iter().map(|&x| if (4.99..=5.01).contains(&x) { 25.0 } else { 0.0 }).collect();
        let s = spectral_damage(&f, &d, 2.0).unwrap();
        assert!((s.moments[0] - 0.625).abs() < 1e-12, "{s:?}");
        assert!((s.zero_crossings_hz - 5.0).abs() < 0.01);
        assert!((s.alpha2 - 1.0).abs() < 1e-3);
        assert!((s.narrow_band - s.zero_crossings_hz * 8.0 * s.moments[0]).abs() < 1e-12 * s.narrow_band, "{s:?}");
        // A narrow band: all three methods agree.
        assert!((s.dirlik / s.narrow_band - 1.0).abs() < 0.02, "{s:?}");
        assert!((s.tovo_benasciutti / s.narrow_band - 1.0).abs() < 0.02, "{s:?}");
    }

    #[test]
    fn streaming_holds_the_residue_not_the_signal() {
        // A million samples of a steady random load: the residue stays small.
        let mut s = 1u64;
        let mut rf = Rainflow::new(Method::Astm);
        let mut rev = Reversals::new();
        let mut d = DamageSum::default();
        for _ in 0..1_000_000 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let v = (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5;
            rev.push(v, &mut |p, i| {
                rf.push(p, i, &mut |c| {
                    d.add(&c, 3.0);
                })
            });
        }
        assert!(rf.max_residue < 64, "{}", rf.max_residue);
        assert!(d.cycles > 300_000.0);
    }
}
