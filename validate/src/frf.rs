//! `bellows frf`: the frequency response between two signals of one recording or
//! table, by Welch averaging in the memory of one segment (`identify::spectral`'s
//! `CsdStream`): H1, H2 and Hv with the coherence and confidence bands, the dynamic
//! stiffness and loss angle when it is a force over a displacement, and the modes of a
//! least-squares complex-frequency fit with its stabilisation diagram when asked.
//!
//! The two signals' samples are paired one to one, and they must share a rate. Two
//! messages of one sender that both carry its sample counter pair by that counter
//! (one pair, one controller sample; the stamps differ by the frames' transmission).
//! Otherwise a first sample of the output up to one sample period after (or before)
//! the input's is a delay that the phase is corrected for, more is refused (give
//! `--start`, so both begin together).

use std::path::PathBuf;

use identify::modal::{FrfModal, ModalOptions};
use identify::spectral::{CsdStream, FrfEstimator, Taper, Welch};
use num_complex::Complex64;
use serde::Serialize;

use export::input::{Input, Source};

use crate::analyze::{Signal, identify_err, plot_path, segments, stem, stream_opened};
pub use crate::options::{FrfOptions, Window};
use crate::plot::{self, Chart, Line, Scale};
use crate::{Result, ValidateError};

#[derive(Debug, Clone)]
/// What `bellows frf` analyses.
pub struct FrfConfig {
    /// The recording or table (or a table in memory).
    pub file: Source,
    /// The excitation (a displacement, a floor's acceleration).
    pub input: String,
    /// The response (a force, a seat's acceleration).
    pub output: String,
    /// Which part.
    pub window: Window,
    /// How.
    pub options: FrfOptions,
    /// Write plots here.
    pub plot_dir: Option<PathBuf>,
}

/// What the response is, from the units of its two signals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FrfKind {
    /// A force over a displacement: the dynamic stiffness |K*| (N/m) and the loss
    /// angle δ (its phase).
    DynamicStiffness,
    /// Two quantities of one kind (accelerations, displacements): a transmissibility.
    Transmissibility,
    /// Anything else.
    Response,
}

/// How `bellows frf` paired the input's samples with the output's.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Pairing {
    /// Both signals' messages (of one bus) carry a [`SAMPLE_COUNTER`] and their first
    /// counters in the window agree to a sample: each pair is one controller sample,
    /// whatever the frames' stamps, and the phase is not corrected.
    SampleCounter,
    /// One to one from the first sample; the phase is corrected for the output's
    /// first stamp after the input's (under one sample period).
    TimeStamps,
}

/// The signal by which a rig controller numbers its samples, in each message it
/// sends (the MTS rig's DBC); two messages carrying it are paired by it.
pub const SAMPLE_COUNTER: &str = "sample_counter";

/// The counters of the input's and the output's messages, when the two are different
/// messages of one bus and both carry a [`SAMPLE_COUNTER`]. Whether they are one
/// sender's is judged on the first samples: counters more than a sample apart are two
/// senders' own (two accelerometers), and those pair by their stamps.
fn sample_counters(input: &Input, c: &FrfConfig) -> Option<[String; 2]> {
    let rec = input.recording()?;
    let (Ok(a), Ok(b)) = (rec.resolve(&c.input), rec.resolve(&c.output)) else { return None };
    if a.bus != b.bus || a.message == b.message {
        return None;
    }
    let counter = |r: &recording::read::SignalRef| {
        let name = format!("{}/{}.{SAMPLE_COUNTER}", r.bus, r.message);
        rec.resolve(&name).is_ok().then_some(name)
    };
    counter(&a).zip(counter(&b)).map(|(a, b)| [a, b])
}

