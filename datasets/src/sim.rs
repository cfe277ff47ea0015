//! The simulator: a virtual MTS rig with an air spring in it, and an instrumented bus
//! on a road, emitting the CAN traffic their sensors would, through the shipped DBC
//! files.
//!
//! Physics comes from `identify::model` (the seed papers' models); this module adds
//! what sits between physics and the bus: test programs, sensor noise, the DBC's
//! quantisation and clipping, sample counters, and receive-time jitter. Everything is
//! drawn from one seeded Pcg64, so the same seed gives the same frames.

use std::f64::consts::PI;
use std::path::Path;

use identify::model::airspring::AirSpring;
pub use identify::model::ride::Road;
use identify::model::ride::{AXLE_CHANNELS, FLOOR_CHANNELS, RideAccels, SEAT_CHANNELS, ride_motion, road_profile};
use identify::model::vehicle::HalfCar;
use rand::{RngExt, SeedableRng};
use rand_distr::{Distribution, Normal};
use rand_pcg::Pcg64;
use recording::Frame;
use recording::dbc::Database;
use recording::layout::{TestKind, TestRun};

use crate::traffic::DEFAULT_START_NS;

/// A DBC file compiled into the binary, so the simulator works wherever `bellows` is
/// installed, without the source tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EmbeddedDbc {
    /// Its file name (attached to recordings under it).
    pub name: &'static str,
    /// The DBC text.
    pub text: &'static str,
}

impl EmbeddedDbc {
    /// The parsed DBC.
    pub fn database(&self) -> Result<Database> {
        Ok(Database::parse(Path::new(self.name), self.text)?)
    }
}

/// `mts_rig.dbc`: the servo-hydraulic rig's bus.
pub const RIG_DBC: EmbeddedDbc = EmbeddedDbc { name: "mts_rig.dbc", text: include_str!("../dbc/mts_rig.dbc") };
/// `vehicle_accel.dbc`: the bus's seat and axle accelerometers.
pub const VEHICLE_DBC: EmbeddedDbc =
    EmbeddedDbc { name: "vehicle_accel.dbc", text: include_str!("../dbc/vehicle_accel.dbc") };

/// A simulated test: frames on named buses, time ordered, with the DBC of each bus and
/// the test-run metadata that goes into the recording.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// The test's name (the recording's file stem).
    pub name: String,
    /// Bus names; a frame's bus index points here.
    pub buses: Vec<String>,
    /// The DBC of each bus.
    pub dbc: Vec<EmbeddedDbc>,
    /// `(bus index, frame)`, by time: see [`SimRun::frames`].
    pub frames: Frames,
    /// The test-run metadata that goes into the recording.
    pub metadata: TestRun,
    /// Length of the test, s.
    pub duration_s: f64,
}

/// The frames of a simulated run.
#[derive(Debug, Clone)]
pub enum Frames {
    /// Built in memory (rig tests: minutes of one bus).
    Listed(Vec<(u8, Frame)>),
    /// Generated as they are read (ride tests run for hours: 23 M frames an hour,
    /// 2 GB as `Frame`s, would not fit for an eight-hour ride).
    Ride(std::sync::Arc<RideFrames>),
}

impl SimRun {
    /// `(bus index, frame)`, by time. The same seed gives the same frames on every
    /// call.
    pub fn frames(&self) -> Box<dyn Iterator<Item = (u8, Frame)> + Send + '_> {
        match &self.frames {
            Frames::Listed(v) => Box::new(v.iter().copied()),
            Frames::Ride(r) => Box::new(r.iter()),
        }
    }

    /// How many frames [`SimRun::frames`] gives.
    pub fn frame_count(&self) -> u64 {
        match &self.frames {
            Frames::Listed(v) => v.len() as u64,
            Frames::Ride(r) => r.count(),
        }
    }

    /// Write as a candump log (`(time) bus id#data`), the format every CAN tool reads.
    pub fn write_candump(&self, out: &mut dyn std::io::Write) -> std::io::Result<u64> {
        let mut line = String::new();
        let mut n = 0;
        for (bus, f) in self.frames() {
            line.clear();
            canlog::candump::format_line(&f, &self.buses[bus as usize], &mut line);
            out.write_all(line.as_bytes())?;
            n += 1;
        }
        Ok(n)
    }
}

/// Errors of the simulator (bad test parameters, a DBC that lacks a message).
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A DBC that does not parse, or a file the simulator cannot write.
    #[error("{0}")]
    Dbc(#[from] recording::RecordingError),
    /// A DBC without a message the simulator needs, or a target it cannot write.
    #[error("{0}")]
    Layout(String),
    /// A test parameter out of range.
    #[error("{what}: {why}")]
    Parameter {
        /// The test or target.
        what: &'static str,
        /// What is wrong and the range that works.
        why: String,
    },
    /// The servo rig cannot play the program (its valve saturates, or the spring or
    /// the actuator would leave its range): what a diverging drive ends in.
    #[error("the rig refused the drive: {0}")]
    RigRefused(String),
}

type Result<T, E = SimError> = std::result::Result<T, E>;

/// Sensor noise levels (one standard deviation).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Noise {
    /// Actuator displacement (LVDT), m.
    pub displacement_m: f64,
    /// Load cell, N.
    pub load_n: f64,
    /// Pressure transducer, Pa.
    pub pressure_pa: f64,
    /// Gas temperature, K.
    pub temperature_k: f64,
    /// Accelerometers, m/s².
    pub acceleration_m_s2: f64,
    /// Receive-time jitter of the CAN interface, s (the sample clock itself is exact).
    pub jitter_s: f64,
}

impl Noise {
    /// No noise and no jitter: the model's values, quantised by the DBC only.
    pub fn none() -> Noise {
        Noise {
            displacement_m: 0.0,
            load_n: 0.0,
            pressure_pa: 0.0,
            temperature_k: 0.0,
            acceleration_m_s2: 0.0,
            jitter_s: 0.0,
        }
    }
}

impl Default for Noise {
    /// Typical of an MTS LVDT (0.01 % of a 250 mm stroke), a 50 kN load cell (0.04 %),
    /// a 1.6 MPa transducer (0.02 %), and MEMS accelerometers (about 0.02 m/s² r.m.s.
    /// over 0 to 500 Hz).
    fn default() -> Noise {
        Noise {
            displacement_m: 2.5e-5,
            load_n: 20.0,
            pressure_pa: 300.0,
            temperature_k: 0.05,
            acceleration_m_s2: 0.02,
            jitter_s: 50e-6,
        }
    }
}

