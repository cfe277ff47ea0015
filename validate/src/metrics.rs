//! Curve comparison metrics: ISO/TS 18571 objective rating, and the classic error
//! measures (NRMSE and fit percent as MATLAB's `compare`, correlation, peak and peak
//! time, Sprague & Geers, Russell).
//!
//! Inputs are two curves on one uniform time base, reference first. ISO/TS 18571
//! assumes 10 kHz sampling because its slope smoothing is a fixed number of samples;
//! callers resample to it.

use serde::Serialize;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

/// ISO/TS 18571 parameters (the standard's values by default).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Iso18571Params {
    /// Inner and outer corridor half-widths as fractions of max |reference|.
    pub inner: f64,
    /// Outer corridor half-width, fraction of max |reference|.
    pub outer: f64,
    /// Corridor exponent.
    pub k_z: f64,
    /// Largest phase shift, fraction of the window.
    pub max_shift: f64,
    /// Phase score exponent.
    pub k_p: f64,
    /// Magnitude error at which the magnitude score reaches 0.
    pub magnitude_limit: f64,
    /// Magnitude score exponent.
    pub k_m: f64,
    /// Slope error at which the slope score reaches 0.
    pub slope_limit: f64,
    /// Slope score exponent.
    pub k_s: f64,
    /// Dynamic time warping band, fraction of the window.
    pub dtw_band: f64,
    /// Moving-average length of the slope smoothing, samples.
    pub slope_smoothing: usize,
}

impl Default for Iso18571Params {
    fn default() -> Self {
        Iso18571Params {
            inner: 0.05,
            outer: 0.5,
            k_z: 2.0,
            max_shift: 0.2,
            k_p: 1.0,
            magnitude_limit: 0.5,
            k_m: 1.0,
            slope_limit: 2.0,
            k_s: 1.0,
            dtw_band: 0.1,
            slope_smoothing: 9,
        }
    }
}

/// The ISO/TS 18571 rating of a comparison against a reference.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Iso18571 {
    /// Corridor score, 0 to 1.
    pub corridor: f64,
    /// Phase score, 0 to 1.
    pub phase: f64,
    /// Magnitude score, 0 to 1.
    pub magnitude: f64,
    /// Slope score, 0 to 1.
    pub slope: f64,
    /// R = 0.4 Z + 0.2 E_P + 0.2 E_M + 0.2 E_S.
    pub overall: f64,
    /// ISO/TS 18571 grade: excellent, good, fair or poor.
    pub grade: &'static str,
    /// The phase shift found, samples (positive: the comparison lags).
    pub shift_samples: i64,
}

/// ISO/TS 18571 grades: excellent above 0.94, good above 0.80, fair above 0.58.
pub fn grade(r: f64) -> &'static str {
    if r > 0.94 {
        "excellent"
    } else if r > 0.80 {
        "good"
    } else if r > 0.58 {
        "fair"
    } else {
        "poor"
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

fn pearson(a: &[f64], b: &[f64]) -> f64 {
    let (ma, mb) = (mean(a), mean(b));
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        sab += (x - ma) * (y - mb);
        saa += (x - ma) * (x - ma);
        sbb += (y - mb) * (y - mb);
    }
    if saa == 0.0 || sbb == 0.0 { if saa == sbb { 1.0 } else { 0.0 } } else { sab / (saa * sbb).sqrt() }
}

/// The rating of `c` against the reference `t` (equal lengths, at least 10 samples).
pub fn iso18571(t: &[f64], c: &[f64], p: &Iso18571Params) -> Option<Iso18571> {
    let n = t.len().min(c.len());
    if n < 10 {
        return None;
    }
    let (t, c) = (&t[..n], &c[..n]);
    // Corridor.
    let tmax = t.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let (di, d_o) = (p.inner * tmax, p.outer * tmax);
    let corridor = mean(
        &t.iter()
            .zip(c)
            .map(|(t, c)| {
                let d = (c - t).abs();
                if d <= di {
                    1.0
                } else if d >= d_o {
                    0.0
                } else {
                    ((d_o - d) / (d_o - di)).powf(p.k_z)
                }
            })
            .collect::<Vec<_>>(),
    );
    // Phase: the shift with the largest correlation, smallest on ties.
    let max_shift = (p.max_shift * n as f64).floor() as i64;
    let shift = best_shift(t, c, max_shift);
    let phase = if shift.abs() >= max_shift {
        0.0
    } else {
        ((max_shift as f64 - shift.abs() as f64) / max_shift as f64).powf(p.k_p)
    };
    // Magnitude and slope on the phase-corrected overlap.
    let s = shift.unsigned_abs() as usize;
    let (ts, cs) = if shift > 0 { (&t[..n - s], &c[s..]) } else { (&t[s..], &c[..n - s]) };
    let (tw, cw) = dtw(ts, cs, (p.dtw_band * ts.len() as f64).ceil() as usize);
    let l1 = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum::<f64>();
    let tnorm: f64 = tw.iter().map(|v| v.abs()).sum();
    let eps_m = if tnorm > 0.0 { l1(&cw, &tw) / tnorm } else { 0.0 };
    let magnitude = ((p.magnitude_limit - eps_m) / p.magnitude_limit).clamp(0.0, 1.0).powf(p.k_m);
    let (dt, dc) = (smooth(&derivative(ts), p.slope_smoothing), smooth(&derivative(cs), p.slope_smoothing));
    let dnorm: f64 = dt.iter().map(|v| v.abs()).sum();
    let eps_s = if dnorm > 0.0 { l1(&dc, &dt) / dnorm } else { 0.0 };
    let slope = ((p.slope_limit - eps_s) / p.slope_limit).clamp(0.0, 1.0).powf(p.k_s);
    let overall = 0.4 * corridor + 0.2 * phase + 0.2 * magnitude + 0.2 * slope;
    Some(Iso18571 { corridor, phase, magnitude, slope, overall, grade: grade(overall), shift_samples: shift })
}

