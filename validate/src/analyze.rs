//! The analysis commands behind `bellows psd`, `natfreq`, `leq` and `fit airspring`:
//! read signals from a recording or a table, check them (uniform sampling, no gaps, no
//! NaN), run the identification numerics, and draw plots when asked.
//!
//! Each function takes a plain config struct and returns a serialisable report; the
//! binary only parses arguments and prints.

use std::path::{Path, PathBuf};

use identify::exposure::{self, Exposure};
use identify::modal::{self, Modal, ModalOptions};
use identify::natfreq::{self, Decay, DecayOptions, SpectralMode};
use identify::spectral::{self, Peak, Welch};
use identify::weighting::Weighting;
use identify::{airspring_fit as fit, comfort};
use serde::Serialize;

use export::input::{Input, Source};

pub use crate::options::{
    AirspringOptions, AlignOptions, Band, FatigueOptions, HeightSource, LeqOptions, NatfreqMethod, NatfreqOptions,
    Posture, PsdOptions, SpringModel, Window,
};
use crate::plot::{self, Chart, Line, Scale};
use crate::uniform::Uniform;
use crate::{Result, ValidateError};

/// A uniformly sampled, checked signal.
#[derive(Debug, Clone, Serialize)]
pub struct Signal {
    /// The file it came from.
    pub file: PathBuf,
    /// Its name (`bus/Message.signal`, or the column).
    pub name: String,
    /// Its unit.
    pub unit: String,
    /// Sample rate, Hz (from the time stamps unless given).
    pub rate_hz: f64,
    /// Time of the first sample analysed, s.
    pub start_s: f64,
    /// Samples analysed.
    pub samples: usize,
    #[serde(skip)]
    /// The samples.
    pub values: Vec<f64>,
    /// About the source (a damaged recording read up to where it is readable).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
}

impl Signal {
    /// Length of the analysed record, s.
    pub fn duration_s(&self) -> f64 {
        self.samples as f64 / self.rate_hz
    }
}

impl Window {
    fn reading(&self) -> recording::read::Window {
        recording::read::Window { start_s: self.start_s, end_s: self.end_s }
    }
}

/// Read `name` from `file` and check it: times increase, the spacing is uniform
/// within 50 % (CAN receive times jitter; a gap is more), no NaN or infinite value.
pub fn load(source: &Source, name: &str, w: &Window) -> Result<Signal> {
    Ok(load_many(&source.open()?, &[name], w)?.remove(0))
}

/// Read several signals of one input in one pass and check each as [`load`] does. A
/// recording that is damaged or cut short is read up to where it is readable, and
/// that is said (in the log and in the signals' warnings).
pub fn load_many(input: &Input, names: &[&str], w: &Window) -> Result<Vec<Signal>> {
    Ok(load_timed(input, names, w)?.into_iter().map(|(s, _)| s).collect())
}

/// [`load_many`], and each signal's time grid fitted to its stamps by least squares,
/// `(t0_s, rate_hz)`: the first stamp and the mean spacing carry the jitter of the
/// first and last frames (a CAN receive time's tenth of a millisecond), the fit that
/// of all of them. With `--rate-hz`, that rate and the fitted start.
fn load_timed(input: &Input, names: &[&str], w: &Window) -> Result<Vec<(Signal, (f64, f64))>> {
    let file = match input {
        Input::Recording(r) => r.path().to_path_buf(),
        Input::Table(t) => t.path.clone(),
    };
    let read = input.read(names, &w.reading())?;
    let damage = damage_warning(&file, read.stopped.as_ref());
    read.series
        .into_iter()
        .map(|s| {
            let inside = |t: &&f64| w.start_s.is_none_or(|a| **t >= a) && w.end_s.is_none_or(|b| **t <= b);
            let times: Vec<f64> = s.time_s.iter().filter(inside).copied().collect();
            let (mut sig, note) = to_si(checked_within(&file, s, w, Some(read.span_s))?);
            sig.warnings.extend(note);
            sig.warnings.extend(damage.clone());
            let grid = fitted_grid(&times, w.rate_hz).unwrap_or((sig.start_s, sig.rate_hz));
            Ok((sig, grid))
        })
        .collect()
}

/// `t_k ≈ t0 + k / rate` by least squares over the stamps (the rate given, if it is).
fn fitted_grid(t: &[f64], rate_hz: Option<f64>) -> Option<(f64, f64)> {
    let n = t.len();
    if n < 2 {
        return None;
    }
    let km = (n - 1) as f64 / 2.0;
    let tm = t.iter().sum::<f64>() / n as f64;
    let spacing = match rate_hz {
        Some(r) => 1.0 / r,
        None => {
            let (mut sxy, mut sxx) = (0.0, 0.0);
            for (k, t) in t.iter().enumerate() {
                let dk = k as f64 - km;
                sxy += dk * (t - tm);
                sxx += dk * dk;
            }
            sxy / sxx
        }
    };
    (spacing.is_finite() && spacing > 0.0).then(|| (tm - spacing * km, 1.0 / spacing))
}

/// Check that `sig` (already in SI, see [`to_si`]) is a `quantity`, or refuse it
/// with the spellings accepted: a rig test's height, load and pressure need their
/// units. A load in kg is a weight, converted to N.
pub fn require(file: &Path, sig: &mut Signal, quantity: export::units::Quantity) -> Result<()> {
    let unit = unit_for(&sig.name, &sig.unit, quantity).map_err(|message| ValidateError::Data {
        path: file.to_path_buf(),
        signal: sig.name.clone(),
        message,
    })?;
    if unit.factor() != 1.0 {
        sig.values.iter_mut().for_each(|v| *v = unit.to_si(*v));
        sig.warnings.push(format!("{} is in {}: converted to {}", sig.name, unit.symbol, quantity.si()));
    }
    sig.unit = quantity.si().to_string();
    Ok(())
}

/// `sig` in SI when its unit is one Bellows converts (g to m/s², mm to m, kPa to Pa,
/// …; see [`export::units`]), and the note that says so; as it is otherwise.
pub fn to_si(mut sig: Signal) -> (Signal, Option<String>) {
    let Some(u) = export::units::parse(&sig.unit) else { return (sig, None) };
    let si = u.quantity.si();
    let note = (u.factor() != 1.0).then(|| {
        sig.values.iter_mut().for_each(|v| *v = u.to_si(*v));
        format!("{} is in {}: converted to {si}", sig.name, u.symbol)
    });
    sig.unit = si.to_string();
    (sig, note)
}

/// A series read by other means (an external table), checked as [`load`] checks.
pub fn checked(file: &Path, s: recording::series::Series, w: &Window) -> Result<Signal> {
    checked_within(file, s, w, None)
}

/// `--start` must come before `--end`.
fn check_window(file: &Path, signal: &str, w: &Window) -> Result<()> {
    if let (Some(a), Some(b)) = (w.start_s, w.end_s)
        && a >= b
    {
        return Err(ValidateError::Data {
            path: file.to_path_buf(),
            signal: signal.to_string(),
            message: format!("--start {a} is not before --end {b}"),
        });
    }
    Ok(())
}

/// [`checked`], where `span_s` is the source's whole span (for the message about an
/// empty window).
fn checked_within(file: &Path, s: recording::series::Series, w: &Window, span_s: Option<(f64, f64)>) -> Result<Signal> {
    check_window(file, &s.name, w)?;
    let keep = |k: &usize| w.start_s.is_none_or(|a| s.time_s[*k] >= a) && w.end_s.is_none_or(|b| s.time_s[*k] <= b);
    let kept: Vec<usize> = (0..s.time_s.len()).filter(keep).collect();
    let t: Vec<f64> = kept.iter().map(|&k| s.time_s[k]).collect();
    let v: Vec<f64> = kept.iter().map(|&k| s.values[k]).collect();
    let span = span_s.unwrap_or((s.time_s.first().copied().unwrap_or(0.0), s.time_s.last().copied().unwrap_or(0.0)));
    let mut values = Vec::with_capacity(v.len());
    let mut take = |_: f64, x: &[f64]| {
        values.extend_from_slice(x);
        Ok(())
    };
    let mut check = Uniform::new(file, &s.name, w.rate_hz);
    check.push(&t, &v, &mut take)?;
    let c = check.finish(w, span, &mut take)?;
    Ok(Signal {
        file: file.to_path_buf(),
        name: s.name,
        unit: s.unit,
        rate_hz: c.rate_hz,
        start_s: c.start_s,
        samples: c.samples,
        values,
        warnings: Vec::new(),
    })
}

/// Where a damaged or cut-short recording stops, as a warning (also logged); `None`
/// for a whole one.
pub fn damage_warning(file: &Path, stopped: Option<&recording::scan::Stop>) -> Option<String> {
    let d = stopped.map(|st| {
        format!(
            "{}: readable up to byte {} ({}); the analysis uses what comes before; `bellows recover {} OUT.mcap` \
             rebuilds the rest",
            file.display(),
            st.offset,
            st.reason,
            file.display()
        )
    })?;
    tracing::warn!("{d}");
    Some(d)
}

/// What [`stream_checked`] hands checked values to: `(signal index, name, rate_hz,
/// values)`.
type Consumer<'a> = dyn FnMut(usize, &str, f64, &[f64]) -> Result<()> + 'a;

/// Stream the signals `names` of `file` through the checks of [`load`] into one
/// consumer each, without holding them in memory. `consume(i, name, rate_hz,
/// values)` gets signal `i`'s checked values in order, at the rate its numerics
/// start with.
/// Returns each signal's description (its `values` left empty) and the damage
/// warning, if any.
pub(crate) fn stream_checked(
    source: &Source,
    names: &[&str],
    w: &Window,
    consume: &mut Consumer<'_>,
) -> Result<Vec<Signal>> {
    stream_opened(&source.open()?, source.path(), names, w, consume)
}

