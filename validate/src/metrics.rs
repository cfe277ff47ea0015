//! Curve comparison metrics: ISO/TS 18571 objective rating, and the classic error
//! measures (NRMSE and fit percent as MATLAB's `compare`, correlation, peak and peak
//! time, Sprague & Geers, Russell).
//!
//! Inputs are two curves on one uniform time base, reference first. ISO/TS 18571
//! assumes 10 kHz sampling because its slope smoothing is a fixed number of samples;
//! callers resample to it.

use serde::Serialize;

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
    let mut best = (pearson(t, c), 0i64);
    for s in 1..max_shift {
        let s_us = s as usize;
        for shift in [s, -s] {
            let rho = if shift > 0 { pearson(&t[..n - s_us], &c[s_us..]) } else { pearson(&t[s_us..], &c[..n - s_us]) };
            if rho > best.0 + 1e-12 {
                best = (rho, shift);
            }
        }
    }
    let shift = best.1;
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
/// samples; the two warped sequences along the optimal path. Memory is one byte per
/// cell of the band (the step taken) and two rows of costs.
fn dtw(t: &[f64], c: &[f64], band: usize) -> (Vec<f64>, Vec<f64>) {
    let n = t.len();
    let band = band.max(1);
    let width = 2 * band + 1;
    // Row i holds j = i − band .. i + band at k = j − i + band.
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
            // From (i−1, j−1): same k in the previous row; (i−1, j): k+1; (i, j−1): k−1.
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
