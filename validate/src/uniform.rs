//! The checks every analysed signal passes, sample by sample as it is read: time
//! stamps are numbers and increase, the spacing is uniform within 50 % of its median
//! (CAN receive times jitter; a gap is more), and no value is NaN or infinite.
//!
//! The median spacing and the sample rate the numerics start with come from the first
//! [`PROBE`] intervals, which are held until then; everything after is checked and
//! handed on as it arrives, so a check costs memory of the probe, not of the record.
//! The rate reported at the end is the whole record's, `(n − 1) / (t_last − t_first)`,
//! unless the user gave one.

use std::path::{Path, PathBuf};

use crate::{Result, ValidateError};

/// Intervals that set the median spacing and the starting rate (3.2 s at 1280 Hz).
pub(crate) const PROBE: usize = 4096;

/// A signal's checks while it streams. `out(rate_hz, values)` receives checked values
/// in order; `rate_hz` is the probe's (or the user's) and is the same on every call.
#[derive(Debug)]
pub(crate) struct Uniform {
    file: PathBuf,
    name: String,
    rate_override: Option<f64>,
    samples: usize,
    first_s: f64,
    last_s: f64,
    probe_t: Vec<f64>,
    probe_v: Vec<f64>,
    /// Median spacing and starting rate, once the probe is full.
    spacing: Option<(f64, f64)>,
}

/// What [`Uniform::finish`] found.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Checked {
    /// Samples that passed.
    pub samples: usize,
    /// Time of the first, s.
    pub start_s: f64,
    /// The whole record's rate (or the user's), Hz.
    pub rate_hz: f64,
}

impl Uniform {
    pub(crate) fn new(file: &Path, name: &str, rate_override: Option<f64>) -> Uniform {
        Uniform {
            file: file.to_path_buf(),
            name: name.to_string(),
            rate_override,
            samples: 0,
            first_s: f64::NAN,
            last_s: f64::NAN,
            probe_t: Vec::new(),
            probe_v: Vec::new(),
            spacing: None,
        }
    }

    fn data(&self, message: String) -> ValidateError {
        ValidateError::Data { path: self.file.clone(), signal: self.name.clone(), message }
    }

    /// Check the stamps and values of one sample, `n` from 0, against the previous.
    fn check_one(&self, n: usize, prev_s: f64, t: f64, v: f64) -> Result<()> {
        if !t.is_finite() {
            return Err(self.data(format!("time stamp {} is not a number", n + 1)));
        }
        if n > 0 && t - prev_s <= 0.0 {
            return Err(self.data(format!("time goes backwards or repeats at {t:.6} s (sample {})", n + 1)));
        }
        if !v.is_finite() {
            return Err(self.data(format!(
                "value at {t:.4} s is {v} (a gap or a sensor fault); analyse a window without it (--start/--end)"
            )));
        }
        Ok(())
    }

    fn check_gap(&self, prev_s: f64, t: f64, median: f64) -> Result<()> {
        if t - prev_s > 1.5 * median {
            return Err(self.data(format!(
                "gap of {:.4} s at {prev_s:.4} s (the signal is sampled every {median:.6} s); analyse a window \
                 without it (--start/--end) or fill it first",
                t - prev_s
            )));
        }
        Ok(())
    }

    /// Check the probe's spacing and hand its values on.
    fn close_probe(&mut self, out: &mut dyn FnMut(f64, &[f64]) -> Result<()>) -> Result<()> {
        let mut dts: Vec<f64> = self.probe_t.windows(2).map(|p| p[1] - p[0]).collect();
        dts.sort_by(f64::total_cmp);
        let median = dts.get(dts.len() / 2).copied().unwrap_or(f64::NAN);
        for p in self.probe_t.windows(2) {
            self.check_gap(p[0], p[1], median)?;
        }
        let n = self.probe_t.len();
        let rate = self.rate_override.unwrap_or((n - 1) as f64 / (self.probe_t[n - 1] - self.probe_t[0]));
        self.spacing = Some((median, rate));
        let values = std::mem::take(&mut self.probe_v);
        self.probe_t = Vec::new();
        out(rate, &values)
    }

    /// Take the next samples of the signal. The probe takes exactly its first
    /// [`PROBE`] + 1 samples, however the source cuts them into chunks, so the rate the
    /// numerics start with does not depend on the file's layout.
    pub(crate) fn push(&mut self, t: &[f64], v: &[f64], out: &mut dyn FnMut(f64, &[f64]) -> Result<()>) -> Result<()> {
        let (mut t, mut v) = (t, v);
        if self.spacing.is_none() {
            let k = (PROBE + 1 - self.probe_t.len()).min(t.len());
            self.check_run(&t[..k], &v[..k], None)?;
            self.probe_t.extend_from_slice(&t[..k]);
            self.probe_v.extend_from_slice(&v[..k]);
            (t, v) = (&t[k..], &v[k..]);
            if self.probe_t.len() <= PROBE {
                return Ok(());
            }
            self.close_probe(out)?;
        }
        let median = self.spacing.map(|s| s.0);
        self.check_run(t, v, median)?;
        match self.spacing {
            Some((_, rate)) if !v.is_empty() => out(rate, v),
            _ => Ok(()),
        }
    }