/// [`stream_checked`] on a source already open (`file` names it).
pub(crate) fn stream_opened(
    input: &Input,
    file: &Path,
    names: &[&str],
    w: &Window,
    consume: &mut Consumer<'_>,
) -> Result<Vec<Signal>> {
    for n in names {
        check_window(file, n, w)?;
    }
    let mut checks: Vec<Uniform> = names.iter().map(|n| Uniform::new(file, n, w.rate_hz)).collect();
    let streamed = input.stream(names, &w.reading(), &mut |i, t, v| {
        checks[i].push(t, v, &mut |rate, x| consume(i, names[i], rate, x))
    })?;
    let damage = damage_warning(file, streamed.stopped.as_ref());
    let mut out = Vec::new();
    for (i, (check, (name, unit))) in checks.into_iter().zip(streamed.signals).enumerate() {
        let c = check.finish(w, streamed.span_s, &mut |rate, x| consume(i, names[i], rate, x))?;
        out.push(Signal {
            file: file.to_path_buf(),
            name,
            unit,
            rate_hz: c.rate_hz,
            start_s: c.start_s,
            samples: c.samples,
            values: Vec::new(),
            warnings: damage.iter().cloned().collect(),
        });
    }
    Ok(out)
}

pub(crate) fn identify_err(sig: &Signal, e: identify::IdentifyError) -> ValidateError {
    ValidateError::Identify { path: sig.file.clone(), signal: sig.name.clone(), source: e }
}

/// `dir/name`, with `dir` made first.
pub(crate) fn plot_path(dir: &Path, name: &str) -> Result<PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| ValidateError::io(dir, "cannot create", e))?;
    Ok(dir.join(name))
}

/// Make a signal name safe as a file name.
pub(crate) fn stem(name: &str) -> String {
    name.chars().map(|c| if c.is_ascii_alphanumeric() || c == '_' || c == '-' { c } else { '_' }).collect()
}

// ---------------------------------------------------------------------------- psd

