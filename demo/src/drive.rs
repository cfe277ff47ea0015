//! Road simulation on the simulated rig by drive-file iteration (`bellows drive`):
//! identify the rig's FRF from a band-limited random drive, then iterate a drive until
//! the rig reproduces a target response ([`identify::drive`] does the numerics).
//!
//! Every play is what a live rig gives: the drive written as an RPC III file, read back
//! as the rig's program, played on the simulated servo-hydraulic rig
//! ([`identify::model::servo`]), its CAN traffic recorded into MCAP through the
//! recorder, and the response read from that recording. Drive and response pair sample
//! by sample from the start (the rig starts its recording with the drive, as the
//! simulator does; a real rig's gateway must say the same).

use std::path::{Path, PathBuf};

use datasets::sim::{Noise, RIG_RATE_HZ, RigProgram, RigTest};
use identify::drive::InverseFrf;
use identify::model::airspring::AirSpring;
use identify::model::servo::ServoActuator;
use identify::spectral::{Welch, frf};
use num_complex::Complex64;
use serde::{Deserialize, Serialize};
use validate::ValidateError;
use validate::analyze::{self, Window};
use validate::plot::{self, Chart, Line, Scale};

use crate::{DemoError, Result, demo_err, io, record_file, simulate};

/// The rig a drive is played on: the specimen, its charge and height, the actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Rig {
    /// The specimen.
    pub spring: AirSpring,
    /// Gauge pressure at the start, Pa.
    pub initial_pressure_pa: f64,
    /// Height at zero displacement, m.
    pub initial_height_m: f64,
    /// The actuator, valve and loop.
    pub actuator: ServoActuator,
}

impl Rig {
    /// The city bus's rear spring at the demo road load's charge, on the 50 kN rig.
    pub fn bus_rear() -> Rig {
        let bus = identify::model::vehicle::HalfCar::city_bus();
        let h0 = bus.design_height_m;
        Rig {
            spring: bus.spring,
            initial_pressure_pa: bus.static_spring_loads_n()[1] / bus.spring.area_m2(h0),
            initial_height_m: h0,
            actuator: ServoActuator::rig_50kn(),
        }
    }
}

/// The rig's FRF from drive to response, as `bellows drive identify` writes it
/// (`rig_frf.json`) and `bellows drive iterate --frf` reads it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RigFrf {
    /// The random drive played (RPC III).
    pub drive: PathBuf,
    /// Its recording.
    pub recording: PathBuf,
    /// The response's signal in the recording.
    pub response: String,
    /// The response's unit (SI); the drive is in m.
    pub response_unit: String,
    /// The drive's r.m.s., m.
    pub drive_rms_m: f64,
    /// The band of the random drive, Hz.
    pub band_hz: (f64, f64),
    /// Sample rate, Hz.
    pub rate_hz: f64,
    /// Bin spacing, Hz.
    pub resolution_hz: f64,
    /// Segments averaged.
    pub segments: usize,
    /// Frequencies, Hz.
    pub freq_hz: Vec<f64>,
    /// H1 as [re, im], response unit per m.
    pub h1: Vec<[f64; 2]>,
    /// Coherence, 0 to 1.
    pub coherence: Vec<f64>,
}

impl RigFrf {
    /// Read `rig_frf.json`.
    pub fn read(path: &Path) -> Result<RigFrf> {
        let text = std::fs::read_to_string(path).map_err(|e| io(path, e))?;
        serde_json::from_str(&text)
            .map_err(|e| demo_err(path, format!("not an FRF of `bellows drive identify` ({e}); make one with it")))
    }

    fn inverse(&self, band_hz: (f64, f64), min_coherence: f64) -> Result<InverseFrf> {
        let h: Vec<Complex64> = self.h1.iter().map(|[re, im]| Complex64::new(*re, *im)).collect();
        InverseFrf::new(&self.freq_hz, &h, &self.coherence, band_hz, min_coherence)
            .map_err(|e| demo_err(&self.recording, e.to_string()))
    }
}

/// The identification drive's r.m.s. by default, m: enough for a coherence near 1,
/// little enough that the valve has the flow for it over the band.
pub const IDENTIFY_RMS_M: f64 = 0.002;
/// Its band by default, Hz: beyond the iteration's 0.5-25 Hz on both sides.
pub const IDENTIFY_BAND_HZ: (f64, f64) = (0.25, 30.0);
/// Its length by default, s.
pub const IDENTIFY_SECONDS: f64 = 120.0;
/// The FRF's bin spacing by default, Hz.
pub const IDENTIFY_RESOLUTION_HZ: f64 = 0.25;

