//! Where the simulator's traffic goes: a candump log, an MCAP recording (through the
//! recorder itself, so the file is exactly what a rig recording would be), a
//! socketcand server that `bellows record` or python-can connect to, or a SocketCAN
//! interface (vcan in the VM test).

use std::path::{Path, PathBuf};

use daq::config::{BusConfig, RecorderConfig};
use daq::source::candump::CandumpConfig;

use crate::sim::{SimError, SimRun};

/// A destination for simulated traffic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A candump log (never an existing file).
    Candump(PathBuf),
    /// An MCAP recording, made by the recorder (never an existing file).
    Mcap(PathBuf),
    /// Listen address of a socketcand server, and clients to wait for.
    Socketcand {
        /// `HOST:PORT` to listen on.
        addr: String,
        /// Clients to wait for before sending.
        clients: usize,
    },
    /// A SocketCAN interface.
    SocketCan(String),
}

impl Target {
    /// `FILE.log`, `FILE.mcap`, `candump:FILE`, `mcap:FILE`, `socketcand:ADDR` or
    /// `socketcan:IFACE`.
    pub fn parse(s: &str) -> Result<Target, String> {
        let (kind, rest) = s.split_once(':').unwrap_or(("", s));
        Ok(match kind {
            "candump" => Target::Candump(rest.into()),
            "mcap" => Target::Mcap(rest.into()),
            "socketcand" => Target::Socketcand { addr: rest.into(), clients: 1 },
            "socketcan" => Target::SocketCan(rest.into()),
            _ if s.ends_with(".mcap") => Target::Mcap(s.into()),
            _ if s.ends_with(".log") => Target::Candump(s.into()),
            _ => {
                return Err(format!(
                    "`{s}` is not a target: give FILE.log, FILE.mcap, socketcand:HOST:PORT or socketcan:IFACE"
                ));
            }
        })
    }
}

/// What was delivered.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Delivered {
    /// The test's name.
    pub test: String,
    /// The target, as given.
    pub target: String,
    /// Frames written or sent.
    pub frames: u64,
    /// The file written, for file targets.
    pub file: Option<PathBuf>,
}

fn io(path: &Path, e: std::io::Error) -> SimError {
    SimError::Layout(format!("{}: {e}", path.display()))
}

/// File targets are never replaced: a simulation must not land on a recording by a
/// slip of the path.
fn exists(path: &Path) -> SimError {
    SimError::Layout(format!(
        "{}: already exists; a simulation never replaces a file (remove it, or pass --overwrite)",
        path.display()
    ))
}

/// Send `run` to `target`. `realtime` paces network and SocketCAN targets by the
/// frames' time stamps (files are always written as fast as possible). A file target
/// that exists already is an error, and stays as it was.
pub fn deliver(run: &SimRun, target: &Target, realtime: bool, shutdown: &daq::Shutdown) -> Result<Delivered, SimError> {
    let mut out = Delivered { test: run.name.clone(), target: format!("{target:?}"), frames: 0, file: None };
    match target {
        Target::Candump(path) => {
            let f =
                std::fs::File::options().write(true).create_new(true).open(path).map_err(|e| {
                    if e.kind() == std::io::ErrorKind::AlreadyExists { exists(path) } else { io(path, e) }
                })?;
            let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
            out.frames = run.write_candump(&mut w).map_err(|e| io(path, e))?;
            std::io::Write::flush(&mut w).map_err(|e| io(path, e))?;
            out.file = Some(path.clone());
        }
        Target::Mcap(path) => {
            if path.exists() {
                return Err(exists(path));
            }
            let dir = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
            std::fs::create_dir_all(dir).map_err(|e| io(dir, e))?;
            let stem = path.file_stem().map_or("sim".into(), |s| s.to_string_lossy().into_owned());
            let log = dir.join(format!(".{stem}.sim.log"));
            let _ = std::fs::remove_file(&log); // left by an interrupted run
            deliver(run, &Target::Candump(log.clone()), false, shutdown)?;
            // The recorder decodes with, and attaches, a DBC file: write the embedded one.
            let dbc_dir = dir.join(format!(".{stem}.dbc"));
            let dbc = match run.dbc.first() {
                Some(d) => {
                    std::fs::create_dir_all(&dbc_dir).map_err(|e| io(&dbc_dir, e))?;
                    let p = dbc_dir.join(d.name);
                    std::fs::write(&p, d.text).map_err(|e| io(&p, e))?;
                    Some(p)
                }
                None => None,
            };
            let mut config = RecorderConfig::default();
            config.output.dir = dir.join(format!(".{stem}.sim"));
            config.output.prefix = stem.clone();
            config.control.disabled = true;
            for (k, v) in run.metadata.to_map() {
                config.metadata.extra.insert(k, toml::Value::String(v));
            }
            // One log holds every bus; the buses of one run share a DBC.
            config.buses.push(BusConfig::Candump(CandumpConfig { path: log.clone(), bus: None, realtime: false, dbc }));
            let summary = daq::run(config, shutdown.clone());
            let _ = std::fs::remove_file(&log);
            let _ = std::fs::remove_dir_all(&dbc_dir);
            let summary = summary?;
            let file = summary.files.first().ok_or_else(|| SimError::Layout("the recorder wrote no file".into()))?;
            // A hard link does not replace a file that appeared meanwhile, as a rename would.
            match std::fs::hard_link(file, path) {
                Ok(()) => std::fs::remove_file(file).map_err(|e| io(file, e))?,
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => return Err(exists(path)),
                Err(_) => std::fs::rename(file, path).map_err(|e| io(path, e))?,
            }
            let _ = std::fs::remove_dir(dir.join(format!(".{stem}.sim")));
            out.frames = summary.buses.iter().map(|b| b.written).sum();
            out.file = Some(path.clone());
        }
        Target::Socketcand { addr, clients } => {
            let mut server = daq::socketcand_server::Server::bind(addr, run.buses.clone())?;
            eprintln!(
                "socketcand server on {} serving {}; waiting for {clients} client(s)",
                server.local_addr(),
                run.buses.join(", ")
            );
            if !server.wait_clients(*clients, std::time::Duration::from_secs(60), shutdown) {
                return Err(SimError::Parameter {
                    what: "socketcand target",
                    why: format!("only {} of {clients} client(s) connected within 60 s", server.clients()),
                });
            }
            out.frames = server.send_paced(
                run.frames().map(|(bus, f)| (run.buses[bus as usize].as_str(), f)),
                realtime,
                shutdown,
            );
        }
        Target::SocketCan(iface) => {
            out.frames = daq::source::socketcan::send(iface, run.frames().map(|(_, f)| f), realtime, shutdown)?;
        }
    }
    Ok(out)
}
