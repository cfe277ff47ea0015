//! `bellows frf`: frequency response, coherence, dynamic stiffness and modes.
//!
//! - Against its peers on the same samples (tests/interop/frf_peer.py, PyPI): a
//!   two-degree-of-freedom model driven by noise, made by scipy.signal; H1, H2 and the
//!   coherence equal scipy.signal's `csd`/`welch` on the same segments within 1e-12
//!   (Hann), and H1, H2 and the coherence equal sdypy-FRF's (a boxcar window, the
//!   one their windows share with scipy's), Hv its spectra's (its own Hv loses digits
//!   to cancellation: 1e-8 here); the LSCF modes within 0.5 % (frequency) and
//!   5 % (damping) of the model's eigenvalues and near sdypy-EMA's LSCF poles.
//! - The simulated rig's spring by random excitation: without friction the dynamic
//!   stiffness is the model's linear one, k + jωc, within 2 % and 1°, and inside the
//!   95 % bands at nine bins in ten or more; with it the spring stiffens with
//!   frequency above that and the coherence says the response is not linear.
//! - Two messages of one controller sample (RigMotion, RigPneumatic) pair by their
//!   sample counter, not their stamps: pressure over displacement keeps its phase of 0.
#![allow(clippy::unwrap_used)] // a test: a panic is its failure, with the location

mod common;

use std::path::Path;

use common::*;