/// What `bellows drive identify` does.
#[derive(Debug, Clone)]
pub struct IdentifyConfig {
    /// The folder it writes (`identify.drv`, `identify.mcap`, `rig_frf.json`).
    pub out: PathBuf,
    /// The rig.
    pub rig: Rig,
    /// The response's signal in the recording (`actuator_displacement_m`, `load_n`).
    pub response: String,
    /// The random drive's r.m.s., m.
    pub rms_m: f64,
    /// Its band, Hz.
    pub band_hz: (f64, f64),
    /// Its length, s.
    pub seconds: f64,
    /// The FRF's bin spacing, Hz.
    pub resolution_hz: f64,
    /// Seed of the drive's phases and the rig's noise.
    pub seed: u64,
}

impl IdentifyConfig {
    /// The defaults above, into `out`, for `response` on `rig`.
    pub fn new(out: PathBuf, rig: Rig, response: String, seed: u64) -> IdentifyConfig {
        IdentifyConfig {
            out,
            rig,
            response,
            rms_m: IDENTIFY_RMS_M,
            band_hz: IDENTIFY_BAND_HZ,
            seconds: IDENTIFY_SECONDS,
            resolution_hz: IDENTIFY_RESOLUTION_HZ,
            seed,
        }
    }
}

/// Play a band-limited random drive and estimate the rig's FRF from the drive to the
/// recorded response (H1, Hann, 50 % overlap).
pub fn identify(c: &IdentifyConfig, shutdown: &recording::Shutdown) -> Result<RigFrf> {
    std::fs::create_dir_all(&c.out).map_err(|e| io(&c.out, e))?;
    let RigProgram::Random { compression_m: drive, .. } =
        RigProgram::random(c.rms_m, c.band_hz.0, c.band_hz.1, c.seconds, c.seed)?
    else {
        unreachable!("RigProgram::random makes a random program")
    };
    let drive_file = c.out.join("identify.drv");
    write_drive(&drive_file, &drive, "bellows drive identify: band-limited random drive")?;
    let recording = c.out.join("identify.mcap");
    let response = play(&c.rig, &drive_file, &recording, &c.response, c.seed + 1, shutdown)?;
    let welch = Welch::for_resolution(RIG_RATE_HZ, c.resolution_hz).map_err(|e| demo_err(&recording, e.to_string()))?;
    let n = drive.len().min(response.values.len());
    let h =
        frf(&drive[..n], &response.values[..n], RIG_RATE_HZ, welch).map_err(|e| demo_err(&recording, e.to_string()))?;
    let out = RigFrf {
        drive: drive_file,
        recording,
        response: c.response.clone(),
        response_unit: response.unit,
        drive_rms_m: c.rms_m,
        band_hz: c.band_hz,
        rate_hz: RIG_RATE_HZ,
        resolution_hz: h.resolution_hz,
        segments: h.segments,
        freq_hz: h.freq_hz,
        h1: h.h1.iter().map(|v| [v.re, v.im]).collect(),
        coherence: h.coherence,
    };
    let path = c.out.join("rig_frf.json");
    std::fs::write(&path, serde_json::to_string_pretty(&out).expect("plain data")).map_err(|e| io(&path, e))?;
    Ok(out)
}

/// What `bellows drive iterate` does.
#[derive(Debug, Clone)]
pub struct IterateConfig {
    /// The target response (an RPC III `.rsp`, or anything the analyses read).
    pub target: PathBuf,
    /// Its channel.
    pub target_signal: String,
    /// The rig's FRF (from [`identify()`]); its response signal is what is compared.
    pub frf: RigFrf,
    /// The folder it writes (`drive_NN.drv`, `play_NN.mcap`, `iterate.json`, a plot).
    pub out: PathBuf,
    /// The rig.
    pub rig: Rig,
    /// Most plays.
    pub iterations: usize,
    /// The correction's gain, in (0, 1].
    pub gain: f64,
    /// Stop when the normalised r.m.s. error is below this.
    pub tolerance: f64,
    /// The band the error is measured and corrected in, Hz.
    pub band_hz: (f64, f64),
    /// The least coherence where the FRF is used.
    pub min_coherence: f64,
    /// The S-N slope of the pseudo-damage ratio.
    pub slope_m: f64,
    /// Seed of the rig's noise.
    pub seed: u64,
}

