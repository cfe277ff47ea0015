//! `bellows export REC --format rpc3 -o OUT.rsp`: chosen signals as an RPC III time
//! history, for a rig to play or a durability tool to read.
//!
//! RPC III has one time step for every channel, so the signals must share one time
//! base: the signals of one decoded message, at the mean spacing of its receive times
//! (refused when a spacing is off by more than half of it: a gap, or a message sent at
//! two rates), or any signals resampled onto one grid when asked (`--resample-hz`,
//! linear interpolation over the span every chosen message covers, said in the
//! report). Two passes, as MAT: the first finds each channel's count and range (the
//! short-integer scale needs the peak before a point is written), the second writes;
//! memory is one group and, when resampling, the samples the messages' interleaving
//! holds back.

use std::collections::VecDeque;
use std::path::Path;

use recording::series::Table;

use crate::rpc3::{DataType, Rpc3Writer, WriteSpec};
use crate::write::{Chosen, ExportReport, Format, TableReport, one_file, stopped_text, stream_rows};
use crate::{ExportError, Result};

/// What the first pass finds of one chosen message.
#[derive(Debug, Clone)]
struct Pass1 {
    rows: usize,
    first_s: f64,
    last_s: f64,
    /// Largest spacing and where it ends, smallest spacing.
    max_step: (f64, f64),
    min_step: f64,
    ranges: Vec<(f64, f64)>,
    /// Rows where a picked signal is missing (a multiplexed one), the first at.
    missing: Option<(usize, f64)>,
}

#[allow(clippy::too_many_arguments)]
pub(crate) fn export_rpc3(
    rec: &recording::Recording,
    input: &Path,
    out: &Path,
    include: &dyn Fn(&str, &str) -> bool,
    schemas: &[Table],
    chosen: &[Chosen],
    format: Format,
    resample_hz: Option<f64>,
) -> Result<ExportReport> {
    let path = one_file(out, format)?;
    let start_ns = rec.origin_ns();
    let sel = |m: String| ExportError::Selection(format!("{}: {m}", input.display()));
    let mut pass: Vec<Pass1> = chosen
        .iter()
        .map(|c| Pass1 {
            rows: 0,
            first_s: f64::NAN,
            last_s: f64::NAN,
            max_step: (0.0, 0.0),
            min_step: f64::INFINITY,
            ranges: vec![(f64::INFINITY, f64::NEG_INFINITY); c.picked.len()],
            missing: None,
        })
        .collect();
    stream_rows(rec, include, schemas, chosen, start_ns, None, &mut |k, time, cols| {
        let p = &mut pass[k];
        for (r, &t) in time.iter().enumerate() {
            if p.rows > 0 {
                let step = t - p.last_s;
                if step > p.max_step.0 {
                    p.max_step = (step, t);
                }
                p.min_step = p.min_step.min(step);
            } else {
                p.first_s = t;
            }
            p.last_s = t;
            for (range, col) in p.ranges.iter_mut().zip(cols) {
                match col[r] {
                    Some(v) if v.is_finite() => *range = (range.0.min(v), range.1.max(v)),
                    _ => {
                        if p.missing.is_none() {
                            p.missing = Some((p.rows, t));
                        }
                    }
                }
            }
            p.rows += 1;
        }
        Ok(())
    })?;
    let names = |k: usize| {
        let t = &schemas[chosen[k].table];
        format!("{}/{}", t.bus, t.message)
    };
    for (k, p) in pass.iter().enumerate() {
        if p.rows < 2 {
            return Err(sel(format!("{} has {} samples in the window: too few for a time history", names(k), p.rows)));
        }
        if let Some((row, t)) = p.missing {
            return Err(sel(format!(
                "{} lacks a chosen signal (multiplexed, or not a number) from sample {row} at {t:.6} s: RPC III has no \
                 gaps; choose signals every frame carries",
                names(k)
            )));
        }
    }
    let data_type = if format == Format::Rpc3Float { DataType::FloatingPoint } else { DataType::ShortInteger };
    let mut channels = Vec::new();
    let mut ranges = Vec::new();
    for (c, p) in chosen.iter().zip(&pass) {
        let t = &schemas[c.table];
        for (&i, r) in c.picked.iter().zip(&p.ranges) {
            channels.push((t.signals[i].clone(), t.units[i].clone()));
            ranges.push(*r);
        }
    }
    let date = {
        let (y, mo, d, h, mi, s) = recording::time::utc(rec.start_ns());
        format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}")
    };
    let mut notes = Vec::new();
    let (delta_t_s, samples, grid_start) = match resample_hz {
        None if chosen.len() > 1 => {
            let all: Vec<String> = (0..chosen.len()).map(names).collect();
            return Err(sel(format!(
                "the signals come from {} messages ({}), each on its own time base, and RPC III has one: give \
                 --resample-hz RATE to put them on one grid (linear interpolation), or choose one message's signals",
                all.len(),
                all.join(", ")
            )));
        }
        None => {
            let p = &pass[0];
            let step = (p.last_s - p.first_s) / (p.rows - 1) as f64;
            if p.max_step.0 > 1.5 * step || p.min_step < 0.5 * step {
                return Err(sel(format!(
                    "{} is not evenly sampled (spacings from {:.6} s to {:.6} s, the longest ending at {:.3} s, about a \
                     mean of {step:.6} s): a gap or a change of rate; give --resample-hz RATE, or --start/--end around \
                     the gap",
                    names(0),
                    p.min_step,
                    p.max_step.0,
                    p.max_step.1
                )));
            }
            notes.push(format!(
                "DELTA_T {step:.9} s, the mean spacing of {}'s receive times (from {:.6} s to {:.6} s)",
                names(0),
                p.min_step,
                p.max_step.0
            ));
            (step, p.rows, p.first_s)
        }
        Some(hz) => {
            if !(hz.is_finite() && hz > 0.0) {
                return Err(sel(format!("--resample-hz {hz} is not a positive rate")));
            }
            let from = pass.iter().map(|p| p.first_s).fold(f64::NEG_INFINITY, f64::max);
            let to = pass.iter().map(|p| p.last_s).fold(f64::INFINITY, f64::min);
            if to <= from {
                return Err(sel("the chosen messages share no time span to resample over".into()));
            }
            let n = ((to - from) * hz).floor() as usize + 1;
            notes.push(format!(
                "resampled to {hz} Hz by linear interpolation, from {from:.6} s to {:.6} s (the span every chosen \
                 message covers)",
                from + (n - 1) as f64 / hz
            ));
            (1.0 / hz, n, from)
        }
    };
    let spec = WriteSpec {
        channels: channels.clone(),
        delta_t_s,
        samples,
        ranges,
        data_type,
        pts_per_frame: 1024,
        time_type: "RESPONSE".into(),
        date,
        extra: vec![
            ("OPERATION".into(), format!("bellows {} export", env!("CARGO_PKG_VERSION"))),
            ("BELLOWS.START_S".into(), format!("{grid_start:.9}")),
        ],
    };
    let mut w = Rpc3Writer::create(&path, spec)?;
    let widths: Vec<usize> = chosen.iter().map(|c| c.picked.len()).collect();
    let stopped = match resample_hz {
        None => {
            let mut row = vec![0.0; channels.len()];
            stream_rows(rec, include, schemas, chosen, start_ns, None, &mut |_, time, cols| {
                for r in 0..time.len() {
                    for (dst, col) in row.iter_mut().zip(cols) {
                        *dst = col[r].unwrap_or(f64::NAN);
                    }
                    w.push(&row)?;
                }
                Ok(())
            })?
        }
        Some(hz) => {
            let mut grid = Grid::new(&widths, grid_start, hz, samples);
            let s = stream_rows(rec, include, schemas, chosen, start_ns, None, &mut |k, time, cols| {
                for r in 0..time.len() {
                    let v: Vec<f64> = cols.iter().map(|c| c[r].unwrap_or(f64::NAN)).collect();
                    grid.feed(k, time[r], v);
                }
                grid.emit(&mut w)
            })?;
            grid.finish(&mut w)?;
            s
        }
    };
    let file = w.finish()?;
    let stopped = stopped_text(input, stopped);
    let mut columns = vec!["time_s".to_string()];
    columns.extend(channels.iter().map(|(n, u)| if u.is_empty() { n.clone() } else { format!("{n} [{u}]") }));
    let mut report = ExportReport::new(input, start_ns, stopped);
    report.notes = notes;
    report.tables.push(TableReport {
        file,
        bus: chosen.iter().map(|c| schemas[c.table].bus.clone()).collect::<Vec<_>>().join(","),
        message: chosen.iter().map(|c| schemas[c.table].message.clone()).collect::<Vec<_>>().join(","),
        rows: samples,
        columns,
    });
    Ok(report)
}