fn peer() -> std::process::Command {
    let mut c = std::process::Command::new(python());
    c.arg(Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/interop/frf_peer.py"));
    c
}

fn complex(v: &serde_json::Value) -> Vec<(f64, f64)> {
    v.as_array().unwrap().iter().map(|p| (p[0].as_f64().unwrap(), p[1].as_f64().unwrap())).collect()
}

fn reals(v: &serde_json::Value) -> Vec<f64> {
    v.as_array().unwrap().iter().map(|p| p.as_f64().unwrap()).collect()
}

/// The largest |ours − theirs| / |theirs| over the bins.
fn worst(ours: &[(f64, f64)], theirs: &[(f64, f64)]) -> f64 {
    assert_eq!(ours.len(), theirs.len());
    ours.iter().zip(theirs).map(|(a, b)| ((a.0 - b.0).hypot(a.1 - b.1)) / b.0.hypot(b.1)).fold(0.0, f64::max)
}

fn frf(table: &Path, args: &[&str], out: &Path) -> serde_json::Value {
    let o = run_ok(bellows().arg("frf").arg(table).args(["--input", "force", "--output", "x", "--json"]).args(args));
    std::fs::write(out, &o.stdout).unwrap();
    serde_json::from_slice(&o.stdout).unwrap()
}

fn check(table: &Path, report: &Path) -> serde_json::Value {
    let o = peer().arg("check").arg(table).arg(report).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn equals_scipy_and_sdypy_on_a_two_dof_model() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("twodof.csv");
    let made = peer().arg("make").arg(&table).output().unwrap();
    assert!(made.status.success(), "{}", String::from_utf8_lossy(&made.stderr));
    let model: serde_json::Value = serde_json::from_slice(&made.stdout).unwrap();
    let band = ["--resolution-hz", "0.125", "--band-hz", "2,25", "--modes", "2"];

    let hann_path = dir.path().join("hann.json");
    let hann = frf(&table, &band, &hann_path);
    assert_eq!(hann["kind"], "response");
    assert_eq!(hann["segment_len"], 1024);
    let p = check(&table, &hann_path);
    assert_eq!(reals(&p["freq_hz"]), reals(&hann["freq_hz"]));
    for key in ["h1", "h2"] {
        let w = worst(&complex(&hann[key]), &complex(&p["scipy"][key]));
        assert!(w < 1e-12, "{key}: {w:e} from scipy's");
    }
    let coh = reals(&hann["coherence"])
        .iter()
        .zip(reals(&p["scipy"]["coherence"]))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(coh < 1e-12, "coherence: {coh:e} from scipy's");

    let box_path = dir.path().join("boxcar.json");
    let boxcar = frf(&table, &[&band[..], &["--window", "boxcar"]].concat(), &box_path);
    let p = check(&table, &box_path);
    for key in ["h1", "h2"] {
        let w = worst(&complex(&boxcar[key]), &complex(&p["sdypy_frf"][key]));
        assert!(w < 1e-12, "{key}: {w:e} from sdypy-FRF's");
    }
    // A finding: sdypy-FRF's Hv loses digits to cancellation (Sxx is ten orders above
    // Syy here); from its own spectra without it, Hv equals Bellows' within 1e-12.
    let hv = complex(&boxcar["hv"]);
    let theirs = worst(&hv, &complex(&p["sdypy_frf"]["hv"]));
    let stable = worst(&hv, &complex(&p["sdypy_frf"]["hv_from_its_spectra"]));
    eprintln!("Hv: {theirs:.1e} from sdypy-FRF's, {stable:.1e} from its spectra without the cancellation");
    assert!(stable < 1e-12, "hv: {stable:e} from sdypy-FRF's spectra");
    assert!(theirs < 1e-6, "hv: {theirs:e} from sdypy-FRF's own");
    let coh = reals(&boxcar["coherence"])
        .iter()
        .zip(reals(&p["sdypy_frf"]["coherence"]))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(coh < 1e-12, "coherence: {coh:e} from sdypy-FRF's");

    // Modes: Bellows' LSCF (Hann) against the eigenvalues; sdypy-EMA's LSCF poles of
    // sdypy-FRF's boxcar H1 against Bellows' LSCF of the same H1.
    let modes = hann["modal"]["modes"].as_array().unwrap();
    assert_eq!(modes.len(), 2, "{}", hann["modal"]);
    let ema_f = reals(&p["sdypy_ema"]["natural_freq_hz"]);
    let ema_z = reals(&p["sdypy_ema"]["damping_ratio"]);
    let box_modes = boxcar["modal"]["modes"].as_array().unwrap();
    for i in 0..2 {
        let (f, z) = (modes[i]["natural_freq_hz"].as_f64().unwrap(), modes[i]["damping_ratio"].as_f64().unwrap());
        let want = &model["modes"][i];
        let (wf, wz) = (want["natural_freq_hz"].as_f64().unwrap(), want["damping_ratio"].as_f64().unwrap());
        eprintln!(
            "mode {}: {f:.4} Hz ζ {z:.4} (model {wf:.4} Hz ζ {wz:.4}); boxcar {:.4} Hz ζ {:.4}, sdypy-EMA {:.4} Hz ζ {:.4}",
            i + 1,
            box_modes[i]["natural_freq_hz"].as_f64().unwrap(),
            box_modes[i]["damping_ratio"].as_f64().unwrap(),
            ema_f[i],
            ema_z[i]
        );
        assert!((f / wf - 1.0).abs() < 0.005, "mode {}: {f} Hz against {wf}", i + 1);
        assert!((z / wz - 1.0).abs() < 0.05, "mode {}: ζ {z} against {wz}", i + 1);
        let (bf, bz) =
            (box_modes[i]["natural_freq_hz"].as_f64().unwrap(), box_modes[i]["damping_ratio"].as_f64().unwrap());
        assert!((bf / ema_f[i] - 1.0).abs() < 0.005, "mode {}: {bf} Hz against sdypy-EMA's {}", i + 1, ema_f[i]);
        assert!((bz / ema_z[i] - 1.0).abs() < 0.05, "mode {}: ζ {bz} against sdypy-EMA's {}", i + 1, ema_z[i]);
    }
}

fn rig(dir: &Path, name: &str, args: &[&str]) -> std::path::PathBuf {
    let out = dir.join(name);
    run_ok(bellows().args(["sim", "rig", "--to"]).arg(&out).args(["--fast", "--json"]).args(args));
    out
}

fn stiffness(file: &Path) -> serde_json::Value {
    json(bellows().arg("frf").arg(file).args(["--input", "actuator_displacement_m", "--output", "load_n"]))
}

/// The model's k + jωc at the rig's 0.5 MPa and 320 mm (the defaults of `sim rig`),
/// with the exponent the simulator uses for the band (0.5 to 25 Hz).
fn model_stiffness(freq_hz: f64) -> (f64, f64) {
    use identify::model::airspring::AirSpring;
    let program =
        datasets::sim::RigProgram::Sweep { amplitude_m: 0.005, start_hz: 0.5, end_hz: 25.0, duration_s: 120.0 };
    let spring = AirSpring { polytropic_n: datasets::sim::polytropic_for(&program), ..AirSpring::sri1r230a() };
    let k = spring.linear_dynamic_stiffness(spring.charge(0.5e6, 0.32), 0.32, freq_hz);
    (k.norm(), k.arg().to_degrees())
}

#[test]
fn the_simulated_spring_by_random_excitation() {
    let dir = tempfile::tempdir().unwrap();
    let linear =
        rig(dir.path(), "linear.mcap", &["--program", "random", "--seconds", "120", "--friction-n", "0", "--no-noise"]);
    let r = stiffness(&linear);
    assert_eq!(r["kind"], "dynamic_stiffness");
    assert_eq!(r["unit"], "N/m");
    let f = reals(&r["freq_hz"]);
    let (mag, phase, coh) = (reals(&r["magnitude"]), reals(&r["phase_deg"]), reals(&r["coherence"]));
    let (low, high, band) = (reals(&r["magnitude_low"]), reals(&r["magnitude_high"]), reals(&r["phase_band_deg"]));
    // The gas spring is not linear at 5 mm r.m.s. (its stiffness changes with height):
    // its harmonics scatter the estimate as noise would, within the bands.
    let (mut inside, mut phase_inside) = (0, 0);
    for (k, &fk) in f.iter().enumerate() {
        let (m, d) = model_stiffness(fk);
        assert!((mag[k] / m - 1.0).abs() < 0.02, "{fk} Hz: |K*| {} N/m against the model's {m}", mag[k]);
        assert!((phase[k] - d).abs() < 1.0, "{fk} Hz: δ {}° against the model's {d}°", phase[k]);
        assert!(coh[k] > 0.99, "{fk} Hz: γ² {}", coh[k]);
        inside += usize::from(low[k] <= m && m <= high[k]);
        phase_inside += usize::from((phase[k] - d).abs() <= band[k]);
    }
    let share = |n: usize| n as f64 / f.len() as f64;
    eprintln!(
        "the model inside the 95 % band at {:.3} (|K*|) and {:.3} (δ) of the bins",
        share(inside),
        share(phase_inside)
    );
    assert!(share(inside) > 0.9 && share(phase_inside) > 0.9);
    // With the specimen's friction: under all the band's frequencies at once the
    // small fast reversals ride on the slow large ones, and the friction stiffens the
    // fast ones (Berg's law is stiff near a reversal, max/x2 = 90 kN/m): |K*| grows with
    // frequency, above the linear part from 2 Hz and by a tenth from 10 Hz, with more
    // loss; and the response is not all linear in the displacement.
    let rubbing = rig(dir.path(), "friction.mcap", &["--program", "random", "--seconds", "120", "--no-noise"]);
    let r = stiffness(&rubbing);
    let (mag, phase, coh) = (reals(&r["magnitude"]), reals(&r["phase_deg"]), reals(&r["coherence"]));
    for (k, &fk) in f.iter().enumerate() {
        let (m, d) = model_stiffness(fk);
        if fk >= 2.0 {
            assert!(mag[k] > m, "{fk} Hz: |K*| {} N/m not above the linear part's {m}", mag[k]);
            assert!(phase[k] > d, "{fk} Hz: δ {}° not above the linear part's {d}°", phase[k]);
        }
        if fk >= 10.0 {
            assert!(mag[k] > 1.1 * m, "{fk} Hz: |K*| {} N/m not a tenth above {m}", mag[k]);
        }
    }
    assert!(coh.iter().sum::<f64>() / (coh.len() as f64) < 0.999, "friction left the coherence at 1");
    // A logarithmic sweep over the same band gives the linear spring's stiffness too.
    let sweep =
        rig(dir.path(), "sweep.mcap", &["--program", "sweep", "--seconds", "120", "--friction-n", "0", "--no-noise"]);
    let s = stiffness(&sweep);
    for fk in [1.0, 5.0, 20.0] {
        let k = reals(&s["freq_hz"]).iter().position(|x| *x >= fk).unwrap();
        let (m, _) = model_stiffness(fk);
        assert!((reals(&s["magnitude"])[k] / m - 1.0).abs() < 0.02, "sweep at {fk} Hz");
    }
}

/// The delay a straight line through the phase gives, s (least squares over the band).
fn phase_delay_s(r: &serde_json::Value) -> f64 {
    let (f, p) = (reals(&r["freq_hz"]), reals(&r["phase_deg"]));
    let n = f.len() as f64;
    let (mf, mp) = (f.iter().sum::<f64>() / n, p.iter().sum::<f64>() / n);
    let sxy: f64 = f.iter().zip(&p).map(|(f, p)| (f - mf) * (p - mp)).sum();
    let sxx: f64 = f.iter().map(|f| (f - mf).powi(2)).sum();
    -(sxy / sxx) / 360.0
}

/// Pressure over displacement is a purely elastic ratio without friction (phase 0),
/// but the two come in different messages: RigPneumatic is stamped 20 µs after
/// RigMotion, both carrying one controller sample (one `sample_counter`). Paired by
/// the counter the phase stays at 0; a correction for the stamps' 20 µs would turn it
/// by −2πf·20 µs (−0.17° at 24 Hz) and a pairing one sample off by 8° at 24 Hz.
#[test]
fn two_messages_pair_by_their_sample_counter() {
    let dir = tempfile::tempdir().unwrap();
    // 1 mm r.m.s. keeps the gas spring's own nonlinearity (a scatter of the phase)
    // under 0.05°.
    let args = ["--program", "random", "--seconds", "120", "--amplitude-mm", "1", "--friction-n", "0", "--no-noise"];
    let file = rig(dir.path(), "linear.mcap", &args);
    let pressure = |extra: &[&str]| {
        json(
            bellows()
                .arg("frf")
                .arg(&file)
                .args(["--input", "actuator_displacement_m", "--output", "spring_pressure_pa"])
                .args(extra),
        )
    };
    let r = pressure(&[]);
    assert_eq!((r["pairing"].as_str(), r["output_delay_s"].as_f64()), (Some("sample_counter"), Some(0.0)));
    let rms = |r: &serde_json::Value| {
        let p = reals(&r["phase_deg"]);
        (p.iter().map(|p| p * p).sum::<f64>() / p.len() as f64).sqrt()
    };
    eprintln!("pressure over displacement: phase r.m.s. {:.4}°, delay {:.2} µs", rms(&r), phase_delay_s(&r) * 1e6);
    assert!(rms(&r) < 0.05, "phase r.m.s. {}°", rms(&r));
    assert!(phase_delay_s(&r).abs() < 3e-6, "a delay of {} s in the phase", phase_delay_s(&r));
    // A window that begins between the two frames of one sample: RigPneumatic's first
    // frame is a sample before RigMotion's, and is left out.
    let r = pressure(&["--start", "0.00001"]);
    assert_eq!(r["pairing"], "sample_counter");
    assert!(r["input"]["start_s"].as_f64().unwrap() > r["output"]["start_s"].as_f64().unwrap());
    assert!(phase_delay_s(&r).abs() < 3e-6, "a delay of {} s with the window's start", phase_delay_s(&r));
    // Within one message there is nothing to pair by: stamps, and no delay.
    let r = json(bellows().arg("frf").arg(&file).args(["--input", "actuator_displacement_m", "--output", "load_n"]));
    assert_eq!((r["pairing"].as_str(), r["output_delay_s"].as_f64()), (Some("time_stamps"), Some(0.0)));

    // The same traffic as a candump log, its RigPneumatic frames' counters (bytes 6
    // and 7, little-endian) edited, decoded again.
    let log = dir.path().join("rig.log");
    run_ok(bellows().args(["sim", "rig", "--to"]).arg(&log).args([
        "--fast",
        "--json",
        "--program",
        "random",
        "--seconds",
        "10",
    ]));
    let text = std::fs::read_to_string(&log).unwrap();
    let dbc = Path::new(env!("CARGO_MANIFEST_DIR")).join("datasets/dbc/mts_rig.dbc");
    let edited = |name: &str, counter: &dyn Fn(usize, u16) -> u16| {
        let mut seen = 0;
        let mut out = String::new();
        for l in text.lines() {
            match l.split_once(" 101#") {
                Some((head, data)) => {
                    let c = u16::from_str_radix(&format!("{}{}", &data[14..16], &data[12..14]), 16).unwrap();
                    let c = counter(seen, c).to_le_bytes();
                    out.push_str(&format!("{head} 101#{}{:02X}{:02X}\n", &data[..12], c[0], c[1]));
                    seen += 1;
                }
                None => out.push_str(&format!("{l}\n")),
            }
        }
        let (log, mcap) = (dir.path().join(format!("{name}.log")), dir.path().join(format!("{name}.mcap")));
        std::fs::write(&log, out).unwrap();
        run_ok(bellows().arg("import").arg(&log).arg("--dbc").arg(&dbc).arg("-o").arg(&mcap).arg("-q"));
        bellows()
            .arg("frf")
            .arg(&mcap)
            .args(["--input", "actuator_displacement_m", "--output", "spring_pressure_pa", "--json"])
            .output()
            .unwrap()
    };
    // Counters 100 apart are two senders' own: paired by the stamps, the phase
    // corrected for RigPneumatic's 20 µs.
    let out = edited("other_sender", &|_, c| c.wrapping_add(100));
    let r: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(r["pairing"], "time_stamps");
    assert!((r["output_delay_s"].as_f64().unwrap() - 20e-6).abs() < 1e-9, "{}", r["output_delay_s"]);
    // One frame that carries another sample's number is refused where the counters part.
    let out = edited("parting", &|n, c| if n == 5000 { 0xFFFF } else { c });
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && e.contains("sample counter parts") && e.contains("paired sample 5000"), "{e}");
}

#[test]
fn bad_requests_say_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let table = dir.path().join("t.csv");
    let mut s = String::from("time_s,a [m],b [N]\n");
    for i in 0..4096 {
        s.push_str(&format!("{},{},{}\n", i as f64 / 100.0, (i as f64 * 0.3).sin(), (i as f64 * 0.7).cos()));
    }
    std::fs::write(&table, s).unwrap();
    let out = bellows()
        .arg("frf")
        .arg(&table)
        .args(["--input", "a", "--output", "b", "--band-hz", "60,70"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let e = String::from_utf8_lossy(&out.stderr);
    assert!(e.contains("holds no bin") && e.contains("--band-hz"), "{e}");
    let out =
        bellows().arg("frf").arg(&table).args(["--input", "a", "--output", "b", "--overlap", "1"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("overlap"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = bellows().arg("frf").arg(&table).args(["--input", "a", "--output", "nope"]).output().unwrap();
    assert!(!out.status.success());
}