/// What the actuator does.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum RigProgram {
    /// Quasi-static triangle: compress by `amplitude_m`, extend by as much, back, at
    /// `speed_m_s`, for `cycles`.
    Triangle {
        /// Compression amplitude, m.
        amplitude_m: f64,
        /// Actuator speed, m/s.
        speed_m_s: f64,
        /// Number of triangles.
        cycles: u32,
    },
    /// Sinusoid about the initial height.
    Sine {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency, Hz.
        freq_hz: f64,
        /// Number of periods.
        cycles: u32,
    },
    /// Levelling in load control (`identify::model::pneumatic::Levelling::rig`): the
    /// load that carries the spring at its initial pressure and height (the ride
    /// height), then `load_step` times more for `hold_s` (ramped over 0.5 s), then
    /// back to the first load for `hold_s`; the levelling valve fills the spring from
    /// an 828 kPa supply through Li & McLean's capillary line and exhausts it.
    Levelling {
        /// The added load over the first, as a fraction (0.3: 30 % more).
        load_step: f64,
        /// Time at each load, s.
        hold_s: f64,
    },
    /// A logarithmic sine sweep about the initial height (frequency response and
    /// dynamic stiffness over frequency): `amplitude_m · sin φ(t)`, the frequency
    /// rising from `start_hz` to `end_hz` by the same factor each second, over
    /// `duration_s`.
    Sweep {
        /// Amplitude, m.
        amplitude_m: f64,
        /// Frequency at the start, Hz.
        start_hz: f64,
        /// Frequency at the end, Hz.
        end_hz: f64,
        /// Length, s.
        duration_s: f64,
    },
    /// Band-limited random excitation about the initial height: a sum of sines on
    /// every `1/duration_s` from `low_hz` to `high_hz`, of equal amplitude and random
    /// phase (a flat spectrum in the band and none outside, Gaussian in distribution),
    /// scaled to `rms_m`. Made by [`RigProgram::random`].
    Random {
        /// r.m.s. of the compression, m.
        rms_m: f64,
        /// Band, Hz.
        low_hz: f64,
        /// Band, Hz.
        high_hz: f64,
        /// Length, s.
        duration_s: f64,
        /// Seed of the phases.
        seed: u64,
        /// The compression at the rig's rate, m (the program's parameters say how to
        /// make it again).
        #[serde(skip)]
        compression_m: Vec<f64>,
    },
    /// A drive file played in displacement control (a road-load time history as an
    /// MTS rig plays an RPC drive): the compression at each of its points, linearly
    /// interpolated between them. Made by [`RigProgram::drive`].
    Drive {
        /// What it is (the drive file's name), for the test's name and metadata.
        source: String,
        /// Its points' rate, Hz.
        rate_hz: f64,
        /// Points.
        samples: usize,
        /// Its largest |compression|, m.
        peak_m: f64,
        /// Its mean period from its zero crossings (about its mean), s: the stroke
        /// period the gas's polytropic exponent follows.
        period_s: f64,
        /// The commanded compression, m (not in the metadata: the drive file has it).
        #[serde(skip)]
        compression_m: Vec<f64>,
    },
}

impl RigProgram {
    /// A band-limited random program (see [`RigProgram::Random`]), checked: a band
    /// within 0 to half the rig's rate, a positive r.m.s. and a length of 1 s to an
    /// hour.
    pub fn random(rms_m: f64, low_hz: f64, high_hz: f64, duration_s: f64, seed: u64) -> Result<RigProgram> {
        let bad = |why: String| SimError::Parameter { what: "random program", why };
        if !(low_hz >= 0.0 && high_hz > low_hz && high_hz < RIG_RATE_HZ / 2.0) {
            return Err(bad(format!("the band {low_hz}-{high_hz} Hz must rise, within 0 to {} Hz", RIG_RATE_HZ / 2.0)));
        }
        if !(rms_m > 0.0 && rms_m.is_finite() && (1.0..=3600.0).contains(&duration_s)) {
            return Err(bad(format!("r.m.s. {rms_m} m must be positive and the length {duration_s} s 1 to 3600 s")));
        }
        let n = (duration_s * RIG_RATE_HZ).round() as usize;
        let df = RIG_RATE_HZ / n as f64;
        let bins: Vec<usize> = (1..n / 2).filter(|k| (low_hz..=high_hz).contains(&(*k as f64 * df))).collect();
        if bins.is_empty() {
            return Err(bad(format!("the band {low_hz}-{high_hz} Hz holds no multiple of 1/{duration_s} s")));
        }
        // Each sine's amplitude A gives A²/2 of the variance: A = rms·√(2/K).
        let amp = rms_m * (2.0 / bins.len() as f64).sqrt();
        let mut rng = Pcg64::seed_from_u64(seed);
        let mut spectrum = vec![rustfft::num_complex::Complex64::new(0.0, 0.0); n];
        for &k in &bins {
            let phase = rng.random_range(0.0..2.0 * PI);
            let c = rustfft::num_complex::Complex64::from_polar(amp / 2.0, phase);
            spectrum[k] = c;
            spectrum[n - k] = c.conj();
        }
        rustfft::FftPlanner::new().plan_fft_inverse(n).process(&mut spectrum);
        let compression_m = spectrum.iter().map(|c| c.re).collect();
        Ok(RigProgram::Random { rms_m, low_hz, high_hz, duration_s, seed, compression_m })
    }

    /// A drive program: `compression_m` (positive compresses the spring) at `rate_hz`,
    /// from `source`; at least two finite points.
    pub fn drive(source: &str, rate_hz: f64, compression_m: Vec<f64>) -> Result<RigProgram> {
        let bad = |why: String| SimError::Parameter { what: "drive", why };
        if !(rate_hz.is_finite() && rate_hz > 0.0) {
            return Err(bad(format!("{source}: the drive's rate {rate_hz} Hz must be positive")));
        }
        if compression_m.len() < 2 {
            return Err(bad(format!("{source}: a drive needs at least two points, it has {}", compression_m.len())));
        }
        if let Some(i) = compression_m.iter().position(|v| !v.is_finite()) {
            return Err(bad(format!("{source}: point {i} of the drive is {} (NaN or infinite)", compression_m[i])));
        }
        let mean = compression_m.iter().sum::<f64>() / compression_m.len() as f64;
        let crossings = compression_m.windows(2).filter(|w| (w[0] - mean) * (w[1] - mean) < 0.0).count();
        let duration_s = (compression_m.len() - 1) as f64 / rate_hz;
        Ok(RigProgram::Drive {
            source: source.to_string(),
            rate_hz,
            samples: compression_m.len(),
            peak_m: compression_m.iter().fold(0.0f64, |m, v| m.max(v.abs())),
            period_s: if crossings > 0 { 2.0 * duration_s / crossings as f64 } else { duration_s },
            compression_m,
        })
    }
}

/// The load of a levelling test at `t`, N: `base_n` for 2 s, then `base_n·(1 +
/// load_step)` for `hold_s`, then `base_n` again, each change a 0.5 s ramp.
fn levelling_load_n(base_n: f64, load_step: f64, hold_s: f64, t: f64) -> f64 {
    let ramp = |t0: f64| ((t - t0) / 0.5).clamp(0.0, 1.0);
    base_n * (1.0 + load_step * (ramp(2.0) - ramp(2.0 + hold_s)))
}

