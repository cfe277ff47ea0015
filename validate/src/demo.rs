//! `bellows demo`: the whole job on the built-in simulated rig and bus, into one
//! folder with an index page.
//!
//! 1. The nine rig tests of Cai & Gu and the ride tests (class B random road at
//!    40/50/60 km/h, a bump at 30 to 60 km/h, a drop) are simulated and recorded into MCAP through the recorder (the
//!    same path a real bus takes), each file checked against the frames sent.
//! 2. Identification on the recordings: the joint air-spring fit and its load-capacity
//!    table, the natural frequency from the drop test, Leq per seat and speed (Table 2
//!    layout), the pulse's maximum accelerations (Table 3 layout).
//! 3. The index page puts the numbers beside the model's own values (eigenvalues, the
//!    specimen's parameters) so the deviations can be read off, and links the seed
//!    papers' numbers recomputed (`seeds/`).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use datasets::deliver::{Target, deliver};
use datasets::sim::{Noise, RideTest, Road, campaign};
use identify::model::airspring::AirSpring;
use identify::model::road::RoadClass;
use identify::model::vehicle::HalfCar;
use serde::Serialize;

use crate::analyze::{self, HeightSource, NatfreqMethod, Posture, SpringModel, Window};
use crate::{Result, ValidateError};

#[derive(Debug, Clone)]
pub struct DemoConfig {
    pub out: PathBuf,
    /// Seconds of each random-road run (GB/T 4970 asks for about 180).
    pub ride_seconds: f64,
    pub seed: u64,
}

#[derive(Debug, Clone, Serialize)]
pub struct DemoReport {
    pub out: PathBuf,
    pub index: PathBuf,
    pub recordings: Vec<PathBuf>,
    pub frames: u64,
    pub airspring: analyze::AirspringReport,
    pub natfreq: analyze::NatfreqReport,
    /// The model's first eigenvalue (the body mode the drop test should find), Hz.
    pub body_mode_hz: f64,
    /// Both body modes (bounce and pitch, coupled), Hz.
    pub body_modes_hz: [f64; 2],
    pub leq: Vec<(f64, analyze::LeqReport)>,
    /// (speed km/h, seat, maximum |vertical acceleration| m/s²).
    pub pulse_max_m_s2: Vec<(f64, String, f64)>,
    /// The seed papers' numbers recomputed with the models (`bellows validate --seeds`).
    pub seeds: Vec<crate::seeds::SeedRow>,
}

fn io(path: &Path, e: impl std::fmt::Display) -> ValidateError {
    ValidateError::Io { path: path.to_path_buf(), action: "demo", message: e.to_string() }
}

