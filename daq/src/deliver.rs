//! Where generated traffic goes (the simulator's runs, the reference traffic of `gen`):
//! a candump log, an MCAP recording (through [`crate::recorder::record`] into the one
//! file, so a simulated file is exactly a recorded one and nothing is written on the
//! way), a socketcand server that `bellows record` or python-can connect to, or a
//! SocketCAN interface (vcan in the VM test).

use std::path::{Path, PathBuf};

use recording::frame::Frame;
use recording::layout::TestRun;
use recording::shutdown::Shutdown;

use crate::config::RecorderConfig;
use crate::error::{DaqError, Result};
use crate::recorder::{Dbc, Input, Target as RecordTarget, record};
use crate::source::{End, Output, Source};

/// Frames to deliver, with what a recording of them needs: the bus names (a frame's
/// bus index points into them), the DBC they are encoded with, the test-run metadata.
pub struct Traffic<'a> {
    /// The test's name.
    pub name: String,
    /// Bus names; a frame's bus index points here.
    pub buses: Vec<String>,
    /// `(bus index, frame)`, in time order.
    pub frames: Box<dyn Iterator<Item = (u8, Frame)> + Send + 'a>,
    /// The DBC every bus is encoded with: its file name and text.
    pub dbc: Option<(String, String)>,
    /// The test-run metadata of a recording of them.
    pub test_run: TestRun,
}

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

/// A file target is never replaced: a simulation must not land on a recording by a
/// slip of the path.
fn exists(path: &Path, e: std::io::Error) -> DaqError {
    DaqError::io(path, "already exists; a simulation never replaces a file (remove it, or pass --overwrite)", e)
}

/// Frames made in memory as a source: the simulator's run through the recorder.
struct Memory<'a> {
    buses: Vec<String>,
    frames: Option<Box<dyn Iterator<Item = (u8, Frame)> + Send + 'a>>,
}

impl Source for Memory<'_> {
    fn describe(&self) -> String {
        "simulator".into()
    }
    fn is_live(&self) -> bool {
        false
    }
    fn clock(&self) -> crate::source::Clock {
        crate::source::Clock::Generated
    }
    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End> {
        let ids: Vec<_> = self.buses.iter().map(|b| out.open_bus(b)).collect();
        let Some(frames) = self.frames.take() else { return Ok(End::Exhausted) };
        for (k, (bus, f)) in frames.enumerate() {
            if k % 4096 == 0 && shutdown.requested() {
                out.flush();
                return Ok(End::Shutdown);
            }
            let id = ids.get(bus as usize).copied().ok_or_else(|| DaqError::Config {
                path: "simulator".into(),
                message: format!("a frame on bus {bus} of {} buses", ids.len()),
            })?;
            out.frame(id, &f);
        }
        out.flush();
        Ok(End::Exhausted)
    }
}

/// Send `traffic` to `target`. `realtime` paces network and SocketCAN targets by the
/// frames' time stamps (files are always written as fast as possible). A file target
/// that exists already is an error, and stays as it was. `notify` hears what a
/// person waits for (a socketcand target waiting for its clients).
pub fn deliver(
    traffic: Traffic<'_>,
    target: &Target,
    realtime: bool,
    shutdown: &Shutdown,
    notify: &mut dyn FnMut(&str),
) -> Result<Delivered> {
    let mut out = Delivered { test: traffic.name.clone(), target: format!("{target:?}"), frames: 0, file: None };
    let Traffic { buses, frames, dbc, test_run, .. } = traffic;
    match target {
        Target::Candump(path) => {
            let f = std::fs::File::options().write(true).create_new(true).open(path).map_err(|e| {
                if e.kind() == std::io::ErrorKind::AlreadyExists {
                    exists(path, e)
                } else {
                    DaqError::io(path, "cannot create", e)
                }
            })?;
            let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
            let mut line = String::new();
            for (bus, f) in frames {
                line.clear();
                canlog::candump::format_line(&f, &buses[bus as usize], &mut line);
                std::io::Write::write_all(&mut w, line.as_bytes())
                    .map_err(|e| DaqError::io(path, "cannot write", e))?;
                out.frames += 1;
            }
            std::io::Write::flush(&mut w).map_err(|e| DaqError::io(path, "cannot write", e))?;
            out.file = Some(path.clone());
        }
        Target::Mcap(path) => {
            let mut config = RecorderConfig::default();
            config.control.disabled = true;
            for (k, v) in test_run.to_map() {
                config.metadata.extra.insert(k, toml::Value::String(v));
            }
            // The buses of one run share a DBC.
            let dbc = dbc.map(|(name, text)| Dbc::from_text(&name, &text)).transpose()?;
            let input = Input::new(Memory { buses, frames: Some(frames) }).with_dbc(dbc);
            let summary = match record(vec![input], RecordTarget::File(path.clone()), &config, shutdown.clone()) {
                Err(DaqError::Io { source, .. }) if source.kind() == std::io::ErrorKind::AlreadyExists => {
                    return Err(exists(path, source));
                }
                r => r?,
            };
            if let Some(e) = summary.writer_error.or_else(|| summary.source_errors.first().cloned()) {
                return Err(DaqError::Config {
                    path: path.clone(),
                    message: format!("the simulated run stopped: {e}"),
                });
            }
            out.frames = summary.buses.iter().map(|b| b.written).sum();
            out.file = Some(path.clone());
        }
        Target::Socketcand { addr, clients } => {
            let mut server = crate::socketcand_server::Server::bind(addr, buses.clone())?;
            notify(&format!(
                "socketcand server on {} serving {}; waiting for {clients} client(s)",
                server.local_addr(),
                buses.join(", ")
            ));
            if !server.wait_clients(*clients, std::time::Duration::from_secs(60), shutdown) {
                return Err(DaqError::Socketcand {
                    addr: addr.clone(),
                    message: format!("only {} of {clients} client(s) connected within 60 s", server.clients()),
                });
            }
            out.frames =
                server.send_paced(frames.map(|(bus, f)| (buses[bus as usize].as_str(), f)), realtime, shutdown);
        }
        Target::SocketCan(iface) => {
            out.frames = crate::source::socketcan::send(iface, frames.map(|(_, f)| f), realtime, shutdown)?;
        }
    }
    Ok(out)
}