/// One rig test: a specimen charged to a pressure at an initial height, driven by a
/// program.
#[derive(Debug, Clone, PartialEq)]
pub struct RigTest {
    /// The specimen's model.
    pub spring: AirSpring,
    /// Gauge pressure at the start, Pa.
    pub initial_pressure_pa: f64,
    /// Height at zero displacement, m.
    pub initial_height_m: f64,
    /// What the actuator does.
    pub program: RigProgram,
}

/// Sample rate of the rig bus (RigMotion and RigPneumatic), Hz.
pub const RIG_RATE_HZ: f64 = 1024.0;
/// Rate of the controller's setpoint message, Hz.
pub const SETPOINT_RATE_HZ: f64 = 128.0;

/// Polytropic exponent for a program's motion (`identify`'s thermal blend for the
/// stroke's period).
pub fn polytropic_for(program: &RigProgram) -> f64 {
    let period_s = match *program {
        RigProgram::Triangle { amplitude_m, speed_m_s, .. } => 4.0 * amplitude_m / speed_m_s,
        RigProgram::Sine { freq_hz, .. } => 1.0 / freq_hz,
        // The air is let in and out over tens of seconds.
        RigProgram::Levelling { hold_s, .. } => 2.0 * hold_s,
        RigProgram::Drive { period_s, .. } => period_s,
        // The band's geometric centre: one exponent for the run (the model has no heat
        // flow of its own, so the gas's stiffness does not change with frequency).
        RigProgram::Sweep { start_hz: a, end_hz: b, .. } | RigProgram::Random { low_hz: a, high_hz: b, .. } => {
            1.0 / (a.max(0.01) * b).sqrt()
        }
    };
    identify::model::airspring::polytropic_for_period(period_s)
}

/// The nine quasi-static tests of Cai & Gu: 0.3/0.5/0.8 MPa at 300/320/340 mm, each a
/// ±50 mm triangle at 10 mm/s for three cycles (60 s).
pub fn campaign(spring: AirSpring) -> Vec<RigTest> {
    let mut out = Vec::new();
    for h in [0.300, 0.320, 0.340] {
        for p in [0.3e6, 0.5e6, 0.8e6] {
            out.push(RigTest {
                spring,
                initial_pressure_pa: p,
                initial_height_m: h,
                program: RigProgram::Triangle { amplitude_m: 0.05, speed_m_s: 0.01, cycles: 3 },
            });
        }
    }
    out
}

/// Sinusoidal tests at 0.5 MPa and 320 mm: 0.5, 1, 2, 5 and 10 Hz at 5 and 10 mm,
/// ten cycles each, for dynamic stiffness and loss angle against frequency.
pub fn sine_campaign(spring: AirSpring) -> Vec<RigTest> {
    let mut out = Vec::new();
    for freq_hz in [0.5, 1.0, 2.0, 5.0, 10.0] {
        for amplitude_m in [0.005, 0.010] {
            out.push(RigTest {
                spring,
                initial_pressure_pa: 0.5e6,
                initial_height_m: 0.32,
                program: RigProgram::Sine { amplitude_m, freq_hz, cycles: 10 },
            });
        }
    }
    out
}

impl RigTest {
    /// The file stem of the test, e.g. `rig_triangle_500kPa_320mm`.
    pub fn name(&self) -> String {
        let kind = match &self.program {
            RigProgram::Triangle { .. } => "triangle".to_string(),
            RigProgram::Sine { freq_hz, amplitude_m, .. } => format!("sine_{freq_hz}Hz_{:.0}mm", amplitude_m * 1e3),
            RigProgram::Levelling { load_step, .. } => format!("levelling_{:+.0}pct", load_step * 100.0),
            RigProgram::Sweep { amplitude_m, start_hz, end_hz, .. } => {
                format!("sweep_{start_hz}-{end_hz}Hz_{:.0}mm", amplitude_m * 1e3)
            }
            RigProgram::Random { rms_m, low_hz, high_hz, .. } => {
                format!("random_{low_hz}-{high_hz}Hz_{:.1}mm", rms_m * 1e3)
            }
            RigProgram::Drive { source, .. } => format!(
                "drive_{}",
                source.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect::<String>()
            ),
        };
        format!("rig_{kind}_{:.0}kPa_{:.0}mm", self.initial_pressure_pa / 1e3, self.initial_height_m * 1e3)
    }

    fn duration_s(&self) -> f64 {
        match self.program {
            RigProgram::Triangle { amplitude_m, speed_m_s, cycles } => cycles as f64 * 4.0 * amplitude_m / speed_m_s,
            RigProgram::Sine { freq_hz, cycles, .. } => cycles as f64 / freq_hz,
            RigProgram::Levelling { hold_s, .. } => 2.0 + 2.0 * hold_s,
            RigProgram::Drive { rate_hz, ref compression_m, .. } => {
                compression_m.len().saturating_sub(1) as f64 / rate_hz
            }
            RigProgram::Sweep { duration_s, .. } | RigProgram::Random { duration_s, .. } => duration_s,
        }
    }

    /// Compression, load, pressure and gas temperature of `n` samples on `servo`.
    #[allow(clippy::type_complexity)]
    fn on_servo(
        &self,
        spring: &AirSpring,
        servo: &identify::model::servo::ServoActuator,
        n: usize,
    ) -> Result<(Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>)> {
        const SUBSTEPS: usize = 32;
        let h0 = self.initial_height_m;
        let charge = spring.charge(self.initial_pressure_pa, h0);
        let p0_abs = self.initial_pressure_pa + identify::model::ATMOSPHERE_PA;
        let mut friction = spring.friction();
        let (load0, _) = spring.load_n(charge, h0, 0.0, &mut friction);
        let rating_n = servo.piston_area_m2 * servo.supply_pa;
        let mut state = servo.at_rest(0.0, load0);
        let dt = 1.0 / (RIG_RATE_HZ * SUBSTEPS as f64);
        let mut pressure_now = self.initial_pressure_pa;
        let mut load_now = load0;
        let mut out = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
        for i in 0..n {
            if i > 0 {
                for j in 0..SUBSTEPS {
                    let t = ((i - 1) * SUBSTEPS + j + 1) as f64 * dt;
                    let cmd = self.command(t);
                    state.step(servo, cmd, dt, &mut |x, v| {
                        let (l, p) = spring.load_n(charge, h0 - x, v, &mut friction);
                        (load_now, pressure_now) = (l, p);
                        l
                    });
                }
            }
            let x = state.x_m;
            if !(h0 - x > 0.17 && h0 - x < 0.43 && load_now.abs() < rating_n && x.is_finite()) {
                return Err(SimError::RigRefused(format!(
                    "at {:.3} s the actuator is at {:.1} mm compression and {:.1} kN: beyond the spring's \
                         travel or the actuator's {:.0} kN; is the drive in metres and within the rig's reach?",
                    i as f64 / RIG_RATE_HZ,
                    x * 1e3,
                    load_now / 1e3,
                    rating_n / 1e3
                )));
            }
            out.0.push(x);
            out.1.push(load_now);
            out.2.push(pressure_now);
            out.3.push(identify::model::airspring::polytropic_temperature_k(
                296.15,
                p0_abs,
                pressure_now + identify::model::ATMOSPHERE_PA,
                spring.polytropic_n,
            ));
        }
        if state.peak_spool >= 1.0 {
            return Err(SimError::RigRefused(format!(
                "the servovalve saturated (the command asks for more than its {:.0} L/min, {:.2} m/s of the \
                     actuator): lower the drive's amplitude or its high frequencies",
                servo.rated_flow_m3_s * 6e4,
                servo.rated_flow_m3_s / servo.piston_area_m2
            )));
        }
        Ok(out)
    }

