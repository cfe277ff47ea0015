//! Signals as plain series, for identification and validation: what
//! [`crate::Recording`] reads the decoded channels into.
//!
//! Times are seconds since the recording's start (the earliest `log_time` in the
//! file), with the absolute start kept beside them. A multiplexed signal a message did
//! not carry is `None` in a [`Table`] and simply absent from a [`Series`].

use crate::counter::{CounterReport, reconstruct};

/// One decoded message's samples.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// The bus.
    pub bus: String,
    /// The DBC message.
    pub message: String,
    /// Signal names, in schema order.
    pub signals: Vec<String>,
    /// Unit per signal ("" when the DBC gives none).
    pub units: Vec<String>,
    /// Receive time of each sample, ns since the epoch.
    pub time_ns: Vec<u64>,
    /// `columns[i][k]`: signal `i` of sample `k`.
    pub columns: Vec<Vec<Option<f64>>>,
    /// The message's sample counter: (signal index, width in bits).
    pub counter: Option<(usize, u32)>,
}

impl Table {
    /// Times in seconds since `start_ns` (negative before it): the receive times, or, with a nominal rate
    /// and a sample counter, the time base rebuilt from the counter (receive times
    /// jitter, the counter does not). Also returns the counter's gaps and resets.
    pub fn times_s(
        &self,
        start_ns: u64,
        counter_rate_hz: Option<f64>,
    ) -> Result<(Vec<f64>, Option<CounterReport>), String> {
        let received: Vec<f64> = self.time_ns.iter().map(|t| crate::time::seconds_since(*t, start_ns)).collect();
        let Some(rate) = counter_rate_hz else { return Ok((received, None)) };
        if !(rate.is_finite() && rate > 0.0) {
            return Err(format!("the nominal rate must be a positive number of Hz, not {rate}"));
        }
        let Some((i, bits)) = self.counter else {
            return Err(format!("{}/{} has no sample counter to rebuild its time base from", self.bus, self.message));
        };
        let counters: Option<Vec<u64>> =
            self.columns[i].iter().map(|v| v.filter(|x| *x >= 0.0 && x.fract() == 0.0).map(|x| x as u64)).collect();
        let counters = counters.ok_or_else(|| {
            format!("{}/{}.{} is not a whole, non-negative counter", self.bus, self.message, self.signals[i])
        })?;
        let (t, report) = reconstruct(&counters, &received, bits, rate);
        Ok((t, Some(report)))
    }
}

/// One signal over time.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// `bus/Message.signal`
    pub name: String,
    /// Its unit ("" when unknown).
    pub unit: String,
    /// Absolute time of `time_s = 0`, ns since the epoch.
    pub start_ns: u64,
    /// Sample times, s since `start_ns`.
    pub time_s: Vec<f64>,
    /// Sample values.
    pub values: Vec<f64>,
}

/// Every signal of `tables` as `bus/Message.signal`, the name that is never ambiguous,
/// sorted.
pub fn qualified_names(tables: &[Table]) -> Vec<String> {
    let mut names: Vec<String> =
        tables.iter().flat_map(|t| t.signals.iter().map(move |s| format!("{}/{}.{s}", t.bus, t.message))).collect();
    names.sort();
    names
}

/// Signals put on one time axis (see [`align`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Aligned {
    /// The rows' times, s since the start, in order.
    pub time_s: Vec<f64>,
    /// Per signal, its value in each row and, when some rows have none, which have
    /// one (`None` when every row has a value).
    pub columns: Vec<(Vec<f64>, Option<Vec<bool>>)>,
}

