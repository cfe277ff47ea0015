//! `bellows demo`: the whole job on the built-in simulated rig and bus, into one
//! folder with an index page.
//!
//! 1. The nine rig tests of Cai & Gu and the ride tests (class B random road at
//!    40/50/60 km/h, a bump at 30 to 60 km/h, a drop) are simulated and recorded into MCAP through the recorder (the
//!    same path a real bus takes), each file checked against the frames sent.
//! 2. Identification on the recordings, by `bellows campaign` (`validate::campaign`, in
//!    `campaign/`): each recording by its kind, then the joint air-spring fit and its
//!    load-capacity table, Leq per seat and speed (Table 2 layout), the pulse's maximum
//!    accelerations (Table 3 layout); then the drop test's natural frequency and body
//!    modes again with their plots.
//! 3. Durability: a class C road's load on one of the bus's rear air springs (its
//!    compression and force, noise-free) is written as RPC III files, the road-load
//!    response and the drive; the rig plays the drive (read back through the one
//!    reader) on the same spring, the recording is counted by rainflow beside the road
//!    and the rig's pseudo-damage is compared with the road's.
//! 4. Road simulation: the road's spring load as a target on the rig with its servo
//!    dynamics (`demo::drive`, `bellows drive`), the drive iterated until the load cell
//!    gives it.
//! 5. Stiffness over frequency: the same spring on the rig under band-limited random
//!    excitation, its dynamic stiffness and loss angle by FRF (`bellows frf`) against
//!    the model's linear part.
//! 6. The index page puts the numbers beside the model's own values (eigenvalues, the
//!    specimen's parameters) so the deviations can be read off, and links the seed
//!    papers' numbers recomputed (`seeds/`).

use std::path::{Path, PathBuf};

use daq::deliver::{Target, deliver};
use datasets::sim::{Noise, RideTest, Road, campaign};
use identify::model::airspring::AirSpring;
use identify::model::road::RoadClass;
use identify::model::vehicle::HalfCar;
use maud::{Markup, html};
use serde::Serialize;

use validate::analyze::Window;
use validate::{ValidateError, analyze};

pub mod drive;
pub mod simulate;