/// Run the demo; `progress` is told each step as (step, steps, what), counted from 1.
pub fn run(
    c: &DemoConfig,
    shutdown: &daq::Shutdown,
    progress: &mut dyn FnMut(usize, usize, &str),
) -> Result<DemoReport> {
    let (rig_dir, ride_dir, plots) = (c.out.join("rig"), c.out.join("ride"), c.out.join("plots"));
    for d in [&rig_dir, &ride_dir, &plots] {
        std::fs::create_dir_all(d).map_err(|e| io(d, e))?;
    }
    let mut recordings = Vec::new();
    let mut frames = 0;
    let mut record = |run: datasets::sim::SimRun, path: PathBuf| -> Result<PathBuf> {
        let sent = run.frames.len() as u64;
        // The demo owns its folder: a second run replaces the first run's recordings.
        if path.is_file() {
            std::fs::remove_file(&path).map_err(|e| io(&path, e))?;
        }
        let d = deliver(&run, &Target::Mcap(path.clone()), false, shutdown).map_err(|e| io(&path, e))?;
        let info = daq::inspect::info(&path).map_err(|e| io(&path, e))?;
        let written: u64 = info.channels.iter().filter(|ch| ch.topic.starts_with("/can/")).map(|ch| ch.messages).sum();
        if !info.complete || written != sent || d.frames != sent {
            return Err(io(
                &path,
                format!("sent {sent} frames, the file holds {written} (complete: {})", info.complete),
            ));
        }
        frames += sent;
        recordings.push(path.clone());
        Ok(path)
    };

    let spring = AirSpring::sri1r230a();
    let tests = campaign(spring);
    const RANDOM_KMH: [f64; 3] = [40.0, 50.0, 60.0];
    const PULSE_KMH: [f64; 4] = [30.0, 40.0, 50.0, 60.0];
    // Rig tests, ride tests (random, pulse, drop), three identifications, the seeds.
    let steps = tests.len() + RANDOM_KMH.len() + PULSE_KMH.len() + 1 + 3 + 1;
    let mut step = 0;
    let mut progress = |what: &str| {
        step += 1;
        progress(step, steps, what);
    };
    let mut rig_files = Vec::new();
    for (i, t) in tests.iter().enumerate() {
        progress(&format!("rig test {}/{}: {}", i + 1, tests.len(), t.name()));
        let run = t.simulate(c.seed + i as u64, Noise::default()).map_err(|e| io(&rig_dir, e))?;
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
        let run = t.simulate(c.seed + 100 + k as u64, Noise::default()).map_err(|e| io(&ride_dir, e))?;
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
        let run = pulse.simulate(c.seed + 200 + k as u64, Noise::default()).map_err(|e| io(&ride_dir, e))?;
        pulse_files.push((speed, record(run, ride_dir.join(format!("{}.mcap", pulse.name())))?));
    }
    progress("ride test: drop from a 60 mm block at 5 km/h");
    let drop = RideTest { vehicle: bus, speed_kmh: 5.0, road: Road::Drop { height_m: 0.06 }, duration_s: 12.0 };
    let run = drop.simulate(c.seed + 300, Noise::default()).map_err(|e| io(&ride_dir, e))?;
    let drop_file = record(run, ride_dir.join(format!("{}.mcap", drop.name())))?;

    progress("identify: joint air-spring fit of the nine rig tests");
    // Each recording's metadata gives its initial height, as for `bellows fit airspring`.
    let airspring = analyze::airspring(&analyze::AirspringConfig {
        files: rig_files,
        model: SpringModel::Physical,
        height: HeightSource::Displacement { signal: "actuator_displacement_m".into(), initial_height_m: None },
        load: "load_n".into(),
        pressure: "spring_pressure_pa".into(),
        window: Window::default(),
        degree: 3,
        plot_dir: Some(plots.clone()),
        table_heights_m: vec![0.415, 0.340, 0.290, 0.240, 0.175],
        table_pressures_pa: vec![0.3e6, 0.5e6, 0.8e6],
    })?;
    progress("identify: natural frequency from the drop test");
    let natfreq = analyze::natfreq(&analyze::NatfreqConfig {
        file: drop_file.clone(),
        signal: "seat_middle_z_m_s2".into(),
        input: None,
        window: Window::default(),
        method: NatfreqMethod::Decay,
        // Cai & Gu low-pass at 20 Hz; on seat acceleration after a drop that keeps the
        // axle hop (7 to 8 Hz), which then dominates. 4 Hz leaves the body modes.
        lowpass_hz: 4.0,
        band_hz: (0.5, 3.0),
        resolution_hz: 0.1,
        plot_dir: Some(plots.clone()),
    })?;
    progress("identify: Leq per seat and speed (GB/T 4970)");
    let mut leq = Vec::new();
    for (speed, file) in &ride {
        for seat in ["seat_front", "seat_middle", "seat_rear"] {
            let r = analyze::leq(&analyze::LeqConfig {
                file: file.clone(),
                axes: [Some(format!("{seat}_x_m_s2")), Some(format!("{seat}_y_m_s2")), Some(format!("{seat}_z_m_s2"))],
                posture: Posture::Seated,
                window: Window::default(),
                plot_dir: None,
            })?;
            leq.push((*speed, r));
        }
    }
    let mut pulse_max = Vec::new();
    for (speed, file) in &pulse_files {
        for seat in ["seat_front", "seat_middle", "seat_rear"] {
            let s = analyze::load(file, &format!("{seat}_z_m_s2"), &Window::default())?;
            pulse_max.push((*speed, seat.to_string(), s.values.iter().fold(0.0f64, |m, v| m.max(v.abs()))));
        }
    }
    let modes = bus.modes();
    let body_mode_hz = modes[0].natural_freq_hz;
    let body_modes_hz = [modes[0].natural_freq_hz, modes[1].natural_freq_hz];
    progress("validate: the seed papers' numbers, recomputed");
    let seeds = crate::seeds::regression();
    crate::seeds::write(&seeds, &c.out.join("seeds"))?;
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
        leq,
        pulse_max_m_s2: pulse_max,
    };
    std::fs::write(&index, index_html(&report, &spring)).map_err(|e| io(&index, e))?;
    let json = c.out.join("results.json");
    std::fs::write(&json, serde_json::to_string_pretty(&report).expect("plain data")).map_err(|e| io(&json, e))?;
    Ok(report)
}

