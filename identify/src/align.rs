//! Two records of one motion made on two clocks (a rig controller and a vehicle
//! logger, two loggers without a common time source): the offset between the clocks
//! and their drift, from the motion itself.
//!
//! Model: an event the first record stamps at `t` (its own time axis), the second
//! stamps at `t + offset_s + drift · t`. Both records are brought to the lower of
//! their two rates (linear interpolation, each on its own grid), the mean removed;
//! a coarse lag comes from the cross-correlation of the whole records (block means
//! when they are long), at shifts where they overlap by at least half the shorter.
//! Then windows spread over the overlap each give a lag, the peak of the Pearson
//! correlation (each stretch less its own mean) of the window with B, refined between
//! samples by a parabola through it and its neighbours; a least-squares line through
//! the windows' delays. Each window is then compared again with B interpolated at the
//! instants that line maps its samples to, which takes out the drift within the
//! window, and walked to its peak by parabolas through one stretch's three shifts;
//! the line through these delays is the answer, with the standard errors of its two
//! coefficients.
//!
//! The motion must not repeat within the search (a random road, a sweep, steps: a
//! pure sine is aligned only to within its period), and both records must hold it
//! below the Nyquist frequency of the lower rate (no anti-alias filter is applied
//! when one is brought to the other's rate).

use crate::error::{IdentifyError, Result, check_finite, check_rate};
use crate::spectral;

/// One record: uniform samples from `t0_s` on its own clock.
#[derive(Debug, Clone, Copy)]
pub struct Record<'a> {
    /// Time of the first sample, s.
    pub t0_s: f64,
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// The samples.
    pub values: &'a [f64],
}

/// How [`align`] searches.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Length of each window, s.
    pub window_s: f64,
    /// Most windows spread over the overlap.
    pub windows: usize,
    /// Largest drift between the clocks searched, ppm (quartz: tens; a PC's clock
    /// without NTP: up to a few hundred).
    pub max_drift_ppm: f64,
    /// A window whose correlation peak is lower is not used.
    pub min_correlation: f64,
}

impl Default for Settings {
    fn default() -> Settings {
        Settings { window_s: 10.0, windows: 16, max_drift_ppm: 1000.0, min_correlation: 0.5 }
    }
}

/// One window's finding.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Window {
    /// Centre of the window on the first record's axis, s.
    pub time_s: f64,
    /// Second clock minus first at that event, s.
    pub delay_s: f64,
    /// Peak of the normalised cross-correlation (1: the same shape).
    pub correlation: f64,
    /// Used in the fit (else: too weak a peak, or at the edge of the search).
    pub used: bool,
}

/// What [`align`] found: `t_second = t_first + offset_s + drift_ppm·1e-6 · t_first`.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct Alignment {
    /// The second clock minus the first at time 0 of the first record's axis, s.
    pub offset_s: f64,
    /// Its standard error from the scatter of the windows about the line, s.
    pub offset_std_s: f64,
    /// How much faster the second clock runs, ppm (negative: slower).
    pub drift_ppm: f64,
    /// Its standard error, ppm.
    pub drift_std_ppm: f64,
    /// r.m.s. of the windows' delays about the line, s.
    pub residual_rms_s: f64,
    /// The second record is the first's motion with the sign turned (a sensor
    /// mounted the other way up).
    pub inverted: bool,
    /// The rate both were compared at, Hz.
    pub rate_hz: f64,
    /// Each window, in time order.
    pub windows: Vec<Window>,
}

impl Alignment {
    /// The time on the first record's axis of an event the second stamps at `t_s`.
    pub fn first_time_of(&self, t_s: f64) -> f64 {
        (t_s - self.offset_s) / (1.0 + self.drift_ppm * 1e-6)
    }
}

/// Longest record the coarse search correlates as it is; longer ones are block-averaged.
const COARSE_MAX: usize = 1 << 19;