    /// Commanded compression at time t (positive = spring compressed), m.
    fn command(&self, t: f64) -> f64 {
        match &self.program {
            &RigProgram::Triangle { amplitude_m, speed_m_s, .. } => {
                let period = 4.0 * amplitude_m / speed_m_s;
                let u = (t / period).fract();
                amplitude_m
                    * if u < 0.25 {
                        4.0 * u
                    } else if u < 0.75 {
                        2.0 - 4.0 * u
                    } else {
                        4.0 * u - 4.0
                    }
            }
            &RigProgram::Sine { amplitude_m, freq_hz, .. } => amplitude_m * (2.0 * PI * freq_hz * t).sin(),
            // In load control there is no displacement command.
            RigProgram::Levelling { .. } => 0.0,
            &RigProgram::Sweep { amplitude_m, start_hz, end_hz, duration_s } => {
                let rate = (end_hz / start_hz).ln() / duration_s;
                let phase = if rate.abs() < 1e-12 {
                    2.0 * PI * start_hz * t
                } else {
                    2.0 * PI * start_hz * ((rate * t).exp() - 1.0) / rate
                };
                amplitude_m * phase.sin()
            }
            RigProgram::Random { compression_m, .. } => {
                let i = ((t * RIG_RATE_HZ).round().max(0.0) as usize).min(compression_m.len().saturating_sub(1));
                compression_m.get(i).copied().unwrap_or(0.0)
            }
            RigProgram::Drive { rate_hz, compression_m, .. } => {
                if compression_m.len() < 2 {
                    return compression_m.first().copied().unwrap_or(0.0);
                }
                let u = (t * rate_hz).max(0.0);
                let i = (u.floor() as usize).min(compression_m.len() - 2);
                let f = (u - i as f64).min(1.0);
                compression_m[i] * (1.0 - f) + compression_m[i + 1] * f
            }
        }
    }

    /// The test as CAN traffic on bus `rig` through `mts_rig.dbc`.
    pub fn simulate(&self, seed: u64, noise: Noise) -> Result<SimRun> {
        self.simulate_on(seed, noise, None)
    }

