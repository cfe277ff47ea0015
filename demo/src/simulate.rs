//! A simulated run delivered where `bellows sim --to` says: the simulator's frames
//! (`datasets::sim`) as the traffic `daq::deliver` sends to a log, a recording, a
//! socketcand server or a SocketCAN interface.

use daq::deliver::{Delivered, Target, Traffic};
use datasets::sim::SimRun;
use recording::Shutdown;

/// The run's frames, buses, DBC and metadata as traffic to deliver.
pub fn traffic(run: &SimRun) -> Traffic<'_> {
    Traffic {
        name: run.name.clone(),
        buses: run.buses.clone(),
        frames: run.frames(),
        dbc: run.dbc.first().map(|d| (d.name.to_string(), d.text.to_string())),
        test_run: run.metadata.clone(),
    }
}

/// Send `run` to `target` (see [`daq::deliver::deliver`]).
pub fn deliver(
    run: &SimRun,
    target: &Target,
    realtime: bool,
    shutdown: &Shutdown,
    notify: &mut dyn FnMut(&str),
) -> daq::Result<Delivered> {
    daq::deliver::deliver(traffic(run), target, realtime, shutdown, notify)
}

/// The drive in `path`, channel `signal` (an RPC III drive file, a table or a
/// recording: anything the analyses read), as a rig program in displacement control:
/// its values in metres (the channel must be a length: mm and cm are converted),
/// compression positive, on the file's own time base.
pub fn drive(path: &std::path::Path, signal: &str) -> crate::Result<datasets::sim::RigProgram> {
    let sig = validate::analyze::load(&path.into(), signal, &validate::analyze::Window::default())?;
    let (sig, _) = validate::analyze::to_si(sig);
    if sig.unit != "m" {
        return Err(validate::ValidateError::Data {
            path: path.to_path_buf(),
            signal: signal.to_string(),
            message: format!(
                "a drive is the actuator's displacement, in m or mm; this channel is in `{}`",
                if sig.unit.is_empty() { "no unit" } else { &sig.unit }
            ),
        }
        .into());
    }
    let name = path.file_stem().map_or_else(|| "drive".to_string(), |s| s.to_string_lossy().into_owned());
    Ok(datasets::sim::RigProgram::drive(&name, sig.rate_hz, sig.values)?)
}
