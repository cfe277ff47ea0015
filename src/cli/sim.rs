//! `bellows sim rig|ride`: the simulated rig and vehicle as CAN traffic.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use clap::{Args, Subcommand};
use daq::deliver::Target;
use datasets::sim::{Noise, RideTest, RigProgram, RigTest, Road, campaign};
use demo::simulate::deliver;
use identify::model::airspring::AirSpring;
use identify::model::road::RoadClass;
use identify::model::vehicle::HalfCar;

/// A rig test program.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgramKind {
    /// Quasi-static triangle at --speed-mm-s.
    Triangle,
    /// Logarithmic sine sweep over --band-hz in --seconds, --amplitude-mm (default 5).
    Sweep,
    /// Band-limited random over --band-hz for --seconds, --amplitude-mm r.m.s.
    /// (default 5).
    Random,
    /// Sinusoid at --freq-hz.
    Sine,
    /// Levelling in load control: --load-step-pct more load for --hold-s, then back;
    /// a levelling valve and Li & McLean's capillary line refill and vent the spring.
    Level,
    /// A drive file played in displacement control (--drive FILE --drive-signal NAME):
    /// a road-load time history as an RPC drive.
    Drive,
}

/// The road of a ride test.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum RoadKind {
    /// ISO 8608 random road of --class.
    Random,
    /// A triangular bump of --height-mm and --length-mm.
    Pulse,
    /// Rolling off a block of --height-mm: a free decay.
    Drop,
}

fn road_class(s: &str) -> Result<RoadClass, String> {
    RoadClass::parse(s).ok_or_else(|| format!("road class `{s}` is not A to H"))
}

#[derive(Subcommand, Debug)]
pub enum SimCommand {
    /// An MTS rig test of the air spring (quasi-static triangle, sinusoid, sine sweep,
    /// random, levelling or a drive file), or with
    /// --campaign the nine tests of Cai & Gu (0.3/0.5/0.8 MPa at 300/320/340 mm).
    Rig(RigArgs),
    /// A ride test of the bus: random road (ISO 8608), pulse (bump) or drop (free decay).
    Ride(RideArgs),
}