/// Which of two messages' first counters in a window is one sample early: `Ok(None)`
/// when they are equal, `Ok(Some(0))` when `a`'s (`b` is `a + 1`), `Ok(Some(1))` when
/// `b`'s; a step without a wrap is taken first, then a wrap to 0 from the top of a
/// counter of 4 bits or more (15, 255, 65535). More than a sample apart is `Err`.
fn early(a: f64, b: f64) -> std::result::Result<Option<usize>, ()> {
    let wraps = |top: f64| top >= 15.0 && ((top + 1.0) as u64).is_power_of_two();
    match () {
        _ if a == b => Ok(None),
        _ if b == a + 1.0 => Ok(Some(0)),
        _ if a == b + 1.0 => Ok(Some(1)),
        _ if b == 0.0 && wraps(a) => Ok(Some(0)),
        _ if a == 0.0 && wraps(b) => Ok(Some(1)),
        _ => Err(()),
    }
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows frf` found; every array is over the band asked for.
pub struct FrfReport {
    /// The excitation.
    pub input: Signal,
    /// The response.
    pub output: Signal,
    /// What the response is.
    pub kind: FrfKind,
    /// Its unit (output over input).
    pub unit: String,
    /// The estimate in `magnitude` and `phase_deg`.
    pub estimator: FrfEstimator,
    /// The segments' window.
    pub window: Taper,
    /// Their overlap, samples.
    pub overlap: usize,
    /// Samples per segment.
    pub segment_len: usize,
    /// Frequency resolution, Hz.
    pub resolution_hz: f64,
    /// Welch segments averaged.
    pub segments: usize,
    /// The independent averages they are worth (overlapping segments are not).
    pub averages: f64,
    /// How the two signals' samples were paired.
    pub pairing: Pairing,
    /// The output's first sample after the input's, s, that the phase is corrected
    /// for (0 when paired by sample counter).
    pub output_delay_s: f64,
    /// Probability of the bands.
    pub confidence: f64,
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// |H| of the estimator (for a dynamic stiffness, |K*| in N/m).
    pub magnitude: Vec<f64>,
    /// Its phase, degrees (for a dynamic stiffness, the loss angle δ).
    pub phase_deg: Vec<f64>,
    /// Lower edge of the magnitude's band (Goodman's circle about H1, relative).
    pub magnitude_low: Vec<f64>,
    /// Upper edge.
    pub magnitude_high: Vec<f64>,
    /// Half width of the phase's band, degrees (180 where the circle holds 0).
    pub phase_band_deg: Vec<f64>,
    /// γ², 0 to 1.
    pub coherence: Vec<f64>,
    /// H1 as `[re, im]`.
    pub h1: Vec<[f64; 2]>,
    /// H2 as `[re, im]`.
    pub h2: Vec<[f64; 2]>,
    /// Hv as `[re, im]`.
    pub hv: Vec<[f64; 2]>,
    /// The modes of the estimate, when asked for.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub modal: Option<FrfModal>,
    /// Plots written.
    pub plots: Vec<PathBuf>,
    /// What to be careful about.
    pub warnings: Vec<String>,
}

impl FrfReport {
    /// The magnitude at `freq_hz`, interpolated linearly between bins (`None` outside
    /// the band).
    pub fn magnitude_at(&self, freq_hz: f64) -> Option<f64> {
        interpolate(&self.freq_hz, &self.magnitude, freq_hz)
    }

    /// The phase at `freq_hz`, degrees, as [`FrfReport::magnitude_at`].
    pub fn phase_at(&self, freq_hz: f64) -> Option<f64> {
        interpolate(&self.freq_hz, &self.phase_deg, freq_hz)
    }
}

fn interpolate(x: &[f64], y: &[f64], at: f64) -> Option<f64> {
    let i = x.iter().position(|f| *f >= at)?;
    if i == 0 {
        return (x[0] == at).then_some(y[0]);
    }
    let u = (at - x[i - 1]) / (x[i] - x[i - 1]);
    Some(y[i - 1] + u * (y[i] - y[i - 1]))
}

/// Below this many independent averages the bands are wide, and that is said.
const FEW_AVERAGES: f64 = 8.0;

/// The frequency response from `c.input` to `c.output`.
pub fn frf(c: &FrfConfig) -> Result<FrfReport> {
    let o = &c.options;
    if !(o.confidence > 0.0 && o.confidence < 1.0) {
        return Err(ValidateError::Usage(format!(
            "--confidence {} must lie between 0 and 1 (0.95: 95 %)",
            o.confidence
        )));
    }
    let path = c.file.path().to_path_buf();
    let opened = c.file.open()?;
    let counters = sample_counters(&opened, c);
    let mut stream: Option<CsdStream> = None;
    let mut rates: [Option<f64>; 2] = [None, None];
    // The input, the output and, when paired by counter, their messages' counters.
    let mut pending: [Vec<f64>; 4] = Default::default();
    let mut by_counter = counters.is_some();
    let mut aligned = !by_counter;
    let mut paired: u64 = 0;
    let mut names = vec![c.input.as_str(), c.output.as_str()];
    if let Some([a, b]) = &counters {
        names.extend([a.as_str(), b.as_str()]);
    }
    let sigs = stream_opened(&opened, &path, &names, &c.window, &mut |i, name, rate, x| {
        let e = |e| ValidateError::Identify { path: path.clone(), signal: name.to_string(), source: e };
        if i >= 2 && !by_counter {
            return Ok(());
        }
        pending[i].extend_from_slice(x);
        if i < 2 {
            rates[i].get_or_insert(rate);
            if let [Some(a), Some(b)] = rates
                && (a / b - 1.0).abs() > 1e-3
            {
                return Err(ValidateError::Data {
                    path: path.clone(),
                    signal: name.to_string(),
                    message: format!(
                        "{} is sampled at {a:.6} Hz and {} at {b:.6} Hz: an FRF pairs their samples one to one; \
                         record both at one rate (or resample one, `bellows export --resample-hz`)",
                        names[0], names[1]
                    ),
                });
            }
        }
        if !aligned && !pending[2].is_empty() && !pending[3].is_empty() {
            // The first samples of the two messages in the window need not be one
            // controller sample: a lead of one sample is dropped. Counters further
            // apart are two senders' own: pair by the stamps.
            match early(pending[2][0], pending[3][0]) {
                Err(()) => {
                    by_counter = false;
                    pending[2..].iter_mut().for_each(Vec::clear);
                }
                Ok(Some(k)) => {
                    if pending[k].is_empty() || pending[k + 2].is_empty() {
                        return Ok(());
                    }
                    pending[k].remove(0);
                    pending[k + 2].remove(0);
                }
                Ok(None) => {}
            }
            aligned = true;
        }
        if !aligned {
            return Ok(());
        }
        let used = if by_counter { 4 } else { 2 };
        let n = pending[..used].iter().map(Vec::len).min().unwrap_or(0);
        if n == 0 {
            return Ok(());
        }
        if by_counter && let Some(j) = (0..n).find(|&j| pending[2][j] != pending[3][j]) {
            return Err(ValidateError::Data {
                path: path.clone(),
                signal: names[1].to_string(),
                message: format!(
                    "its message's sample counter parts from {}'s at paired sample {} ({} against {}): a frame of one \
                     of the two messages was lost there; analyse a window before or after it (--start, --end)",
                    names[0],
                    paired + j as u64,
                    pending[3][j],
                    pending[2][j]
                ),
            });
        }
        let s = match &mut stream {
            Some(s) => s,
            slot => {
                let rate = rates[0].unwrap_or(rate);
                let welch = Welch::for_resolution(rate, o.resolution_hz)
                    .and_then(|w| w.with(o.overlap, o.window))
                    .map_err(e)?;
                slot.insert(CsdStream::new(rate, welch).map_err(e)?)
            }
        };
        s.push(&pending[0][..n], &pending[1][..n]).map_err(e)?;
        pending[..used].iter_mut().for_each(|p| drop(p.drain(..n)));
        paired += n as u64;
        Ok(())
    })?;
    let mut sigs = sigs;
    sigs.truncate(2);
    let [input, output]: [Signal; 2] = sigs.try_into().expect("two signals asked for, two described");
    let (fx, input) = si(input);
    let (fy, output) = si(output);
    let stream =
        stream.ok_or(identify::IdentifyError::Empty { what: "FRF input" }).map_err(|e| identify_err(&input, e))?;
    let rate = input.rate_hz;
    let paired = stream.samples() as f64;
    let drift = (input.rate_hz / output.rate_hz - 1.0).abs() * paired;
    if drift > 0.5 {
        return Err(ValidateError::Data {
            path,
            signal: output.name.clone(),
            message: format!(
                "its rate ({:.6} Hz) differs from {}'s ({:.6} Hz) by {drift:.1} samples over the {:.0} s paired: an \
                 FRF pairs samples one to one; resample both to one rate first",
                output.rate_hz,
                input.name,
                input.rate_hz,
                paired / rate
            ),
        });
    }
    // Paired by counter, each pair is one controller sample: the frames' stamps differ
    // by their transmission, not by when they were sampled, and there is no delay.
    let (pairing, delay_s) =
        if by_counter { (Pairing::SampleCounter, 0.0) } else { (Pairing::TimeStamps, output.start_s - input.start_s) };
    if delay_s.abs() * rate >= 1.0 {
        return Err(ValidateError::Data {
            path,
            signal: output.name.clone(),
            message: format!(
                "its first sample is {:.3} ms after {}'s ({:.1} samples): an FRF pairs samples one to one; give \
                 --start so both begin together",
                delay_s * 1e3,
                input.name,
                delay_s * rate
            ),
        });
    }
    let mut spectra = stream.finish().map_err(|e| identify_err(&input, e))?;
    // The spectra in SI: the samples were averaged as read.
    spectra.pxx.iter_mut().for_each(|v| *v *= fx * fx);
    spectra.pyy.iter_mut().for_each(|v| *v *= fy * fy);
    spectra.pxy.iter_mut().for_each(|v| *v *= fx * fy);
    let welch = spectra.welch;
    let mut r = spectra.frf();
    // The output's samples are `delay_s` late against the input's: undo the phase.
    for (k, f) in r.freq_hz.iter().enumerate() {
        let turn = Complex64::from_polar(1.0, -2.0 * std::f64::consts::PI * f * delay_s);
        for h in [&mut r.h1, &mut r.h2, &mut r.hv] {
            h[k] *= turn;
        }
    }
    let (lo, hi) = o.band_hz.hz();
    let bins: Vec<usize> = (0..r.freq_hz.len()).filter(|&k| r.freq_hz[k] >= lo && r.freq_hz[k] <= hi).collect();
    if bins.is_empty() {
        return Err(ValidateError::Usage(format!(
            "the band {lo}-{hi} Hz holds no bin of the spectrum (0 to {:.1} Hz in steps of {:.4} Hz); widen --band-hz \
             or refine --resolution-hz",
            rate / 2.0,
            r.resolution_hz
        )));
    }
    let h = r.estimate(o.estimator).to_vec();
    let pick = |v: &[f64]| -> Vec<f64> { bins.iter().map(|&k| v[k]).collect() };
    let pairs = |v: &[Complex64]| -> Vec<[f64; 2]> { bins.iter().map(|&k| [v[k].re, v[k].im]).collect() };
    let radius: Vec<f64> = bins.iter().map(|&k| r.relative_radius(k, o.confidence)).collect();
    let magnitude: Vec<f64> = bins.iter().map(|&k| h[k].norm()).collect();
    let phase_deg: Vec<f64> = bins.iter().map(|&k| h[k].arg().to_degrees()).collect();
    let magnitude_low = magnitude.iter().zip(&radius).map(|(m, r)| m * (1.0 - r).max(0.0)).collect();
    let magnitude_high = magnitude.iter().zip(&radius).map(|(m, r)| m * (1.0 + r)).collect();
    let phase_band_deg = radius.iter().map(|r| if *r >= 1.0 { 180.0 } else { r.asin().to_degrees() }).collect();
    let kind = kind_of(&input.unit, &output.unit);
    let unit = match (output.unit.as_str(), input.unit.as_str()) {
        ("N", "m") => "N/m".to_string(),
        (a, b) if a == b => "1".to_string(),
        (a, b) => format!("{}/{}", if a.is_empty() { "1" } else { a }, if b.is_empty() { "1" } else { b }),
    };
    let mut warnings: Vec<String> = input.warnings.iter().chain(&output.warnings).cloned().collect();
    warnings.dedup();
    if r.averages < FEW_AVERAGES {
        warnings.push(format!(
            "{} worth {:.1} independent averages: the {:.0} % bands are wide (a coarser --resolution-hz or a longer \
             record averages more)",
            segments(r.segments),
            r.averages,
            o.confidence * 100.0
        ));
    }
    let low_coherence = bins.iter().filter(|&&k| r.coherence[k] < 0.8).count();
    if low_coherence * 10 > bins.len() {
        warnings.push(format!(
            "the coherence is below 0.8 at {low_coherence} of the band's {} bins: noise, another input or a \
             nonlinearity (friction) there; the bands say how far to trust each bin",
            bins.len()
        ));
    }
    let modal = if o.modes > 0 {
        let opts = ModalOptions { band_hz: (lo, hi), modes: o.modes, ..ModalOptions::default() };
        Some(
            identify::modal::lscf(&r.freq_hz, &[&h], Some(&r.coherence), &opts)
                .map_err(|e| identify_err(&output, e))?,
        )
    } else {
        None
    };
    if let Some(m) = &modal {
        warnings.extend(m.warnings.iter().cloned());
    }
    let mut report = FrfReport {
        kind,
        unit,
        estimator: o.estimator,
        window: welch.taper,
        overlap: welch.overlap,
        segment_len: welch.segment_len,
        resolution_hz: r.resolution_hz,
        segments: r.segments,
        averages: r.averages,
        pairing,
        output_delay_s: delay_s,
        confidence: o.confidence,
        freq_hz: pick(&r.freq_hz),
        magnitude,
        phase_deg,
        magnitude_low,
        magnitude_high,
        phase_band_deg,
        coherence: pick(&r.coherence),
        h1: pairs(&r.h1),
        h2: pairs(&r.h2),
        hv: pairs(&r.hv),
        modal,
        plots: Vec::new(),
        warnings,
        input,
        output,
    };
    if let Some(dir) = &c.plot_dir {
        report.plots = draw(dir, &report)?;
    }
    Ok(report)
}

/// The SI factor of a signal's unit, and the signal described in SI.
fn si(sig: Signal) -> (f64, Signal) {
    let factor = export::units::parse(&sig.unit).map_or(1.0, |u| u.factor());
    let (mut sig, note) = crate::analyze::to_si(sig);
    sig.warnings.extend(note);
    (factor, sig)
}

fn kind_of(input_unit: &str, output_unit: &str) -> FrfKind {
    use export::units::Quantity;
    let q = |u: &str| export::units::parse(u).map(|u| u.quantity);
    match (q(input_unit), q(output_unit)) {
        (Some(Quantity::Length), Some(Quantity::Force)) => FrfKind::DynamicStiffness,
        (Some(a), Some(b)) if a == b => FrfKind::Transmissibility,
        _ if input_unit == output_unit && !input_unit.is_empty() => FrfKind::Transmissibility,
        _ => FrfKind::Response,
    }
}

fn draw(dir: &std::path::Path, r: &FrfReport) -> Result<Vec<PathBuf>> {
    let name = format!("frf_{}_{}.svg", stem(&r.output.name), stem(&r.input.name));
    let path = plot_path(dir, &name)?;
    let est = format!("{:?}", r.estimator).to_uppercase();
    let band = format!("{:.0} % band", r.confidence * 100.0);
    let (title, mag_label, phase_label) = match r.kind {
        FrfKind::DynamicStiffness => (
            format!("dynamic stiffness {} / {}", r.output.name, r.input.name),
            "|K*| [N/m]".to_string(),
            "loss angle δ [°]",
        ),
        FrfKind::Transmissibility => {
            (format!("transmissibility {} / {}", r.output.name, r.input.name), "|T| [1]".to_string(), "phase [°]")
        }
        FrfKind::Response => {
            (format!("FRF {} / {}", r.output.name, r.input.name), format!("|H| [{}]", r.unit), "phase [°]")
        }
    };
    let title = format!("{title} ({est}, {:.3} Hz, {:.0} averages)", r.resolution_hz, r.averages);
    let low: Vec<f64> = r.phase_deg.iter().zip(&r.phase_band_deg).map(|(p, b)| p - b).collect();
    let high: Vec<f64> = r.phase_deg.iter().zip(&r.phase_band_deg).map(|(p, b)| p + b).collect();
    let f = &r.freq_hz;
    let charts = [
        Chart {
            title: &title,
            x_label: "frequency [Hz]",
            y_label: &mag_label,
            lines: vec![
                Line { label: &est, x: f, y: &r.magnitude },
                Line { label: &band, x: f, y: &r.magnitude_high },
                Line { label: "", x: f, y: &r.magnitude_low },
            ],
            scale: Scale::LogLog,
            points: vec![],
        },
        Chart {
            title: "",
            x_label: "frequency [Hz]",
            y_label: phase_label,
            lines: vec![
                Line { label: &est, x: f, y: &r.phase_deg },
                Line { label: &band, x: f, y: &high },
                Line { label: "", x: f, y: &low },
            ],
            scale: Scale::LogX,
            points: vec![],
        },
        Chart {
            title: "",
            x_label: "frequency [Hz]",
            y_label: "coherence γ² [1]",
            lines: vec![Line { label: "", x: f, y: &r.coherence }],
            scale: Scale::LogX,
            points: vec![],
        },
    ];
    plot::draw_stacked(&path, &charts)?;
    let mut out = vec![path];
    if let Some(m) = &r.modal {
        let path = plot_path(dir, &format!("stabilisation_{}_{}.svg", stem(&r.output.name), stem(&r.input.name)))?;
        let pick = |stable: bool| -> (Vec<f64>, Vec<f64>) {
            m.stabilisation.iter().filter(|p| p.stable == stable).map(|p| (p.natural_freq_hz, p.order as f64)).unzip()
        };
        let ((sf, so), (uf, uo)) = (pick(true), pick(false));
        let modes_f: Vec<f64> = m.modes.iter().map(|m| m.natural_freq_hz).collect();
        let modes_o: Vec<f64> = m.modes.iter().map(|_| m.max_order as f64 + 2.0).collect();
        plot::draw(
            &path,
            &Chart {
                title: &format!("stabilisation (LSCF on {est}), {} bins", m.bins),
                x_label: "natural frequency [Hz]",
                y_label: "model order",
                lines: vec![],
                scale: Scale::Linear,
                points: vec![
                    Line { label: "not stable", x: &uf, y: &uo },
                    Line { label: "stable", x: &sf, y: &so },
                    Line { label: "reported", x: &modes_f, y: &modes_o },
                ],
            },
        )?;
        out.push(path);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn which_first_counter_is_early() {
        assert_eq!(early(7.0, 7.0), Ok(None));
        assert_eq!(early(1.0, 2.0), Ok(Some(0)));
        // 1 then 0 is a step back, not a 1-bit counter's wrap.
        assert_eq!(early(1.0, 0.0), Ok(Some(1)));
        assert_eq!(early(65_535.0, 0.0), Ok(Some(0)));
        assert_eq!(early(0.0, 255.0), Ok(Some(1)));
        assert_eq!(early(0.0, 15.0), Ok(Some(1)));
        assert_eq!(early(3.0, 0.0), Err(()), "no 2-bit counters");
        assert_eq!(early(1000.0, 0.0), Err(()));
        assert_eq!(early(10.0, 12.0), Err(()));
    }

    #[test]
    fn kinds_and_interpolation() {
        assert_eq!(kind_of("m", "N"), FrfKind::DynamicStiffness);
        assert_eq!(kind_of("m/s^2", "m/s^2"), FrfKind::Transmissibility);
        assert_eq!(kind_of("m", "Pa"), FrfKind::Response);
        assert_eq!(interpolate(&[1.0, 2.0], &[10.0, 20.0], 1.25), Some(12.5));
        assert_eq!(interpolate(&[1.0, 2.0], &[10.0, 20.0], 3.0), None);
        assert_eq!(interpolate(&[1.0, 2.0], &[10.0, 20.0], 0.5), None);
    }
}