/// Find the offset and drift between the clocks of `first` and `second`.
pub fn align(first: Record<'_>, second: Record<'_>, s: &Settings) -> Result<Alignment> {
    const WHAT: &str = "align";
    for r in [&first, &second] {
        check_finite(WHAT, r.values)?;
        check_rate(WHAT, r.rate_hz)?;
        if !r.t0_s.is_finite() {
            return Err(IdentifyError::BadParameter {
                what: WHAT,
                name: "t0_s",
                value: r.t0_s,
                why: "a record's start must be a number",
            });
        }
    }
    let bad = |name, value, why| Err(IdentifyError::BadParameter { what: WHAT, name, value, why });
    if !(s.window_s.is_finite() && s.window_s > 0.0) {
        return bad("window_s", s.window_s, "it must be a positive number of seconds");
    }
    if s.windows < 2 {
        return bad("windows", s.windows as f64, "a drift needs at least 2 windows");
    }
    if !(s.max_drift_ppm.is_finite() && (0.0..=100_000.0).contains(&s.max_drift_ppm)) {
        return bad("max_drift_ppm", s.max_drift_ppm, "it must be between 0 and 100000 ppm");
    }
    if !(s.min_correlation > 0.0 && s.min_correlation < 1.0) {
        return bad("min_correlation", s.min_correlation, "it must be between 0 and 1");
    }
    let rate = first.rate_hz.min(second.rate_hz);
    let a = centred(WHAT, &resample(first, rate))?;
    let b = centred(WHAT, &resample(second, rate))?;
    let w = (s.window_s * rate).round() as usize;
    if w < 16 {
        return bad("window_s", s.window_s, "a window must hold at least 16 samples at the lower of the two rates");
    }
    let shorter = a.len().min(b.len());
    if shorter < 2 * w {
        return Err(IdentifyError::TooShort {
            what: WHAT,
            samples: shorter,
            rate_hz: rate,
            seconds: shorter as f64 / rate,
            needed_s: 2.0 * w as f64 / rate,
        });
    }

    // Coarse: the whole records, B's shift (in samples) that best matches A.
    let q = a.len().max(b.len()).div_ceil(COARSE_MAX).max(1);
    let (ca, cb) = (block_means(&a, q), block_means(&b, q));
    let n = ca.len().max(cb.len());
    let pad = |x: &[f64]| {
        let mut v = x.to_vec();
        v.resize(n, 0.0);
        v
    };
    let cc = spectral::cross_correlation(&pad(&ca), &pad(&cb))?;
    let need = ca.len().min(cb.len()).div_ceil(2);
    let mut best: Option<(i64, f64)> = None;
    for (k, c) in cc.iter().enumerate() {
        let shift = k as i64 - (n as i64 - 1);
        let overlap = (ca.len() as i64).min(cb.len() as i64 - shift) - 0.max(-shift);
        if overlap < need as i64 {
            continue;
        }
        let score = c / overlap as f64;
        if best.is_none_or(|(_, b)| score.abs() > b.abs()) {
            best = Some((shift, score));
        }
    }
    let Some((coarse, score)) = best else {
        return Err(IdentifyError::NotFound { what: WHAT, why: "the records do not overlap by half".into() });
    };
    let sign = if score < 0.0 { -1.0 } else { 1.0 };
    let coarse = coarse * q as i64;

    // Windows over the part of A that B covers at the coarse shift, kept clear of
    // B's ends by what the drift may move them.
    let margin = (s.max_drift_ppm * 1e-6 * shorter as f64).ceil() as i64 + 2 * q as i64 + 4;
    let lo = 0.max(margin - coarse) as usize;
    let hi = (a.len() as i64).min(b.len() as i64 - coarse - margin).max(lo as i64) as usize;
    if hi - lo < 2 * w {
        return Err(IdentifyError::TooShort {
            what: WHAT,
            samples: hi - lo,
            rate_hz: rate,
            seconds: (hi - lo) as f64 / rate,
            needed_s: 2.0 * w as f64 / rate,
        });
    }
    let count = s.windows.min((hi - lo) / w);
    let starts: Vec<usize> = (0..count).map(|j| lo + j * (hi - lo - w) / (count - 1)).collect();
    let half = (w as f64 - 1.0) / 2.0;
    let centre_s = |i0: usize| first.t0_s + (i0 as f64 + half) / rate;
    // The first pass: each window's match in B near the coarse shift, within what the
    // drift may move it, as a delay at the window's centre.
    let first_pass = starts
        .iter()
        .map(|&i0| {
            let (delay_s, correlation, used) = match peak(&a[i0..i0 + w], &b, i0 as i64 + coarse, margin, sign)? {
                Some((j, c, inside)) => {
                    (second.t0_s + (j + half) / rate - centre_s(i0), c, inside && c >= s.min_correlation)
                }
                None => (f64::NAN, 0.0, false),
            };
            Ok(Window { time_s: centre_s(i0), delay_s, correlation, used })
        })
        .collect::<Result<Vec<Window>>>()?;
    let (o, d, _) = fit_line(&first_pass).ok_or_else(|| too_few(&first_pass, s))?;
    // Within a window the first pass's lag moves by the drift (2 ms over 10 s at
    // 200 ppm), and a parabola through a broad, lopsided peak (a mostly slow motion)
    // is pulled aside. So each window is compared again with B interpolated at the
    // instants the line maps A's samples to, moved by e: at e and one sample either
    // side, the three from one interpolated stretch so that each has B's noise
    // smoothed alike (linear interpolation halves white noise's variance half-way
    // between samples, and a correlation with the smoothed values is higher), and e
    // moves to the parabola's vertex, three times over, until the peak is centred.
    let windows: Vec<Window> = starts
        .iter()
        .zip(&first_pass)
        .map(|(&i0, w1)| {
            let aw = demeaned(&a[i0..i0 + w]);
            let ea: f64 = aw.iter().map(|v| v * v).sum();
            let t_c = centre_s(i0);
            let mut y = vec![0.0; w + 2];
            let mut three = |e_s: f64| -> Option<[f64; 3]> {
                for (k, v) in y.iter_mut().enumerate() {
                    let t = first.t0_s + (i0 as f64 + k as f64 - 1.0) / rate;
                    *v = at(second, t + o + d * t + e_s)?;
                }
                let mut out = [0.0; 3];
                for (j, r) in out.iter_mut().enumerate() {
                    let seg = demeaned(&y[j..j + w]);
                    let dot: f64 = aw.iter().zip(&seg).map(|(x, y)| x * y).sum();
                    let eb: f64 = seg.iter().map(|v| v * v).sum();
                    if eb <= 0.0 || ea <= 0.0 {
                        return None;
                    }
                    *r = sign * dot / (ea * eb).sqrt();
                }
                Some(out)
            };
            // Start from the first pass's own finding for the window.
            let mut e = if w1.delay_s.is_finite() { w1.delay_s - (o + d * t_c) } else { 0.0 };
            let step = (1.0 + d) / rate;
            let mut c = None;
            for _ in 0..3 {
                let Some([l, m, r]) = three(e) else {
                    c = None;
                    break;
                };
                let den = l - 2.0 * m + r;
                e += if den < 0.0 { (0.5 * (l - r) / den).clamp(-1.0, 1.0) * step } else { 0.0 };
                c = Some(m);
            }
            let c = c.and_then(|_| three(e)).map(|[_, m, _]| m);
            Ok(match c {
                Some(c) => Window {
                    time_s: t_c,
                    delay_s: o + d * t_c + e,
                    correlation: c,
                    used: w1.used && c >= s.min_correlation,
                },
                None => Window { time_s: t_c, delay_s: f64::NAN, correlation: 0.0, used: false },
            })
        })
        .collect::<Result<Vec<Window>>>()?;
    let line = fit_line(&windows).ok_or_else(|| too_few(&windows, s))?;
    let (offset_s, drift, (offset_std_s, drift_std, residual_rms_s)) = line;
    Ok(Alignment {
        offset_s,
        offset_std_s,
        drift_ppm: drift * 1e6,
        drift_std_ppm: drift_std * 1e6,
        residual_rms_s,
        inverted: sign < 0.0,
        rate_hz: rate,
        windows,
    })
}