#[derive(Args, Debug)]
pub struct TargetArgs {
    /// FILE.log (candump), FILE.mcap (recorded through the recorder with the DBC and
    /// the test metadata), socketcand:HOST:PORT (a server; waits for --clients) or
    /// socketcan:IFACE.
    #[arg(long)]
    pub to: String,
    /// Network and SocketCAN targets are paced in real time; send as fast as possible.
    #[arg(long)]
    pub fast: bool,
    /// Replace a file target that exists (without it that is an error, so a simulation
    /// never lands on a recording by a slip of the path).
    #[arg(long)]
    pub overwrite: bool,
    /// socketcand clients to wait for before sending.
    #[arg(long, default_value_t = 1)]
    pub clients: usize,
    /// Seed of the noise, jitter and road: the same seed gives the same traffic.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// No sensor noise or receive-time jitter (exact model values, quantised by the DBC).
    #[arg(long)]
    pub no_noise: bool,
    /// Print what was written or sent as JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args, Debug)]
pub struct RigArgs {
    /// Initial gauge pressure, MPa.
    #[arg(long, default_value_t = 0.5)]
    pub pressure_mpa: f64,
    /// Initial height, mm.
    #[arg(long, default_value_t = 320.0)]
    pub height_mm: f64,
    /// triangle, sine, sweep (logarithmic sine sweep), random, level or drive.
    #[arg(long, value_enum, default_value_t = ProgramKind::Triangle)]
    pub program: ProgramKind,
    /// Drive: the file to play (an RPC III .drv/.rsp, a CSV or Parquet table, a
    /// recording), its channel a displacement (compression positive) in m or mm.
    #[arg(long, value_name = "FILE")]
    pub drive: Option<PathBuf>,
    /// Drive: the channel of --drive to play.
    #[arg(long, value_name = "NAME")]
    pub drive_signal: Option<String>,
    /// Levelling: the load added to the spring's initial load, per cent.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true)]
    pub load_step_pct: f64,
    /// Levelling: time at each load, s.
    #[arg(long, default_value_t = 60.0)]
    pub hold_s: f64,
    /// Compression amplitude, mm: 50 for a triangle or a sine, 5 for a sweep; for
    /// random excitation its r.m.s., 5.
    #[arg(long)]
    pub amplitude_mm: Option<f64>,
    /// Sweep and random: the band, Hz, as LOW,HIGH.
    #[arg(long, value_name = "LOW,HIGH", default_value = "0.5,25")]
    pub band_hz: validate::options::Band,
    /// The specimen's friction (Berg's law, its largest force), N; the default is the
    /// SRI1R230a model's. 0 leaves the spring's linear part (gas and viscous term).
    #[arg(long, default_value_t = AirSpring::sri1r230a().friction_max_n)]
    pub friction_n: f64,
    /// Sweep and random: the length, s.
    #[arg(long, default_value_t = 120.0)]
    pub seconds: f64,
    /// Sweep speed, mm/s.
    #[arg(long, default_value_t = 10.0)]
    pub speed_mm_s: f64,
    /// Sine frequency, Hz.
    #[arg(long, default_value_t = 1.0)]
    pub freq_hz: f64,
    /// Number of triangle or sine cycles.
    #[arg(long, default_value_t = 3)]
    pub cycles: u32,
    /// Write a campaign into --to DIR, one MCAP per test: `triangle` (the nine
    /// quasi-static tests) or `sine` (0.5 to 10 Hz at 5 and 10 mm).
    #[arg(long, value_enum, num_args = 0..=1, default_missing_value = "triangle")]
    pub campaign: Option<ProgramKind>,
    #[command(flatten)]
    pub t: TargetArgs,
}

#[derive(Args, Debug)]
pub struct RideArgs {
    /// Vehicle speed, km/h.
    #[arg(long, default_value_t = 50.0)]
    pub speed_kmh: f64,
    /// random, pulse or drop.
    #[arg(long, value_enum, default_value_t = RoadKind::Random)]
    pub road: RoadKind,
    /// ISO 8608 class for the random road, A to H (bus ride tests use B: QC/T 474).
    #[arg(long, value_parser = road_class, default_value = "B")]
    pub class: RoadClass,
    /// Bump or block height, mm.
    #[arg(long, default_value_t = 60.0)]
    pub height_mm: f64,
    /// Bump length, mm.
    #[arg(long, default_value_t = 400.0)]
    pub length_mm: f64,
    /// Duration of the run, s (GB/T 4970 asks for about 180 on a random road).
    #[arg(long, default_value_t = 180.0)]
    pub seconds: f64,
    /// Scale the air springs' rate (force change from static): a deliberately wrong
    /// model for validation.
    #[arg(long, default_value_t = 1.0)]
    pub spring_rate_scale: f64,
    #[command(flatten)]
    pub t: TargetArgs,
}

fn noise(t: &TargetArgs) -> Noise {
    if t.no_noise { Noise::none() } else { Noise::default() }
}

pub(crate) fn shutdown() -> Result<recording::Shutdown> {
    let s = recording::Shutdown::new();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, s.flag()).context("cannot install signal handler")?;
    }
    Ok(s)
}

fn target(t: &TargetArgs) -> Result<Target> {
    let mut target = Target::parse(&t.to).map_err(anyhow::Error::msg)?;
    if let Target::Socketcand { clients, .. } = &mut target {
        *clients = t.clients;
    }
    if let Target::Candump(path) | Target::Mcap(path) = &target {
        replace(t, path)?;
    }
    Ok(target)
}

/// With --overwrite, remove an existing file target first.
fn replace(t: &TargetArgs, path: &std::path::Path) -> Result<()> {
    if t.overwrite && path.is_file() {
        std::fs::remove_file(path).with_context(|| format!("{}: cannot remove it to overwrite", path.display()))?;
    }
    Ok(())
}