#[derive(Debug, Clone)]
/// What `bellows psd` analyses.
pub struct PsdConfig {
    /// The recording or table (or a table in memory).
    pub file: Source,
    /// The signal.
    pub signal: String,
    /// Which part.
    pub window: Window,
    /// How.
    pub options: PsdOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows psd` found.
pub struct PsdReport {
    /// The signal analysed.
    pub signal: Signal,
    /// Frequency resolution, Hz.
    pub resolution_hz: f64,
    /// Welch segments averaged.
    pub segments: usize,
    /// Samples per segment.
    pub segment_len: usize,
    /// r.m.s. of the mean-removed signal from the spectrum (Parseval).
    pub rms: f64,
    /// The peak in the band asked for.
    pub peak: Option<Peak>,
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// (unit)²/Hz.
    pub density: Vec<f64>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// Below this many Welch segments the density is hardly averaged, and that is said.
const FEW_SEGMENTS: usize = 4;

/// Welch PSD of one signal, with its peak and r.m.s.
pub fn psd(c: &PsdConfig) -> Result<PsdReport> {
    // Welch averaging streams: memory of one segment, however long the record.
    let mut stream: Option<(Welch, spectral::PsdStream)> = None;
    let mut sigs = stream_checked(&c.file, &[&c.signal], &c.window, &mut |_, name, rate, x| {
        let e = |e| ValidateError::Identify { path: c.file.path().to_path_buf(), signal: name.to_string(), source: e };
        let s = match &mut stream {
            Some(s) => s,
            slot => {
                let welch = Welch::for_resolution(rate, c.options.resolution_hz).map_err(e)?;
                slot.insert((welch, spectral::PsdStream::new(rate, welch).map_err(e)?))
            }
        };
        s.1.push(x).map_err(e)
    })?;
    // The density is quadratic in the signal: a signal in g, say, is averaged as read
    // and its density scaled by the square of the factor to SI after.
    let sig = sigs.remove(0);
    let factor = export::units::parse(&sig.unit).map_or(1.0, |u| u.factor());
    let (mut sig, unit_note) = to_si(sig);
    sig.warnings.extend(unit_note);
    let (welch, s) =
        stream.ok_or(identify::IdentifyError::Empty { what: "PSD input" }).map_err(|e| identify_err(&sig, e))?;
    let mut s = s.finish().map_err(|e| identify_err(&sig, e))?;
    if factor != 1.0 {
        s.density.iter_mut().for_each(|d| *d *= factor * factor);
    }
    let peak = s.peak(c.options.band_hz.0, c.options.band_hz.1);
    let mut plots = Vec::new();
    if let Some(dir) = &c.plot_dir {
        let path = plot_path(dir, &format!("psd_{}.svg", stem(&sig.name)))?;
        let y_label = format!("PSD [({})²/Hz]", if sig.unit.is_empty() { "1" } else { &sig.unit });
        let title = format!("PSD of {} (Welch, {:.3} Hz, {})", sig.name, s.resolution_hz, segments(s.segments));
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label: "frequency [Hz]",
                y_label: &y_label,
                lines: vec![Line { label: "", x: &s.freq_hz[1..], y: &s.density[1..] }],
                scale: Scale::LogLog,
                points: vec![],
            },
        )?;
        plots.push(path);
    }
    let mut warnings = sig.warnings.clone();
    if s.segments < FEW_SEGMENTS {
        warnings.push(format!(
            "{}: {} at {:.3} Hz resolution: each value of the density scatters by roughly ±{:.0} %; a coarser \
             --resolution-hz or a longer record averages more",
            sig.name,
            segments(s.segments),
            s.resolution_hz,
            100.0 / (s.segments as f64).sqrt()
        ));
    }
    Ok(PsdReport {
        warnings,
        rms: s.total_power().sqrt(),
        resolution_hz: s.resolution_hz,
        segments: s.segments,
        segment_len: welch.segment_len,
        peak,
        freq_hz: s.freq_hz,
        density: s.density,
        signal: sig,
        plots,
    })
}

// ------------------------------------------------------------------------ fatigue

#[derive(Debug, Clone)]
/// What `bellows fatigue` counts.
pub struct FatigueConfig {
    /// The recording or table (or a table in memory).
    pub file: Source,
    /// The load (or stress, strain, acceleration) signal.
    pub signal: String,
    /// Which part.
    pub window: Window,
    /// How.
    pub options: FatigueOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows fatigue` found: the cycles, their damage and how they are spread.
pub struct FatigueReport {
    /// The signal counted (values in its SI unit).
    pub signal: Signal,
    /// How cycles were taken.
    pub method: identify::fatigue::Method,
    /// What the residue counted as.
    pub residue: identify::fatigue::Residue,
    /// Cycles counted (a half cycle is 0.5).
    pub cycles: f64,
    /// Of them, half cycles (each counted 0.5 in `cycles`).
    pub half_cycles: u64,
    /// The largest range.
    pub max_range: f64,
    /// Σ n·S^m for the slope: the pseudo-damage (damage on a curve with C = 1), what a
    /// rig-to-road ratio compares.
    pub pseudo_damage: f64,
    /// The S-N slope used.
    pub slope_m: f64,
    /// The damage-equivalent range: repeated `del_cycles` times it does the same damage.
    pub del_range: f64,
    /// Its cycles.
    pub del_cycles: f64,
    /// With a reference point: the S-N curve, Miner's damage and the repeats of the
    /// record to failure (1 / damage).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sn_curve: Option<identify::fatigue::SnCurve>,
    /// With `sn_file`: the S-N curve read from it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sn_table: Option<identify::fatigue::SnTable>,
    /// Miner's damage of the record on `sn_curve` or `sn_table`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub damage: Option<f64>,
    /// Repeats of the record to failure.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub repeats_to_failure: Option<f64>,
    /// Range-mean, from-to and level-crossing counts.
    pub matrices: identify::fatigue::Matrices,
    /// Cumulative pseudo-damage at the end of each of up to 256 equal stretches of the
    /// record: (time_s, Σ n·S^m so far).
    pub damage_history: Vec<(f64, f64)>,
    /// Most turning points held at once (the memory the count took).
    pub max_residue: usize,
    /// The same damage from the record's PSD by the spectral methods (for a
    /// stationary Gaussian load), per second and over the record.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spectral: Option<SpectralFatigue>,
    /// Why there is no `spectral` (a record shorter than one PSD segment).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spectral_error: Option<String>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, Serialize)]
/// Spectral fatigue of a record: the methods' rates, their pseudo-damage over the
/// record (comparable with the rainflow count's), and the PSD they started from.
pub struct SpectralFatigue {
    /// Moments, rates and the three methods' pseudo-damage per second.
    #[serde(flatten)]
    pub rates: identify::fatigue::SpectralDamage,
    /// The record's length, s.
    pub record_s: f64,
    /// Pseudo-damage over the record: narrow band, Dirlik, Tovo-Benasciutti.
    pub pseudo_damage: [f64; 3],
    /// The PSD: frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// The PSD: (SI unit)²/Hz.
    pub density: Vec<f64>,
}

/// Rainflow counting, Miner damage and the damage-equivalent range of one signal,
/// streaming: the record is read twice (its span first, for the matrices' bins), and
/// memory is the residue, not the record.
pub fn fatigue(c: &FatigueConfig) -> Result<FatigueReport> {
    use identify::fatigue::{DamageSum, Matrices, Rainflow, Reversals, SnCurve};
    let o = &c.options;
    let bad = |name: &'static str, value: f64, why: &'static str| ValidateError::Identify {
        path: c.file.path().to_path_buf(),
        signal: c.signal.clone(),
        source: identify::IdentifyError::BadParameter { what: "fatigue", name, value, why },
    };
    if !(o.slope_m.is_finite() && o.slope_m > 0.0) {
        return Err(bad("slope_m", o.slope_m, "the S-N slope must be a positive number"));
    }
    if !(o.del_cycles.is_finite() && o.del_cycles > 0.0) {
        return Err(bad("del_cycles", o.del_cycles, "the equivalent cycles must be a positive number"));
    }
    let curve =
        o.reference_range.map(|r| SnCurve::through(o.slope_m, r, o.reference_cycles)).transpose().map_err(|e| {
            ValidateError::Identify { path: c.file.path().to_path_buf(), signal: c.signal.clone(), source: e }
        })?;
    let table = match (&o.sn_file, &curve) {
        (Some(f), Some(_)) => {
            return Err(ValidateError::Input {
                path: f.clone(),
                message: "give an S-N curve from a file or by --reference-range, not both".into(),
            });
        }
        (Some(f), None) => Some(read_sn_table(f)?),
        (None, _) => None,
    };
    // Pass 1: the span (for the bins) and the length (for the damage history).
    let (mut low, mut high, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0u64);
    let first = stream_checked(&c.file, &[&c.signal], &c.window, &mut |_, _, _, x| {
        for v in x {
            low = low.min(*v);
            high = high.max(*v);
        }
        n += x.len() as u64;
        Ok(())
    })?
    .remove(0);
    let factor = export::units::parse(&first.unit).map_or(1.0, |u| u.factor());
    let (sig, unit_note) = to_si(first);
    let (low, high) = (low * factor, high * factor);
    let matrices = Matrices::new(low, high, o.bins).map_err(|e| ValidateError::Identify {
        path: sig.file.clone(),
        signal: sig.name.clone(),
        source: e,
    })?;
    // Pass 2: count.
    struct Tally {
        sum: DamageSum,
        table: Option<identify::fatigue::SnTable>,
        table_damage: f64,
        matrices: Matrices,
        history: Vec<f64>,
        half: u64,
        stretches: u64,
        n: u64,
        slope: f64,
    }
    impl Tally {
        fn take(&mut self, cy: identify::fatigue::Cycle) {
            let d = self.sum.add(&cy, self.slope);
            if let Some(t) = &self.table {
                self.table_damage += cy.count / t.cycles_to_failure(cy.range());
            }
            self.matrices.add(&cy);
            if cy.count < 1.0 {
                self.half += 1;
            }
            let k = ((cy.end_index * self.stretches) / self.n.max(1)).min(self.stretches - 1) as usize;
            self.history[k] += d;
        }
    }
    let stretches = n.clamp(1, 256);
    let slope = o.slope_m;
    let mut t = Tally {
        sum: DamageSum::default(),
        table,
        table_damage: 0.0,
        matrices,
        history: vec![0.0; stretches as usize],
        half: 0,
        stretches,
        n,
        slope,
    };
    let mut rev = Reversals::new();
    let mut rf = Rainflow::new(o.method);
    let mut psd: Option<std::result::Result<spectral::PsdStream, identify::IdentifyError>> = None;
    let mut si = Vec::new();
    stream_checked(&c.file, &[&c.signal], &c.window, &mut |_, _, rate, x| {
        si.clear();
        si.extend(x.iter().map(|v| v * factor));
        for &v in &si {
            t.matrices.add_sample(v, 1.0 / rate);
            rev.push(v, &mut |p, i| rf.push(p, i, &mut |cy| t.take(cy)));
        }
        let stream = psd.get_or_insert_with(|| {
            Welch::for_resolution(rate, o.psd_resolution_hz).and_then(|w| spectral::PsdStream::new(rate, w))
        });
        if let Ok(s) = stream
            && let Err(e) = s.push(&si)
        {
            *stream = Err(e);
        }
        Ok(())
    })?;
    rev.finish(&mut |p, i| rf.push(p, i, &mut |cy| t.take(cy)));
    let max_residue = rf.max_residue;
    rf.finish(o.residue, &mut |cy| t.take(cy));
    let Tally { sum, matrices, history, half, table, table_damage, .. } = t;
    let mut acc = 0.0;
    let damage_history: Vec<(f64, f64)> = history
        .iter()
        .enumerate()
        .map(|(k, d)| {
            acc += d;
            (sig.start_s + ((k as u64 + 1) * n / stretches) as f64 / sig.rate_hz, acc)
        })
        .collect();
    let damage = curve.as_ref().map(|cv| sum.damage(cv)).or(table.as_ref().map(|_| table_damage));
    let record_s = sig.duration_s();
    let spectral = psd
        .ok_or(identify::IdentifyError::Empty { what: "spectral fatigue" })
        .and_then(|s| s)
        .and_then(|s| s.finish())
        .and_then(|s| {
            let rates = identify::fatigue::spectral_damage(&s.freq_hz, &s.density, slope)?;
            Ok(SpectralFatigue {
                pseudo_damage: [rates.narrow_band, rates.dirlik, rates.tovo_benasciutti].map(|d| d * record_s),
                rates,
                record_s,
                freq_hz: s.freq_hz,
                density: s.density,
            })
        });
    let (spectral, spectral_error) = match spectral {
        Ok(s) => (Some(s), None),
        Err(e) => (None, Some(e.to_string())),
    };
    let mut warnings = sig.warnings.clone();
    warnings.extend(unit_note);
    let mut plots = Vec::new();
    if let Some(dir) = &c.plot_dir {
        let unit = if sig.unit.is_empty() { "1".to_string() } else { sig.unit.clone() };
        // Exceedance: cycles with a range at or above each range bin's lower edge.
        let per_range: Vec<f64> = matrices.range_mean.iter().map(|row| row.iter().sum()).collect();
        let mut above: Vec<f64> = per_range
            .iter()
            .rev()
            .scan(0.0, |s, v| {
                *s += v;
                Some(*s)
            })
            .collect();
        above.reverse();
        let edges = &matrices.range_edges[..per_range.len()];
        let (x, y): (Vec<f64>, Vec<f64>) =
            edges.iter().zip(&above).filter(|(_, n)| **n > 0.0).map(|(e, n)| (*n, *e)).unzip();
        let path = plot_path(dir, &format!("fatigue_ranges_{}.svg", stem(&sig.name)))?;
        let title = format!("Rainflow ranges of {} ({:.0} cycles)", sig.name, sum.cycles);
        let x_label = "cycles exceeding";
        let y_label = format!("range [{unit}]");
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label,
                y_label: &y_label,
                lines: vec![Line { label: "", x: &x, y: &y }],
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        plots.push(path);
        let path = plot_path(dir, &format!("fatigue_matrix_{}.svg", stem(&sig.name)))?;
        let title = format!("Rainflow matrix of {} (cycles per cell)", sig.name);
        let (x_label, y_label) = (format!("range [{unit}]"), format!("mean [{unit}]"));
        plot::draw_heatmap(
            &path,
            &plot::Heatmap {
                title: &title,
                x_label: &x_label,
                y_label: &y_label,
                x_edges: &matrices.range_edges,
                y_edges: &matrices.level_edges,
                counts: &matrices.range_mean,
            },
        )?;
        plots.push(path);
        let levels: Vec<f64> = matrices.level_edges[1..matrices.level_edges.len() - 1].to_vec();
        let path = plot_path(dir, &format!("fatigue_crossings_{}.svg", stem(&sig.name)))?;
        let title = format!("Level crossings of {}", sig.name);
        let x_label = format!("level [{unit}]");
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label: &x_label,
                y_label: "upward crossings",
                lines: vec![Line { label: "", x: &levels, y: &matrices.crossings }],
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        plots.push(path);
        let (t, d): (Vec<f64>, Vec<f64>) =
            damage_history.iter().map(|(t, d)| (*t, d / sum.sum_n_s_m.max(f64::MIN_POSITIVE))).unzip();
        let path = plot_path(dir, &format!("fatigue_damage_{}.svg", stem(&sig.name)))?;
        let title = format!("Cumulative damage of {} (slope {})", sig.name, slope);
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label: "time [s]",
                y_label: "share of the record's damage",
                lines: vec![Line { label: "", x: &t, y: &d }],
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        plots.push(path);
    }
    Ok(FatigueReport {
        method: o.method,
        residue: o.residue,
        cycles: sum.cycles,
        half_cycles: half,
        max_range: sum.max_range,
        pseudo_damage: sum.sum_n_s_m,
        slope_m: slope,
        del_range: sum.equivalent_range(slope, o.del_cycles),
        del_cycles: o.del_cycles,
        repeats_to_failure: damage.map(|d| 1.0 / d),
        damage,
        sn_curve: curve,
        sn_table: table,
        matrices,
        damage_history,
        max_residue,
        spectral,
        spectral_error,
        plots,
        warnings,
        signal: sig,
    })
}

/// An S-N curve from a text file: per line a range and its cycles to failure,
/// separated by a comma, semicolon, tab or spaces; `#` starts a comment, and a first
/// line that is not two numbers is a header.
pub fn read_sn_table(path: &Path) -> Result<identify::fatigue::SnTable> {
    let text = std::fs::read_to_string(path).map_err(|e| ValidateError::io(path, "cannot read the S-N curve", e))?;
    let bad = |message: String| ValidateError::Input { path: path.to_path_buf(), message };
    let mut points = Vec::new();
    let mut seen = false;
    for (k, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let fields: Vec<&str> =
            line.split(|c: char| c == ',' || c == ';' || c.is_whitespace()).filter(|f| !f.is_empty()).collect();
        let numbers: Vec<Option<f64>> = fields.iter().map(|f| f.parse::<f64>().ok()).collect();
        match numbers.as_slice() {
            [Some(s), Some(n)] => points.push((*s, *n)),
            _ if !seen => {}
            _ => {
                return Err(bad(format!(
                    "line {}: `{line}` is not a range and its cycles to failure (two numbers)",
                    k + 1
                )));
            }
        }
        seen = true;
    }
    identify::fatigue::SnTable::new(points).map_err(|e| bad(format!("S-N curve: {e}")))
}

// -------------------------------------------------------------------------- align

#[derive(Debug, Clone)]
/// What `bellows align` compares.
pub struct AlignConfig {
    /// The reference record (its clock is the one the result is on).
    pub first: Source,
    /// The record whose clock is measured against it.
    pub second: Source,
    /// The signal in the first.
    pub signal: String,
    /// The signal in the second (default: the same name).
    pub second_signal: Option<String>,
    /// Which part, on each file's own time axis.
    pub window: Window,
    /// How.
    pub options: AlignOptions,
    /// Write the plot here.
    pub plot_dir: Option<PathBuf>,
    /// Store the map in the second (a recording), so every read of it gives its times
    /// on the first's clock (`--write`).
    pub write: bool,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows align` found: an event the first stamps at `t` (s since its start) is
/// stamped by the second at `t + offset_s + drift_ppm·1e-6·t`, both on the first's axis
/// (for recordings, their absolute start times are taken into account).
pub struct AlignReport {
    /// The first signal.
    pub first: Signal,
    /// The second.
    pub second: Signal,
    /// The second's start minus the first's, s, by their own clocks (0 for tables,
    /// whose times have no date).
    pub starts_apart_s: f64,
    /// Offset, drift, their standard errors and each window.
    #[serde(flatten)]
    pub alignment: identify::align::Alignment,
    /// With `--write`: the map stored in the second, from its stamps as stored to the
    /// first's clock (an earlier map of the second's and this one, as one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub written: Option<recording::layout::TimeMap>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

/// The offset and drift between the clocks of two records of one motion.
pub fn align(c: &AlignConfig) -> Result<AlignReport> {
    let (input_a, input_b) = (c.first.open()?, c.second.open()?);
    let second_rec = input_b.recording();
    if c.write && second_rec.is_none() {
        return Err(ValidateError::Usage(format!(
            "--write stores the map in the second input, and {} is a table, which holds no metadata: give the \
             recording second (the table's clock is then the reference)",
            c.second.path().display()
        )));
    }
    let load = |input: &Input, name: &str| -> Result<(Signal, (f64, f64))> {
        Ok(load_timed(input, &[name], &c.window)?.remove(0))
    };
    let (first, grid_a) = load(&input_a, &c.signal)?;
    let (second, grid_b) = load(&input_b, c.second_signal.as_deref().unwrap_or(&c.signal))?;
    // Each time_s counts from its file's origin (its start, or its clock map's reference zero).
    let (start_a, start_b) = (input_a.recording().map(|r| r.origin_ns()), second_rec.map(|r| r.origin_ns()));
    let mut warnings: Vec<String> = first.warnings.iter().chain(&second.warnings).cloned().collect();
    if let Some(m) = second_rec.and_then(|r| r.time_map()) {
        warnings.push(format!(
            "{} was read through the clock map stored in it (onto {}'s clock): the offset and drift are what is left \
             of the difference{}",
            c.second.path().display(),
            m.reference,
            if c.write { "; the map written is the two as one" } else { "" }
        ));
    }
    let starts_apart_s = match (start_a, start_b) {
        (Some(a), Some(b)) => (i128::from(b) - i128::from(a)) as f64 / 1e9,
        (None, None) => 0.0,
        _ => {
            warnings.push(
                "one of the two is a table, whose times have no date: its time_s is taken as seconds since the \
                 recording's start"
                    .into(),
            );
            0.0
        }
    };
    fn rec(s: &Signal, (t0_s, rate_hz): (f64, f64)) -> identify::align::Record<'_> {
        identify::align::Record { t0_s, rate_hz, values: &s.values }
    }
    let alignment = identify::align::align(
        rec(&first, grid_a),
        rec(&second, (grid_b.0 + starts_apart_s, grid_b.1)),
        &c.options.settings(),
    )
    .map_err(|e| ValidateError::Identify {
        path: c.second.path().to_path_buf(),
        signal: second.name.clone(),
        source: e,
    })?;
    let unused = alignment.windows.iter().filter(|w| !w.used).count();
    if unused > 0 {
        warnings.push(format!(
            "{unused} of {} windows left out (correlation below {} or their peak at the edge of the search)",
            alignment.windows.len(),
            c.options.min_correlation
        ));
    }
    if alignment.inverted {
        warnings.push(format!(
            "{} moves against {}: the sensors are mounted opposite ways (or one sign is flipped in its DBC)",
            second.name, first.name
        ));
    }
    let mut plots = Vec::new();
    if let Some(dir) = &c.plot_dir {
        let path = plot_path(dir, "align.svg")?;
        let used: Vec<&identify::align::Window> = alignment.windows.iter().filter(|w| w.used).collect();
        let t: Vec<f64> = used.iter().map(|w| w.time_s).collect();
        let d: Vec<f64> = used.iter().map(|w| w.delay_s * 1e3).collect();
        let line: Vec<f64> = t.iter().map(|t| (alignment.offset_s + alignment.drift_ppm * 1e-6 * t) * 1e3).collect();
        let title = format!(
            "{} against {}: offset {:.3} ms, drift {:.2} ppm",
            second.name,
            first.name,
            alignment.offset_s * 1e3,
            alignment.drift_ppm
        );
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label: "time on the first record [s]",
                y_label: "second clock − first [ms]",
                lines: vec![Line { label: "fit", x: &t, y: &line }],
                scale: Scale::Linear,
                points: vec![Line { label: "windows", x: &t, y: &d }],
            },
        )?;
        plots.push(path);
    }
    let written = match second_rec.filter(|_| c.write) {
        Some(rec) => {
            let name = |p: &Path| p.file_name().map_or_else(|| p.display().to_string(), |n| n.to_string_lossy().into());
            let here = recording::layout::TimeMap {
                reference: name(c.first.path()),
                // A table's time zero is taken as the recording's (its start, or the
                // reference zero of its map).
                reference_start_ns: start_a.unwrap_or(rec.origin_ns()),
                offset_s: alignment.offset_s,
                drift_ppm: alignment.drift_ppm,
                measured_with: format!("{} in the reference, {} here", first.name, second.name),
            };
            let map = rec.time_map().map_or_else(|| here.clone(), |earlier| earlier.then(&here));
            recording::amend::add_metadata(rec.path(), recording::layout::TIME_MAP_METADATA, &map.to_map())?;
            Some(map)
        }
        None => None,
    };
    Ok(AlignReport { first, second, starts_apart_s, alignment, written, plots, warnings })
}

// ------------------------------------------------------------------------ natfreq

#[derive(Debug, Clone)]
/// What `bellows natfreq` analyses.
pub struct NatfreqConfig {
    /// The recording or table (or a table in memory).
    pub file: Source,
    /// The body response: the time-history and spectral methods use it.
    pub signal: String,
    /// More responses of the same decay (seats, axles): with them, or with `modes`,
    /// the modal identification runs over `signal` and these together.
    pub others: Vec<String>,
    /// The excitation (axle under the body) for the FRF and SDOF fit.
    pub input: Option<String>,
    /// Which part.
    pub window: Window,
    /// How.
    pub options: NatfreqOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows natfreq` found.
pub struct NatfreqReport {
    /// The response analysed.
    pub signal: Signal,
    /// The time-history method's result.
    pub decay: Option<Decay>,
    /// Why the time-history method gave nothing, when it was asked for.
    pub decay_error: Option<String>,
    /// The spectral method's result.
    pub spectral: Option<SpectralMode>,
    /// Why the spectral method gave nothing, when it was asked for.
    pub spectral_error: Option<String>,
    /// The signals of the modal identification, in the order of its mode shapes.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub modal_signals: Vec<String>,
    /// The modal identification's result (several modes from several signals).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modal: Option<Modal>,
    /// Why the modal identification gave nothing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modal_error: Option<String>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
}

/// Natural frequency and damping by the methods asked for.
pub fn natfreq(c: &NatfreqConfig) -> Result<NatfreqReport> {
    // The responses and the excitation in one pass.
    let mut names = vec![c.signal.as_str()];
    names.extend(c.others.iter().map(String::as_str));
    names.extend(c.input.as_deref());
    let mut read = load_many(&c.file.open()?, &names, &c.window)?.into_iter();
    let sig = read.next().expect("the response");
    let others: Vec<Signal> = read.by_ref().take(c.others.len()).collect();
    let excitation = read.next();
    let mut report = NatfreqReport {
        signal: sig.clone(),
        decay: None,
        decay_error: None,
        spectral: None,
        spectral_error: None,
        modal_signals: vec![],
        modal: None,
        modal_error: None,
        plots: vec![],
    };
    if !others.is_empty() || c.options.modes.is_some() {
        let mut all = vec![&sig];
        all.extend(&others);
        report.modal_signals = all.iter().map(|s| s.name.clone()).collect();
        let opts = ModalOptions {
            band_hz: c.options.band_hz.hz(),
            modes: c.options.modes.unwrap_or(2),
            // The time-history method's corner is for one mode's peaks; the modal fit
            // wants the band and some room above it.
            lowpass_hz: None,
            // A window the user gave is the decay; otherwise find it.
            whole_record: c.window.start_s.is_some(),
            ..ModalOptions::default()
        };
        match modal_of(&all, &opts) {
            Ok(m) => report.modal = Some(m),
            Err(e) if !others.is_empty() && c.options.modes.is_none() => report.modal_error = Some(e.to_string()),
            Err(e) => return Err(e),
        }
    }
    if c.options.method != NatfreqMethod::Spectral {
        let opts = DecayOptions { lowpass_hz: c.options.lowpass_hz.min(0.45 * sig.rate_hz), ..DecayOptions::default() };
        match natfreq::free_decay(&sig.values, sig.rate_hz, opts) {
            Ok(mut d) => {
                if d.natural_freq_hz < c.options.band_hz.0 || d.natural_freq_hz > c.options.band_hz.1 {
                    d.warnings.push(format!(
                        "the decay is at {:.2} Hz, outside the {:.2}-{:.2} Hz band asked for: another mode dominates \
                         after the low-pass; lower --lowpass-hz (to about twice the band's top)",
                        d.natural_freq_hz, c.options.band_hz.0, c.options.band_hz.1
                    ));
                }
                report.decay = Some(d)
            }
            Err(e) if c.options.method == NatfreqMethod::Both => report.decay_error = Some(e.to_string()),
            Err(e) => return Err(identify_err(&sig, e)),
        }
    }
    if c.options.method != NatfreqMethod::Decay {
        let input = match excitation {
            Some(u) => {
                if u.samples != sig.samples {
                    return Err(ValidateError::Data {
                        path: c.file.path().to_path_buf(),
                        signal: u.name,
                        message: format!(
                            "{} samples against {} of {}; both must come from the same sample clock",
                            u.samples, sig.samples, sig.name
                        ),
                    });
                }
                Some(u.values)
            }
            None => None,
        };
        match natfreq::spectral(
            &sig.values,
            input.as_deref(),
            sig.rate_hz,
            c.options.band_hz.hz(),
            c.options.resolution_hz,
        ) {
            Ok(m) => report.spectral = Some(m),
            Err(e) if c.options.method == NatfreqMethod::Both => report.spectral_error = Some(e.to_string()),
            Err(e) => return Err(identify_err(&sig, e)),
        }
    }
    if report.decay.is_none() && report.spectral.is_none() && report.modal.is_none() {
        return Err(ValidateError::Data {
            path: c.file.path().to_path_buf(),
            signal: sig.name.clone(),
            message: format!(
                "no method found a mode: time history: {}; spectral: {}{}",
                report.decay_error.as_deref().unwrap_or("-"),
                report.spectral_error.as_deref().unwrap_or("-"),
                report.modal_error.as_deref().map(|e| format!("; modal: {e}")).unwrap_or_default()
            ),
        });
    }
    if let (Some(dir), Some(d)) = (&c.plot_dir, &report.decay) {
        let filtered =
            natfreq::lowpass_zero_phase(&sig.values, sig.rate_hz, c.options.lowpass_hz.min(0.45 * sig.rate_hz))
                .map_err(|e| identify_err(&sig, e))?;
        let t: Vec<f64> = (0..sig.samples).map(|i| sig.start_s + i as f64 / sig.rate_hz).collect();
        let (a, b) = ((d.start_s - 1.0).max(0.0), d.end_s + 1.0);
        let range: Vec<usize> =
            (0..sig.samples).filter(|&i| t[i] - sig.start_s >= a && t[i] - sig.start_s <= b).collect();
        let (lo, hi) = (range[0], range[range.len() - 1] + 1);
        let path = plot_path(dir, &format!("decay_{}.svg", stem(&sig.name)))?;
        let title = format!(
            "Free decay of {}: fn {:.3} Hz, ζ {:.3} ({})",
            sig.name,
            d.natural_freq_hz,
            d.damping_ratio,
            cycles(d.cycles)
        );
        let y_label = format!("{} [{}]", sig.name, sig.unit);
        plot::draw(
            &path,
            &Chart {
                title: &title,
                x_label: "time [s]",
                y_label: &y_label,
                lines: vec![
                    Line { label: "measured", x: &t[lo..hi], y: &sig.values[lo..hi] },
                    Line { label: "low-passed", x: &t[lo..hi], y: &filtered[lo..hi] },
                ],
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        report.plots.push(path);
    }
    if let (Some(dir), Some(m)) = (&c.plot_dir, &report.modal) {
        report.plots.push(stabilisation_plot(dir, &sig.name, m)?);
    }
    Ok(report)
}

/// ERA over signals read together: each is put on the first one's time grid over
/// the span all of them cover (linear interpolation; signals of different CAN
/// messages have their own receive times).
fn modal_of(signals: &[&Signal], opts: &ModalOptions) -> Result<Modal> {
    let first = signals[0];
    let start = signals.iter().map(|s| s.start_s).fold(f64::MIN, f64::max);
    let end = signals.iter().map(|s| s.start_s + (s.samples.max(1) - 1) as f64 / s.rate_hz).fold(f64::MAX, f64::min);
    let n = ((end - start) * first.rate_hz).floor() as usize + 1;
    if end <= start || n < 2 {
        return Err(ValidateError::Data {
            path: first.file.clone(),
            signal: signals.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(", "),
            message: "the signals do not overlap in time; give signals of one test".into(),
        });
    }
    let grid: Vec<Vec<f64>> = signals
        .iter()
        .map(|s| (0..n).map(|k| crate::compare::value_at(s, start + k as f64 / first.rate_hz)).collect())
        .collect();
    let refs: Vec<&[f64]> = grid.iter().map(Vec::as_slice).collect();
    let mut m = modal::era(&refs, first.rate_hz, opts).map_err(|e| identify_err(first, e))?;
    // Times from the recording's start, as the other methods give them.
    m.start_s += start - first.start_s;
    m.end_s += start - first.start_s;
    Ok(m)
}

/// The stabilisation diagram: every in-band pole by model order, the stable ones apart,
/// and the reported modes.
fn stabilisation_plot(dir: &Path, name: &str, m: &Modal) -> Result<PathBuf> {
    let pick = |stable: bool| -> (Vec<f64>, Vec<f64>) {
        m.stabilisation.iter().filter(|p| p.stable == stable).map(|p| (p.natural_freq_hz, p.order as f64)).unzip()
    };
    let (fu, ou) = pick(false);
    let (fs, os) = pick(true);
    let (fm, om): (Vec<f64>, Vec<f64>) = m.modes.iter().map(|x| (x.natural_freq_hz, m.max_order as f64 + 2.0)).unzip();
    let path = plot_path(dir, &format!("stabilisation_{}.svg", stem(name)))?;
    let modes: Vec<String> =
        m.modes.iter().map(|x| format!("{:.3} Hz ζ {:.3}", x.natural_freq_hz, x.damping_ratio)).collect();
    let title = format!("Stabilisation diagram (ERA): {}", modes.join(", "));
    plot::draw(
        &path,
        &Chart {
            title: &title,
            x_label: "natural frequency [Hz]",
            y_label: "model order",
            lines: vec![],
            scale: Scale::Linear,
            points: vec![
                Line { label: "pole", x: &fu, y: &ou },
                Line { label: "stable pole", x: &fs, y: &os },
                Line { label: "reported mode", x: &fm, y: &om },
            ],
        },
    )?;
    Ok(path)
}

// ---------------------------------------------------------------------------- leq

#[derive(Debug, Clone)]
/// What `bellows leq` analyses.
pub struct LeqConfig {
    /// The recording or table (or a table in memory).
    pub file: Source,
    /// Signals for x, y and z; any may be absent.
    pub axes: [Option<String>; 3],
    /// Which part.
    pub window: Window,
    /// How.
    pub options: LeqOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
    /// The floor's vertical acceleration under the seat whose z is given: SEAT %.
    pub floor: Option<String>,
}

/// The factor from `sig`'s unit to m/s² (`unit` overriding it), or an error: ISO 2631
/// weights accelerations, and a signal in another unit, or in none, would give
/// numbers that look right and are not.
pub fn acceleration_factor(file: &Path, sig: &Signal, unit: Option<&str>) -> Result<f64> {
    let (text, hint) = match unit {
        Some(u) => (u, " (given with --unit)"),
        None => (sig.unit.as_str(), "; if the file's unit is missing or wrong, say it with --unit m/s2"),
    };
    unit_for(&sig.name, text, export::units::Quantity::Acceleration).map(|u| u.factor()).map_err(|message| {
        ValidateError::Data { path: file.to_path_buf(), signal: sig.name.clone(), message: message + hint }
    })
}

/// The unit `text` of signal `name` as a `quantity`, or the message that says why
/// not and which spellings are accepted.
fn unit_for(
    name: &str,
    text: &str,
    quantity: export::units::Quantity,
) -> std::result::Result<export::units::Unit, String> {
    let header = export::units::Header {
        header: name.to_string(),
        name: name.to_string(),
        written: text.to_string(),
        unit: export::units::parse(text),
        source: export::units::Source::Brackets,
    };
    header.si_factor(quantity).map_err(|m| m.replacen("column", "signal", 1))
}

#[derive(Debug, Clone, Serialize)]
/// The ride values of one axis.
pub struct AxisValues {
    /// `x`, `y` or `z`.
    pub axis: &'static str,
    /// The signal analysed.
    pub signal: Signal,
    /// `Wd` or `Wk`.
    pub weighting: &'static str,
    /// Multiplying factor of the axis.
    pub k: f64,
    /// Weighted r.m.s., m/s².
    pub aw_m_s2: f64,
    /// GB/T 4970 level, dB re 1e-6 m/s².
    pub leq_db: f64,
    /// Vibration dose value, m/s^1.75.
    pub vdv_m_s1_75: f64,
    /// Maximum transient vibration value, m/s².
    pub mtvv_m_s2: f64,
    /// Peak over r.m.s. of the weighted signal.
    pub crest_factor: f64,
    /// R.m.s. of the unweighted signal, m/s².
    pub unweighted_rms_m_s2: f64,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows leq` found.
pub struct LeqReport {
    /// The posture used.
    pub posture: Posture,
    /// One entry per axis given.
    pub axes: Vec<AxisValues>,
    /// √Σ (k·aw)², m/s².
    pub total_aw_m_s2: f64,
    /// Level of the total, dB.
    pub total_leq_db: f64,
    /// ISO 2631-1 Annex C comfort bands the total falls in.
    pub comfort: Vec<&'static str>,
    /// Motion sickness dose value of the z axis (Wf), m/s^1.5 (ISO 2631-1 Annex D).
    pub msdv_z_m_s1_5: Option<f64>,
    /// A(8) and the daily VDV against the EU directive's action and limit values.
    pub exposure: Option<Exposure>,
    /// The seat against the floor under it (with `floor`).
    pub seat: Option<SeatTransmissibility>,
    /// What to be careful about.
    pub warnings: Vec<String>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
}

/// SEAT % (ISO 10326-1): the seat's z against the floor's, both Wk weighted.
#[derive(Debug, Clone, Serialize)]
pub struct SeatTransmissibility {
    /// The floor signal.
    pub floor: Signal,
    /// Its weighted r.m.s., m/s².
    pub floor_aw_m_s2: f64,
    /// Its VDV, m/s^1.75.
    pub floor_vdv_m_s1_75: f64,
    /// 100 · VDV of the seat over VDV of the floor.
    pub seat_vdv_pct: Option<f64>,
    /// 100 · aw of the seat over aw of the floor.
    pub seat_rms_pct: Option<f64>,
}

/// ISO 2631-1 ride values per axis and combined.
pub fn leq(c: &LeqConfig) -> Result<LeqReport> {
    if c.axes.iter().all(Option::is_none) {
        return Err(ValidateError::Usage("give at least one of --x, --y, --z".into()));
    }
    let names = ["x", "y", "z"];
    let rules = c.options.posture.axes();
    let (weights, ks) = (rules.map(|r| r.0), rules.map(|r| r.1));
    let mut axes = Vec::new();
    let mut warnings = Vec::new();
    let mut traces = Vec::new();
    let mut wanted: Vec<(usize, &str)> =
        c.axes.iter().enumerate().filter_map(|(i, n)| Some((i, n.as_deref()?))).collect();
    if c.floor.is_some() && c.axes[2].is_none() {
        return Err(ValidateError::Usage("--floor needs --z: SEAT compares the seat's z with the floor's".into()));
    }
    let axes_given = wanted.len();
    // The floor streams like a z axis (Wk), after the axes.
    wanted.extend(c.floor.as_deref().map(|f| (2, f)));
    let wanted_names: Vec<&str> = wanted.iter().map(|(_, n)| *n).collect();
    let z_slot = wanted.iter().position(|(i, _)| *i == 2);
    // Each axis streams through its weighting as it is read: hours of ride in the
    // memory of one chunk per reading thread. The z axis also streams through Wf for
    // the motion sickness dose.
    let mut rides: Vec<Option<comfort::RideStream>> = vec![None; wanted.len()];
    let mut sickness: Option<comfort::RideStream> = None;
    let ride_err = |name: &str, e| ValidateError::Identify {
        path: c.file.path().to_path_buf(),
        signal: name.to_string(),
        source: e,
    };
    let signals = stream_checked(&c.file, &wanted_names, &c.window, &mut |k, name, rate, x| {
        let weighting = weights[wanted[k].0];
        let ride = match &mut rides[k] {
            Some(r) => r,
            slot => slot.insert(comfort::RideStream::new(weighting, rate).ok_or_else(|| ValidateError::Data {
                path: c.file.path().to_path_buf(),
                signal: name.to_string(),
                message: format!(
                    "sample rate {rate:.1} Hz is too low for the {weighting:?} weighting (it needs more than 200 Hz)"
                ),
            })?),
        };
        ride.push(x).map_err(|e| ride_err(name, e))?;
        if Some(k) == z_slot {
            let wf = match &mut sickness {
                Some(r) => r,
                slot => slot.insert(comfort::RideStream::new(Weighting::Wf, rate).expect("Wf takes any rate Wk takes")),
            };
            wf.push(x).map_err(|e| ride_err(name, e))?;
        }
        Ok(())
    })?;
    if let Some(w) = signals.first().and_then(|s| s.warnings.first()) {
        warnings.push(w.clone());
    }
    let mut signals = signals.into_iter();
    let mut rides = rides.into_iter();
    let axis_signals: Vec<Signal> = signals.by_ref().take(axes_given).collect();
    let axis_rides: Vec<Option<comfort::RideStream>> = rides.by_ref().take(axes_given).collect();
    let floor = signals.next().zip(rides.next());
    let mut z_factor = 1.0;
    for (((i, _), mut sig), ride) in wanted.into_iter().zip(axis_signals).zip(axis_rides) {
        // Every value below is linear in the signal (the weighting, the r.m.s., VDV's
        // fourth root of a fourth power, MTVV), so a signal in g is weighted as read
        // and its values scaled to m/s² after.
        let scale = acceleration_factor(c.file.path(), &sig, c.options.unit.as_deref())?;
        if scale != 1.0 {
            let read = c.options.unit.as_deref().unwrap_or(&sig.unit);
            warnings.push(format!("{} is in {read}: converted to m/s² (× {scale})", sig.name));
        }
        // What the values below are in.
        sig.unit = "m/s²".into();
        let e = |e| identify_err(&sig, e);
        let mut r =
            ride.ok_or(identify::IdentifyError::Empty { what: "ride values" }).map_err(e)?.finish().map_err(e)?;
        r.running_rms_max_per_s.iter_mut().for_each(|v| *v *= scale);
        r.aw_m_s2 *= scale;
        r.vdv_m_s1_75 *= scale;
        r.mtvv_m_s2 *= scale;
        r.unweighted_rms_m_s2 *= scale;
        warnings.extend(comfort::assess(&sig.name, &r, sig.duration_s()));
        let (aw, crest, vdv, mtvv) = (r.aw_m_s2, r.crest_factor, r.vdv_m_s1_75, r.mtvv_m_s2);
        traces.push(r.running_rms_max_per_s);
        if i == 2 {
            z_factor = scale;
        }
        axes.push(AxisValues {
            axis: names[i],
            weighting: match weights[i] {
                Weighting::Wd => "Wd",
                _ => "Wk",
            },
            k: ks[i],
            aw_m_s2: aw,
            leq_db: comfort::leq_db(aw),
            vdv_m_s1_75: vdv,
            mtvv_m_s2: mtvv,
            crest_factor: crest,
            unweighted_rms_m_s2: r.unweighted_rms_m_s2,
            signal: sig,
        });
    }
    let total = comfort::vibration_total(&axes.iter().map(|a| (a.k, a.aw_m_s2)).collect::<Vec<_>>());
    let z = axes.iter().find(|a| a.axis == "z");
    let msdv_z_m_s1_5 = match (sickness, z) {
        (Some(wf), Some(z)) => {
            let r = wf.finish().map_err(|e| identify_err(&z.signal, e))?;
            Some(exposure::msdv(r.aw_m_s2 * z_factor, z.signal.duration_s()))
        }
        _ => None,
    };
    let measured_s = axes.iter().map(|a| a.signal.duration_s()).fold(0.0, f64::max);
    let exposure_s = c.options.exposure_hours * 3600.0;
    let per_axis: Vec<exposure::AxisExposure> = axes
        .iter()
        .map(|a| exposure::AxisExposure { axis: a.axis, k: a.k, aw_m_s2: a.aw_m_s2, vdv_m_s1_75: a.vdv_m_s1_75 })
        .collect();
    let exposure = exposure::daily(&per_axis, measured_s, exposure_s);
    let seat = match (floor, z) {
        (Some((mut sig, ride)), Some(z)) => {
            let scale = acceleration_factor(c.file.path(), &sig, c.options.unit.as_deref())?;
            sig.unit = "m/s²".into();
            let e = |e| identify_err(&sig, e);
            let r =
                ride.ok_or(identify::IdentifyError::Empty { what: "ride values" }).map_err(e)?.finish().map_err(e)?;
            let (aw, vdv) = (r.aw_m_s2 * scale, r.vdv_m_s1_75 * scale);
            Some(SeatTransmissibility {
                seat_vdv_pct: exposure::seat_pct(z.vdv_m_s1_75, vdv),
                seat_rms_pct: exposure::seat_pct(z.aw_m_s2, aw),
                floor_aw_m_s2: aw,
                floor_vdv_m_s1_75: vdv,
                floor: sig,
            })
        }
        _ => None,
    };
    let mut plots = Vec::new();
    if let Some(dir) = &c.plot_dir {
        let mut rms_lines = Vec::new();
        for (a, r) in axes.iter().zip(traces) {
            // The largest running r.m.s. of each second, at that second's end.
            let t: Vec<f64> = (0..r.len()).map(|i| a.signal.start_s + (i + 1) as f64).collect();
            rms_lines.push((format!("{} ({}, {})", a.axis, a.signal.name, a.weighting), t, r));
        }
        if !rms_lines.is_empty() {
            let path = plot_path(dir, "running_rms.svg")?;
            plot::draw(
                &path,
                &Chart {
                    title: "Weighted acceleration, 1 s running r.m.s., largest per second (ISO 2631-1)",
                    x_label: "time [s]",
                    y_label: "aw(t) [m/s²]",
                    lines: rms_lines.iter().map(|(l, t, r)| Line { label: l, x: t, y: r }).collect(),
                    scale: Scale::Linear,
                    points: vec![],
                },
            )?;
            plots.push(path);
        }
    }
    Ok(LeqReport {
        posture: c.options.posture,
        axes,
        total_aw_m_s2: total,
        total_leq_db: comfort::leq_db(total),
        comfort: comfort::comfort(total),
        msdv_z_m_s1_5,
        exposure,
        seat,
        warnings,
        plots,
    })
}

// ---------------------------------------------------------------------- airspring

#[derive(Debug, Clone)]
/// What `bellows fit airspring` fits.
pub struct AirspringConfig {
    /// One rig test per file.
    pub files: Vec<PathBuf>,
    /// Which part of each test.
    pub window: Window,
    /// Which signals, which fit.
    pub options: AirspringOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows fit airspring` found.
pub struct AirspringReport {
    /// The tests, by name.
    pub tests: Vec<String>,
    /// Per-test polynomials.
    pub empirical: Vec<fit::EmpiricalFit>,
    /// The joint physical fit (quasi-static tests).
    pub physical: Option<fit::PhysicalFit>,
    /// Load capacity, stiffness and natural frequency from the physical fit.
    pub characteristics: Option<fit::Characteristics>,
    /// Sinusoidal tests: dynamic stiffness per test (with `SpringModel::Dynamic`).
    pub dynamic: Vec<DynamicResult>,
    /// About the campaign as a whole (the fit's own warnings are in `physical`).
    pub warnings: Vec<String>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
}

/// The `initial_height_m` a recording's test-run metadata gives.
fn recorded_initial_height(input: &Input, file: &Path) -> Result<f64> {
    use recording::layout::test_run::key;
    let k = key::initial_height_m;
    let missing = |why: String| ValidateError::Data {
        path: file.to_path_buf(),
        signal: k.name.into(),
        message: format!("{why}; give the height at zero displacement with --initial-height-m"),
    };
    let Some(run) = input.test_run() else {
        return Err(missing("a table carries no test-run metadata".into()));
    };
    if let Some(v) = run.invalid_text(k) {
        return Err(missing(format!("its {} `{v}` is not a number", k.name)));
    }
    k.get(run).ok_or_else(|| missing(format!("the recording's metadata has no {}", k.name)))
}

/// One rig test read from a file as the config names its signals.
/// Physically possible ranges of a rig test's samples, SI: a spring height, a gauge
/// pressure whose absolute value is positive, a load within a 1 MN rig. Unlike a load
/// table's rows, a test passes through zero load and pressure.
const PLAUSIBLE_RIG: [(&str, &str, f64, f64); 3] = [
    ("height", "m", 0.01, 2.0),
    ("gauge pressure", "Pa", -identify::model::ATMOSPHERE_PA, 5e6),
    ("load", "N", -1e6, 1e6),
];

/// One warning per rig-test signal with samples outside [`PLAUSIBLE_RIG`]: how many,
/// and the first by its time.
fn implausible_samples(file: &Path, rate_hz: f64, start_s: f64, series: [(&str, &[f64]); 3]) -> Vec<String> {
    let mut out = Vec::new();
    for ((what, si, lo, hi), (name, v)) in PLAUSIBLE_RIG.into_iter().zip(series) {
        let bad = |x: &f64| !(lo..=hi).contains(x);
        if let Some(first) = v.iter().position(bad) {
            out.push(format!(
                "{}: {} of {} samples of {what} (`{name}`) are outside {lo:e} to {hi:e} {si}, first {:.4e} {si} at \
                 {:.3} s: implausible for an air spring on a rig; is the signal in the unit it says?",
                file.display(),
                v.iter().filter(|x| bad(x)).count(),
                v.len(),
                v[first],
                start_s + first as f64 / rate_hz
            ));
        }
    }
    out
}

fn rig_test(file: &Path, c: &AirspringConfig) -> Result<(fit::RigTest, Vec<String>)> {
    let input = Input::open(file)?;
    let height = c.options.height_source();
    let (height_name, h0) = match &height {
        HeightSource::Height(s) => (s.as_str(), None),
        HeightSource::Displacement { signal, initial_height_m } => {
            let h0 = match initial_height_m {
                Some(h) => *h,
                None => recorded_initial_height(&input, file)?,
            };
            (signal.as_str(), Some(h0))
        }
    };
    let mut read = load_many(&input, &[height_name, &c.options.load, &c.options.pressure], &c.window)?.into_iter();
    let (mut h, mut f, mut p) = (read.next().expect("three"), read.next().expect("three"), read.next().expect("three"));
    use export::units::Quantity;
    for (sig, quantity) in [(&mut h, Quantity::Length), (&mut f, Quantity::Force), (&mut p, Quantity::Pressure)] {
        require(file, sig, quantity)?;
    }
    let n = h.samples.min(f.samples).min(p.samples);
    if [h.samples, f.samples, p.samples].iter().any(|&k| k > n + 2) {
        return Err(ValidateError::Data {
            path: file.to_path_buf(),
            signal: c.options.load.clone(),
            message: format!(
                "height, load and pressure have {}, {} and {} samples; they must share one sample clock",
                h.samples, f.samples, p.samples
            ),
        });
    }
    let height_m: Vec<f64> = match h0 {
        None => h.values[..n].to_vec(),
        Some(h0) => h.values[..n].iter().map(|d| h0 - d).collect(),
    };
    let warnings = implausible_samples(
        file,
        h.rate_hz,
        h.start_s,
        [(&h.name, &height_m), (&p.name, &p.values[..n]), (&f.name, &f.values[..n])],
    );
    let test = fit::RigTest {
        name: file.file_stem().map_or_else(|| file.display().to_string(), |s| s.to_string_lossy().into_owned()),
        rate_hz: h.rate_hz,
        height_m,
        load_n: f.values[..n].to_vec(),
        pressure_pa: p.values[..n].to_vec(),
    };
    Ok((test, warnings))
}

/// Read the rig tests and fit them.
pub fn airspring(c: &AirspringConfig) -> Result<AirspringReport> {
    if c.files.is_empty() {
        return Err(ValidateError::Usage("give at least one rig test file".into()));
    }
    let (tests, read): (Vec<fit::RigTest>, Vec<Vec<String>>) =
        c.files.iter().map(|f| rig_test(f, c)).collect::<Result<Vec<_>>>()?.into_iter().unzip();
    let mut r = airspring_tests(
        tests,
        c.options.model,
        c.options.degree,
        c.plot_dir.as_deref(),
        &c.options.table_heights_m,
        &c.options.table_pressures_pa,
    )?;
    r.warnings.splice(0..0, read.into_iter().flatten());
    Ok(r)
}

/// The air-spring analysis of tests already read.
fn airspring_tests(
    tests: Vec<fit::RigTest>,
    model: SpringModel,
    degree: usize,
    plot_dir: Option<&Path>,
    table_heights_m: &[f64],
    table_pressures_pa: &[f64],
) -> Result<AirspringReport> {
    let by_test = |t: &fit::RigTest, e: identify::IdentifyError| ValidateError::Identify {
        path: PathBuf::from(&t.name),
        signal: "load".into(),
        source: e,
    };
    let empirical =
        tests.iter().map(|t| fit::empirical_fit(t, degree).map_err(|e| by_test(t, e))).collect::<Result<Vec<_>>>()?;
    let physical = match model {
        SpringModel::Poly | SpringModel::Dynamic => None,
        SpringModel::Physical => Some(fit::fit_physical(&tests, fit::FitOptions::default()).map_err(|e| {
            ValidateError::Identify { path: PathBuf::from(&tests[0].name), signal: "campaign".into(), source: e }
        })?),
    };
    let characteristics =
        physical.as_ref().map(|p| fit::characteristics(&p.spring, table_heights_m, table_pressures_pa));
    let (hmin, hmax) =
        tests.iter().flat_map(|t| t.height_m.iter()).fold((f64::MAX, f64::MIN), |(a, b), &h| (a.min(h), b.max(h)));
    let mut warnings = Vec::new();
    let outside: Vec<String> = table_heights_m
        .iter()
        .filter(|&&h| h < hmin - 1e-3 || h > hmax + 1e-3)
        .map(|h| format!("{:.0}", h * 1e3))
        .collect();
    if physical.is_some() && !outside.is_empty() {
        warnings.push(format!(
            "the tests cover {:.0} to {:.0} mm: the table rows at {} mm extrapolate the fitted area polynomial",
            hmin * 1e3,
            hmax * 1e3,
            outside.join(", ")
        ));
    }
    let mut plots = Vec::new();
    if let Some(dir) = plot_dir {
        let disp: Vec<Vec<f64>> = tests.iter().map(|t| t.height_m.iter().map(|h| h * 1e3).collect()).collect();
        let kn: Vec<Vec<f64>> = tests.iter().map(|t| t.load_n.iter().map(|f| f / 1e3).collect()).collect();
        let mpa: Vec<Vec<f64>> = tests.iter().map(|t| t.pressure_pa.iter().map(|p| p / 1e6).collect()).collect();
        for (name, title, y_label, ys) in [
            ("load_vs_height.svg", "Load against height, per test", "load [kN]", &kn),
            ("pressure_vs_height.svg", "Pressure against height, per test", "gauge pressure [MPa]", &mpa),
        ] {
            let path = plot_path(dir, name)?;
            plot::draw(
                &path,
                &Chart {
                    title,
                    x_label: "height [mm]",
                    y_label,
                    lines: tests
                        .iter()
                        .enumerate()
                        .map(|(i, t)| Line { label: &t.name, x: &disp[i], y: &ys[i] })
                        .collect(),
                    scale: Scale::Linear,
                    points: vec![],
                },
            )?;
            plots.push(path);
        }
        // Backbone (mean of loading and unloading) with the loop's half width.
        let bb: Vec<(Vec<f64>, Vec<f64>, Vec<f64>)> = empirical
            .iter()
            .map(|e| {
                let b = &e.backbone;
                let h: Vec<f64> = b.height_m.iter().map(|h| h * 1e3).collect();
                let mid: Vec<f64> = b.backbone_n.iter().map(|f| f / 1e3).collect();
                let half: Vec<f64> = b.loading_n.iter().zip(&b.unloading_n).map(|(l, u)| (l - u) / 2.0).collect();
                (h, mid, half)
            })
            .collect();
        let path = plot_path(dir, "backbone.svg")?;
        plot::draw(
            &path,
            &Chart {
                title: "Backbone curves (mean of loading and unloading), per test",
                x_label: "height [mm]",
                y_label: "load [kN]",
                lines: tests.iter().zip(&bb).map(|(t, (h, mid, _))| Line { label: &t.name, x: h, y: mid }).collect(),
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        plots.push(path);
        let path = plot_path(dir, "hysteresis_half_width.svg")?;
        plot::draw(
            &path,
            &Chart {
                title: "Hysteresis: half the load gap between loading and unloading",
                x_label: "height [mm]",
                y_label: "half width [N]",
                lines: tests.iter().zip(&bb).map(|(t, (h, _, half))| Line { label: &t.name, x: h, y: half }).collect(),
                scale: Scale::Linear,
                points: vec![],
            },
        )?;
        plots.push(path);
        if let Some(ch) = &characteristics {
            let h_mm: Vec<f64> = ch.heights_m.iter().map(|h| h * 1e3).collect();
            let cols: Vec<(String, Vec<f64>)> = (0..ch.pressures_pa.len())
                .map(|j| {
                    (format!("{:.2} MPa", ch.pressures_pa[j] / 1e6), ch.natural_freq_hz.iter().map(|r| r[j]).collect())
                })
                .collect();
            let path = plot_path(dir, "natural_frequency.svg")?;
            plot::draw(
                &path,
                &Chart {
                    title: "Natural frequency of the carried mass (fitted model)",
                    x_label: "height [mm]",
                    y_label: "natural frequency [Hz]",
                    lines: cols.iter().map(|(l, y)| Line { label: l, x: &h_mm, y }).collect(),
                    scale: Scale::Linear,
                    points: vec![],
                },
            )?;
            plots.push(path);
        }
    }
    let dynamic = if model == SpringModel::Dynamic { dynamic_stiffness(&tests)? } else { Vec::new() };
    Ok(AirspringReport {
        dynamic,
        tests: tests.iter().map(|t| t.name.clone()).collect(),
        empirical,
        physical,
        characteristics,
        warnings,
        plots,
    })
}

/// Dynamic stiffness of one sinusoidal rig test.
#[derive(Debug, Clone, Serialize)]
pub struct DynamicResult {
    /// The test.
    pub test: String,
    /// From the displacement's mean crossings, Hz.
    pub freq_hz: f64,
    /// Displacement amplitude, m.
    pub amplitude_m: f64,
    /// |K*|, N/m.
    pub magnitude_n_m: f64,
    /// Loss angle, degrees.
    pub loss_angle_deg: f64,
    /// tan of the loss angle.
    pub loss_factor: f64,
    /// Whole cycles analysed.
    pub cycles: usize,
}

/// Dynamic stiffness |K*| and loss angle of each sinusoidal test (ISO 10846-1 style,
/// first harmonics over whole cycles, the first cycle left out as start-up).
pub fn dynamic_stiffness(tests: &[fit::RigTest]) -> Result<Vec<DynamicResult>> {
    let mut out = Vec::new();
    for t in tests {
        let e = |e: identify::IdentifyError| ValidateError::Identify {
            path: PathBuf::from(&t.name),
            signal: "displacement".into(),
            source: e,
        };
        let compression: Vec<f64> = t.height_m.iter().map(|h| t.height_m[0] - h).collect();
        let f = identify::spectral::crossing_frequency(&compression, t.rate_hz).map_err(e)?.ok_or_else(|| {
            ValidateError::Data {
                path: PathBuf::from(&t.name),
                signal: "displacement".into(),
                message: "not a sinusoidal test: the displacement does not cross its mean twice".into(),
            }
        })?;
        let d = fit::dynamic_stiffness(&compression, &t.load_n, t.rate_hz, f, 1).map_err(e)?;
        out.push(DynamicResult {
            test: t.name.clone(),
            freq_hz: f,
            amplitude_m: d.amplitude_m,
            magnitude_n_m: d.magnitude_n_m,
            loss_angle_deg: d.loss_angle_rad.to_degrees(),
            loss_factor: d.loss_factor,
            cycles: d.cycles,
        });
    }
    Ok(out)
}

/// Fit the effective area to a load table alone (CSV or Parquet with height, pressure
/// and load columns, each with its unit in brackets, `height [mm]`, or as a suffix,
/// `height_mm`: see [`export::units`]).
#[derive(Debug, Clone, Serialize)]
pub struct TableReport {
    /// The table.
    pub file: PathBuf,
    /// The unit read for each of the height, pressure and load columns.
    pub units: Vec<ColumnUnit>,
    /// Rows whose values are implausible for an air spring (a wrong unit, a typing
    /// error): named by their file line. They are fitted all the same.
    pub warnings: Vec<String>,
    /// Its rows, in SI.
    pub rows: Vec<fit::LoadPoint>,
    /// The area fit.
    pub fit: fit::TableFit,
    /// Heights of the capacity table (the table's own), m.
    pub heights_m: Vec<f64>,
    /// Pressures of the capacity table, Pa.
    pub pressures_pa: Vec<f64>,
    /// Load capacity from the fit, kg, `[height][pressure]`.
    pub capacity_kg: Vec<Vec<f64>>,
}

/// The unit a table's column was read in.
#[derive(Debug, Clone, Serialize)]
pub struct ColumnUnit {
    /// What Bellows took it for: `height`, `pressure`, `load`.
    pub quantity: &'static str,
    /// The column's header as written.
    pub column: String,
    /// The unit read, as printed (`mm`, `MPa`, `kg`).
    pub unit: &'static str,
    /// Where it was read: brackets or a name suffix.
    pub from: export::units::Source,
    /// Its factor to SI (m, Pa, N; kg of load × g).
    pub factor_to_si: f64,
}

/// What a load table's values may be for an air spring: (quantity, SI unit, least,
/// greatest). Wider than any bus or truck spring, narrow enough to catch a unit taken
/// for another (415 m for 415 mm; 0.5 Pa for 0.5 MPa).
const PLAUSIBLE: [(&str, &str, f64, f64); 3] =
    [("height", "m", 0.01, 2.0), ("gauge pressure", "Pa", 1e3, 5e6), ("load", "N", 0.0, 1e6)];

/// Fit the effective area to a load table and give its capacity table.
pub fn airspring_table(file: &Path, degree: usize) -> Result<TableReport> {
    airspring_table_of(&export::table::Table::read(file, &export::table::TextOptions::default())?, degree)
}

/// [`airspring_table`] of a table already read (or built in memory).
pub fn airspring_table_of(table: &export::table::Table, degree: usize) -> Result<TableReport> {
    use export::units::{self, Quantity};
    let file = table.path.as_path();
    let bad = |signal: &str, message: String| ValidateError::Data {
        path: file.to_path_buf(),
        signal: signal.into(),
        message,
    };
    let mut units = Vec::new();
    let mut find = |want: &'static str, quantity: Quantity| -> Result<Vec<f64>> {
        let headers: Vec<units::Header> = table.headers.iter().map(|h| units::header(h)).collect();
        let i = headers
            .iter()
            .position(|h| h.name.to_ascii_lowercase().starts_with(want))
            .ok_or_else(|| bad(want, format!("no `{want}` column; it has: {}", table.headers.join(", "))))?;
        let unit = headers[i].si_factor(quantity).map_err(|m| bad(&table.headers[i], m))?;
        units.push(ColumnUnit {
            quantity: want,
            column: table.headers[i].clone(),
            unit: unit.symbol,
            from: headers[i].source,
            factor_to_si: unit.factor(),
        });
        Ok(table.numbers(i)?.iter().map(|&v| unit.to_si(v)).collect())
    };
    let (h, p, l) =
        (find("height", Quantity::Length)?, find("pressure", Quantity::Pressure)?, find("load", Quantity::Force)?);
    for (what, v) in [("height", &h), ("pressure", &p), ("load", &l)] {
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(ValidateError::Data {
                path: file.to_path_buf(),
                signal: what.into(),
                message: format!("row {} has no {what} value (the cell is empty)", i + 1),
            });
        }
    }
    let mut warnings = Vec::new();
    for ((what, si, lo, hi), (v, u)) in PLAUSIBLE.into_iter().zip([&h, &p, &l].into_iter().zip(&units)) {
        for (k, &x) in v.iter().enumerate() {
            if !(lo..=hi).contains(&x) {
                warnings.push(format!(
                    "line {}: {what} {x:.4e} {si} (read as {}) is outside {lo:e} to {hi:e} {si}, implausible for an \
                     air spring: is `{}` in the unit it says?",
                    table.lines[k], u.unit, u.column
                ));
            }
        }
    }
    let rows: Vec<fit::LoadPoint> =
        (0..h.len()).map(|i| fit::LoadPoint { height_m: h[i], pressure_pa: p[i], load_n: l[i] }).collect();
    let f = fit::fit_table(&rows, degree).map_err(|e| ValidateError::Identify {
        path: file.to_path_buf(),
        signal: "table".into(),
        source: e,
    })?;
    let mut heights: Vec<f64> = h.clone();
    heights.sort_by(|a, b| b.total_cmp(a));
    heights.dedup();
    let mut pressures: Vec<f64> = p.clone();
    pressures.sort_by(f64::total_cmp);
    pressures.dedup();
    let capacity = fit::load_capacity_kg(|x| f.area.eval(x), &heights, &pressures);
    Ok(TableReport {
        file: file.to_path_buf(),
        units,
        warnings,
        rows,
        fit: f,
        heights_m: heights,
        pressures_pa: pressures,
        capacity_kg: capacity,
    })
}

/// "1 cycle", "3 cycles": a count and its noun, for text.
pub fn count(n: usize, noun: &str) -> String {
    if n == 1 { format!("1 {noun}") } else { format!("{n} {noun}s") }
}

/// A free decay's whole cycles, for text: "1 cycle", "3 cycles".
pub fn cycles(n: usize) -> String {
    count(n, "cycle")
}

/// Welch segments, for text: "1 segment", "8 segments".
pub fn segments(n: usize) -> String {
    count(n, "segment")
}

#[cfg(test)]
mod tests {
    /// A window with no samples says which window, in seconds, and what the signal spans.
    #[test]
    fn empty_window_names_the_window() {
        let s = || recording::series::Series {
            name: "rig/RigMotion.load_n".into(),
            unit: "N".into(),
            start_ns: 0,
            time_s: (0..100).map(|k| f64::from(k) * 0.1).collect(),
            values: vec![0.0; 100],
        };
        let file = std::path::Path::new("rig.mcap");
        let err = |w: super::Window| super::checked(file, s(), &w).unwrap_err().to_string();
        let e = err(super::Window { start_s: Some(100.0), ..Default::default() });
        assert!(
            e.contains("0 sample(s) in the window from 100 s to the end; the signal spans 0.000 to 9.900 s"),
            "{e}"
        );
        let e = err(super::Window { end_s: Some(-1.0), ..Default::default() });
        assert!(e.contains("in the window up to -1 s;") && e.contains("rig.mcap"), "{e}");
    }

    /// A load table with an empty cell names the row and the column.
    #[test]
    fn load_table_gap_names_row_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("t1.csv");
        std::fs::write(&f, "height [mm],pressure [MPa],load [kg]\n340,0.5,1587\n290,0.5,\n240,0.5,2281\n").unwrap();
        let e = super::airspring_table(&f, 2).unwrap_err().to_string();
        assert!(e.contains("t1.csv") && e.contains("row 2 has no load value"), "{e}");
    }

    /// The paper's Table 1 typed with the project's suffixes (`height_mm,pressure_mpa,
    /// load_kg`, as an engineer types it) reads as the bracketed seed file does: every
    /// row in SI equal to the seed table's own conversion (`paper::table1`: mm, MPa and
    /// kg to m, Pa and kg, the load then × g), the same fit, and the units read are
    /// reported with where they came from.
    #[test]
    fn suffix_units_read_as_brackets_do() {
        use export::units::Source;
        let dir = tempfile::tempdir().unwrap();
        let seed = datasets::tables::CAI_GU_TABLE1.text;
        let (brackets, suffixes) = (dir.path().join("brackets.csv"), dir.path().join("suffixes.csv"));
        std::fs::write(&brackets, seed).unwrap();
        let body = seed.split_once('\n').unwrap().1;
        std::fs::write(&suffixes, format!("height_mm,pressure_mpa,load_kg\n{body}")).unwrap();
        let (a, b) = (super::airspring_table(&brackets, 2).unwrap(), super::airspring_table(&suffixes, 2).unwrap());
        let paper = crate::paper::table1();
        assert_eq!(b.rows.len(), paper.len());
        for (row, p) in b.rows.iter().zip(paper) {
            assert_eq!(row.height_m, p.height_m);
            assert_eq!(row.pressure_pa, p.pressure_pa);
            assert_eq!(row.load_n, p.load_kg * 9.80665);
        }
        assert_eq!(a.fit.area.coefficients, b.fit.area.coefficients);
        let read: Vec<_> = b.units.iter().map(|u| (u.quantity, u.unit, u.from)).collect();
        assert_eq!(
            read,
            [("height", "mm", Source::Suffix), ("pressure", "MPa", Source::Suffix), ("load", "kg", Source::Suffix)]
        );
        assert_eq!(a.units[0].from, Source::Brackets);
        assert!(a.warnings.is_empty() && b.warnings.is_empty(), "{:?} {:?}", a.warnings, b.warnings);
    }

    /// A load table without units is refused, naming the column and the spellings; one
    /// whose heights are in mm but labelled m is fitted with a warning per row that
    /// names its line.
    #[test]
    fn load_table_units_missing_or_implausible() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("bare.csv");
        std::fs::write(&f, "height,pressure,load\n0.415,500000,10000\n0.34,500000,14000\n0.29,500000,17000\n").unwrap();
        let e = super::airspring_table(&f, 1).unwrap_err().to_string();
        assert!(
            e.contains("bare.csv") && e.contains("`height` does not say its unit") && e.contains("[mm] or _mm"),
            "{e}"
        );
        let f = dir.path().join("metres.csv");
        std::fs::write(&f, "height_m,pressure_mpa,load_kg\n415,0.5,1020\n340,0.5,1440\n290,0.5,1730\n").unwrap();
        let r = super::airspring_table(&f, 1).unwrap();
        assert_eq!(r.warnings.len(), 3, "{:?}", r.warnings);
        assert!(
            r.warnings[0].starts_with("line 2: height 4.1500e2 m") && r.warnings[0].contains("`height_m`"),
            "{:?}",
            r.warnings
        );
        assert!(r.warnings[2].starts_with("line 4:"), "{:?}", r.warnings);
    }

    #[test]
    fn cycles_reads_as_english() {
        assert_eq!([0, 1, 2].map(super::cycles), ["0 cycles", "1 cycle", "2 cycles"]);
        assert_eq!([1, 2].map(super::segments), ["1 segment", "2 segments"]);
    }
}