/// Pearson's correlation of `t` and `c` shifted by `shift` samples (positive: `c`
/// lags), over their overlap.
fn shifted_pearson(t: &[f64], c: &[f64], shift: i64) -> f64 {
    let (n, s) = (t.len(), shift.unsigned_abs() as usize);
    if shift >= 0 { pearson(&t[..n - s], &c[s..]) } else { pearson(&t[s..], &c[..n - s]) }
}

/// The shift in `-max_shift < shift < max_shift` with the largest correlation: the
/// first in the order 0, 1, −1, 2, −2, … to beat every earlier one by more than
/// 1e-12. Evaluating every shift directly costs 0.4·N² (4e9 products for a 10 s
/// window), so the correlations of all shifts come from one FFT cross-correlation and
/// prefix sums, and only those within 1e-6 of the largest (or with a vanishing
/// variance) are evaluated directly and compared by that rule. The others are further
/// below than the FFT's rounding (about 1e-12 here), so they could never win; the
/// result is the direct search's.
fn best_shift(t: &[f64], c: &[f64], max_shift: i64) -> i64 {
    let n = t.len();
    let (mt, mc) = (mean(t), mean(c));
    let ta: Vec<f64> = t.iter().map(|v| v - mt).collect();
    let ca: Vec<f64> = c.iter().map(|v| v - mc).collect();
    // Without the sums (a non-finite input) every shift is evaluated directly.
    let cross = identify::spectral::cross_correlation(&ta, &ca).ok();
    let prefix = |x: &[f64]| {
        let (mut p1, mut p2) = (vec![0.0; n + 1], vec![0.0; n + 1]);
        for (i, v) in x.iter().enumerate() {
            p1[i + 1] = p1[i] + v;
            p2[i + 1] = p2[i] + v * v;
        }
        (p1, p2)
    };
    let ((t1, t2), (c1, c2)) = (prefix(&ta), prefix(&ca));
    let scale = (t2[n] * c2[n]).sqrt().max(f64::MIN_POSITIVE);
    let order = std::iter::once(0).chain((1..max_shift.max(1)).flat_map(|s| [s, -s]));
    // Approximate correlation, or None where a variance (nearly) vanishes.
    let approx = |shift: i64| -> Option<f64> {
        let s = shift.unsigned_abs() as usize;
        let m = (n - s) as f64;
        let ((ta0, ta1), (cb0, cb1)) = if shift >= 0 { ((0, n - s), (s, n)) } else { ((s, n), (0, n - s)) };
        let (sa, sb) = (t1[ta1] - t1[ta0], c1[cb1] - c1[cb0]);
        let va = t2[ta1] - t2[ta0] - sa * sa / m;
        let vb = c2[cb1] - c2[cb0] - sb * sb / m;
        let cov = cross.as_ref()?[(n as i64 - 1 + shift) as usize] - sa * sb / m;
        if va <= 1e-9 * t2[n] || vb <= 1e-9 * c2[n] || va * vb <= 1e-18 * scale * scale {
            None
        } else {
            Some(cov / (va * vb).sqrt())
        }
    };
    let rho: Vec<(i64, Option<f64>)> = order.map(|s| (s, approx(s))).collect();
    let top = rho.iter().filter_map(|r| r.1).fold(f64::NEG_INFINITY, f64::max);
    let mut best: Option<(f64, i64)> = None;
    for (shift, r) in rho {
        if r.is_some_and(|r| r < top - 1e-6) {
            continue;
        }
        let exact = shifted_pearson(t, c, shift);
        match best {
            Some((b, _)) if exact <= b + 1e-12 => {}
            _ => best = Some((exact, shift)),
        }
    }
    best.map_or(0, |b| b.1)
}

/// Central differences (one-sided at the ends), per sample.
fn derivative(x: &[f64]) -> Vec<f64> {
    let n = x.len();
    (0..n)
        .map(|i| match i {
            0 => x[1] - x[0],
            i if i == n - 1 => x[n - 1] - x[n - 2],
            _ => (x[i + 1] - x[i - 1]) / 2.0,
        })
        .collect()
}

/// Centred moving average of `len` samples (shorter at the ends).
fn smooth(x: &[f64], len: usize) -> Vec<f64> {
    let h = len / 2;
    (0..x.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(h), (i + h + 1).min(x.len()));
            mean(&x[a..b])
        })
        .collect()
}