    /// The test on a rig whose actuator has `servo`'s dynamics (valve, oil column,
    /// moving mass: [`identify::model::servo`]) instead of an ideal one that follows its
    /// command with a 5 ms lag: the specimen's force is then evaluated inside the
    /// integration (32 steps per sample), and the displacement recorded is the
    /// actuator's, not its command. Refused ([`SimError::RigRefused`]) where the valve
    /// saturates (the command asks for more flow than it has), the spring leaves its
    /// travel or the load passes the actuator's rating. A levelling test is in load
    /// control, where the actuator's dynamics do not enter: `servo` is not used for it.
    pub fn simulate_on(
        &self,
        seed: u64,
        noise: Noise,
        servo: Option<&identify::model::servo::ServoActuator>,
    ) -> Result<SimRun> {
        let h0 = self.initial_height_m;
        if !((0.17..=0.43).contains(&h0) && self.initial_pressure_pa > 0.0 && self.initial_pressure_pa < 1.6e6) {
            return Err(SimError::Parameter {
                what: "rig test",
                why: format!(
                    "initial height {h0} m and pressure {} Pa must lie within the spring's 175-425 mm and the \
                     transducer's 0-1.6 MPa",
                    self.initial_pressure_pa
                ),
            });
        }
        let db = RIG_DBC.database()?;
        let msg = |name: &str| db.message(name).ok_or_else(|| SimError::Layout(format!("mts_rig.dbc has no {name}")));
        let (motion, pneumatic, setpoint) = (msg("RigMotion")?, msg("RigPneumatic")?, msg("RigSetpoint")?);
        let spring = AirSpring { polytropic_n: polytropic_for(&self.program), ..self.spring };
        let range = match &self.program {
            RigProgram::Drive { source, compression_m, .. } => Some((source.clone(), compression_m.clone())),
            RigProgram::Random { compression_m, .. } => Some((self.name(), compression_m.clone())),
            &RigProgram::Sweep { amplitude_m, .. } => Some((self.name(), vec![-amplitude_m, amplitude_m])),
            _ => None,
        };
        if let RigProgram::Sweep { start_hz, end_hz, duration_s, .. } = self.program
            && !(start_hz > 0.0 && end_hz > 0.0 && end_hz < RIG_RATE_HZ / 2.0 && (0.1..=3600.0).contains(&duration_s))
        {
            return Err(SimError::Parameter {
                what: "sweep",
                why: format!(
                    "{start_hz} to {end_hz} Hz over {duration_s} s: the frequencies must be positive and below {} Hz, \
                     the length 0.1 to 3600 s",
                    RIG_RATE_HZ / 2.0
                ),
            });
        }
        if let Some((source, compression_m)) = &range {
            let (lo, hi) = compression_m.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
            if h0 - hi < 0.175 || h0 - lo > 0.425 {
                return Err(SimError::Parameter {
                    what: "drive",
                    why: format!(
                        "{source} compresses the spring from {:.1} to {:.1} mm about its {:.0} mm: that leaves the \
                         spring's 175-425 mm; is the drive in metres, compression positive?",
                        lo * 1e3,
                        hi * 1e3,
                        h0 * 1e3
                    ),
                });
            }
        }
        let n = (self.duration_s() * RIG_RATE_HZ).round() as usize + 1;
        let p0_abs = self.initial_pressure_pa + identify::model::ATMOSPHERE_PA;
        // Displacement control: a servo follows its command with a small lag (first
        // order, 5 ms), and the spring's load and pressure follow. Load control (a
        // levelling test): the spring's height and pressure follow the load and the
        // valve; the gas temperature is then the gas law's for the air in the spring.
        let (compression, load, pressure, temperature_k) = if let RigProgram::Levelling { load_step, hold_s } =
            self.program
        {
            if !(load_step > -0.9 && load_step.is_finite() && hold_s > 0.0 && hold_s <= 3600.0) {
                return Err(SimError::Parameter {
                    what: "levelling test",
                    why: format!("load step {load_step} must be above -0.9 and hold {hold_s} s in (0, 3600]"),
                });
            }
            let rig = identify::model::pneumatic::Levelling {
                spring,
                temperature_k: 296.15,
                ..identify::model::pneumatic::Levelling::rig(h0)
            };
            let base = spring.elastic_force_n(spring.charge(self.initial_pressure_pa, h0), h0);
            let load: Vec<f64> =
                (0..n).map(|i| levelling_load_n(base, load_step, hold_s, i as f64 / RIG_RATE_HZ)).collect();
            let r = rig.simulate(&load, RIG_RATE_HZ, (0.175, 0.425));
            if r.at_limit {
                return Err(SimError::Parameter {
                    what: "levelling test",
                    why: format!(
                        "a load step of {:+.0} % pushes the spring beyond its 175-425 mm before the valve can \
                         level it; choose a smaller --load-step-pct",
                        load_step * 100.0
                    ),
                });
            }
            let temperature: Vec<f64> = (0..n)
                .map(|i| {
                    let p_abs = r.pressure_pa[i] + identify::model::ATMOSPHERE_PA;
                    identify::model::airspring::gas_temperature_k(
                        p_abs,
                        spring.volume_m3(r.height_m[i]),
                        r.air_mass_kg[i],
                    )
                })
                .collect();
            (r.height_m.iter().map(|h| h0 - h).collect(), load, r.pressure_pa, temperature)
        } else if let Some(servo) = servo {
            self.on_servo(&spring, servo, n)?
        } else {
            let lag = (-1.0 / (RIG_RATE_HZ * 0.005)).exp();
            let mut x = 0.0;
            let compression: Vec<f64> = (0..n)
                .map(|i| {
                    x = lag * x + (1.0 - lag) * self.command(i as f64 / RIG_RATE_HZ);
                    x
                })
                .collect();
            let heights: Vec<f64> = compression.iter().map(|c| h0 - c).collect();
            let (load, pressure) = spring.simulate(spring.charge(self.initial_pressure_pa, h0), &heights, RIG_RATE_HZ);
            // Gas temperature follows the polytropic change.
            let temperature = pressure
                .iter()
                .map(|p| {
                    let p_abs = p + identify::model::ATMOSPHERE_PA;
                    identify::model::airspring::polytropic_temperature_k(296.15, p0_abs, p_abs, spring.polytropic_n)
                })
                .collect();
            (compression, load, pressure, temperature)
        };
        let load_control = matches!(self.program, RigProgram::Levelling { .. });
        let mut rng = Pcg64::seed_from_u64(seed);
        let gauss = |s: f64| Normal::new(0.0, s.max(1e-300)).expect("finite sigma");
        let (nd, nl, np, nt) =
            (gauss(noise.displacement_m), gauss(noise.load_n), gauss(noise.pressure_pa), gauss(noise.temperature_k));
        let jitter = gauss(noise.jitter_s);
        let mut frames = Vec::with_capacity(2 * n + n / 8);
        let (freq, amp) = match self.program {
            RigProgram::Triangle { amplitude_m, .. } => (0.0, amplitude_m),
            RigProgram::Sine { freq_hz, amplitude_m, .. } => (freq_hz, amplitude_m),
            RigProgram::Levelling { .. } => (0.0, 0.0),
            RigProgram::Drive { peak_m, .. } => (0.0, peak_m),
            RigProgram::Sweep { amplitude_m, .. } => (0.0, amplitude_m),
            RigProgram::Random { rms_m, .. } => (0.0, rms_m),
        };
        let t0 = DEFAULT_START_NS;
        let stamp = |i: usize, rate: f64, rng: &mut Pcg64| -> u64 {
            let t = i as f64 / rate + jitter.sample(rng).abs();
            t0 + (t * 1e9) as u64
        };
        let encode = |m: &recording::dbc::MessageDef, v: &[(&str, f64)]| m.encode(v).map_err(SimError::Layout);
        for i in 0..n {
            let counter = (i % 65536) as f64;
            let temp = temperature_k[i];
            let state = if i + 1 == n { 0.0 } else { 1.0 };
            let d1 = encode(
                motion,
                &[
                    ("actuator_displacement_m", compression[i] + nd.sample(&mut rng)),
                    ("load_n", load[i] + nl.sample(&mut rng)),
                    ("sample_counter", counter),
                ],
            )?;
            let d2 = encode(
                pneumatic,
                &[
                    ("spring_pressure_pa", pressure[i] + np.sample(&mut rng)),
                    ("spring_temperature_k", temp + nt.sample(&mut rng)),
                    ("test_state", state),
                    ("sample_counter", counter),
                ],
            )?;
            let ts = stamp(i, RIG_RATE_HZ, &mut rng);
            frames.push((0, Frame::data_frame(ts, motion.id, motion.extended, &d1).expect("8-byte frame")));
            frames.push((
                0,
                Frame::data_frame(ts + 20_000, pneumatic.id, pneumatic.extended, &d2).expect("8-byte frame"),
            ));
            // In load control the controller sends no displacement setpoint.
            if !load_control && i % (RIG_RATE_HZ / SETPOINT_RATE_HZ) as usize == 0 {
                let k = i / (RIG_RATE_HZ / SETPOINT_RATE_HZ) as usize;
                let d3 = encode(
                    setpoint,
                    &[
                        ("command_displacement_m", self.command(i as f64 / RIG_RATE_HZ)),
                        ("command_frequency_hz", freq),
                        ("command_amplitude_m", amp),
                        ("sample_counter", (k % 256) as f64),
                    ],
                )?;
                frames.push((
                    0,
                    Frame::data_frame(ts + 40_000, setpoint.id, setpoint.extended, &d3).expect("8-byte frame"),
                ));
            }
        }
        frames.sort_by_key(|(_, f)| f.time_ns);
        let rig = match servo {
            None => "MTS servo-hydraulic (simulated by bellows)".to_string(),
            Some(a) => format!(
                "MTS servo-hydraulic (simulated by bellows, with its dynamics: {:.0} kN actuator, valve {:.0} Hz, \
                 oil column {:.0} Hz, loop gain {:.0} 1/s)",
                a.piston_area_m2 * a.supply_pa / 1e3,
                a.valve_freq_hz,
                a.oil_column_hz(),
                a.loop_gain_1_s
            ),
        };
        let metadata = TestRun {
            rig: Some(rig),
            specimen: Some("SRI1R230a diaphragm air spring (bellows model)".into()),
            test: Some(self.name()),
            test_kind: Some(TestKind::Rig),
            initial_pressure_pa: Some(self.initial_pressure_pa),
            initial_height_m: Some(self.initial_height_m),
            program: Some(serde_json::to_string(&self.program).expect("plain data")),
            polytropic_n: Some((spring.polytropic_n * 1e4).round() / 1e4),
            seed: Some(seed),
            ..TestRun::default()
        };
        Ok(SimRun {
            name: self.name(),
            buses: vec!["rig".into()],
            dbc: vec![RIG_DBC],
            frames: Frames::Listed(frames),
            metadata,
            duration_s: self.duration_s(),
        })
    }
}

/// A ride test of the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RideTest {
    /// The bus.
    pub vehicle: HalfCar,
    /// Its speed, km/h.
    pub speed_kmh: f64,
    /// The road.
    pub road: Road,
    /// Length of the run, s.
    pub duration_s: f64,
}

