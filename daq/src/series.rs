//! Signals as plain series, for identification and validation: what
//! [`crate::recording::Recording`] reads the decoded channels into.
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
    /// Times in seconds since `start_ns`: the receive times, or, with a nominal rate
    /// and a sample counter, the time base rebuilt from the counter (receive times
    /// jitter, the counter does not). Also returns the counter's gaps and resets.
    pub fn times_s(
        &self,
        start_ns: u64,
        counter_rate_hz: Option<f64>,
    ) -> Result<(Vec<f64>, Option<CounterReport>), String> {
        let received: Vec<f64> = self.time_ns.iter().map(|t| t.saturating_sub(start_ns) as f64 / 1e9).collect();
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