/// Dynamic time warping with squared cost inside a Sakoe–Chiba band of `band`
/// samples; the two warped sequences along the optimal path.
///
/// The full table of steps would be a byte per cell of the band, 0.2 N² (2 GB for a
/// 10 s window at 10 kHz). Instead the forward pass keeps one row of costs and, every
/// `seg` rows, a checkpoint of the row; the path is then traced back segment by
/// segment, each segment's steps recomputed from its checkpoint (the next segment's on
/// the second core meanwhile). Memory is about 3·√(8N)·width bytes (54 MB at 10 s).
/// Every cost and step the path depends on is the one the full table has, so the path
/// is the same.
///
/// The work: the forward pass sweeps the whole band, split between two cores
/// ([`Band::forward_split`]); the second pass recomputes only the cells that can be on
/// the path ([`Band::steps`]), on similar curves a small part of the band. Rows go two
/// at a time ([`Band::rows`]): a cell waits for its left neighbour, so one row is a
/// chain of dependent additions, and two rows interleaved keep the processor twice as
/// busy.
fn dtw(t: &[f64], c: &[f64], band: usize) -> (Vec<f64>, Vec<f64>) {
    let n = t.len();
    let band = band.max(1);
    let width = 2 * band + 1;
    // Rows per segment: balances the checkpoints (8 bytes a cell, n/seg rows) against
    // the segments' steps (a byte a cell).
    let seg = ((8.0 * n as f64).sqrt().ceil() as usize).clamp(1, n.max(1));
    let table = Band { t, c, n, band, width };
    // Checkpoint m holds row (m + 1)·seg − 1, the row before segment m + 1.
    let (checkpoints, total) = table.forward(seg);
    // Trace back from (n − 1, n − 1), each segment's steps recomputed from its checkpoint.
    let (mut i, mut j) = (n - 1, n - 1);
    let (mut tw, mut cw) = (vec![t[j]], vec![c[i]]);
    let mut steps = [vec![0u8; seg * width], vec![0u8; seg * width]];
    let mut segment = (n - 1) / seg;
    loop {
        // This segment's steps, and the one before it on another thread.
        let [hi, lo] = &mut steps;
        std::thread::scope(|scope| {
            if segment > 0 {
                let lo = &mut *lo;
                let (table, checkpoints) = (&table, &checkpoints);
                scope.spawn(move || table.steps(segment - 1, seg, checkpoints, (j, total), lo));
            }
            table.steps(segment, seg, &checkpoints, (j, total), hi);
        });
        for (s, buf) in [(segment, &steps[0]), (segment.wrapping_sub(1), &steps[1])] {
            if s == usize::MAX {
                break;
            }
            let s0 = s * seg;
            while (i > 0 || j > 0) && i >= s0 {
                let k = j + band - i;
                match buf[(i - s0) * width + k] {
                    0 => {
                        i -= 1;
                        j -= 1;
                    }
                    1 => i -= 1,
                    _ => j -= 1,
                }
                tw.push(t[j]);
                cw.push(c[i]);
                if i < s0 {
                    break;
                }
            }
        }
        if i == 0 && j == 0 {
            break;
        }
        segment = i / seg;
    }
    (tw, cw)
}

/// One cell of the table: d² plus the least of diagonal, up and left, with the step
/// taken (0 diagonal, 1 up, 2 left), without branches (the comparisons depend on the
/// data, and mispredicted branches were most of the time). On ties: diagonal, then up,
/// then left.
///
/// Rounding is monotone, so d² + min(diag, up, left) is exactly
/// min(d² + min(diag, up), d² + left): the first term is off the chain of dependent
/// cells along a row, which is then one addition and one select a cell instead of an
/// addition and two selects.
#[inline(always)]
fn cell<const STEPS: bool>(d: f64, diag: f64, up: f64, left: f64) -> (f64, u8) {
    let d2 = d * d;
    let v = lesser(d2 + lesser(diag, up), d2 + left);
    if !STEPS {
        return (v, 0);
    }
    // The least value is the same whichever of equals is taken; the step, off the
    // chain of values, says which: diagonal unless one is less, then up unless left is
    // less.
    let m1 = lesser(up, left);
    (v, u8::from(diag > m1) * (1 + u8::from(up > left)))
}

/// The lesser of two costs. `f64::min` also handles NaN, which costs a compare and
/// three masks on the dependency chain; the costs here are never NaN, so a plain
/// select (`minsd`).
#[inline(always)]
fn lesser(a: f64, b: f64) -> f64 {
    if a < b { a } else { b }
}

/// The band of a DTW table: row i holds j = i − band .. i + band at k = j − i + band.
/// Rows are stored with a sentinel cell on each side: cell k at index k + 1, infinity
/// outside the band and the table.
struct Band<'a> {
    t: &'a [f64],
    c: &'a [f64],
    n: usize,
    band: usize,
    width: usize,
}