fn too_few(windows: &[Window], s: &Settings) -> IdentifyError {
    let used = windows.iter().filter(|w| w.used).count();
    let best = windows.iter().map(|w| w.correlation).fold(0.0, f64::max);
    IdentifyError::NotFound {
        what: "align",
        why: format!(
            "{used} of {} windows have a correlation peak of at least {} (the best is {best:.3}); the records may \
             not hold the same motion, or it repeats (a pure sine); try other signals, longer windows \
             (window_s), or a lower min_correlation",
            windows.len(),
            s.min_correlation
        ),
    }
}

/// `r` at `rate` on its own grid (from its first sample), linearly interpolated.
fn resample(r: Record<'_>, rate: f64) -> Vec<f64> {
    let x = r.values;
    if r.rate_hz == rate || x.len() < 2 {
        return x.to_vec();
    }
    let step = r.rate_hz / rate;
    let n = ((x.len() - 1) as f64 / step).floor() as usize + 1;
    (0..n)
        .map(|k| {
            let p = k as f64 * step;
            let i = (p.floor() as usize).min(x.len() - 2);
            let f = p - i as f64;
            x[i] + f * (x[i + 1] - x[i])
        })
        .collect()
}

/// `r` at time `t_s` on its clock, linearly interpolated; `None` outside it.
fn at(r: Record<'_>, t_s: f64) -> Option<f64> {
    let p = (t_s - r.t0_s) * r.rate_hz;
    let x = r.values;
    if !(p >= 0.0 && p <= (x.len() - 1) as f64) {
        return None;
    }
    let i = (p.floor() as usize).min(x.len().saturating_sub(2));
    let f = p - i as f64;
    Some(if x.len() == 1 { x[0] } else { x[i] + f * (x[i + 1] - x[i]) })
}