/// Linear interpolation of several messages onto one grid, as their samples arrive:
/// a grid point is written once every message has a sample at or after it.
struct Grid {
    /// Per message: its samples not yet passed (the last before the next grid point
    /// and those after it).
    held: Vec<VecDeque<(f64, Vec<f64>)>>,
    widths: Vec<usize>,
    start_s: f64,
    rate_hz: f64,
    next: usize,
    samples: usize,
}

impl Grid {
    fn new(widths: &[usize], start_s: f64, rate_hz: f64, samples: usize) -> Grid {
        Grid { held: vec![VecDeque::new(); widths.len()], widths: widths.to_vec(), start_s, rate_hz, next: 0, samples }
    }

    fn time(&self, k: usize) -> f64 {
        self.start_s + k as f64 / self.rate_hz
    }

    fn feed(&mut self, message: usize, t: f64, values: Vec<f64>) {
        self.held[message].push_back((t, values));
    }

    /// Write every grid point that every message has passed.
    fn emit(&mut self, w: &mut Rpc3Writer) -> Result<()> {
        let mut row = Vec::with_capacity(self.widths.iter().sum());
        while self.next < self.samples {
            let t = self.time(self.next);
            if !self.held.iter().all(|h| h.back().is_some_and(|(last, _)| *last >= t)) {
                return Ok(());
            }
            row.clear();
            for h in &mut self.held {
                // Keep the last sample at or before t as the front.
                while h.len() > 1 && h[1].0 <= t {
                    h.pop_front();
                }
                let (t0, v0) = &h[0];
                match h.get(1) {
                    Some((t1, v1)) if *t0 < t => {
                        let f = (t - t0) / (t1 - t0);
                        row.extend(v0.iter().zip(v1).map(|(a, b)| a + f * (b - a)));
                    }
                    _ => row.extend_from_slice(v0),
                }
            }
            w.push(&row)?;
            self.next += 1;
        }
        Ok(())
    }

    fn finish(&mut self, w: &mut Rpc3Writer) -> Result<()> {
        self.emit(w)?;
        // The last grid point is at or before every message's last sample, so emit
        // wrote them all; anything short is a count the writer refuses.
        Ok(())
    }
}