impl Band<'_> {
    /// The valid cells of row `i`: 0 <= j = i + k − band < n.
    fn range(&self, i: usize) -> (usize, usize) {
        (self.band.saturating_sub(i), (self.n - 1 + self.band - i).min(self.width - 1))
    }

    /// Row i's sample of `c` and the j of its cell 0 (wrapping: every valid cell k
    /// brings the sum j + k back in range).
    #[inline(always)]
    fn row(&self, i: usize) -> (f64, usize) {
        (self.c[i], i.wrapping_sub(self.band))
    }

    /// A sweep of row i (and i + 1) from row i − 1's costs in `prev`.
    #[inline(always)]
    fn sweep<'a>(&'a self, i: usize, prev: &'a [f64]) -> Sweep<'a> {
        Sweep { band: self, prev, i }
    }

    /// The forward pass: every row's costs, keeping the row before each segment, and
    /// the path's total cost (the last cell's). Split
    /// between two threads ([`Band::forward_split`]) when there are two cores and the
    /// band is wide enough to be worth it.
    fn forward(&self, seg: usize) -> (Vec<Vec<f64>>, f64) {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        if cores >= 2 && self.band >= 256 && self.n >= 256 { self.forward_split(seg) } else { self.forward_one(seg) }
    }

    /// Whether row `row`'s costs are a checkpoint: the row before a segment.
    fn is_checkpoint(&self, row: usize, seg: usize) -> bool {
        (row + 1).is_multiple_of(seg) && row + 1 < self.n
    }

    /// The forward pass on one thread.
    fn forward_one(&self, seg: usize) -> (Vec<Vec<f64>>, f64) {
        let mut checkpoints = Vec::new();
        let mut prev = vec![f64::INFINITY; self.width + 2];
        let (mut a, mut b) = (prev.clone(), prev.clone());
        let mut keep = |row: usize, costs: &Vec<f64>| {
            if self.is_checkpoint(row, seg) {
                checkpoints.push(costs.clone());
            }
        };
        self.rows::<false>(0, &prev, &mut a, None, &mut [], (0, usize::MAX));
        keep(0, &a);
        std::mem::swap(&mut prev, &mut a);
        let mut i = 1;
        while i < self.n {
            let two = i + 1 < self.n;
            self.rows::<false>(i, &prev, &mut a, two.then_some(&mut b), &mut [], (0, usize::MAX));
            keep(i, &a);
            if two {
                keep(i + 1, &b);
                std::mem::swap(&mut prev, &mut b);
            } else {
                std::mem::swap(&mut prev, &mut a);
            }
            i += 2;
        }
        (checkpoints, prev[self.band + 1])
    }

    /// The forward pass on two threads, each sweeping its half of every row: the left
    /// half k < band, the right half k >= band. A cell needs the cell to its left and
    /// the two above it, so the halves meet at one seam: the left half needs the right
    /// half's first cell of the row above, the right half the left half's last cell of
    /// its own row. Each passes those through a [`Seam`] as it computes them, and the
    /// right half runs about one pair of rows behind the left. Every cost is computed
    /// as [`Band::forward_one`] computes it, so the checkpoints are the same to the bit.
    fn forward_split(&self, seg: usize) -> (Vec<Vec<f64>>, f64) {
        let (left, right) = (Seam::new(self.n), Seam::new(self.n));
        let (l, r) = std::thread::scope(|scope| {
            let l = scope.spawn(|| self.half::<false>(seg, &left, &right));
            let r = self.half::<true>(seg, &left, &right);
            (l.join(), r)
        });
        let (l, _) = l.unwrap_or_else(|panic| std::panic::resume_unwind(panic));
        let (r, total) = r;
        let checkpoints = l
            .into_iter()
            .zip(r)
            .map(|(mut row, part)| {
                row.extend_from_slice(&part);
                row
            })
            .collect();
        (checkpoints, total)
    }

    /// One half of the split forward pass: its part of each checkpoint (stored cells
    /// 0..=band for the left half, the rest for the right), and its last row's cell at
    /// k = band (the last cell of the table, for the right half).
    fn half<const RIGHT: bool>(&self, seg: usize, left: &Seam, right: &Seam) -> (Vec<Vec<f64>>, f64) {
        let _guard = SeamGuard([left, right]);
        let m = self.band;
        let own = if RIGHT { m + 1..self.width + 2 } else { 0..m + 1 };
        let mut parts = Vec::new();
        let mut prev = vec![f64::INFINITY; self.width + 2];
        let (mut a, mut b) = (prev.clone(), prev.clone());
        // Row 0's cells are k >= band, all in the right half.
        if RIGHT {
            self.rows::<false>(0, &prev, &mut a, None, &mut [], (0, usize::MAX));
            right.put(0, a[m + 1]);
        } else {
            left.put(0, f64::INFINITY);
        }
        if self.is_checkpoint(0, seg) {
            parts.push(a[own.clone()].to_vec());
        }
        std::mem::swap(&mut prev, &mut a);
        let mut i = 1;
        while i < self.n {
            let two = i + 1 < self.n;
            let b_row = two.then_some(&mut b[..]);
            if RIGHT {
                self.right_rows(i, &prev, &mut a, b_row, left, right);
            } else {
                self.left_rows(i, &mut prev, &mut a, b_row, left, right);
            }
            for (row, costs) in [(i, &a), (i + 1, &b)].into_iter().take(1 + usize::from(two)) {
                if self.is_checkpoint(row, seg) {
                    parts.push(costs[own.clone()].to_vec());
                }
            }
            if two {
                std::mem::swap(&mut prev, &mut b);
            } else {
                std::mem::swap(&mut prev, &mut a);
            }
            i += 2;
        }
        (parts, prev[m + 1])
    }

    /// The left half (k < band) of rows i and, with `b`, i + 1, as [`Band::rows`]
    /// sweeps them; the right half's cells at the seam come from `right`, this half's go
    /// to `left`.
    fn left_rows(&self, i: usize, prev: &mut [f64], a: &mut [f64], b: Option<&mut [f64]>, left: &Seam, right: &Seam) {
        let m = self.band;
        // Row i − 1's first right-half cell, above row i's last left-half cell.
        prev[m + 1] = right.get(i - 1);
        a[..=m].fill(f64::INFINITY);
        let (ka0, ka1) = self.range(i);
        let ka1 = ka1.min(m - 1);
        let sw = self.sweep(i, prev);
        let cur = Cursor { next: ka0, la: f64::INFINITY, lb: f64::INFINITY };
        let Some(b) = b else {
            sw.advance::<false>(a, &mut [], ka1, cur);
            left.put(i, a[m]);
            return;
        };
        b[..=m].fill(f64::INFINITY);
        let (kb0, kb1) = self.range(i + 1);
        let end = kb1.min(m - 1) + 1;
        // Row i + 1 but its seam cell; then row i complete: its seam cell out, the
        // right half's first cell of it in, and row i + 1's seam cell from it.
        let cur = sw.pair::<false>((a, b), &mut [], ka1, kb0..end.min(m - 1), cur);
        let cur = sw.advance::<false>(a, &mut [], ka1, cur);
        left.put(i, a[m]);
        a[m + 1] = right.get(i);
        sw.pair::<false>((a, b), &mut [], ka1, kb0.max(m - 1)..end, cur);
        left.put(i + 1, b[m]);
    }

    /// The right half (k >= band) of rows i and, with `b`, i + 1; the left half's
    /// cells at the seam come from `left`, this half's go to `right`.
    fn right_rows(&self, i: usize, prev: &[f64], a: &mut [f64], b: Option<&mut [f64]>, left: &Seam, right: &Seam) {
        let m = self.band;
        a[m + 1..].fill(f64::INFINITY);
        let (ka0, ka1) = self.range(i);
        let ka0 = ka0.max(m);
        // The left neighbour of cell m is the left half's; of a later first cell, none.
        let la = if ka0 == m { left.get(i) } else { f64::INFINITY };
        let sw = self.sweep(i, prev);
        let cur = Cursor { next: ka0, la, lb: f64::INFINITY };
        let Some(b) = b else {
            sw.advance::<false>(a, &mut [], ka1, cur);
            right.put(i, a[m + 1]);
            return;
        };
        // Row i's first cell, which the left half waits for.
        let cur = sw.advance::<false>(a, &mut [], m.min(ka1), cur);
        right.put(i, a[m + 1]);
        b[m + 1..].fill(f64::INFINITY);
        let (kb0, kb1) = self.range(i + 1);
        let kb0 = kb0.max(m);
        let cur = Cursor { lb: if kb0 == m { left.get(i + 1) } else { f64::INFINITY }, ..cur };
        // Row i + 1's first cell, which the left half's next rows wait for; then the rest.
        let cur = sw.pair::<false>((a, b), &mut [], ka1, kb0..(kb0 + 1).min(kb1 + 1), cur);
        right.put(i + 1, b[m + 1]);
        let cur = sw.pair::<false>((a, b), &mut [], ka1, kb0 + 1..kb1 + 1, cur);
        sw.advance::<false>(a, &mut [], ka1, cur);
    }

    /// The steps of segment `s` (rows s·seg .. (s + 1)·seg) into `out`, a row of
    /// `width` bytes each, recomputed from the checkpoint before it, for only the cells
    /// that can be on the path: those with j <= `jmax` (the path, traced back from a
    /// cell in column `jmax`, never goes right, and those cells depend only on cells
    /// left of them), and those right of the checkpoint's first cell that costs no more
    /// than `total`, the path's cost, less one cell a row. On similar curves that is a
    /// small part of the band.
    fn steps(&self, s: usize, seg: usize, checkpoints: &[Vec<f64>], (jmax, total): (usize, f64), out: &mut [u8]) {
        let (s0, s1) = (s * seg, ((s + 1) * seg).min(self.n));
        let mut prev = if s == 0 { vec![f64::INFINITY; self.width + 2] } else { checkpoints[s - 1].clone() };
        // The checkpoint's first cell that can be on the path: costs only grow along a
        // path, so a cell dearer than the path's total is not on it, nor is any cell
        // reached only through such cells. From row to row that bound moves left by
        // at most one cell (a step from the row above), so the cells left of it are
        // never needed; infinite there, they leave every cost and step that is needed
        // as it was. (Stored cell k is at index k + 1.)
        let lo =
            if s == 0 { 0 } else { prev.iter().position(|&v| v <= total).map_or(self.width, |x| x.saturating_sub(1)) };
        let (mut a, mut b) = (vec![f64::INFINITY; self.width + 2], vec![f64::INFINITY; self.width + 2]);
        let w = self.width;
        let mut i = s0;
        while i < s1 {
            let two = i > 0 && i + 1 < s1;
            let rows = &mut out[(i - s0) * w..(i - s0 + if two { 2 } else { 1 }) * w];
            let clip = (lo.saturating_sub(i + 1 - s0), jmax.saturating_add(self.band).saturating_sub(i));
            self.rows::<true>(i, &prev, &mut a, two.then_some(&mut b), rows, clip);
            if two {
                std::mem::swap(&mut prev, &mut b);
                i += 2;
            } else {
                std::mem::swap(&mut prev, &mut a);
                i += 1;
            }
        }
    }

    /// Row `i`'s costs into `a` from row i − 1's in `prev` and, if `b` is given, row
    /// i + 1's into `b`, the two swept together. With `STEPS`, the step taken into each
    /// cell goes into `steps` (row i, then row i + 1, `width` bytes each): 0 diagonal,
    /// 1 from the row above, 2 from the left, preferred in that order on ties. Only the
    /// cells `kmin..=kmax` of row i (one less each for row i + 1) are computed; the
    /// others are left infinite.
    #[inline]
    fn rows<const STEPS: bool>(
        &self,
        i: usize,
        prev: &[f64],
        a: &mut [f64],
        b: Option<&mut [f64]>,
        steps: &mut [u8],
        (kmin, kmax): (usize, usize),
    ) {
        let t = self.t;
        a.fill(f64::INFINITY);
        let (ka0, ka1) = self.range(i);
        let (ka0, ka1) = (ka0.max(kmin), ka1.min(kmax));
        let ca = self.c[i];
        if i == 0 {
            // The first cell starts the path; the rest of row 0 come from the left.
            let mut left = 0.0;
            for k in ka0..=ka1 {
                let d = ca - t[k - ka0];
                left += d * d;
                a[k + 1] = left;
            }
            if STEPS {
                steps[ka0 + 1..=ka1].fill(2);
                steps[ka0] = 0;
            }
            return;
        }
        let sw = self.sweep(i, prev);
        let cur = Cursor { next: ka0, la: f64::INFINITY, lb: f64::INFINITY };
        let Some(b) = b else {
            sw.advance::<STEPS>(a, steps, ka1, cur);
            return;
        };
        b.fill(f64::INFINITY);
        let (kb0, kb1) = self.range(i + 1);
        let (kb0, kb1) = (kb0.max(kmin.saturating_sub(1)), kb1.min(kmax.saturating_sub(1)));
        let cur = sw.pair::<STEPS>((a, b), steps, ka1, kb0..kb1 + 1, cur);
        sw.advance::<STEPS>(a, steps, ka1, cur);
    }
}