/// One play of a drive.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Iteration {
    /// From 0 (the inverse FRF applied to the target).
    pub index: usize,
    /// The drive played (RPC III).
    pub drive: PathBuf,
    /// Its recording.
    pub recording: PathBuf,
    /// ‖band(target − response)‖ / ‖band(target)‖.
    pub nrmse: f64,
    /// Rainflow pseudo-damage of the response over the target's (1: the same).
    pub damage_ratio: f64,
    /// r.m.s. of the drive, m.
    pub drive_rms_m: f64,
    /// r.m.s. of the response in the band.
    pub response_rms: f64,
}

/// What `bellows drive iterate` found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterateReport {
    /// The target.
    pub target: PathBuf,
    /// Its channel and unit.
    pub target_signal: String,
    /// Its unit (SI).
    pub unit: String,
    /// The response compared.
    pub response: String,
    /// The band, Hz.
    pub band_hz: (f64, f64),
    /// The gain, tolerance and S-N slope used.
    pub gain: f64,
    /// The tolerance.
    pub tolerance: f64,
    /// The S-N slope.
    pub slope_m: f64,
    /// r.m.s. of the target in the band.
    pub target_rms: f64,
    /// The error of the target itself played as the drive, what iteration improves on
    /// (for a target in the drive's quantity, a displacement; none for a force).
    pub uncorrected_nrmse: Option<f64>,
    /// Every play.
    pub iterations: Vec<Iteration>,
    /// Whether the error got below the tolerance.
    pub converged: bool,
    /// Why it stopped short (an error that grew, the plays used up).
    pub stopped: Option<String>,
    /// The play with the least error.
    pub best: usize,
    /// The plot.
    pub plot: Option<PathBuf>,
}