/// Road-load data of one of the bus's rear air springs, as a road-load acquisition
/// records it (a displacement transducer across the spring and a load cell under it):
/// what a durability test plays on the rig as its drive and compares the rig's
/// response with.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadLoad {
    /// Its name (the ride test's, `road_load_` first).
    pub name: String,
    /// Sample rate, Hz (the rig's: [`RIG_RATE_HZ`]).
    pub rate_hz: f64,
    /// The spring's compression from the design height, m.
    pub compression_m: Vec<f64>,
    /// The spring's force, N (with the static load).
    pub load_n: Vec<f64>,
    /// The spring's design height, m: the rig test's initial height.
    pub design_height_m: f64,
    /// The spring's gauge pressure at the design height, Pa: the rig test's initial
    /// pressure.
    pub initial_pressure_pa: f64,
}

impl RideTest {
    /// The road load of a rear air spring on the test's road (the same road as
    /// [`RideTest::simulate`] with `seed`), at [`RIG_RATE_HZ`], noise-free: the
    /// compression is the half vehicle's rear suspension deflection, and the force is
    /// the spring's (`AirSpring::simulate`: the gas, its friction and its viscous
    /// term) along it, charged for its static load, with the polytropic exponent the
    /// rig uses for the same drive ([`polytropic_for`] of [`RigProgram::drive`]), so a
    /// rig that followed the drive exactly would measure exactly this force.
    pub fn road_load(&self, seed: u64) -> Result<RoadLoad> {
        self.check()?;
        let mut rng = Pcg64::seed_from_u64(seed);
        let profile = road_profile(self.road, self.speed_kmh, self.road_length_m(), || rng.random::<f64>() * 2.0 * PI);
        let mut r = ride_motion(&self.vehicle, &profile, self.speed_kmh, self.duration_s, RIG_RATE_HZ);
        let name = format!("road_load_{}", self.name().trim_start_matches("ride_"));
        let compression = std::mem::take(&mut r.deflection_m[1]);
        let program = RigProgram::drive(&name, RIG_RATE_HZ, compression.clone())?;
        let spring = AirSpring { polytropic_n: polytropic_for(&program), ..self.vehicle.spring };
        let h0 = self.vehicle.design_height_m;
        let charge = spring.charge_for_load(self.vehicle.static_spring_loads_n()[1], h0);
        let heights: Vec<f64> = compression.iter().map(|c| h0 - c).collect();
        let (load_n, _) = spring.simulate(charge, &heights, RIG_RATE_HZ);
        Ok(RoadLoad {
            name,
            rate_hz: RIG_RATE_HZ,
            compression_m: compression,
            load_n,
            design_height_m: h0,
            initial_pressure_pa: spring.pressure_pa(charge, h0),
        })
    }
}

/// Sample rate of the accelerometers, Hz (Cai & Gu sampled at 1280 Hz).
pub const ACCEL_RATE_HZ: f64 = 1280.0;

/// The longest ride test, s: a working day's eight hours. Its road and motion are
/// held in memory (about 2.4 GB of samples, 4.6 GB at the peak while they are made);
/// its frames are generated as they are written.
pub const MAX_RIDE_S: f64 = 8.0 * 3600.0;

impl RideTest {
    /// The file stem of the test, e.g. `ride_random_B_50kmh`.
    pub fn name(&self) -> String {
        let road = match self.road {
            Road::Random { class } => format!("random_{class:?}"),
            Road::Pulse { .. } => "pulse".into(),
            Road::Drop { .. } => "drop".into(),
        };
        format!("ride_{road}_{:.0}kmh", self.speed_kmh)
    }

    /// The test as CAN traffic on buses `seats` and `axles` through
    /// `vehicle_accel.dbc`. The half vehicle gives vertical motion and pitch; lateral
    /// (y) channels carry sensor noise only, since the model has no roll.
    fn check(&self) -> Result<()> {
        if !(self.speed_kmh > 0.0 && self.speed_kmh <= 150.0 && self.duration_s > 0.0 && self.duration_s <= MAX_RIDE_S)
        {
            return Err(SimError::Parameter {
                what: "ride test",
                why: format!(
                    "speed {} km/h and duration {} s must be in (0, 150] and (0, {MAX_RIDE_S}] (eight hours)",
                    self.speed_kmh, self.duration_s
                ),
            });
        }
        Ok(())
    }

    /// Length of the road generated for the test, m. A random road's components depend
    /// on it, so a model run that re-creates the road from the seed needs it too (it
    /// is in the recording's metadata as `road_length_m`).
    pub fn road_length_m(&self) -> f64 {
        self.speed_kmh / 3.6 * self.duration_s + self.vehicle.front_axle_m + self.vehicle.rear_axle_m + 20.0
    }

    /// The half vehicle's motion over the test's road, at [`ACCEL_RATE_HZ`]; a random
    /// road draws its phases from `rng` (first, so a seed fixes the road whatever the
    /// noise).
    fn motion(&self, rng: &mut Pcg64) -> RideAccels {
        let profile = road_profile(self.road, self.speed_kmh, self.road_length_m(), || rng.random::<f64>() * 2.0 * PI);
        let r = ride_motion(&self.vehicle, &profile, self.speed_kmh, self.duration_s, ACCEL_RATE_HZ);
        RideAccels::new(&self.vehicle, r, ACCEL_RATE_HZ)
    }

    /// What the accelerometers would read without noise, quantisation or jitter: the
    /// model's own output under the names of `vehicle_accel.dbc`, at [`ACCEL_RATE_HZ`]
    /// from time 0. With the seed of a simulated recording, the road is the same one.
    /// This is the built-in model run that `bellows validate` compares with a test.
    pub fn response(&self, seed: u64) -> Result<Vec<(String, Vec<f64>)>> {
        self.check()?;
        Ok(self.motion(&mut Pcg64::seed_from_u64(seed)).channels())
    }