/// What rows i and i + 1 of a sweep read: the curves, the costs of row i − 1, and
/// which row i is.
#[derive(Clone, Copy)]
struct Sweep<'a> {
    band: &'a Band<'a>,
    prev: &'a [f64],
    i: usize,
}

impl Sweep<'_> {
    /// Row i's cells from `cur.next` to `upto` into `a`, from row i − 1's; with
    /// `STEPS`, each cell's step into `steps[k]`. The costs go from cell to cell in
    /// `cur`, by value, so that they stay in registers.
    #[inline(always)]
    fn advance<const STEPS: bool>(&self, a: &mut [f64], steps: &mut [u8], upto: usize, cur: Cursor) -> Cursor {
        let (t, prev) = (self.band.t, self.prev);
        let (ca, ja) = self.band.row(self.i);
        let Cursor { mut next, mut la, lb } = cur;
        while next <= upto {
            let (v, s) = cell::<STEPS>(ca - t[ja.wrapping_add(next)], prev[next + 1], prev[next + 2], la);
            a[next + 1] = v;
            la = v;
            if STEPS {
                steps[next] = s;
            }
            next += 1;
        }
        Cursor { next, la, lb }
    }

    /// Row i + 1's cells `kb` into `b`, each after the cells of row i (into `a`, up to
    /// `ka1`) that it needs: cell k needs row i's cells k and k + 1. The two chains of
    /// dependent cells interleaved keep the processor twice as busy as one. With
    /// `STEPS`, row i + 1's steps go to `steps[width + k]`.
    #[inline(always)]
    fn pair<const STEPS: bool>(
        &self,
        (a, b): (&mut [f64], &mut [f64]),
        steps: &mut [u8],
        ka1: usize,
        kb: std::ops::Range<usize>,
        cur: Cursor,
    ) -> Cursor {
        let (t, w) = (self.band.t, self.band.width);
        let (cb, jb) = self.band.row(self.i + 1);
        let mut cur = cur;
        for k in kb {
            cur = self.advance::<STEPS>(a, steps, (k + 1).min(ka1), cur);
            let (v, s) = cell::<STEPS>(cb - t[jb.wrapping_add(k)], a[k + 1], a[k + 2], cur.lb);
            b[k + 1] = v;
            cur.lb = v;
            if STEPS {
                steps[w + k] = s;
            }
        }
        cur
    }
}