/// Iterate the drive for `c.target` (see the module).
pub fn iterate(c: &IterateConfig, shutdown: &recording::Shutdown) -> Result<IterateReport> {
    let bad = |why: String| demo_err(&c.target, why);
    if !(c.gain > 0.0 && c.gain <= 1.0) || c.iterations == 0 || !(c.tolerance > 0.0 && c.tolerance.is_finite()) {
        return Err(bad(format!(
            "gain {} must be in (0, 1], iterations {} at least 1, tolerance {} positive",
            c.gain, c.iterations, c.tolerance
        )));
    }
    std::fs::create_dir_all(&c.out).map_err(|e| io(&c.out, e))?;
    let target = analyze::load(&c.target.clone().into(), &c.target_signal, &Window::default())?;
    let (target, _) = analyze::to_si(target);
    if target.unit != c.frf.response_unit {
        return Err(bad(format!(
            "the target `{}` is in {}, the rig's FRF is to `{}` in {}: identify the rig with the target's quantity \
             (--response)",
            c.target_signal, target.unit, c.frf.response, c.frf.response_unit
        )));
    }
    if (target.rate_hz / c.frf.rate_hz - 1.0).abs() > 1e-3 {
        return Err(bad(format!(
            "the target is sampled at {:.3} Hz, the rig at {:.3} Hz: resample the target to the rig's rate",
            target.rate_hz, c.frf.rate_hz
        )));
    }
    let rate = c.frf.rate_hz;
    let inv = c.frf.inverse(c.band_hz, c.min_coherence)?;
    let num = |e: identify::IdentifyError| bad(e.to_string());
    let t = &target.values;
    // A drive in the target's quantity (a displacement) keeps its slow content; a drive
    // for a force starts from the rig's rest out of the band.
    let passthrough = target.unit == "m";
    let target_band = identify::drive::band_pass(t, rate, c.band_hz).map_err(num)?;
    let target_rms = rms(&target_band);
    let damage_t = pseudo_damage(t, c.slope_m).map_err(num)?;
    let compare = |r: &[f64]| -> Result<(f64, f64, f64)> {
        let e = identify::drive::nrmse(t, r, rate, c.band_hz).map_err(num)?;
        let r_band = identify::drive::band_pass(&r[..t.len().min(r.len())], rate, c.band_hz).map_err(num)?;
        Ok((e, pseudo_damage(r, c.slope_m).map_err(num)? / damage_t, rms(&r_band)))
    };
    // The target itself played: what the rig does without iteration (only for a drive
    // in the target's quantity).
    let uncorrected_nrmse = if passthrough {
        let path = c.out.join("uncorrected.drv");
        write_drive(&path, t, "bellows drive iterate: the target played as it is")?;
        let r = play(&c.rig, &path, &c.out.join("uncorrected.mcap"), &c.frf.response, c.seed, shutdown)?;
        Some(compare(&r.values)?.0)
    } else {
        None
    };
    let mut drive = inv.initial_drive(t, rate, passthrough).map_err(num)?;
    let mut iterations: Vec<Iteration> = Vec::new();
    let mut stopped = None;
    let mut converged = false;
    for index in 0..c.iterations {
        let drive_path = c.out.join(format!("drive_{index:02}.drv"));
        write_drive(&drive_path, &drive, &format!("bellows drive iterate: iteration {index}"))?;
        let rec = c.out.join(format!("play_{index:02}.mcap"));
        let r = match play(&c.rig, &drive_path, &rec, &c.frf.response, c.seed + 1 + index as u64, shutdown) {
            Ok(r) => r,
            // The rig refused the drive (the valve saturated, the spring's travel or the
            // actuator's force exceeded): what a diverging iteration ends in.
            Err(DemoError::Sim(e @ datasets::sim::SimError::RigRefused(_))) if !iterations.is_empty() => {
                stopped = Some(format!(
                    "the rig refused iteration {index}'s drive ({e}); the best drive is iteration {}",
                    index - 1
                ));
                break;
            }
            Err(e) => return Err(e),
        };
        let (nrmse, damage_ratio, response_rms) = compare(&r.values)?;
        let grew = iterations.last().is_some_and(|p| nrmse > p.nrmse);
        iterations.push(Iteration {
            index,
            drive: drive_path,
            recording: rec,
            nrmse,
            damage_ratio,
            drive_rms_m: rms(&drive),
            response_rms,
        });
        if nrmse < c.tolerance {
            converged = true;
            break;
        }
        if grew {
            let prev = iterations[index - 1].nrmse;
            stopped = Some(format!(
                "the error grew from {:.2} % to {:.2} % at iteration {index}: the rig's FRF no longer describes it \
                 (identify again at the target's level) or the gain {} is too high; the best drive is iteration {}",
                prev * 100.0,
                nrmse * 100.0,
                c.gain,
                index - 1
            ));
            break;
        }
        if index + 1 == c.iterations {
            stopped = Some(format!(
                "{} plays used, the error is still {:.2} % (above {:.2} %): more plays, or a gain nearer 1",
                c.iterations,
                nrmse * 100.0,
                c.tolerance * 100.0
            ));
            break;
        }
        let n = t.len().min(r.values.len());
        let mut error: Vec<f64> = t[..n].iter().zip(&r.values[..n]).map(|(a, b)| a - b).collect();
        error.resize(t.len(), 0.0);
        let corr = inv.correction(&error, rate, c.gain).map_err(num)?;
        drive.iter_mut().zip(&corr).for_each(|(d, e)| *d += e);
    }
    let best = iterations.iter().min_by(|a, b| a.nrmse.total_cmp(&b.nrmse)).map(|i| i.index).unwrap_or_default();
    let mut report = IterateReport {
        target: c.target.clone(),
        target_signal: c.target_signal.clone(),
        unit: target.unit.clone(),
        response: c.frf.response.clone(),
        band_hz: c.band_hz,
        gain: c.gain,
        tolerance: c.tolerance,
        slope_m: c.slope_m,
        target_rms,
        uncorrected_nrmse,
        iterations,
        converged,
        stopped,
        best,
        plot: None,
    };
    report.plot = Some(plot_iterations(&report, t, rate, &c.out)?);
    let path = c.out.join("iterate.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report).expect("plain data")).map_err(|e| io(&path, e))?;
    Ok(report)
}

fn rms(x: &[f64]) -> f64 {
    (x.iter().map(|v| v * v).sum::<f64>() / x.len().max(1) as f64).sqrt()
}

/// Σ n S^m of a signal's rainflow cycles (ASTM, half cycles for the residue).
fn pseudo_damage(x: &[f64], slope_m: f64) -> std::result::Result<f64, identify::IdentifyError> {
    let cycles = identify::fatigue::cycles(x, Default::default(), Default::default())?;
    let mut sum = identify::fatigue::DamageSum::default();
    cycles.iter().for_each(|c| {
        sum.add(c, slope_m);
    });
    Ok(sum.sum_n_s_m)
}

/// A one-channel RPC III drive in m, 32-bit floats.
fn write_drive(path: &Path, drive: &[f64], operation: &str) -> Result<()> {
    use export::rpc3::{DataType, Rpc3Writer, WriteSpec};
    let range = drive.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let spec = WriteSpec {
        channels: vec![(DRIVE_CHANNEL.to_string(), "m".to_string())],
        delta_t_s: 1.0 / RIG_RATE_HZ,
        samples: drive.len(),
        ranges: vec![range],
        data_type: DataType::FloatingPoint,
        pts_per_frame: 1024,
        time_type: "DRIVE".into(),
        date: {
            let (y, mo, d, h, mi, s) = recording::time::utc(datasets::traffic::DEFAULT_START_NS);
            format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}")
        },
        extra: vec![("OPERATION".into(), operation.into())],
    };
    let err = |e: export::ExportError| DemoError::from(ValidateError::from(e));
    let mut w = Rpc3Writer::create(path, spec).map_err(err)?;
    for v in drive {
        w.push(&[*v]).map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(())
}

/// The drive files' channel.
pub const DRIVE_CHANNEL: &str = "drive_compression_m";

/// Play the drive file at `drive` on `rig`, record it into `recording`, and read back
/// its `response` (in SI).
fn play(
    rig: &Rig,
    drive: &Path,
    recording: &Path,
    response: &str,
    seed: u64,
    shutdown: &recording::Shutdown,
) -> Result<analyze::Signal> {
    let test = RigTest {
        spring: rig.spring,
        initial_pressure_pa: rig.initial_pressure_pa,
        initial_height_m: rig.initial_height_m,
        program: simulate::drive(drive, DRIVE_CHANNEL)?,
    };
    let run = test.simulate_on(seed, Noise::default(), Some(&rig.actuator))?;
    record_file(run, recording, shutdown)?;
    let sig = analyze::load(&recording.to_path_buf().into(), response, &Window::default())?;
    let (sig, _) = analyze::to_si(sig);
    if (sig.rate_hz / RIG_RATE_HZ - 1.0).abs() > 1e-3 {
        return Err(demo_err(
            recording,
            format!("`{response}` is at {:.3} Hz, the drive at {RIG_RATE_HZ} Hz: they must pair", sig.rate_hz),
        ));
    }
    Ok(sig)
}

/// The target's spectrum beside the first and the best response's, and the error per
/// iteration.
fn plot_iterations(r: &IterateReport, target: &[f64], rate: f64, out: &Path) -> Result<PathBuf> {
    let path = out.join("iterate.svg");
    let welch = Welch::for_resolution(rate, 0.25).map_err(|e| demo_err(&path, e.to_string()))?;
    let spectrum = |x: &[f64]| -> Result<(Vec<f64>, Vec<f64>)> {
        let s = identify::spectral::psd(x, rate, welch).map_err(|e| demo_err(&path, e.to_string()))?;
        Ok(s.freq_hz.iter().zip(&s.density).filter(|(f, _)| (r.band_hz.0..=r.band_hz.1).contains(*f)).unzip())
    };
    let read = |p: &Path| -> Result<Vec<f64>> {
        let s = analyze::load(&p.to_path_buf().into(), &r.response, &Window::default())?;
        Ok(analyze::to_si(s).0.values)
    };
    let (tf, tp) = spectrum(target)?;
    let first = &r.iterations[0];
    let best = &r.iterations[r.best];
    let (ff, fp) = spectrum(&read(&first.recording)?)?;
    let (bf, bp) = spectrum(&read(&best.recording)?)?;
    let first_label = format!("iteration 0 ({:.1} %)", first.nrmse * 100.0);
    let best_label = format!("iteration {} ({:.1} %)", best.index, best.nrmse * 100.0);
    let it: Vec<f64> = r.iterations.iter().map(|i| i.index as f64).collect();
    let err: Vec<f64> = r.iterations.iter().map(|i| i.nrmse * 100.0).collect();
    let tol = vec![r.tolerance * 100.0; it.len()];
    let y_label = format!("PSD [{}²/Hz]", r.unit);
    plot::draw_stacked(
        &path,
        &[
            Chart {
                title: &format!("{}: target and response", r.target_signal),
                x_label: "frequency [Hz]",
                y_label: &y_label,
                lines: vec![
                    Line { label: "target", x: &tf, y: &tp },
                    Line { label: &first_label, x: &ff, y: &fp },
                    Line { label: &best_label, x: &bf, y: &bp },
                ],
                scale: Scale::LogLog,
                points: vec![],
            },
            Chart {
                title: "normalised r.m.s. error in the band",
                x_label: "iteration",
                y_label: "error [%]",
                lines: vec![Line { label: "tolerance", x: &it, y: &tol }],
                scale: Scale::Linear,
                points: vec![Line { label: "normalised error", x: &it, y: &err }],
            },
        ],
    )?;
    Ok(path)
}