    /// The test as CAN traffic on buses `seats` and `axles` through
    /// `vehicle_accel.dbc`. The half vehicle gives vertical motion and pitch; lateral
    /// (y) channels carry sensor noise only, since the model has no roll.
    pub fn simulate(&self, seed: u64, noise: Noise) -> Result<SimRun> {
        self.check()?;
        let db = VEHICLE_DBC.database()?;
        let msg = |name: &str| {
            db.message(name).cloned().ok_or_else(|| SimError::Layout(format!("vehicle_accel.dbc has no {name}")))
        };
        let seat_msgs = [msg("AccelSeatFront")?, msg("AccelSeatMiddle")?, msg("AccelSeatRear")?];
        let floor_msgs = [msg("AccelFloorFront")?, msg("AccelFloorRear")?];
        let axle_msgs = [msg("AccelAxleFront")?, msg("AccelAxleRear")?];
        let names = |prefix: &str| ["x", "y", "z"].map(|axis| format!("{prefix}_{axis}_m_s2"));
        let seat_names = SEAT_CHANNELS.map(names);
        let floor_names = FLOOR_CHANNELS.map(|(f, _)| names(f));
        let axle_names = AXLE_CHANNELS.map(names);
        // Every message must take the signals the generator gives it: checked here, so
        // that generating frames later cannot fail.
        let pairs = seat_msgs.iter().zip(&seat_names).chain(floor_msgs.iter().zip(&floor_names));
        for (m, n) in pairs.chain(axle_msgs.iter().zip(&axle_names)) {
            m.encode(&[(&n[0], 0.0), (&n[1], 0.0), (&n[2], 0.0), ("sample_counter", 0.0)]).map_err(SimError::Layout)?;
        }
        let mut rng = Pcg64::seed_from_u64(seed);
        let motion = self.motion(&mut rng);
        let frames =
            RideFrames { motion, rng, noise, seat_msgs, floor_msgs, axle_msgs, seat_names, floor_names, axle_names };
        let metadata = TestRun {
            rig: Some("instrumented city bus (simulated by bellows)".into()),
            specimen: Some("12 m city bus, half vehicle model on SRI1R230a air springs".into()),
            test: Some(self.name()),
            test_kind: Some(TestKind::Ride),
            speed_kmh: Some(self.speed_kmh),
            road: Some(serde_json::to_string(&self.road).expect("plain data")),
            road_length_m: Some(self.road_length_m()),
            seed: Some(seed),
            ..TestRun::default()
        };
        Ok(SimRun {
            name: self.name(),
            buses: vec!["seats".into(), "axles".into()],
            dbc: vec![VEHICLE_DBC, VEHICLE_DBC],
            frames: Frames::Ride(std::sync::Arc::new(frames)),
            metadata,
            duration_s: self.duration_s,
        })
    }
}

/// A ride test's frames, generated on demand from its motion and the noise generator
/// as it stood after the road was drawn.
#[derive(Debug)]
pub struct RideFrames {
    motion: RideAccels,
    rng: Pcg64,
    noise: Noise,
    seat_msgs: [recording::dbc::MessageDef; 3],
    floor_msgs: [recording::dbc::MessageDef; 2],
    axle_msgs: [recording::dbc::MessageDef; 2],
    seat_names: [[String; 3]; 3],
    floor_names: [[String; 3]; 2],
    axle_names: [[String; 3]; 2],
}

/// Samples generated at a time: their frames are sorted by receive time together,
/// and those that a later sample's frames cannot precede are handed out.
const RIDE_BLOCK: usize = 1280;

impl RideFrames {
    fn count(&self) -> u64 {
        (SEAT_CHANNELS.len() + FLOOR_CHANNELS.len() + AXLE_CHANNELS.len()) as u64 * self.motion.len() as u64
    }

    fn iter(&self) -> RideIter<'_> {
        RideIter {
            src: self,
            rng: self.rng.clone(),
            gauss: Normal::new(0.0, self.noise.acceleration_m_s2.max(1e-300)).expect("finite sigma"),
            jitter: Normal::new(0.0, self.noise.jitter_s.max(1e-300)).expect("finite sigma"),
            next: 0,
            block: RIDE_BLOCK,
            pending: Vec::new(),
            ready: std::collections::VecDeque::new(),
        }
    }
}

/// The sampling instant of accelerometer sample `i`, ns: a frame's receive time is
/// this plus a non-negative delay.
fn sample_time_ns(i: usize) -> u64 {
    DEFAULT_START_NS + (i as f64 / ACCEL_RATE_HZ * 1e9) as u64
}

struct RideIter<'a> {
    src: &'a RideFrames,
    rng: Pcg64,
    gauss: Normal<f64>,
    jitter: Normal<f64>,
    next: usize,
    block: usize,
    pending: Vec<(u8, Frame)>,
    ready: std::collections::VecDeque<(u8, Frame)>,
}

impl RideIter<'_> {
    /// Generate the next block of samples' frames. Draws from the generator in the
    /// order of the sample, message and axis, so a seed fixes every frame; the stable
    /// sort and the cut at the next sample's instant give the order of one sort of
    /// the whole run.
    fn fill(&mut self) {
        let src = self.src;
        let m = &src.motion;
        let n = m.len();
        let end = self.next.saturating_add(self.block).min(n);
        for i in self.next..end {
            let t = sample_time_ns(i);
            let counter = (i % 65536) as f64;
            // The seat pans on bus 0; the floor and the axles on bus 1, the chassis
            // bus (docs/FORMAT.md has the bus loads); each message 15 µs after the one
            // before it on its bus.
            let seats = src.seat_msgs.iter().zip(&src.seat_names).zip(&m.seat_z_m_s2);
            let floors = src.floor_msgs.iter().zip(&src.floor_names).zip(&m.floor_z_m_s2);
            let axles = src.axle_msgs.iter().zip(&src.axle_names).zip(&m.axle_z_m_s2).map(|a| (a, 0.0));
            let chassis = floors.map(|f| (f, m.floor_x_m_s2[i])).chain(axles);
            let sensors = seats.map(|s| (0, (s, m.seat_x_m_s2[i]))).chain(chassis.map(|c| (1, c)));
            let mut slot = [0u64; 2];
            for (bus, (((msg, names), z), x)) in sensors {
                let values = [
                    (names[0].as_str(), x + self.gauss.sample(&mut self.rng)),
                    (names[1].as_str(), self.gauss.sample(&mut self.rng)),
                    (names[2].as_str(), z[i] + self.gauss.sample(&mut self.rng)),
                    ("sample_counter", counter),
                ];
                let ts = t + (self.jitter.sample(&mut self.rng).abs() * 1e9) as u64 + slot[bus] * 15_000;
                slot[bus] += 1;
                self.push(bus as u8, ts, msg, &values);
            }
        }
        self.next = end;
        self.pending.sort_by_key(|(_, f)| f.time_ns);
        let limit = if end >= n { u64::MAX } else { sample_time_ns(end) };
        let cut = self.pending.partition_point(|(_, f)| f.time_ns < limit);
        self.ready.extend(self.pending.drain(..cut));
    }

    fn push(&mut self, bus: u8, ts: u64, msg: &recording::dbc::MessageDef, values: &[(&str, f64)]) {
        // The signals were checked against the messages when the run was made.
        if let Ok(d) = msg.encode(values) {
            self.pending.push((bus, Frame::data_frame(ts, msg.id, msg.extended, &d).expect("8-byte frame")));
        }
    }
}