/// Where a sweep of rows i and i + 1 has got to: row i's next cell, and the cost left
/// of the next cell of each row.
#[derive(Clone, Copy)]
struct Cursor {
    next: usize,
    la: f64,
    lb: f64,
}

/// The cells at the seam between the halves of [`Band::forward_split`], one slot a
/// row, each written once by one thread and waited for by the other.
struct Seam {
    slots: Vec<AtomicU64>,
    /// Set when either half panics, so the other stops waiting and panics too.
    failed: AtomicBool,
}

impl Seam {
    /// An empty slot: a NaN, which no cost is.
    const EMPTY: u64 = u64::MAX;

    fn new(n: usize) -> Self {
        Seam { slots: (0..n).map(|_| AtomicU64::new(Self::EMPTY)).collect(), failed: AtomicBool::new(false) }
    }

    fn put(&self, row: usize, cost: f64) {
        self.slots[row].store(cost.to_bits(), Ordering::Release);
    }

    /// Row `row`'s cell, once the other half has put it: a short spin (it is usually a
    /// fraction of a microsecond away), then yielding the core.
    fn get(&self, row: usize) -> f64 {
        let mut spins = 0u32;
        loop {
            let bits = self.slots[row].load(Ordering::Acquire);
            if bits != Self::EMPTY {
                return f64::from_bits(bits);
            }
            if spins < 1 << 12 {
                spins += 1;
                std::hint::spin_loop();
            } else {
                assert!(!self.failed.load(Ordering::Relaxed), "the other half of the DTW forward pass panicked");
                std::thread::yield_now();
            }
        }
    }
}

/// Marks both seams failed if its half of the forward pass unwinds.
struct SeamGuard<'a>([&'a Seam; 2]);

impl Drop for SeamGuard<'_> {
    fn drop(&mut self) {
        if std::thread::panicking() {
            for seam in self.0 {
                seam.failed.store(true, Ordering::Relaxed);
            }
        }
    }
}

/// The classic error measures between a reference `m` (measured) and `c` (computed).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Errors {
    /// ‖m − c‖ / ‖m − mean(m)‖.
    pub nrmse: f64,
    /// 100 (1 − NRMSE), as MATLAB's `compare`.
    pub fit_percent: f64,
    /// Pearson correlation.
    pub correlation: f64,
    /// Peak |value| of each and the relative difference.
    pub peak_reference: f64,
    /// Peak |value| of the comparison.
    pub peak_comparison: f64,
    /// Relative peak difference.
    pub peak_error: f64,
    /// Time of each peak from the start, s, and the difference (comparison − reference).
    pub peak_time_error_s: f64,
    /// Sprague & Geers magnitude, phase and comprehensive errors.
    pub sg_magnitude: f64,
    /// Sprague & Geers phase error.
    pub sg_phase: f64,
    /// Sprague & Geers comprehensive error.
    pub sg_comprehensive: f64,
    /// Russell's magnitude, phase and comprehensive error factors.
    pub russell_magnitude: f64,
    /// Russell phase error factor.
    pub russell_phase: f64,
    /// Russell comprehensive error factor.
    pub russell_comprehensive: f64,
}

