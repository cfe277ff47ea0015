//! `bellows demo`: the whole job on the built-in simulated rig and bus
//! (`validate::demo`), with progress on stderr and the result paths on stdout.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};

pub fn run(out: PathBuf, ride_seconds: f64, seed: u64, json: bool) -> Result<ExitCode> {
    if !(20.0..=3600.0).contains(&ride_seconds) {
        bail!("--ride-seconds must be between 20 and 3600 (Leq needs a long enough record)");
    }
    let shutdown = recording::Shutdown::new();
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, shutdown.flag()).context("cannot install signal handler")?;
    }
    let start = std::time::Instant::now();
    let mut progress = |step: usize, steps: usize, what: &str| {
        eprintln!("[{step:>2}/{steps} {:>5.1} s] {what}", start.elapsed().as_secs_f64());
    };
    let cfg = demo::DemoConfig { out, ride_seconds, seed };
    let r = demo::run(&cfg, &shutdown, &mut progress)?;
    if json {
        println!("{}", serde_json::to_string_pretty(&r)?);
        return Ok(ExitCode::SUCCESS);
    }
    println!("results in {} ({:.0} s)", r.out.display(), start.elapsed().as_secs_f64());
    println!("  {}  (open it in a browser)", r.index.display());
    println!("  {} recordings, {} CAN frames, all checked", r.recordings.len(), r.frames);
    if let Some(d) = &r.natfreq.decay {
        println!(
            "  natural frequency {:.3} Hz from one seat's drop-test time history (model eigenvalue {:.3} Hz)",
            d.natural_freq_hz, r.body_mode_hz
        );
    }
    let signals = r.natfreq.modal_signals.len();
    for (d, name) in r.mode_deviations.iter().zip(["bounce", "pitch"]) {
        println!(
            "  {name} mode {:.3} Hz ζ {:.3} from {signals} signals (model {:.3} Hz ζ {:.3}: {:+.1} %, {:+.1} %)",
            d.found_freq_hz,
            d.found_damping_ratio,
            d.model_freq_hz,
            d.model_damping_ratio,
            d.freq_deviation_pct,
            d.damping_deviation_pct
        );
    }
    let seat: Vec<String> = r
        .leq
        .iter()
        .filter_map(|l| l.seat_pct.map(|[vdv, _]| format!("{} {:.0} km/h {vdv:.0} %", l.seat, l.speed_kmh)))
        .collect();
    if !seat.is_empty() {
        println!("  SEAT by VDV (ISO 10326-1): {}", seat.join(", "));
    }
    if let Some(p) = &r.airspring.physical {
        let n = p.parameters.iter().find(|e| e.name == "polytropic_n").map_or(f64::NAN, |e| e.value);
        println!("  air spring: polytropic exponent {n:.3}, load r.m.s. residual {:.1} N", p.load_rms_n);
    }
    if let Some(p) = &r.durability.comparison.pseudo_damage {
        println!(
            "  durability: a class C road's spring load played on the rig, DEL {:.0} N on the road, {:.0} N on the rig, \
             pseudo-damage ratio {:.3}",
            r.durability.road.del_range, r.durability.rig_fatigue.del_range, p.ratio
        );
    }
    let at = |f: f64| r.stiffness.points.iter().find(|p| p.freq_hz == f);
    if let (Some(a), Some(b)) = (at(1.0), at(20.0)) {
        println!(
            "  dynamic stiffness by FRF (random 0.5-25 Hz): {:.1} kN/m δ {:.1}° at 1 Hz, {:.1} kN/m δ {:.1}° at 20 Hz \
             (model without friction {:.1}, {:.1} kN/m)",
            a.measured_n_m / 1e3,
            a.measured_loss_deg,
            b.measured_n_m / 1e3,
            b.measured_loss_deg,
            a.model_n_m / 1e3,
            b.model_n_m / 1e3
        );
    }
    let errors: Vec<String> = r.drive.iterations.iter().map(|i| format!("{:.1} %", i.nrmse * 100.0)).collect();
    if !errors.is_empty() {
        println!(
            "  drive iteration on the rig's dynamics ({} as the target): error per play {}{}",
            r.drive.target_signal,
            errors.join(", "),
            if r.drive.converged { "" } else { " (did not converge)" }
        );
    }
    let passed = r.seeds.iter().filter(|s| s.pass).count();
    println!(
        "  seed papers: {passed} of {} numbers within tolerance ({})",
        r.seeds.len(),
        r.out.join("seeds/seeds.html").display()
    );
    Ok(ExitCode::SUCCESS)
}