/// Errors of the demo: the simulator's, the recorder's, the analyses', and a
/// recording that does not hold what was sent.
#[derive(Debug, thiserror::Error)]
pub enum DemoError {
    /// An analysis, the campaign or a report failed.
    #[error(transparent)]
    Validate(#[from] ValidateError),
    /// The simulator refused a test.
    #[error(transparent)]
    Sim(#[from] datasets::sim::SimError),
    /// Recording the simulated traffic failed.
    #[error(transparent)]
    Daq(#[from] daq::DaqError),
    /// A recording could not be read back.
    #[error(transparent)]
    Recording(#[from] recording::RecordingError),
}

/// A result with a [`DemoError`].
pub type Result<T, E = DemoError> = std::result::Result<T, E>;

#[derive(Debug, Clone)]
/// What `bellows demo` does.
pub struct DemoConfig {
    /// The folder it writes (recordings, plots, index page).
    pub out: PathBuf,
    /// Seconds of each random-road run (GB/T 4970 asks for about 180).
    pub ride_seconds: f64,
    /// Seed of the simulator: the same seed gives the same results.
    pub seed: u64,
}

#[derive(Debug, Clone, Serialize)]
/// What `bellows demo` made.
pub struct DemoReport {
    /// Its folder.
    pub out: PathBuf,
    /// The index page.
    pub index: PathBuf,
    /// Every recording made.
    pub recordings: Vec<PathBuf>,
    /// CAN frames recorded, all checked.
    pub frames: u64,
    /// The joint air-spring fit of the rig tests.
    pub airspring: analyze::AirspringReport,
    /// The drop test's natural frequency.
    pub natfreq: analyze::NatfreqReport,
    /// The model's first eigenvalue (the body mode the drop test should find), Hz.
    pub body_mode_hz: f64,
    /// Both body modes (bounce and pitch, coupled), Hz.
    pub body_modes_hz: [f64; 2],
    /// Both body modes of the model, with damping.
    pub body_modes: Vec<identify::model::Mode>,
    /// Each body mode the modal identification found in the drop test against the
    /// model's eigenvalue.
    pub mode_deviations: Vec<ModeDeviation>,
    /// Leq per speed and seat (from the campaign's metrics).
    pub leq: Vec<LeqCell>,
    /// The campaign over the demo's recordings (`campaign/`).
    pub campaign: PathBuf,
    /// (speed km/h, seat, maximum |vertical acceleration| m/s²).
    pub pulse_max_m_s2: Vec<(f64, String, f64)>,
    /// The seed papers' numbers recomputed with the models (`bellows validate --seeds`).
    pub seeds: Vec<validate::seeds::SeedRow>,
    /// The road load played on the rig, counted and compared.
    pub durability: Durability,
    /// The spring's dynamic stiffness over frequency from random excitation.
    pub stiffness: Stiffness,
    /// The road load reproduced on the rig with its dynamics by drive iteration.
    pub drive: drive::IterateReport,
}

/// The demo's drive iteration: the road-load response's channel it reproduces and the
/// rig's signal that answers it.
const DRIVE_RESPONSE: (&str, &str) = ("spring_load_n", "load_n");

/// The demo's stiffness-over-frequency step: the spring on the rig under band-limited
/// random excitation, its dynamic stiffness by FRF against the model's.
#[derive(Debug, Clone, Serialize)]
pub struct Stiffness {
    /// The rig's recording.
    pub rig: PathBuf,
    /// `bellows frf` of the load over the displacement.
    pub frf: validate::frf::FrfReport,
    /// At 0.5, 1, 2, 5, 10 and 20 Hz: the measured |K*| and δ against the model's
    /// linear part k + jωc (the friction is not in it).
    pub points: Vec<StiffnessPoint>,
}

/// The measured dynamic stiffness at one frequency against the model's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StiffnessPoint {
    /// Frequency, Hz.
    pub freq_hz: f64,
    /// |K*| from the FRF, N/m.
    pub measured_n_m: f64,
    /// The model's |k + jωc|, N/m.
    pub model_n_m: f64,
    /// The loss angle from the FRF, degrees.
    pub measured_loss_deg: f64,
    /// The model's atan(ωc/k), degrees.
    pub model_loss_deg: f64,
}

/// The demo's durability step: a road's load on a rear air spring played on the rig.
#[derive(Debug, Clone, Serialize)]
pub struct Durability {
    /// The road-load response file (RPC III): `spring_compression_m`, `spring_load_n`.
    pub road_load: PathBuf,
    /// The drive file the rig played (RPC III, `TIME_TYPE DRIVE`): the compression.
    pub drive: PathBuf,
    /// The rig's recording.
    pub rig: PathBuf,
    /// Rainflow of the road's spring force.
    pub road: analyze::FatigueReport,
    /// Rainflow of the rig's load cell.
    pub rig_fatigue: analyze::FatigueReport,
    /// The rig's load against the road's (NRMSE, pseudo-damage ratio for slope 5).
    pub comparison: validate::compare::CompareReport,
}

fn io(path: &Path, e: std::io::Error) -> DemoError {
    ValidateError::Io { path: path.to_path_buf(), action: "demo", source: e }.into()
}

fn demo_err(path: &Path, message: String) -> DemoError {
    ValidateError::Input { path: path.to_path_buf(), message }.into()
}

/// Record `run` into the MCAP file `path` through the recorder, replacing a file of
/// that name (the demo and `bellows drive` own their folders), and check that the file
/// holds every frame sent; returns the frames.
pub(crate) fn record_file(run: datasets::sim::SimRun, path: &Path, shutdown: &recording::Shutdown) -> Result<u64> {
    let sent = run.frame_count();
    if path.is_file() {
        std::fs::remove_file(path).map_err(|e| io(path, e))?;
    }
    let d = deliver(simulate::traffic(&run), &Target::Mcap(path.to_path_buf()), false, shutdown, &mut |_| {})?;
    let rec = recording::Recording::open(path)?;
    let written = rec.frame_count();
    if !rec.complete() || written != sent || d.frames != sent {
        return Err(demo_err(
            path,
            format!("sent {sent} frames, the file holds {written} (complete: {})", rec.complete()),
        ));
    }
    Ok(sent)
}

/// Run the demo; `progress` is told each step as (step, steps, what), counted from 1.
pub fn run(
    c: &DemoConfig,
    shutdown: &recording::Shutdown,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<DemoReport> {
    let (rig_dir, ride_dir, plots) = (c.out.join("rig"), c.out.join("ride"), c.out.join("plots"));
    for d in [&rig_dir, &ride_dir, &plots] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let mut recordings = Vec::new();
    let mut frames = 0;
    let mut record = |run: datasets::sim::SimRun, path: PathBuf| -> Result<PathBuf> {
        frames += record_file(run, &path, shutdown)?;
        recordings.push(path.clone());
        Ok(path)
    };

    let spring = AirSpring::sri1r230a();
    let tests = campaign(spring);
    const RANDOM_KMH: [f64; 3] = [40.0, 50.0, 60.0];
    const PULSE_KMH: [f64; 4] = [30.0, 40.0, 50.0, 60.0];
    // Rig tests, ride tests (random, pulse, drop), durability, drive iteration, stiffness over frequency,
    // the campaign, the drop's modes, the seeds.
    let steps = tests.len() + RANDOM_KMH.len() + PULSE_KMH.len() + 1 + 1 + 1 + 1 + 2 + 1;
    let mut step = 0;
    let mut progress = |what: &str| {
        step += 1;
        progress(step, steps, what);
    };
    let mut rig_files = Vec::new();
    for (i, t) in tests.iter().enumerate() {
        progress(&format!("rig test {}/{}: {}", i + 1, tests.len(), t.name()));
        let run = t.simulate(c.seed + i as u64, Noise::default())?;
        rig_files.push(record(run, rig_dir.join(format!("{}.mcap", t.name())))?);
    }
    let bus = HalfCar::city_bus();
    let mut ride = Vec::new();
    // Bus ride tests run on class B asphalt (QC/T 474, after GB 7031 / ISO 8608).
    for (k, speed) in RANDOM_KMH.into_iter().enumerate() {
        progress(&format!("ride test: random road, class B, {speed} km/h, {} s", c.ride_seconds));
        let t = RideTest {
            vehicle: bus,
            speed_kmh: speed,
            road: Road::Random { class: RoadClass::B },
            duration_s: c.ride_seconds,
        };
        let run = t.simulate(c.seed + 100 + k as u64, Noise::default())?;
        ride.push((speed, record(run, ride_dir.join(format!("{}.mcap", t.name())))?));
    }
    let mut pulse_files = Vec::new();
    for (k, speed) in PULSE_KMH.into_iter().enumerate() {
        progress(&format!("ride test: pulse (60 mm triangular bump) at {speed} km/h"));
        let pulse = RideTest {
            vehicle: bus,
            speed_kmh: speed,
            road: Road::Pulse { height_m: 0.06, length_m: 0.4 },
            duration_s: 8.0,
        };
        let run = pulse.simulate(c.seed + 200 + k as u64, Noise::default())?;
        pulse_files.push((speed, record(run, ride_dir.join(format!("{}.mcap", pulse.name())))?));
    }
    progress("ride test: drop from a 60 mm block at 5 km/h");
    let drop = RideTest { vehicle: bus, speed_kmh: 5.0, road: Road::Drop { height_m: 0.06 }, duration_s: 12.0 };
    let run = drop.simulate(c.seed + 300, Noise::default())?;
    let drop_file = record(run, ride_dir.join(format!("{}.mcap", drop.name())))?;

    progress("durability: a class C road's load on a rear air spring, played on the rig as an RPC III drive");
    let dur_dir = c.out.join("durability");
    std::fs::create_dir_all(&dur_dir).map_err(|e| io(&dur_dir, e))?;
    let road_test =
        RideTest { vehicle: bus, speed_kmh: 50.0, road: Road::Random { class: RoadClass::C }, duration_s: 60.0 };
    let load = road_test.road_load(c.seed + 400)?;
    let road_file = dur_dir.join(format!("{}.rsp", load.name));
    let drive_file = dur_dir.join(format!("{}.drv", load.name));
    write_road_load(&road_file, &load, true)?;
    write_road_load(&drive_file, &load, false)?;
    let rig_test = datasets::sim::RigTest {
        spring: bus.spring,
        initial_pressure_pa: load.initial_pressure_pa,
        initial_height_m: load.design_height_m,
        program: simulate::drive(&drive_file, "spring_compression_m")?,
    };
    let rig_file =
        record(rig_test.simulate(c.seed + 401, Noise::default())?, dur_dir.join(format!("{}.mcap", rig_test.name())))?;
    let dur_plots = plots.join("durability");
    let count = |file: &Path, signal: &str| {
        analyze::fatigue(&analyze::FatigueConfig {
            file: file.into(),
            signal: signal.into(),
            window: Window::default(),
            options: analyze::FatigueOptions::default(),
            plot_dir: Some(dur_plots.clone()),
        })
    };
    let durability = Durability {
        road: count(&road_file, "spring_load_n")?,
        rig_fatigue: count(&rig_file, "load_n")?,
        comparison: validate::compare::compare(&validate::compare::CompareConfig {
            measured: road_file.clone().into(),
            simulated: rig_file.clone().into(),
            signal: "spring_load_n".into(),
            sim_signal: Some("load_n".into()),
            window: Window::default(),
            options: validate::compare::CompareOptions {
                damage_slope_m: Some(analyze::FatigueOptions::default().slope_m),
                plot_dir: Some(dur_plots.clone()),
                ..Default::default()
            },
        })?,
        road_load: road_file,
        drive: drive_file,
        rig: rig_file,
    };

    progress("drive iteration: the road's spring load reproduced on the rig with its servo dynamics");
    let drive = {
        let out = dur_dir.join("drive");
        let rig = drive::Rig::bus_rear();
        let frf = drive::identify(
            &drive::IdentifyConfig::new(out.clone(), rig, DRIVE_RESPONSE.1.into(), c.seed + 450),
            shutdown,
        )?;
        drive::iterate(
            &drive::IterateConfig {
                target: durability.road_load.clone(),
                target_signal: DRIVE_RESPONSE.0.into(),
                frf,
                out,
                rig,
                iterations: 6,
                gain: 0.8,
                tolerance: 0.05,
                band_hz: (0.5, 25.0),
                min_coherence: 0.5,
                slope_m: analyze::FatigueOptions::default().slope_m,
                seed: c.seed + 460,
            },
            shutdown,
        )?
    };

    progress("stiffness: the spring under random excitation (0.5-25 Hz, 5 mm r.m.s.), K*(f) by FRF");
    let stiff_test = datasets::sim::RigTest {
        spring: bus.spring,
        initial_pressure_pa: 0.5e6,
        initial_height_m: 0.32,
        program: datasets::sim::RigProgram::random(0.005, 0.5, 25.0, 120.0, c.seed + 500)?,
    };
    let stiff_rig = record(
        stiff_test.simulate(c.seed + 501, Noise::default())?,
        dur_dir.join(format!("{}.mcap", stiff_test.name())),
    )?;
    let frf = validate::frf::frf(&validate::frf::FrfConfig {
        file: stiff_rig.clone().into(),
        input: "actuator_displacement_m".into(),
        output: "load_n".into(),
        window: Window::default(),
        options: validate::options::FrfOptions::default(),
        plot_dir: Some(plots.join("stiffness")),
    })?;
    let stiffness = stiffness_step(&stiff_test, stiff_rig, frf, &plots.join("stiffness"))?;

    progress("identify: campaign over the recordings (each by its kind, then the joint air-spring fit and the tables)");
    let inputs = recordings.iter().map(|p| p.display().to_string()).collect();
    let camp = validate::campaign::run(
        &validate::campaign::CampaignConfig {
            inputs,
            out: c.out.join("campaign"),
            jobs: 0,
            signals: true,
            // Cai & Gu's Table 1 grid.
            table_heights_m: vec![0.415, 0.340, 0.290, 0.240, 0.175],
            table_pressures_pa: vec![0.3e6, 0.5e6, 0.8e6],
        },
        shutdown,
        &|_| {},
    )?;
    if let Some(s) = camp.summary.skipped.first() {
        return Err(demo_err(&s.path, format!("the campaign skipped a demo recording: {}", s.reason)));
    }
    let airspring = camp.airspring.clone().ok_or_else(|| {
        demo_err(&c.out, format!("the joint air-spring fit failed: {}", camp.airspring_error.as_deref().unwrap_or("-")))
    })?;
    let value = |path: &Path, analysis: &str, subject: &str, name: &str| -> Result<f64> {
        let real = std::fs::canonicalize(path).map_err(|e| io(path, e))?;
        camp.results
            .iter()
            .filter(|r| r.path == real)
            .flat_map(|r| &r.rows)
            .find(|m| m.analysis == analysis && m.subject == subject)
            .and_then(|m| m.values.get(name).copied())
            .ok_or_else(|| demo_err(path, format!("the campaign has no {analysis} {name} of {subject}")))
    };
    let mut leq = Vec::new();
    for (speed, file) in &ride {
        for seat in ["seat_front", "seat_middle", "seat_rear"] {
            leq.push(LeqCell {
                speed_kmh: *speed,
                seat: seat.to_string(),
                aw_total_m_s2: value(file, "iso2631", seat, "aw_total_m_s2")?,
                leq_db: value(file, "iso2631", seat, "leq_db")?,
                // The seats with a floor accelerometer under them.
                seat_pct: value(file, "iso2631", seat, "seat_vdv_pct")
                    .and_then(|v| Ok([v, value(file, "iso2631", seat, "seat_rms_pct")?]))
                    .ok(),
            });
        }
    }
    let mut pulse_max = Vec::new();
    for (speed, file) in &pulse_files {
        for seat in ["seat_front", "seat_middle", "seat_rear"] {
            pulse_max.push((*speed, seat.to_string(), value(file, "peak", seat, "peak_z_m_s2")?));
        }
    }
    progress("identify: natural frequency and body modes of the drop test, with plots");
    let signals: Vec<String> =
        recording::Recording::open(&drop_file)?.signal_refs().into_iter().map(|r| r.signal).collect();
    let cfg = validate::campaign::free_decay_config(&drop_file, &signals, Some(plots.clone()))
        .ok_or_else(|| demo_err(&drop_file, "no seat acceleration in the drop test".into()))?;
    let natfreq = analyze::natfreq(&cfg)?;
    let modes = bus.modes();
    let body_mode_hz = modes[0].natural_freq_hz;
    let body_modes_hz = [modes[0].natural_freq_hz, modes[1].natural_freq_hz];
    let mode_deviations = deviations(natfreq.modal.as_ref(), &modes[..2]);
    progress("validate: the seed papers' numbers, recomputed");
    let seeds = validate::seeds::regression();
    validate::seeds::write(&seeds, &c.out.join("seeds"))?;
    let index = c.out.join("index.html");
    let report = DemoReport {
        seeds,
        out: c.out.clone(),
        index: index.clone(),
        recordings,
        frames,
        airspring,
        natfreq,
        body_mode_hz,
        body_modes_hz,
        body_modes: modes[..2].to_vec(),
        mode_deviations,
        leq,
        campaign: camp.summary.index.clone(),
        pulse_max_m_s2: pulse_max,
        durability,
        stiffness,
        drive,
    };
    std::fs::write(&index, index_html(&report, &spring)).map_err(|e| io(&index, e))?;
    let json = c.out.join("results.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report).expect("plain data")).map_err(|e| io(&json, e))?;
    Ok(report)
}

/// The measured K*(f) beside the model's linear part at the test's pressure, height and
/// polytropic exponent, with a plot of both.
fn stiffness_step(
    test: &datasets::sim::RigTest,
    rig: PathBuf,
    frf: validate::frf::FrfReport,
    plots: &Path,
) -> Result<Stiffness> {
    let spring = AirSpring { polytropic_n: datasets::sim::polytropic_for(&test.program), ..test.spring };
    let charge = spring.charge(test.initial_pressure_pa, test.initial_height_m);
    let model = |f: f64| spring.linear_dynamic_stiffness(charge, test.initial_height_m, f);
    let points = [0.5, 1.0, 2.0, 5.0, 10.0, 20.0]
        .into_iter()
        .filter_map(|f| {
            Some(StiffnessPoint {
                freq_hz: f,
                measured_n_m: frf.magnitude_at(f)?,
                model_n_m: model(f).norm(),
                measured_loss_deg: frf.phase_at(f)?,
                model_loss_deg: model(f).arg().to_degrees(),
            })
        })
        .collect();
    let model_k: Vec<f64> = frf.freq_hz.iter().map(|f| model(*f).norm()).collect();
    let model_d: Vec<f64> = frf.freq_hz.iter().map(|f| model(*f).arg().to_degrees()).collect();
    use validate::plot::{Chart, Line, Scale};
    let path = plots.join("stiffness_model.svg");
    let f = &frf.freq_hz;
    validate::plot::draw_stacked(
        &path,
        &[
            Chart {
                title: "air spring K*(f): random excitation on the rig against the model (k + jωc)",
                x_label: "frequency [Hz]",
                y_label: "|K*| [N/m]",
                lines: vec![
                    Line { label: "rig (H1)", x: f, y: &frf.magnitude },
                    Line { label: "95 % band", x: f, y: &frf.magnitude_high },
                    Line { label: "", x: f, y: &frf.magnitude_low },
                    Line { label: "model, no friction", x: f, y: &model_k },
                ],
                scale: Scale::LogX,
                points: vec![],
            },
            Chart {
                title: "",
                x_label: "frequency [Hz]",
                y_label: "loss angle δ [°]",
                lines: vec![
                    Line { label: "rig (H1)", x: f, y: &frf.phase_deg },
                    Line { label: "model, no friction", x: f, y: &model_d },
                ],
                scale: Scale::LogX,
                points: vec![],
            },
        ],
    )?;
    let mut frf = frf;
    frf.plots.push(path);
    Ok(Stiffness { rig, frf, points })
}

/// `load` as an RPC III file in 16-bit integers: the road-load response (`response`:
/// the compression and the force, `TIME_TYPE RESPONSE`) or the drive (the compression
/// alone, `TIME_TYPE DRIVE`).
pub fn write_road_load(path: &Path, load: &datasets::sim::RoadLoad, response: bool) -> Result<()> {
    use export::rpc3::{DataType, Rpc3Writer, WriteSpec};
    let mut columns = vec![("spring_compression_m", "m", &load.compression_m)];
    if response {
        columns.push(("spring_load_n", "N", &load.load_n));
    }
    let range = |x: &[f64]| x.iter().fold((f64::MAX, f64::MIN), |(a, b), v| (a.min(*v), b.max(*v)));
    let spec = WriteSpec {
        channels: columns.iter().map(|(n, u, _)| (n.to_string(), u.to_string())).collect(),
        delta_t_s: 1.0 / load.rate_hz,
        samples: load.compression_m.len(),
        ranges: columns.iter().map(|(_, _, x)| range(x)).collect(),
        data_type: DataType::ShortInteger,
        pts_per_frame: 1024,
        time_type: if response { "RESPONSE" } else { "DRIVE" }.into(),
        // The simulator's recordings start at this instant; so does the road load.
        date: {
            let (y, mo, d, h, mi, s) = recording::time::utc(datasets::traffic::DEFAULT_START_NS);
            format!("{y:04}-{mo:02}-{d:02}T{h:02}:{mi:02}:{s:02}")
        },
        extra: vec![("OPERATION".into(), "bellows demo: simulated road load, rear air spring".into())],
    };
    let err = |e: export::ExportError| DemoError::from(ValidateError::from(e));
    let mut w = Rpc3Writer::create(path, spec).map_err(err)?;
    let mut row = vec![0.0; columns.len()];
    for i in 0..load.compression_m.len() {
        for (v, (_, _, x)) in row.iter_mut().zip(&columns) {
            *v = x[i];
        }
        w.push(&row).map_err(err)?;
    }
    w.finish().map_err(err)?;
    Ok(())
}

/// A random-road ride's ride values at one seat.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LeqCell {
    /// The speed, km/h.
    pub speed_kmh: f64,
    /// The seat (`seat_front`, `seat_middle`, `seat_rear`).
    pub seat: String,
    /// √Σ (k·aw)², m/s².
    pub aw_total_m_s2: f64,
    /// Its level, dB (GB/T 4970).
    pub leq_db: f64,
    /// SEAT % (ISO 10326-1) by VDV and by r.m.s. of z, against the floor under the
    /// seat, where the bus has a floor accelerometer there.
    pub seat_pct: Option<[f64; 2]>,
}

/// One identified mode against the model's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ModeDeviation {
    /// The model's (linearised eigenvalue) natural frequency, Hz.
    pub model_freq_hz: f64,
    /// The model's damping ratio.
    pub model_damping_ratio: f64,
    /// The drop test's, Hz.
    pub found_freq_hz: f64,
    /// Its standard error, Hz.
    pub found_freq_se_hz: f64,
    /// The drop test's damping ratio.
    pub found_damping_ratio: f64,
    /// Its standard error.
    pub found_damping_ratio_se: f64,
    /// Deviation of the frequency, %.
    pub freq_deviation_pct: f64,
    /// Deviation of the damping ratio, %.
    pub damping_deviation_pct: f64,
}

/// Pair the identified modes with the model's, nearest frequency first.
fn deviations(found: Option<&identify::modal::Modal>, model: &[identify::model::Mode]) -> Vec<ModeDeviation> {
    let Some(found) = found else { return vec![] };
    model
        .iter()
        .filter_map(|want| {
            let got = found.modes.iter().min_by(|a, b| {
                (a.natural_freq_hz - want.natural_freq_hz)
                    .abs()
                    .total_cmp(&(b.natural_freq_hz - want.natural_freq_hz).abs())
            })?;
            Some(ModeDeviation {
                model_freq_hz: want.natural_freq_hz,
                model_damping_ratio: want.damping_ratio,
                found_freq_hz: got.natural_freq_hz,
                found_freq_se_hz: got.natural_freq_se_hz,
                found_damping_ratio: got.damping_ratio,
                found_damping_ratio_se: got.damping_ratio_se,
                freq_deviation_pct: 100.0 * (got.natural_freq_hz / want.natural_freq_hz - 1.0),
                damping_deviation_pct: 100.0 * (got.damping_ratio / want.damping_ratio - 1.0),
            })
        })
        .collect()
}

/// "paper experiment / simulation" under a cell, where the paper has the cell.
fn paper_cell(t: &[validate::paper::SeatCell], speed: f64, seat: &str) -> Markup {
    match validate::paper::cell(t, speed, seat) {
        Some(c) => {
            html! { br; small { "paper " (format!("{:.1}", c.experiment)) " / " (format!("{:.1}", c.simulation)) } }
        }
        None => html! {},
    }
}

fn rel(r: &DemoReport, p: &Path) -> String {
    p.strip_prefix(&r.out).unwrap_or(p).display().to_string()
}

fn index_html(r: &DemoReport, truth: &AirSpring) -> String {
    let truth_vals = [
        truth.area_m2[0],
        truth.area_m2[1],
        truth.area_m2[2],
        truth.area_m2[3],
        truth.ref_volume_m3,
        // The simulator's exponent for the campaign's sweep rate.
        datasets::sim::polytropic_for(&datasets::sim::campaign(*truth)[0].program),
        truth.friction_max_n,
        truth.friction_x2_m,
        truth.viscous_n_s_m,
    ];
    let held = r.seeds.iter().filter(|s| s.held).count();
    let passed = r.seeds.iter().filter(|s| s.held && s.pass).count();
    let body = html! {
        h1 { "Bellows demo" }
        p { "Simulated MTS rig and city bus, recorded through the Bellows recorder into " (r.recordings.len())
            " MCAP files (" (r.frames) " CAN frames, every one checked), then identified from the recordings alone." }
        h2 { "Recordings" }
        p { "Every recording analysed by its kind, the metrics table and the signals as a Parquet dataset: "
            a href=(rel(r, &r.campaign)) { (rel(r, &r.campaign)) } " (" code { "bellows campaign" } ")." }
        ul { @for f in &r.recordings { li { a href=(rel(r, f)) { (rel(r, f)) } } } }
        h2 { "Air spring: joint fit of the nine rig tests" }
        @if let Some(p) = &r.airspring.physical {
            p { (p.points) " points; load r.m.s. residual " (format!("{:.1}", p.load_rms_n)) " N, pressure "
                (format!("{:.0}", p.pressure_rms_pa)) " Pa." }
            table {
                tr { th { "parameter" } th { "fitted" } th { "± s.e." } th { "specimen model" } }
                @for (i, e) in p.parameters.iter().enumerate() {
                    tr {
                        td { (e.name) " [" (e.unit) "]" }
                        td.num { (format!("{:.5e}", e.value)) }
                        td.num { (format!("{:.2e}", e.std_error)) }
                        td.num { @match truth_vals.get(i) { Some(t) => (format!("{t:.5e}")), None => "-" } }
                    }
                }
            }
            @for w in p.warnings.iter().chain(&r.airspring.warnings) { p.warn { (w) } }
        }
        @if let Some(ch) = &r.airspring.characteristics {
            h3 { "Load capacity, kg (Cai & Gu Table 1 layout)" }
            table {
                tr { th { "height" } @for p in &ch.pressures_pa { th { (format!("{:.1} MPa", p / 1e6)) } } }
                @for (i, h) in ch.heights_m.iter().enumerate() {
                    tr { td { (format!("{:.0} mm", h * 1e3)) } @for v in &ch.load_kg[i] { td.num { (format!("{v:.0}")) } } }
                }
            }
        }
        @for p in &r.airspring.plots { p { img src=(rel(r, p)); } }
        h2 { "Natural frequency and damping (drop test)" }
        h3 { "Both body modes: modal identification (ERA) over three seats and both axles" }
        @if r.mode_deviations.is_empty() {
            p.warn { (format!("The modal identification found no mode: {}", r.natfreq.modal_error.as_deref().unwrap_or("-"))) }
        } @else {
            table {
                tr { th { "mode" } th { "model fn" } th { "drop test fn" } th { "deviation" } th { "model ζ" } th { "drop test ζ" } th { "deviation" } }
                @for (d, name) in r.mode_deviations.iter().zip(["bounce", "pitch"]) {
                    tr {
                        td { (name) }
                        td.num { (format!("{:.3} Hz", d.model_freq_hz)) }
                        td.num { (format!("{:.3} ± {:.3} Hz", d.found_freq_hz, d.found_freq_se_hz)) }
                        td.num { (format!("{:+.1} %", d.freq_deviation_pct)) }
                        td.num { (format!("{:.3}", d.model_damping_ratio)) }
                        td.num { (format!("{:.3} ± {:.3}", d.found_damping_ratio, d.found_damping_ratio_se)) }
                        td.num { (format!("{:+.1} %", d.damping_deviation_pct)) }
                    }
                }
            }
            p { "± is the output-error fit's standard error. The model's values are the eigenvalues of its linearised matrices; the drop test is its nonlinear time integration, with accelerometer noise." }
        }
        h3 { "One seat: the time-history method of Cai & Gu" }
        @if let Some(d) = &r.natfreq.decay {
            p { (format!(
                "Seat above the rear axle: fn = {:.3} Hz (damped {:.3} Hz, ζ = {:.3}, {}). The model's body modes \
                 (linearised eigenvalues): {:.3} Hz and {:.3} Hz; deviation from the first {:+.1} % (a seat sees bounce \
                 and pitch together). Cai & Gu: 1.28 Hz measured, 1.21 Hz simulated.",
                d.natural_freq_hz,
                d.damped_freq_hz,
                d.damping_ratio,
                validate::analyze::cycles(d.cycles),
                r.body_modes_hz[0],
                r.body_modes_hz[1],
                100.0 * (d.natural_freq_hz / r.body_mode_hz - 1.0)
            )) }
            @for w in &d.warnings { p.warn { (w) } }
        }
        @for p in &r.natfreq.plots { p { img src=(rel(r, p)); } }
        h2 { "Weighted vibration level Leq, dB (GB/T 4970, Table 2 layout)" }
        p { "Random road, class B, at the seat pans. Each cell: this simulation (aw), then Cai & Gu's experiment / simulation where the paper has them." }
        table {
            tr { th { "speed" } th { "front seat" } th { "seat above rear axle" } th { "rear seat" } }
            @for row in r.leq.chunks(3) {
                tr {
                    td { (format!("{:.0} km/h", row[0].speed_kmh)) }
                    @for (l, seat) in row.iter().zip(["front", "rear_axle", "rear"]) {
                        td.num { (format!("{:.1} ({:.3} m/s²)", l.leq_db, l.aw_total_m_s2)) (paper_cell(validate::paper::table2(), l.speed_kmh, seat)) }
                    }
                }
            }
        }
        h2 { "Seat cushions: SEAT %, ISO 10326-1" }
        p { "The seat pan's vertical vibration over the floor's under it, both Wk weighted: by VDV, then by r.m.s. "
            "Below 100 % the seat isolates. The simulated seats are a 4 Hz, ζ 0.3 cushion with its occupant "
            "(identify::model::seat); the floor accelerometers are under the driver's and the rear seat." }
        table {
            tr { th { "speed" } th { "front seat" } th { "rear seat" } }
            @for row in r.leq.chunks(3) {
                tr {
                    td { (format!("{:.0} km/h", row[0].speed_kmh)) }
                    @for l in row.iter().filter(|l| l.seat_pct.is_some()) {
                        @if let Some([vdv, rms]) = l.seat_pct { td.num { (format!("{vdv:.0} % / {rms:.0} %")) } }
                    }
                }
            }
        }
        h2 { "Pulse road: maximum vertical seat acceleration, m/s² (Table 3 layout)" }
        p { "A 60 mm, 400 mm triangular bump. Each cell: this simulation, then Cai & Gu's experiment / simulation (their bump's size is not given in the seed text)." }
        table {
            tr { th { "speed" } th { "front seat" } th { "middle seat" } th { "rear seat" } }
            @for row in r.pulse_max_m_s2.chunks(3) {
                tr {
                    td { (format!("{:.0} km/h", row[0].0)) }
                    @for ((speed, _, v), seat) in row.iter().zip(["front", "middle", "rear"]) {
                        td.num { (format!("{v:.2}")) (paper_cell(validate::paper::table3(), *speed, seat)) }
                    }
                }
            }
        }
        h2 { "Durability: the road on the rig" }
        @let d = &r.durability;
        p { "A class C road at 50 km/h under the bus: one rear air spring's compression and force, written as RPC III ("
            a href=(rel(r, &d.road_load)) { (rel(r, &d.road_load)) } "), its compression as the drive ("
            a href=(rel(r, &d.drive)) { (rel(r, &d.drive)) } ") played on the simulated rig with the same spring ("
            a href=(rel(r, &d.rig)) { (rel(r, &d.rig)) } "), both counted by rainflow (ASTM, slope "
            (d.road.slope_m) ")." }
        table {
            tr { th {} th { "cycles" } th { "largest range" } th { "DEL (10⁶ cycles)" } th { "pseudo-damage Σ n·S^m" } }
            @for (name, f) in [("road (spring force)", &d.road), ("rig (load cell)", &d.rig_fatigue)] {
                tr {
                    td { (name) }
                    td.num { (format!("{:.1}", f.cycles)) }
                    td.num { (format!("{:.0} N", f.max_range)) }
                    td.num { (format!("{:.1} N", f.del_range)) }
                    td.num { (format!("{:.4e}", f.pseudo_damage)) }
                }
            }
        }
        @if let Some(p) = &d.comparison.pseudo_damage {
            p { (format!(
                "Pseudo-damage ratio, rig over road: {:.3} (NRMSE of the load {:.4}). The drive is the road's \
                 compression itself, not an iterated drive: the servo's 5 ms lag and the load cell's noise are \
                 what separate the two.",
                p.ratio, d.comparison.errors.nrmse
            )) }
        }
        @for p in d.road.plots.iter().chain(&d.rig_fatigue.plots).filter(|p| p.to_string_lossy().contains("matrix")) {
            p { img src=(rel(r, p)); }
        }
        h2 { "Road simulation: drive iteration" }
        @let dr = &r.drive;
        p { "The same road's " (dr.target_signal) " as the target, on a rig with its dynamics: a 50 kN actuator whose \
             position loop, servovalve (100 Hz) and oil column (130 Hz) stand between the drive and the spring. Its FRF \
             from a random drive to the load cell, then the drive corrected by the inverse FRF with a gain of "
            (dr.gain) ", each drive an RPC III file and each play a recording, the error measured from "
            (format!("{}-{} Hz", dr.band_hz.0, dr.band_hz.1)) "." }
        table {
            tr { th { "iteration" } th { "normalised r.m.s. error" } th { "pseudo-damage ratio" } th { "drive" } }
            @for it in &dr.iterations {
                tr {
                    td.num { (it.index) }
                    td.num { (format!("{:.2} %", it.nrmse * 100.0)) }
                    td.num { (format!("{:.3}", it.damage_ratio)) }
                    td { a href=(rel(r, &it.drive)) { (rel(r, &it.drive)) } }
                }
            }
        }
        p { @match &dr.stopped {
            None => (format!("Below {:.0} % at iteration {}.", dr.tolerance * 100.0, dr.best)),
            Some(why) => (format!("Stopped: {why}")),
        } }
        @if let Some(p) = &dr.plot { p { img src=(rel(r, p)); } }
        h2 { "Dynamic stiffness over frequency" }
        @let st = &r.stiffness;
        p { "The rear spring at 0.5 MPa and 320 mm on the rig under band-limited random excitation (0.5 to 25 Hz, 5 mm r.m.s., 120 s: "
            a href=(rel(r, &st.rig)) { (rel(r, &st.rig)) } "), its load over its displacement by Welch averaging ("
            (format!("{:.0}", st.frf.averages)) " independent averages at " (format!("{:.2}", st.frf.resolution_hz))
            " Hz), against the model's linear part: the gas's stiffness at the run's exponent and the viscous term. The model's friction is not in that line: it stiffens a small motion and adds a loss of its own, and the coherence below 1 is its mark." }
        table {
            tr { th { "frequency" } th { "|K*| rig" } th { "|K*| model" } th { "δ rig" } th { "δ model" } }
            @for pt in &st.points {
                tr {
                    td.num { (format!("{} Hz", pt.freq_hz)) }
                    td.num { (format!("{:.1} kN/m", pt.measured_n_m / 1e3)) }
                    td.num { (format!("{:.1} kN/m", pt.model_n_m / 1e3)) }
                    td.num { (format!("{:.1}°", pt.measured_loss_deg)) }
                    td.num { (format!("{:.1}°", pt.model_loss_deg)) }
                }
            }
        }
        @for p in &st.frf.plots {
            p { img src=(rel(r, p)); }
        }
        h2 { "The seed papers, recomputed" }
        p { (passed) " of " (held) " numbers of Li & McLean and Cai & Gu held by the regression are within their tolerances; "
            (r.seeds.len() - held) " known gaps (Table 3's pulse-road maxima) are shown with why: "
            a href="seeds/seeds.html" { "seeds/seeds.html" } "." }
        p { "All numbers: " a href="results.json" { "results.json" } "." }
    };
    validate::html::page("Bellows demo", body)
}