/// NRMSE, correlation, peaks, Sprague & Geers and Russell of `c` against the reference `m`; `None` with fewer than 2 samples.
pub fn errors(m: &[f64], c: &[f64], rate_hz: f64) -> Option<Errors> {
    let n = m.len().min(c.len());
    if n < 2 {
        return None;
    }
    let (m, c) = (&m[..n], &c[..n]);
    let mm = mean(m);
    let num: f64 = m.iter().zip(c).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    let den: f64 = m.iter().map(|a| (a - mm).powi(2)).sum::<f64>().sqrt();
    let nrmse = if den > 0.0 { num / den } else { f64::INFINITY };
    let peak = |x: &[f64]| {
        x.iter()
            .enumerate()
            .fold((0usize, 0.0f64), |(bi, bv), (i, v)| if v.abs() > bv { (i, v.abs()) } else { (bi, bv) })
    };
    let ((im, pm), (ic, pc)) = (peak(m), peak(c));
    let (smm, scc, smc) = m.iter().zip(c).fold((0.0, 0.0, 0.0), |(a, b, d), (x, y)| (a + x * x, b + y * y, d + x * y));
    let sg_m = (scc / smm).sqrt() - 1.0;
    let cosine = (smc / (smm * scc).sqrt()).clamp(-1.0, 1.0);
    let sg_p = cosine.acos() / std::f64::consts::PI;
    let rm_raw = (scc - smm) / (scc * smm).sqrt();
    let rm = rm_raw.signum() * (1.0 + rm_raw.abs()).log10();
    Some(Errors {
        nrmse,
        fit_percent: 100.0 * (1.0 - nrmse),
        correlation: pearson(m, c),
        peak_reference: pm,
        peak_comparison: pc,
        peak_error: if pm > 0.0 { (pc - pm) / pm } else { f64::NAN },
        peak_time_error_s: (ic as f64 - im as f64) / rate_hz,
        sg_magnitude: sg_m,
        sg_phase: sg_p,
        sg_comprehensive: (sg_m * sg_m + sg_p * sg_p).sqrt(),
        russell_magnitude: rm,
        russell_phase: sg_p,
        russell_comprehensive: (std::f64::consts::PI / 4.0 * (rm * rm + sg_p * sg_p)).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The full-table DTW this module had before (a step byte per cell of the band):
    /// the reference the checkpointed one must equal.
    fn dtw_full_table(t: &[f64], c: &[f64], band: usize) -> (Vec<f64>, Vec<f64>) {
        let n = t.len();
        let band = band.max(1);
        let width = 2 * band + 1;
        let mut steps = vec![0u8; n * width];
        let (mut prev, mut cur) = (vec![f64::INFINITY; width], vec![f64::INFINITY; width]);
        for i in 0..n {
            cur.fill(f64::INFINITY);
            for k in 0..width {
                let j = i as i64 + k as i64 - band as i64;
                if j < 0 || j >= n as i64 {
                    continue;
                }
                let j = j as usize;
                let cost = (c[i] - t[j]).powi(2);
                if i == 0 && j == 0 {
                    cur[k] = cost;
                    continue;
                }
                let diag = if i > 0 && j > 0 { prev[k] } else { f64::INFINITY };
                let up = if i > 0 && k + 1 < width { prev[k + 1] } else { f64::INFINITY };
                let left = if j > 0 && k > 0 { cur[k - 1] } else { f64::INFINITY };
                let (m, step) = if diag <= up && diag <= left {
                    (diag, 0)
                } else if up <= left {
                    (up, 1)
                } else {
                    (left, 2)
                };
                cur[k] = cost + m;
                steps[i * width + k] = step;
            }
            std::mem::swap(&mut prev, &mut cur);
        }
        let (mut i, mut j) = (n - 1, n - 1);
        let (mut tw, mut cw) = (vec![t[j]], vec![c[i]]);
        while i > 0 || j > 0 {
            let k = j + band - i;
            match steps[i * width + k] {
                0 => {
                    i -= 1;
                    j -= 1;
                }
                1 => i -= 1,
                _ => j -= 1,
            }
            tw.push(t[j]);
            cw.push(c[i]);
        }
        (tw, cw)
    }

    /// The direct search this module had before: every shift, in order.
    fn best_shift_direct(t: &[f64], c: &[f64], max_shift: i64) -> i64 {
        let mut best = (pearson(t, c), 0i64);
        for s in 1..max_shift {
            for shift in [s, -s] {
                let rho = shifted_pearson(t, c, shift);
                if rho > best.0 + 1e-12 {
                    best = (rho, shift);
                }
            }
        }
        best.1
    }

    /// The FFT-guided shift search finds the direct search's shift on shifted, scaled,
    /// noisy and offset curves, on periodic curves whose correlation has several near
    /// ties, and on a curve that is constant for a while (vanishing variances).
    #[test]
    fn fft_guided_shift_equals_the_direct_search() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(2012);
        for n in [10usize, 50, 333, 1500, 4000] {
            for lag in [0i64, 3, -17, 90] {
                let base: Vec<f64> =
                    (0..n + 200).map(|i| (i as f64 * 0.02).sin() + 0.3 * (i as f64 * 0.11).cos()).collect();
                let t: Vec<f64> = base[100..100 + n].iter().map(|v| v + 9.81).collect();
                let c: Vec<f64> = (0..n)
                    .map(|i| 1.3 * base[(100 + i as i64 - lag) as usize] + 0.05 * rng.random::<f64>() - 2.0)
                    .collect();
                let max = (0.2 * n as f64).floor() as i64;
                assert_eq!(best_shift(&t, &c, max), best_shift_direct(&t, &c, max), "n {n} lag {lag}");
            }
            let periodic: Vec<f64> = (0..n).map(|i| (i as f64 * 2.0 * std::f64::consts::PI / 20.0).sin()).collect();
            let max = (0.2 * n as f64).floor() as i64;
            assert_eq!(
                best_shift(&periodic, &periodic, max),
                best_shift_direct(&periodic, &periodic, max),
                "periodic {n}"
            );
            let mut flat = vec![1.0; n];
            for (i, v) in flat.iter_mut().enumerate().skip(n / 2) {
                *v = (i as f64).sqrt();
            }
            assert_eq!(best_shift(&flat, &periodic, max), best_shift_direct(&flat, &periodic, max), "flat {n}");
        }
    }

    /// The checkpointed DTW follows the same path as the full table, on random curves
    /// of many lengths and bands (lengths around segment boundaries included), and on
    /// curves with exact ties (steps and plateaus).
    #[test]
    fn checkpointed_dtw_equals_the_full_table() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(18571);
        for n in [2usize, 3, 10, 31, 32, 33, 100, 257, 1000, 2500] {
            for band_frac in [0.01, 0.1, 0.5, 1.0] {
                let band = ((band_frac * n as f64).ceil() as usize).max(1);
                let t: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).sin() + 0.1 * rng.random::<f64>()).collect();
                let c: Vec<f64> =
                    (0..n).map(|i| 1.2 * (i as f64 * 0.05 - 0.3).sin() + 0.1 * rng.random::<f64>()).collect();
                assert_eq!(dtw(&t, &c, band), dtw_full_table(&t, &c, band), "n {n} band {band}");
                let steps: Vec<f64> = (0..n).map(|i| ((i / 7) % 3) as f64).collect();
                let flat = vec![1.0; n];
                assert_eq!(dtw(&steps, &flat, band), dtw_full_table(&steps, &flat, band), "ties, n {n} band {band}");
            }
        }
    }

    /// The forward pass split between two threads keeps the same checkpoints, to the
    /// bit, as the one-thread pass, on random curves and curves with ties, for bands
    /// from one cell to wider than the table and lengths around the pair and segment
    /// boundaries.
    #[test]
    fn split_forward_pass_equals_one_thread() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(4970);
        for n in [2usize, 3, 4, 5, 10, 33, 100, 257, 1001, 3000] {
            let t: Vec<f64> = (0..n).map(|i| (i as f64 * 0.05).sin() + 0.1 * rng.random::<f64>()).collect();
            let c: Vec<f64> = (0..n).map(|i| 1.2 * (i as f64 * 0.05 - 0.3).sin() + 0.1 * rng.random::<f64>()).collect();
            let ties: Vec<f64> = (0..n).map(|i| ((i / 7) % 3) as f64).collect();
            let flat = vec![1.0; n];
            for band in [1usize, 2, 3, n / 10 + 1, n / 2 + 1, n, 2 * n] {
                let seg = ((8.0 * n as f64).sqrt().ceil() as usize).clamp(1, n);
                for (t, c) in [(&t, &c), (&ties, &flat)] {
                    let table = Band { t, c, n, band, width: 2 * band + 1 };
                    let ((one, total_one), (two, total_two)) = (table.forward_one(seg), table.forward_split(seg));
                    assert_eq!(total_one.to_bits(), total_two.to_bits(), "n {n} band {band}");
                    assert_eq!(one.len(), two.len(), "n {n} band {band}");
                    for (m, (a, b)) in one.iter().zip(&two).enumerate() {
                        let bits = |r: &[f64]| r.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                        assert_eq!(bits(a), bits(b), "n {n} band {band} checkpoint {m}");
                    }
                }
            }
        }
    }

    fn reference() -> Vec<f64> {
        (0..1500).map(|i| (20.0 * i as f64 * 1e-4).sin()).collect()
    }

    /// Identical curves rate 1 on every score and have no error.
    #[test]
    fn identical_is_perfect() {
        let t = reference();
        let r = iso18571(&t, &t, &Iso18571Params::default()).unwrap();
        assert_eq!((r.corridor, r.phase, r.magnitude, r.slope, r.overall), (1.0, 1.0, 1.0, 1.0, 1.0));
        assert_eq!(r.grade, "excellent");
        let e = errors(&t, &t, 1e4).unwrap();
        assert_eq!((e.nrmse, e.fit_percent, e.sg_comprehensive), (0.0, 100.0, 0.0));
        assert!(e.russell_comprehensive.abs() < 1e-6);
    }

    /// The TU Graz ISO/TS 18571 implementation's worked example: reference sin(20 t) on
    /// [0, 0.15) s at 10 kHz; comparison 1.3 sin(20 t) rates R = 0.713 (Z 0.478, E_P 1,
    /// E_M 0.76, E_S 0.85).
    #[test]
    fn tu_graz_scaled_example() {
        let t = reference();
        let c: Vec<f64> = t.iter().map(|v| 1.3 * v).collect();
        let r = iso18571(&t, &c, &Iso18571Params::default()).unwrap();
        // Within half a unit of the published figures (three decimals; E_M two).
        let near = |a: f64, b: f64| (a - b).abs() <= 0.0005;
        assert!(near(r.corridor, 0.478), "{r:?}");
        assert_eq!(r.phase, 1.0, "{r:?}");
        assert!((r.magnitude - 0.76).abs() <= 0.005, "{r:?}");
        assert!(near(r.slope, 0.85), "{r:?}");
        assert!(near(r.overall, 0.713), "{r:?}");
        assert_eq!(r.grade, "fair");
        // A known scale: Sprague & Geers magnitude is the scale minus one, phase zero.
        let e = errors(&t, &c, 1e4).unwrap();
        assert!((e.sg_magnitude - 0.3).abs() < 1e-12 && e.sg_phase.abs() < 1e-6, "{e:?}");
        assert!((e.peak_error - 0.3).abs() < 1e-12);
    }

    /// The same worked example, shifted by 10 ms and cut to the overlap: R = 0.815 (Z
    /// 0.716, E_P 0.643, E_M 1, E_S 1); the shift found is the 100 samples applied.
    #[test]
    fn tu_graz_shifted_example() {
        let full = reference();
        let (t, c) = (&full[100..], &full[..1400]);
        let r = iso18571(t, c, &Iso18571Params::default()).unwrap();
        let near = |a: f64, b: f64| (a - b).abs() <= 0.0005;
        assert_eq!(r.shift_samples.abs(), 100, "{r:?}");
        assert!(near(r.corridor, 0.716), "{r:?}");
        assert!(near(r.phase, 0.643), "{r:?}");
        assert!(near(r.magnitude, 1.0) && near(r.slope, 1.0), "{r:?}");
        assert!(near(r.overall, 0.815), "{r:?}");
        assert_eq!(r.grade, "good");
    }

    /// NRMSE of a constant offset d on a sine of amplitude A is d / (A/√2).
    #[test]
    fn nrmse_of_an_offset() {
        let t: Vec<f64> = (0..10_000).map(|i| 2.0 * (i as f64 * 2.0 * std::f64::consts::PI / 1000.0).sin()).collect();
        let c: Vec<f64> = t.iter().map(|v| v + 0.1).collect();
        let e = errors(&t, &c, 1000.0).unwrap();
        assert!((e.nrmse - 0.1 / 2f64.sqrt()).abs() < 1e-9, "{e:?}");
        assert!((e.fit_percent - 100.0 * (1.0 - 0.1 / 2f64.sqrt())).abs() < 1e-7);
        assert!((e.correlation - 1.0).abs() < 1e-12);
    }
}
