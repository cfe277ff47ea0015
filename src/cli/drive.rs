//! `bellows drive identify|iterate`: road simulation by drive-file iteration on the
//! simulated servo-hydraulic rig (`demo::drive`).

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Result, bail};
use clap::{Args, Subcommand};
use demo::drive::{self, IdentifyConfig, IterateConfig, Rig, RigFrf};

/// Drive-file iteration.
#[derive(Debug, Subcommand)]
pub enum DriveCommand {
    /// Play a band-limited random drive on the rig and estimate its FRF from the drive
    /// to a response (writes identify.drv, identify.mcap and rig_frf.json).
    Identify(IdentifyArgs),
    /// Iterate a drive until the rig reproduces a target response: the inverse FRF
    /// applied to the target, then corrections of the error with a gain below one;
    /// each drive an RPC III file, each play a recording, the error per iteration.
    Iterate(IterateArgs),
}

/// The rig and specimen.
#[derive(Debug, Args)]
pub struct RigArgs {
    /// The spring's gauge pressure at the start, kPa (default: the city bus's rear
    /// spring at its static load).
    #[arg(long)]
    pressure_kpa: Option<f64>,
    /// The spring's height at zero displacement, mm (default: the bus's design height).
    #[arg(long)]
    height_mm: Option<f64>,
    /// Seed of the rig's noise (and of the identification drive's phases).
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

impl RigArgs {
    fn rig(&self) -> Result<Rig> {
        let mut rig = Rig::bus_rear();
        if let Some(p) = self.pressure_kpa {
            rig.initial_pressure_pa = p * 1e3;
        }
        if let Some(h) = self.height_mm {
            rig.initial_height_m = h * 1e-3;
        }
        if !(rig.initial_pressure_pa > 0.0 && rig.initial_height_m > 0.0) {
            bail!("--pressure-kpa and --height-mm must be positive");
        }
        Ok(rig)
    }
}

#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Output folder.
    #[arg(long, default_value = "bellows-drive")]
    out: PathBuf,
    /// The response's signal in the recording: actuator_displacement_m (a displacement
    /// target) or load_n (a load target).
    #[arg(long, default_value = "actuator_displacement_m")]
    response: String,
    /// The random drive's r.m.s., mm.
    #[arg(long, default_value_t = drive::IDENTIFY_RMS_M * 1e3)]
    rms_mm: f64,
    /// Its band, Hz (low,high).
    #[arg(long, value_name = "LOW,HIGH",
          default_value_t = validate::options::Band(drive::IDENTIFY_BAND_HZ.0, drive::IDENTIFY_BAND_HZ.1))]
    band_hz: validate::options::Band,
    /// Its length, s.
    #[arg(long, default_value_t = drive::IDENTIFY_SECONDS)]
    seconds: f64,
    /// The FRF's bin spacing, Hz.
    #[arg(long, default_value_t = drive::IDENTIFY_RESOLUTION_HZ)]
    resolution_hz: f64,
    #[command(flatten)]
    rig: RigArgs,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, Args)]
pub struct IterateArgs {
    /// The target response (an RPC III .rsp, or anything the analyses read).
    #[arg(long)]
    target: PathBuf,
    /// Its channel.
    #[arg(long, default_value = "spring_compression_m")]
    target_signal: String,
    /// The rig's FRF from `bellows drive identify` (default: identify it first, into
    /// the output folder).
    #[arg(long)]
    frf: Option<PathBuf>,
    /// The response's signal, when the rig is identified here.
    #[arg(long, default_value = "actuator_displacement_m")]
    response: String,
    /// Output folder.
    #[arg(long, default_value = "bellows-drive")]
    out: PathBuf,
    /// Most plays.
    #[arg(long, default_value_t = 6)]
    iterations: usize,
    /// The correction's gain, in (0, 1].
    #[arg(long, default_value_t = 0.8)]
    gain: f64,
    /// Stop below this normalised r.m.s. error, %.
    #[arg(long, default_value_t = 5.0)]
    tolerance_pct: f64,
    /// The band the error is measured and corrected in, Hz.
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.5,25")]
    band_hz: validate::options::Band,
    /// The least coherence where the FRF is used.
    #[arg(long, default_value_t = 0.5)]
    min_coherence: f64,
    /// The S-N slope of the pseudo-damage ratio.
    #[arg(long, default_value_t = validate::analyze::FatigueOptions::default().slope_m)]
    slope_m: f64,
    #[command(flatten)]
    rig: RigArgs,
    /// Machine-readable output.
    #[arg(long)]
    json: bool,
}