fn report(json: bool, done: &[daq::deliver::Delivered]) -> Result<ExitCode> {
    if json {
        println!("{}", serde_json::to_string_pretty(done)?);
    } else {
        for d in done {
            match &d.file {
                Some(f) => println!("{}: {} frames into {}", d.test, d.frames, f.display()),
                None => println!("{}: {} frames sent to {}", d.test, d.frames, d.target),
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

pub fn run(c: SimCommand) -> Result<ExitCode> {
    let stop = shutdown()?;
    match c {
        SimCommand::Rig(a) => {
            if let Some(kind) = a.campaign {
                let dir = PathBuf::from(&a.t.to);
                let mut done = Vec::new();
                if !matches!(kind, ProgramKind::Triangle | ProgramKind::Sine) {
                    bail!("--campaign is triangle or sine; the other programs are one run each: --program NAME");
                }
                let tests = if kind == ProgramKind::Sine {
                    datasets::sim::sine_campaign(AirSpring::sri1r230a())
                } else {
                    campaign(AirSpring::sri1r230a())
                };
                for (i, test) in tests.iter().enumerate() {
                    let run = test.simulate(a.t.seed + i as u64, noise(&a.t))?;
                    let path = dir.join(format!("{}.mcap", run.name));
                    replace(&a.t, &path)?;
                    eprintln!("[{}/{}] {}", i + 1, tests.len(), run.name);
                    done.push(deliver(&run, &Target::Mcap(path), false, &stop, &mut |m| eprintln!("{m}"))?);
                }
                return report(a.t.json, &done);
            }
            let dynamic = matches!(a.program, ProgramKind::Sweep | ProgramKind::Random);
            let amplitude_mm = a.amplitude_mm.unwrap_or(if dynamic { 5.0 } else { 50.0 });
            if !(amplitude_mm > 0.0 && a.speed_mm_s > 0.0 && a.freq_hz > 0.0 && a.cycles > 0) {
                bail!("--amplitude-mm, --speed-mm-s, --freq-hz and --cycles must be positive");
            }
            let (low_hz, high_hz) = a.band_hz.hz();
            let program = match a.program {
                ProgramKind::Sine => {
                    RigProgram::Sine { amplitude_m: amplitude_mm / 1e3, freq_hz: a.freq_hz, cycles: a.cycles }
                }
                ProgramKind::Triangle => RigProgram::Triangle {
                    amplitude_m: amplitude_mm / 1e3,
                    speed_m_s: a.speed_mm_s / 1e3,
                    cycles: a.cycles,
                },
                ProgramKind::Sweep => RigProgram::Sweep {
                    amplitude_m: amplitude_mm / 1e3,
                    start_hz: low_hz,
                    end_hz: high_hz,
                    duration_s: a.seconds,
                },
                ProgramKind::Random => RigProgram::random(amplitude_mm / 1e3, low_hz, high_hz, a.seconds, a.t.seed)?,
                ProgramKind::Level => RigProgram::Levelling { load_step: a.load_step_pct / 100.0, hold_s: a.hold_s },
                ProgramKind::Drive => match (&a.drive, &a.drive_signal) {
                    (Some(file), Some(signal)) => demo::simulate::drive(file, signal)?,
                    _ => bail!("--program drive plays --drive FILE's channel --drive-signal NAME: give both"),
                },
            };
            let specimen = AirSpring::sri1r230a();
            let friction_max_n = a.friction_n;
            if !(friction_max_n >= 0.0 && friction_max_n.is_finite()) {
                bail!("--friction-n must be 0 or more");
            }
            let test = RigTest {
                spring: AirSpring { friction_max_n, ..specimen },
                initial_pressure_pa: a.pressure_mpa * 1e6,
                initial_height_m: a.height_mm / 1e3,
                program,
            };
            let run = test.simulate(a.t.seed, noise(&a.t))?;
            let done = deliver(&run, &target(&a.t)?, !a.t.fast, &stop, &mut |m| eprintln!("{m}"))?;
            report(a.t.json, &[done])
        }
        SimCommand::Ride(a) => {
            let road = match a.road {
                RoadKind::Pulse => Road::Pulse { height_m: a.height_mm / 1e3, length_m: a.length_mm / 1e3 },
                RoadKind::Drop => Road::Drop { height_m: a.height_mm / 1e3 },
                RoadKind::Random => Road::Random { class: a.class },
            };
            if !(a.spring_rate_scale > 0.0 && a.spring_rate_scale.is_finite()) {
                bail!("--spring-rate-scale must be a positive number");
            }
            let vehicle = HalfCar { spring_rate_scale: a.spring_rate_scale, ..HalfCar::city_bus() };
            let test = RideTest { vehicle, speed_kmh: a.speed_kmh, road, duration_s: a.seconds };
            let run = test.simulate(a.t.seed, noise(&a.t))?;
            let done = deliver(&run, &target(&a.t)?, !a.t.fast, &stop, &mut |m| eprintln!("{m}"))?;
            report(a.t.json, &[done])
        }
    }
}