impl Iterator for RideIter<'_> {
    type Item = (u8, Frame);

    fn next(&mut self) -> Option<(u8, Frame)> {
        loop {
            if let Some(f) = self.ready.pop_front() {
                return Some(f);
            }
            if self.next >= self.src.motion.len() && self.pending.is_empty() {
                return None;
            }
            self.fill();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use identify::model::road::RoadClass;

    /// Decoding the simulated frames with the shipped DBC gives back the model's
    /// values to within noise and quantisation; the counter counts; the same seed
    /// gives the same frames.
    #[test]
    fn rig_frames_decode_to_the_model() {
        let test = RigTest {
            spring: AirSpring::sri1r230a(),
            initial_pressure_pa: 0.5e6,
            initial_height_m: 0.32,
            program: RigProgram::Triangle { amplitude_m: 0.05, speed_m_s: 0.05, cycles: 1 },
        };
        let quiet = Noise::none();
        let run = test.simulate(1, quiet).unwrap();
        let db = RIG_DBC.database().unwrap();
        let mut out = Vec::new();
        let motion: Vec<Frame> = run.frames().map(|(_, f)| f).filter(|f| f.id == 0x100).collect();
        let pneu: Vec<Frame> = run.frames().map(|(_, f)| f).filter(|f| f.id == 0x101).collect();
        assert_eq!(motion.len(), (4.0 * RIG_RATE_HZ) as usize + 1);
        db.message("RigPneumatic").unwrap().decode(pneu[0].payload(), &mut out);
        assert_eq!(out[0], Some(500_000.0));
        // Quarter way: fully compressed by 50 mm (the servo lag leaves it a little short).
        db.message("RigMotion").unwrap().decode(motion[1024].payload(), &mut out);
        let d = out[0].unwrap();
        assert!((d - 0.05).abs() < 0.001, "{d}");
        let s = AirSpring { polytropic_n: polytropic_for(&test.program), ..test.spring };
        let want = s.elastic_force_n(s.charge(0.5e6, 0.32), 0.32 - d);
        assert!((out[1].unwrap() - want).abs() < 1.5 * s.friction_max_n, "{:?} vs {want}", out[1]);
        db.message("RigMotion").unwrap().decode(motion[1025].payload(), &mut out);
        assert_eq!(out[2], Some(1025.0));
        let again = test.simulate(1, quiet).unwrap();
        assert!(run.frames().eq(again.frames()));
        let other = test.simulate(2, Noise::default()).unwrap();
        assert!(!run.frames().eq(other.frames()));
    }

    /// A load step the spring cannot carry within its travel is refused, not recorded
    /// as a spring sitting on its stop.
    #[test]
    fn a_levelling_step_beyond_the_travel_is_refused() {
        let test = |load_step: f64| RigTest {
            spring: AirSpring::sri1r230a(),
            initial_pressure_pa: 0.5e6,
            initial_height_m: 0.32,
            program: RigProgram::Levelling { load_step, hold_s: 5.0 },
        };
        let e = test(3.0).simulate(1, Noise::none()).unwrap_err().to_string();
        assert!(e.contains("+300 %") && e.contains("--load-step-pct"), "{e}");
        let run = test(0.3).simulate(1, Noise::none()).unwrap();
        assert_eq!(run.frame_count(), 2 * ((12.0 * RIG_RATE_HZ) as u64 + 1), "no setpoints in load control");
    }

    /// Slow strokes are nearly isothermal, fast ones nearly adiabatic.
    #[test]
    fn polytropic_exponent_follows_the_rate() {
        let slow = polytropic_for(&RigProgram::Triangle { amplitude_m: 0.05, speed_m_s: 0.001, cycles: 1 });
        let fast = polytropic_for(&RigProgram::Sine { amplitude_m: 0.01, freq_hz: 5.0, cycles: 1 });
        assert!(slow < 1.05 && fast > 1.39, "{slow} {fast}");
    }

    /// Seven sensors per sample, four on the chassis bus; decoded with the shipped DBC,
    /// each seat and floor signal is the model's own (`response`) to within noise and
    /// quantisation, and the seat's cushion makes it differ from the floor under it.
    #[test]
    fn ride_frames_carry_the_seats_floors_and_axles() {
        let t = RideTest {
            vehicle: HalfCar::city_bus(),
            speed_kmh: 50.0,
            road: Road::Random { class: RoadClass::C },
            duration_s: 2.0,
        };
        let run = t.simulate(3, Noise::default()).unwrap();
        let frames: Vec<(u8, Frame)> = run.frames().collect();
        assert_eq!(frames.len(), 7 * 2560);
        assert_eq!(run.frame_count(), 7 * 2560);
        assert!(frames.windows(2).all(|w| w[0].1.time_ns <= w[1].1.time_ns));
        assert_eq!(frames.iter().filter(|(b, _)| *b == 1).count(), 4 * 2560);
        assert!(t.simulate(3, Noise::default()).unwrap().frames().eq(frames.iter().copied()));

        let quiet = t.simulate(3, Noise::none()).unwrap();
        let want: std::collections::HashMap<String, Vec<f64>> = t.response(3).unwrap().into_iter().collect();
        let db = VEHICLE_DBC.database().unwrap();
        let mut out = Vec::new();
        let mut gap = 0.0f64;
        for (message, id, seat, floor) in [
            ("AccelFloorFront", 0x203, "seat_front", "floor_front"),
            ("AccelFloorRear", 0x204, "seat_rear", "floor_rear"),
        ] {
            let m = db.message(message).unwrap();
            let z: Vec<f64> = quiet
                .frames()
                .filter(|(b, f)| *b == 1 && f.id == id)
                .map(|(_, f)| {
                    m.decode(f.payload(), &mut out);
                    out[2].unwrap()
                })
                .collect();
            let model = &want[&format!("{floor}_z_m_s2")];
            assert_eq!(z.len(), model.len());
            assert!(z.iter().zip(model).all(|(a, b)| (a - b).abs() <= 0.0005 + 1e-9), "{floor} decodes to the model");
            let seat = &want[&format!("{seat}_z_m_s2")];
            gap = gap.max(seat.iter().zip(model).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max));
        }
        assert!(gap > 0.05, "the cushion moves the seat apart from its floor ({gap} m/s²)");
    }

    /// Generated block by block, the frames are those of one sort of the whole run:
    /// every frame of every sample, in receive-time order, ties in the order made,
    /// with jitter large enough that frames of neighbouring samples interleave.
    #[test]
    fn ride_frames_in_blocks_equal_one_sort_of_the_run() {
        let t = RideTest {
            vehicle: HalfCar::city_bus(),
            speed_kmh: 30.0,
            road: Road::Random { class: RoadClass::B },
            duration_s: 3.3,
        };
        let noise = Noise { jitter_s: 2e-3, ..Noise::default() };
        let run = t.simulate(11, noise).unwrap();
        let Frames::Ride(r) = &run.frames else { panic!("a ride is generated") };
        // One block of the whole run: every frame made, then one stable sort.
        let mut whole = r.iter();
        whole.block = usize::MAX;
        let all: Vec<(u8, Frame)> = whole.collect();
        let streamed: Vec<(u8, Frame)> = run.frames().collect();
        assert_eq!(streamed.len(), all.len());
        assert!(streamed == all, "block order differs from one sort");
        let crossings = streamed.windows(2).filter(|w| w[0].1.id > w[1].1.id && w[0].0 == w[1].0).count();
        assert!(crossings > 100, "the jitter interleaves samples ({crossings})");
    }
}