/// `x` less its mean; an error when nothing is left (a constant signal).
fn centred(what: &'static str, x: &[f64]) -> Result<Vec<f64>> {
    let v = demeaned(x);
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(f64::MIN_POSITIVE);
    if v.iter().all(|d| d.abs() <= 1e-12 * scale) {
        return Err(IdentifyError::NotFound {
            what,
            why: "a record is constant: there is no motion to align on; choose a signal that moves".into(),
        });
    }
    Ok(v)
}

fn demeaned(x: &[f64]) -> Vec<f64> {
    let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
    x.iter().map(|v| v - mean).collect()
}

fn block_means(x: &[f64], q: usize) -> Vec<f64> {
    if q == 1 {
        return x.to_vec();
    }
    x.chunks(q).map(|c| c.iter().sum::<f64>() / c.len() as f64).collect()
}

/// The position in `b` (fractional) where `aw` matches best, searching starts
/// `centre − m ..= centre + m` (clipped to `b`), by the normalised correlation times
/// `sign`: `(position, correlation, peak inside the search)`; `None` when no start
/// fits.
fn peak(aw: &[f64], b: &[f64], centre: i64, m: i64, sign: f64) -> Result<Option<(f64, f64, bool)>> {
    let w = aw.len() as i64;
    let from = (centre - m).max(0);
    let to = (centre + m).min(b.len() as i64 - w);
    if to < from {
        return Ok(None);
    }
    let seg = &b[from as usize..(to + w) as usize];
    let l = seg.len();
    // Each stretch of seg is compared less its own mean, as aw is: with the whole
    // records' means, a window of slow motion is off by a constant that pulls the
    // peak aside.
    let mut padded = demeaned(aw);
    let ea: f64 = padded.iter().map(|v| v * v).sum();
    padded.resize(l, 0.0);
    let cc = spectral::cross_correlation(&padded, seg)?;
    // Sum and energy of each w-long stretch of seg, by running sums.
    let (mut sum, mut sq) = (vec![0.0; l + 1], vec![0.0; l + 1]);
    for (k, v) in seg.iter().enumerate() {
        sum[k + 1] = sum[k] + v;
        sq[k + 1] = sq[k] + v * v;
    }
    let starts = (to - from + 1) as usize;
    let wu = w as usize;
    let rho: Vec<f64> = (0..starts)
        .map(|k| {
            let s = sum[k + wu] - sum[k];
            let eb = (sq[k + wu] - sq[k] - s * s / w as f64).max(0.0);
            let d = (ea * eb).sqrt();
            if d > 0.0 { sign * cc[l - 1 + k] / d } else { 0.0 }
        })
        .collect();
    let (k, &c) = rho.iter().enumerate().fold((0, &f64::NEG_INFINITY), |m, e| if e.1 > m.1 { e } else { m });
    let inside = k > 0 && k + 1 < rho.len();
    let frac = if inside {
        let (l, r) = (rho[k - 1], rho[k + 1]);
        let den = l - 2.0 * c + r;
        if den < 0.0 { (0.5 * (l - r) / den).clamp(-0.5, 0.5) } else { 0.0 }
    } else {
        0.0
    };
    Ok(Some((from as f64 + k as f64 + frac, c, inside)))
}