fn shutdown() -> Result<recording::Shutdown> {
    crate::cli::sim::shutdown()
}

pub fn run(c: DriveCommand) -> Result<ExitCode> {
    match c {
        DriveCommand::Identify(a) => {
            let cfg = IdentifyConfig {
                rms_m: a.rms_mm * 1e-3,
                band_hz: a.band_hz.hz(),
                seconds: a.seconds,
                resolution_hz: a.resolution_hz,
                ..IdentifyConfig::new(a.out, a.rig.rig()?, a.response, a.rig.seed)
            };
            let f = demo::drive::identify(&cfg, &shutdown()?)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&f)?);
                return Ok(ExitCode::SUCCESS);
            }
            println!(
                "rig FRF from {} to {} ({} segments, {:.2} Hz bins)",
                f.drive.display(),
                f.response,
                f.segments,
                f.resolution_hz
            );
            println!("{:>8} {:>10} {:>9} {:>6}", "f [Hz]", "|H|", "phase [°]", "γ²");
            for target in [0.5, 1.0, 2.0, 5.0, 10.0, 15.0, 20.0, 25.0] {
                let k = f.freq_hz.partition_point(|x| *x < target).min(f.freq_hz.len() - 1);
                let [re, im] = f.h1[k];
                let (mag, phase_deg) = (re.hypot(im), im.atan2(re).to_degrees());
                println!("{:>8.2} {:>10.4} {:>9.1} {:>6.3}", f.freq_hz[k], mag, phase_deg, f.coherence[k]);
            }
            println!("written: {}", cfg.out.join("rig_frf.json").display());
            Ok(ExitCode::SUCCESS)
        }
        DriveCommand::Iterate(a) => {
            let rig = a.rig.rig()?;
            let shutdown = shutdown()?;
            let frf = match &a.frf {
                Some(p) => RigFrf::read(p)?,
                None => {
                    if !a.json {
                        eprintln!("identifying the rig (a 120 s random drive) into {}", a.out.display());
                    }
                    demo::drive::identify(
                        &IdentifyConfig::new(a.out.clone(), rig, a.response.clone(), a.rig.seed),
                        &shutdown,
                    )?
                }
            };
            let cfg = IterateConfig {
                target: a.target,
                target_signal: a.target_signal,
                frf,
                out: a.out,
                rig,
                iterations: a.iterations,
                gain: a.gain,
                tolerance: a.tolerance_pct / 100.0,
                band_hz: a.band_hz.hz(),
                min_coherence: a.min_coherence,
                slope_m: a.slope_m,
                seed: a.rig.seed + 100,
            };
            let r = demo::drive::iterate(&cfg, &shutdown)?;
            if a.json {
                println!("{}", serde_json::to_string_pretty(&r)?);
            } else {
                println!(
                    "target {} ({}), {:.1}-{:.1} Hz",
                    r.target.display(),
                    r.target_signal,
                    r.band_hz.0,
                    r.band_hz.1
                );
                if let Some(e) = r.uncorrected_nrmse {
                    println!("the target played as its own drive: {:.2} % error", e * 100.0);
                }
                println!("{:>4} {:>10} {:>13}  drive", "it", "error [%]", "damage ratio");
                for i in &r.iterations {
                    println!(
                        "{:>4} {:>10.2} {:>13.3}  {}",
                        i.index,
                        i.nrmse * 100.0,
                        i.damage_ratio,
                        i.drive.display()
                    );
                }
                match &r.stopped {
                    None => println!("converged: below {:.1} % at iteration {}", r.tolerance * 100.0, r.best),
                    Some(why) => println!("stopped: {why}"),
                }
                if let Some(p) = &r.plot {
                    println!("plot: {}", p.display());
                }
            }
            Ok(if r.converged { ExitCode::SUCCESS } else { ExitCode::from(2) })
        }
    }
}