/// A seed table of Cai & Gu as rows of (speed, seat, experiment, simulation).
fn paper_table(name: &str) -> Vec<(f64, String, f64, f64)> {
    let text = std::fs::read_to_string(datasets::samples::table(name)).unwrap_or_default();
    text.lines()
        .skip(1)
        .filter_map(|l| {
            let c: Vec<&str> = l.split(',').collect();
            Some((c.first()?.parse().ok()?, c.get(1)?.to_string(), c.get(2)?.parse().ok()?, c.get(3)?.parse().ok()?))
        })
        .collect()
}

fn paper_cell(t: &[(f64, String, f64, f64)], speed: f64, seat: &str) -> String {
    match t.iter().find(|r| r.0 == speed && r.1 == seat) {
        Some(r) => format!("<br><small>paper {:.1} / {:.1}</small>", r.2, r.3),
        None => String::new(),
    }
}

fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

fn index_html(r: &DemoReport, truth: &AirSpring) -> String {
    let mut h = String::new();
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>Bellows demo</title><style>\
         body{{font-family:sans-serif;max-width:1000px;margin:2em auto;color:#222}}\
         table{{border-collapse:collapse;margin:1em 0}}td,th{{border:1px solid #bbb;padding:3px 8px;text-align:right}}\
         th{{background:#eee}}img{{max-width:100%;border:1px solid #ddd}}.warn{{color:#a40}}</style></head><body>\
         <h1>Bellows demo</h1><p>Simulated MTS rig and city bus, recorded through the Bellows recorder into {} MCAP \
         files ({} CAN frames, every one checked), then identified from the recordings alone.</p>",
        r.recordings.len(),
        r.frames
    );
    let _ = write!(h, "<h2>Recordings</h2><ul>");
    for f in &r.recordings {
        let rel = f.strip_prefix(&r.out).unwrap_or(f);
        let _ = write!(h, "<li><a href=\"{0}\">{0}</a></li>", esc(&rel.display().to_string()));
    }
    let _ = write!(h, "</ul>");
    // Air spring.
    let _ = write!(h, "<h2>Air spring: joint fit of the nine rig tests</h2>");
    if let Some(p) = &r.airspring.physical {
        let _ = write!(
            h,
            "<p>{} points; load r.m.s. residual {:.1} N, pressure {:.0} Pa.</p>",
            p.points, p.load_rms_n, p.pressure_rms_pa
        );
        let _ = write!(h, "<table><tr><th>parameter</th><th>fitted</th><th>± s.e.</th><th>specimen model</th></tr>");
        let truth_vals = [
            truth.area_m2[0],
            truth.area_m2[1],
            truth.area_m2[2],
            truth.area_m2[3],
            truth.ref_volume_m3,
            // The simulator's exponent for the campaign's sweep rate.
            datasets::sim::polytropic_for(datasets::sim::campaign(*truth)[0].program),
            truth.friction_max_n,
            truth.friction_x2_m,
            truth.viscous_n_s_m,
        ];
        for (i, e) in p.parameters.iter().enumerate() {
            let t = truth_vals.get(i).copied().unwrap_or(f64::NAN);
            let t = if t.is_nan() { "-".to_string() } else { format!("{t:.5e}") };
            let _ = write!(
                h,
                "<tr><td>{} [{}]</td><td>{:.5e}</td><td>{:.2e}</td><td>{t}</td></tr>",
                esc(&e.name),
                esc(e.unit),
                e.value,
                e.std_error
            );
        }
        let _ = write!(h, "</table>");
        for w in p.warnings.iter().chain(&r.airspring.warnings) {
            let _ = write!(h, "<p class=\"warn\">{}</p>", esc(w));
        }
    }
    if let Some(ch) = &r.airspring.characteristics {
        let _ = write!(h, "<h3>Load capacity, kg (Cai &amp; Gu Table 1 layout)</h3><table><tr><th>height</th>");
        for p in &ch.pressures_pa {
            let _ = write!(h, "<th>{:.1} MPa</th>", p / 1e6);
        }
        let _ = write!(h, "</tr>");
        for (i, hh) in ch.heights_m.iter().enumerate() {
            let _ = write!(h, "<tr><td>{:.0} mm</td>", hh * 1e3);
            for v in &ch.load_kg[i] {
                let _ = write!(h, "<td>{v:.0}</td>");
            }
            let _ = write!(h, "</tr>");
        }
        let _ = write!(h, "</table>");
    }
    for p in &r.airspring.plots {
        let rel = p.strip_prefix(&r.out).unwrap_or(p);
        let _ = write!(h, "<p><img src=\"{}\"></p>", esc(&rel.display().to_string()));
    }
    // Natural frequency.
    let _ = write!(h, "<h2>Natural frequency (time-history method, drop test)</h2>");
    if let Some(d) = &r.natfreq.decay {
        let dev = 100.0 * (d.natural_freq_hz / r.body_mode_hz - 1.0);
        let _ = write!(
            h,
            "<p>Seat above the rear axle: fn = {:.3} Hz (damped {:.3} Hz, ζ = {:.3}, {}). The model's body \
             modes (linearised eigenvalues): {:.3} Hz and {:.3} Hz; deviation from the first {dev:+.1} % (a seat \
             sees bounce and pitch together). Cai &amp; Gu: 1.28 Hz measured, 1.21 Hz simulated.</p>",
            d.natural_freq_hz,
            d.damped_freq_hz,
            d.damping_ratio,
            crate::analyze::cycles(d.cycles),
            r.body_modes_hz[0],
            r.body_modes_hz[1]
        );
        for w in &d.warnings {
            let _ = write!(h, "<p class=\"warn\">{}</p>", esc(w));
        }
    }
    for p in &r.natfreq.plots {
        let rel = p.strip_prefix(&r.out).unwrap_or(p);
        let _ = write!(h, "<p><img src=\"{}\"></p>", esc(&rel.display().to_string()));
    }
    // Leq beside Cai & Gu's Table 2.
    let paper2 = paper_table("cai_gu_table2_leq.csv");
    let _ = write!(
        h,
        "<h2>Weighted vibration level Leq, dB (GB/T 4970, Table 2 layout)</h2><p>Random road, class B. Each cell: \
         this simulation (aw), then Cai &amp; Gu's experiment / simulation where the paper has them.</p>\
         <table><tr><th>speed</th><th>front seat</th><th>seat above rear axle</th><th>rear seat</th></tr>"
    );
    for row in r.leq.chunks(3) {
        let _ = write!(h, "<tr><td>{:.0} km/h</td>", row[0].0);
        for ((speed, l), seat) in row.iter().zip(["front", "rear_axle", "rear"]) {
            let _ = write!(
                h,
                "<td>{:.1} ({:.3} m/s²){}</td>",
                l.total_leq_db,
                l.total_aw_m_s2,
                paper_cell(&paper2, *speed, seat)
            );
        }
        let _ = write!(h, "</tr>");
    }
    let paper3 = paper_table("cai_gu_table3_pulse_max.csv");
    let _ = write!(
        h,
        "</table><h2>Pulse road: maximum vertical seat acceleration, m/s² (Table 3 layout)</h2><p>A 60 mm, \
         400 mm triangular bump. Each cell: this simulation, then Cai &amp; Gu's experiment / simulation (their \
         bump's size is not given in the seed text).</p><table><tr><th>speed</th><th>front seat</th>\
         <th>middle seat</th><th>rear seat</th></tr>"
    );
    for row in r.pulse_max_m_s2.chunks(3) {
        let _ = write!(h, "<tr><td>{:.0} km/h</td>", row[0].0);
        for ((speed, _, v), seat) in row.iter().zip(["front", "middle", "rear"]) {
            let _ = write!(h, "<td>{v:.2}{}</td>", paper_cell(&paper3, *speed, seat));
        }
        let _ = write!(h, "</tr>");
    }
    let held = r.seeds.iter().filter(|s| s.held).count();
    let passed = r.seeds.iter().filter(|s| s.held && s.pass).count();
    let _ = write!(
        h,
        "</tr></table><h2>The seed papers, recomputed</h2><p>{passed} of {held} numbers of Li &amp; McLean and Cai &amp; \
         Gu held by the regression are within their tolerances; {} known gaps (Table 3's pulse-road maxima) are shown \
         with why: <a href=\"seeds/seeds.html\">seeds/seeds.html</a>.</p>",
        r.seeds.len() - held
    );
    let _ = write!(h, "<p>All numbers: <a href=\"results.json\">results.json</a>.</p></body></html>");
    h
}