/// Least squares `delay = offset + drift · t` over the used windows: `(offset, drift,
/// (offset's standard error, drift's, r.m.s. residual))`; `None` with fewer than two.
fn fit_line(windows: &[Window]) -> Option<(f64, f64, (f64, f64, f64))> {
    let used: Vec<&Window> = windows.iter().filter(|w| w.used).collect();
    let n = used.len();
    if n < 2 {
        return None;
    }
    let nf = n as f64;
    let tm = used.iter().map(|w| w.time_s).sum::<f64>() / nf;
    let dm = used.iter().map(|w| w.delay_s).sum::<f64>() / nf;
    let sxx: f64 = used.iter().map(|w| (w.time_s - tm).powi(2)).sum();
    let sxy: f64 = used.iter().map(|w| (w.time_s - tm) * (w.delay_s - dm)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let drift = sxy / sxx;
    let offset = dm - drift * tm;
    let ss: f64 = used.iter().map(|w| (w.delay_s - offset - drift * w.time_s).powi(2)).sum();
    let rms = (ss / nf).sqrt();
    let (se_offset, se_drift) = if n > 2 {
        let s2 = ss / (nf - 2.0);
        ((s2 * (1.0 / nf + tm * tm / sxx)).sqrt(), (s2 / sxx).sqrt())
    } else {
        (f64::NAN, f64::NAN)
    };
    Some((offset, drift, (se_offset, se_drift, rms)))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A motion that does not repeat: sinusoids 0.1 to 20 Hz with incommensurate
    /// frequencies and fixed phases, at time `t` on the true clock.
    fn motion(t: f64) -> f64 {
        (0..24)
            .map(|k| {
                let f = 0.1 * 1.21f64.powi(k);
                let phase = 0.7 * f64::from(k * k);
                (2.0 * std::f64::consts::PI * f * t + phase).sin() / (1.0 + f)
            })
            .sum()
    }

    /// Samples of the motion at `rate_hz` from `t0_s` on a clock that reads
    /// `true + offset + drift·true`.
    fn sampled(n: usize, rate_hz: f64, t0_s: f64, offset_s: f64, drift: f64) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let clock = t0_s + k as f64 / rate_hz;
                motion((clock - offset_s) / (1.0 + drift))
            })
            .collect()
    }

    #[test]
    fn recovers_a_known_offset_and_drift() {
        // First clock true; the second 12.5 ms ahead and 200 ppm fast, sampled at
        // another rate and started 3 s later on its own clock.
        let a = sampled(120 * 500, 500.0, 0.0, 0.0, 0.0);
        let b = sampled(110 * 400, 400.0, 3.0, 0.0125, 200e-6);
        let r = align(
            Record { t0_s: 0.0, rate_hz: 500.0, values: &a },
            Record { t0_s: 3.0, rate_hz: 400.0, values: &b },
            &Settings::default(),
        )
        .unwrap();
        assert!(!r.inverted);
        assert_eq!(r.rate_hz, 400.0);
        // Without noise the estimate is unbiased to a thousandth of a sample at 400 Hz
        // (2.5 µs) and 0.05 ppm: what is left is the linear interpolation of the two
        // records.
        assert!((r.offset_s - 0.0125).abs() < 2.5e-6, "offset {}", r.offset_s);
        assert!((r.drift_ppm - 200.0).abs() < 0.05, "drift {}", r.drift_ppm);
        assert!(r.residual_rms_s < 2.5e-6, "{r:#?}");
        eprintln!("noiseless: offset {} s, drift {} ppm", r.offset_s, r.drift_ppm);
        assert!(r.windows.iter().all(|w| w.used && w.correlation > 0.999_99), "{:?}", r.windows);
        // The mapping undoes the clocks: an event at 50 s true is at 50 s on A.
        let tb = 50.0 + 0.0125 + 200e-6 * 50.0;
        assert!((r.first_time_of(tb) - 50.0).abs() < 0.5e-3);
    }

    #[test]
    fn an_inverted_noisy_sensor_and_a_large_offset_are_found_within_their_standard_errors() {
        let a = sampled(60 * 200, 200.0, 0.0, 0.0, 0.0);
        // Uniform noise of r.m.s. 0.29 on a motion of r.m.s. about 1.3 (times 2 here).
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let b: Vec<f64> = sampled(60 * 200, 200.0, 0.0, -7.3, -50e-6)
            .iter()
            .map(|v| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                -2.0 * v + 1.0 + (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let r = align(
            Record { t0_s: 0.0, rate_hz: 200.0, values: &a },
            Record { t0_s: 0.0, rate_hz: 200.0, values: &b },
            &Settings { window_s: 5.0, ..Settings::default() },
        )
        .unwrap();
        assert!(r.inverted);
        assert!((r.offset_s + 7.3).abs() < 4.0 * r.offset_std_s, "{r:#?}");
        assert!((r.drift_ppm + 50.0).abs() < 4.0 * r.drift_std_ppm, "{r:#?}");
        // Noise on a mostly slow motion scatters the windows by about a seventh of a
        // sample; the offset is still within a fifth of one.
        assert!((r.offset_s + 7.3).abs() < 1e-3, "{r:#?}");
    }

    #[test]
    fn constant_short_and_unrelated_records_are_refused() {
        let a = sampled(60 * 200, 200.0, 0.0, 0.0, 0.0);
        let flat = vec![1.0; 60 * 200];
        fn rec(v: &[f64]) -> Record<'_> {
            Record { t0_s: 0.0, rate_hz: 200.0, values: v }
        }
        let e = align(rec(&a), rec(&flat), &Settings::default()).unwrap_err().to_string();
        assert!(e.contains("constant"), "{e}");
        let e = align(rec(&a), rec(&a[..300]), &Settings::default()).unwrap_err().to_string();
        assert!(e.contains("shorter than the 20.000 s"), "{e}");
        // White noise from a fixed generator has nothing in common with the motion.
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let noise: Vec<f64> = (0..a.len())
            .map(|_| {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
            })
            .collect();
        let e = align(rec(&a), rec(&noise), &Settings::default()).unwrap_err().to_string();
        assert!(e.contains("windows have a correlation peak"), "{e}");
        let e = align(rec(&a), rec(&a), &Settings { windows: 1, ..Settings::default() }).unwrap_err().to_string();
        assert!(e.contains("at least 2 windows"), "{e}");
    }
}
