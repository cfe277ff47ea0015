//! `bellows demo`: the whole job on built-in data, into one folder.
//!
//! Today that job is the recorder's: reference traffic for a rig bus and a vehicle bus
//! (`datasets::traffic`, sequence-counted, seeded) is written as a candump log, replayed
//! through the recorder into MCAP, and checked frame for frame. The physical rig and
//! vehicle simulator, identification and validation join as they land.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;

use anyhow::{Context, Result, bail};
use daq::config::{BusConfig, RecorderConfig};
use daq::source::candump::CandumpConfig;
use datasets::traffic::{DEFAULT_START_NS, Plan, Stream};

/// The demo's traffic: an MTS rig bus (displacement, load, pressure at 1 kHz) and a
/// vehicle bus (five triaxial accelerometers at 1280 Hz), 10 s.
pub fn plan() -> Plan {
    let mut streams: Vec<Stream> =
        (0..3).map(|i| Stream { bus: 0, id: 0x100 + i, extended: false, rate_hz: 1000.0 }).collect();
    streams.extend((0..5).map(|i| Stream { bus: 1, id: 0x18FF_0000 + i, extended: true, rate_hz: 1280.0 }));
    Plan {
        buses: vec!["rig".into(), "vehicle".into()],
        streams,
        start_ns: DEFAULT_START_NS,
        duration_s: 10.0,
        seed: 2631,
    }
}

pub fn run(out: &Path) -> Result<ExitCode> {
    let input = out.join("input");
    std::fs::create_dir_all(&input).with_context(|| format!("cannot create {}", input.display()))?;
    let log = input.join("demo.log");
    let plan = plan();
    let mut w = BufWriter::new(File::create(&log).with_context(|| format!("cannot create {}", log.display()))?);
    let sent = plan.write_candump(&mut w).with_context(|| format!("cannot write {}", log.display()))?;
    drop(w);
    eprintln!("1/3 generated {sent} frames of reference traffic: {}", log.display());

    let mut config = RecorderConfig::default();
    config.output.dir = out.join("recording");
    config.output.prefix = "demo".into();
    config.control.disabled = true;
    config.metadata.rig = Some("built-in reference traffic".into());
    config.metadata.test = Some("bellows demo".into());
    config.buses.push(BusConfig::Candump(CandumpConfig { path: log.clone(), bus: None, realtime: false, dbc: None }));
    let summary = daq::run(config, daq::Shutdown::new())?;
    let file = summary.files.first().context("the recorder wrote no file")?;
    eprintln!("2/3 recorded {} into {}", summary.buses.iter().map(|b| b.written).sum::<u64>(), file.display());

    let info = daq::inspect::info(file)?;
    let json = out.join("recording-info.json");
    std::fs::write(&json, serde_json::to_string_pretty(&info)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    let frames: u64 = info.channels.iter().filter(|c| c.topic.starts_with("/can/")).map(|c| c.messages).sum();
    if !info.complete || frames != sent {
        bail!("check failed: sent {sent} frames, the file holds {frames} (complete: {})", info.complete);
    }
    eprintln!("3/3 checked: all {sent} frames are in the file, which is complete ({} bytes)", info.bytes);
    println!("results in {}", out.display());
    println!("  {}  (open it in Foxglove, or `bellows info` it)", file.display());
    println!("  {}", json.display());
    Ok(ExitCode::SUCCESS)
}