/// Put `series` on one time axis, losing no sample. Signals of one message share
/// their times and come back as they are, without a validity mask. Otherwise the
/// rows are the union of the times, a time that one signal has `k` times (two frames
/// received in the same microsecond) taking `k` rows, and a signal has NaN (and
/// `false`) in the rows it has no sample for. Each series' times must be in order.
pub fn align(series: &[Series]) -> Aligned {
    let Some(first) = series.first() else { return Aligned { time_s: Vec::new(), columns: Vec::new() } };
    if series.iter().all(|s| s.time_s == first.time_s) {
        return Aligned {
            time_s: first.time_s.clone(),
            columns: series.iter().map(|s| (s.values.clone(), None)).collect(),
        };
    }
    let rows = series.iter().map(|s| s.time_s.len()).max().unwrap_or(0);
    let mut time_s = Vec::with_capacity(rows);
    let mut columns: Vec<(Vec<f64>, Vec<bool>)> =
        series.iter().map(|_| (Vec::with_capacity(rows), Vec::with_capacity(rows))).collect();
    let mut next = vec![0usize; series.len()];
    let mut runs = vec![0usize; series.len()];
    // The earliest time any series has left, then as many rows as the series that has
    // it most often.
    while let Some(t) = series.iter().zip(&next).filter_map(|(s, &k)| s.time_s.get(k).copied()).min_by(f64::total_cmp) {
        for ((s, &k), run) in series.iter().zip(&next).zip(runs.iter_mut()) {
            *run = s.time_s[k.min(s.time_s.len())..].iter().take_while(|&&x| x == t).count();
        }
        let height = runs.iter().copied().max().unwrap_or(0);
        for r in 0..height {
            time_s.push(t);
            for (((s, &k), &run), (values, valid)) in series.iter().zip(&next).zip(&runs).zip(columns.iter_mut()) {
                values.push(if r < run { s.values[k + r] } else { f64::NAN });
                valid.push(r < run);
            }
        }
        for (k, run) in next.iter_mut().zip(&runs) {
            *k += run;
        }
    }
    Aligned { time_s, columns: columns.into_iter().map(|(v, ok)| (v, Some(ok))).collect() }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn series(time_s: &[f64], values: &[f64]) -> Series {
        Series { name: "x".into(), unit: String::new(), start_ns: 0, time_s: time_s.to_vec(), values: values.to_vec() }
    }

    #[test]
    fn signals_of_one_message_come_back_as_they_are() {
        let a = series(&[0.0, 0.1, 0.1, 0.2], &[1.0, 2.0, 3.0, 4.0]);
        let b = series(&[0.0, 0.1, 0.1, 0.2], &[5.0, 6.0, 7.0, 8.0]);
        let got = align(&[a.clone(), b.clone()]);
        assert_eq!(got.time_s, a.time_s);
        assert_eq!(got.columns, vec![(a.values, None), (b.values, None)]);
    }

    /// Different times interleave; a time one signal has twice takes two rows; no
    /// sample is lost and each stays in its order.
    #[test]
    fn different_times_take_the_union_without_losing_a_sample() {
        let a = series(&[0.0, 0.2, 0.2, 0.4], &[1.0, 2.0, 3.0, 4.0]);
        let b = series(&[0.1, 0.2, 0.5], &[10.0, 20.0, 30.0]);
        let got = align(&[a, b]);
        assert_eq!(got.time_s, vec![0.0, 0.1, 0.2, 0.2, 0.4, 0.5]);
        let (av, aok) = &got.columns[0];
        let (bv, bok) = &got.columns[1];
        assert_eq!(aok.as_deref(), Some(&[true, false, true, true, true, false][..]));
        assert_eq!(bok.as_deref(), Some(&[false, true, true, false, false, true][..]));
        let kept = |v: &[f64], ok: &Option<Vec<bool>>| -> Vec<f64> {
            v.iter().zip(ok.as_ref().unwrap()).filter(|(_, k)| **k).map(|(x, _)| *x).collect()
        };
        assert_eq!(kept(av, aok), vec![1.0, 2.0, 3.0, 4.0]);
        assert_eq!(kept(bv, bok), vec![10.0, 20.0, 30.0]);
        assert!(av[1].is_nan() && bv[0].is_nan());
    }

    #[test]
    fn no_series_is_an_empty_table() {
        assert_eq!(align(&[]), Aligned { time_s: Vec::new(), columns: Vec::new() });
    }
}