    /// Check a run of samples that follows those seen, and count it.
    fn check_run(&mut self, t: &[f64], v: &[f64], median: Option<f64>) -> Result<()> {
        let mut prev = self.last_s;
        for (k, (&ti, &vi)) in t.iter().zip(v).enumerate() {
            self.check_one(self.samples + k, prev, ti, vi)?;
            if let Some(m) = median {
                self.check_gap(prev, ti, m)?;
            }
            prev = ti;
        }
        if self.samples == 0
            && let Some(&t0) = t.first()
        {
            self.first_s = t0;
        }
        self.samples += t.len();
        self.last_s = prev;
        Ok(())
    }

    /// The end of the signal: a record of fewer than two samples in the window is
    /// refused (`span_s`, the source's whole span, goes into the message).
    pub(crate) fn finish(
        mut self,
        window: &crate::analyze::Window,
        span_s: (f64, f64),
        out: &mut dyn FnMut(f64, &[f64]) -> Result<()>,
    ) -> Result<Checked> {
        if self.samples < 2 {
            return Err(self.data(format!(
                "{} sample(s) in the window{}; the signal spans {:.3} to {:.3} s",
                self.samples,
                match (window.start_s, window.end_s) {
                    (None, None) => String::new(),
                    (Some(a), None) => format!(" from {a} s to the end"),
                    (None, Some(b)) => format!(" up to {b} s"),
                    (Some(a), Some(b)) => format!(" {a} to {b} s"),
                },
                span_s.0,
                span_s.1
            )));
        }
        if self.spacing.is_none() {
            self.close_probe(out)?;
        }
        let rate_hz = self.rate_override.unwrap_or((self.samples - 1) as f64 / (self.last_s - self.first_s));
        Ok(Checked { samples: self.samples, start_s: self.first_s, rate_hz })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analyze::Window;

    /// Stream `t`, `v` in pieces of `piece` samples; the rate each call saw, the values
    /// passed on, and the result.
    fn stream(t: &[f64], v: &[f64], piece: usize) -> (Vec<f64>, Vec<f64>, Result<Checked>) {
        let (mut rates, mut got) = (Vec::new(), Vec::new());
        let mut take = |r: f64, x: &[f64]| {
            rates.push(r);
            got.extend_from_slice(x);
            Ok(())
        };
        let mut u = Uniform::new(Path::new("f.csv"), "a", None);
        for (a, b) in t.chunks(piece).zip(v.chunks(piece)) {
            if let Err(e) = u.push(a, b, &mut take) {
                return (rates, got, Err(e));
            }
        }
        let r = u.finish(&Window::default(), (0.0, 0.0), &mut take);
        (rates, got, r)
    }

    /// The starting rate comes from exactly the first PROBE intervals whatever the
    /// pieces; every value is passed on once, in order; the final rate is the whole
    /// record's. A gap after the probe and a NaN are found where they are.
    #[test]
    fn the_probe_does_not_depend_on_how_the_record_is_cut() {
        // Jittered stamps whose mean spacing drifts, so probes of other lengths differ.
        let n = 20_000;
        let t: Vec<f64> =
            (0..n).map(|i| i as f64 * 0.001 * (1.0 + i as f64 * 1e-7) + 1e-5 * ((i * 7919) % 13) as f64).collect();
        let v: Vec<f64> = (0..n).map(|i| (i as f64).sin()).collect();
        let (rates, got, r) = stream(&t, &v, 65_536);
        let want = PROBE as f64 / (t[PROBE] - t[0]);
        assert!(rates.iter().all(|r| *r == want), "{rates:?} vs {want}");
        assert_eq!(got, v);
        let c = r.unwrap();
        assert_eq!((c.samples, c.rate_hz), (n, (n - 1) as f64 / (t[n - 1] - t[0])));
        for piece in [1, 7, 1000, 4097] {
            let (r2, g2, _) = stream(&t, &v, piece);
            assert!(r2.iter().all(|r| *r == want), "pieces of {piece}");
            assert_eq!(g2, v, "pieces of {piece}");
        }
        let mut gap = t.clone();
        for x in &mut gap[10_000..] {
            *x += 0.01;
        }
        let e = stream(&gap, &v, 333).2.unwrap_err().to_string();
        assert!(e.contains("gap of 0.011") && e.contains("f.csv"), "{e}");
        let mut bad = v.clone();
        bad[100] = f64::NAN;
        let e = stream(&t, &bad, 50).2.unwrap_err().to_string();
        assert!(e.contains("is NaN"), "{e}");
        let e = stream(&t[..1], &v[..1], 5).2.unwrap_err().to_string();
        assert!(e.contains("1 sample(s) in the window"), "{e}");
    }
}
