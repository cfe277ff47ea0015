//! The control API: newline-delimited JSON over a Unix socket that only its owner can
//! reach (the socket is 0600 inside a 0700 directory). It takes commands, never file
//! paths, so nothing on it can make the recorder read or write elsewhere.
//!
//! Requests: `{"cmd":"status"}`, `{"cmd":"mark","text":"..."}`, `{"cmd":"split"}`,
//! `{"cmd":"stop"}`, `{"cmd":"reset-stats"}`. Each gets one line back: `{"ok":true,...}` or
//! `{"ok":false,"error":"..."}`.

use std::io::{BufRead, BufReader, Read, Write};
use std::os::fd::AsRawFd;
use std::os::unix::fs::PermissionsExt;
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use crossbeam_channel::Sender;
use serde::{Deserialize, Serialize};

use crate::error::{DaqError, Result};
use crate::live::LiveSnapshot;
use crate::monitor::SignalValue;
use crate::source::now_ns;
use crate::status::{BusSnapshot, Status, WriterStatus, lock};
use crate::writer::{Event, WriterMsg};
use recording::shutdown::Shutdown;

/// Longest request line accepted.
const MAX_REQUEST: u64 = 64 * 1024;
/// Longest operator mark kept.
const MAX_MARK: usize = 1000;

#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "cmd", rename_all = "lowercase")]
/// A request on the control socket, one JSON line (`{"cmd":"status"}`).
pub enum Request {
    /// Per-bus counters, the current file, errors.
    Status,
    /// Put an operator mark into the recording.
    Mark {
        /// The mark's text (at most 1000 characters are kept).
        text: String,
    },
    /// Close the current file and continue in a new one.
    Split,
    /// Stop recording and close the file.
    Stop,
    /// Start every signal's minimum and maximum again.
    #[serde(rename = "reset-stats")]
    ResetStats,
}

/// Where the socket goes when the config does not say.
pub fn default_socket_path() -> PathBuf {
    match std::env::var_os("XDG_RUNTIME_DIR") {
        Some(d) if !d.is_empty() => PathBuf::from(d).join("bellows").join("record.sock"),
        // SAFETY: getuid has no preconditions and cannot fail.
        _ => PathBuf::from(format!("/tmp/bellows-{}", unsafe { libc::getuid() })).join("record.sock"),
    }
}

fn control_err(path: &Path, message: impl Into<String>) -> DaqError {
    DaqError::Control { path: path.to_path_buf(), message: message.into() }
}

/// The listening side, run by the recorder.
pub struct ControlServer {
    path: PathBuf,
    stop: Shutdown,
    /// Shared with the thread, so the descriptor stays open until both are done with it.
    listener: Arc<UnixListener>,
    thread: Option<JoinHandle<()>>,
}

impl ControlServer {
    /// Listen on `path` (0600): a recorder already on it is an error, a stale socket is replaced.
    pub fn start(
        path: &Path,
        status: Arc<Status>,
        tx: Sender<WriterMsg>,
        recorder_stop: Shutdown,
    ) -> Result<ControlServer> {
        if let Some(dir) = path.parent() {
            std::fs::create_dir_all(dir).map_err(|e| control_err(path, format!("cannot create directory: {e}")))?;
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))
                .map_err(|e| control_err(path, format!("cannot restrict directory to its owner: {e}")))?;
        }
        if path.exists() {
            if UnixStream::connect(path).is_ok() {
                return Err(control_err(
                    path,
                    "another recorder is already running here: stop it, or give this one its own [control] socket",
                ));
            }
            std::fs::remove_file(path).map_err(|e| control_err(path, format!("cannot remove stale socket: {e}")))?;
        }
        let listener = UnixListener::bind(path).map_err(|e| control_err(path, format!("cannot listen: {e}")))?;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .map_err(|e| control_err(path, format!("cannot set mode 0600: {e}")))?;
        // The thread blocks in `accept` (no polling while idle); stopping wakes it by
        // shutting the listening socket down.
        let listener = Arc::new(listener);
        let stop = Shutdown::new();
        let (s, p, l) = (stop.clone(), path.to_path_buf(), listener.clone());
        let thread = std::thread::Builder::new()
            .name("control".into())
            .spawn(move || serve(&l, status, tx, recorder_stop, s, p))
            .map_err(|e| control_err(path, format!("cannot start thread: {e}")))?;
        tracing::info!(socket = %path.display(), "control API listening");
        Ok(ControlServer { path: path.to_path_buf(), stop, listener, thread: Some(thread) })
    }

    /// Stop serving and remove the socket (dropping the server does the same).
    pub fn stop(self) {}
}

impl Drop for ControlServer {
    fn drop(&mut self) {
        self.stop.request();
        // SAFETY: the descriptor is open: `self.listener` holds it. On Linux, shutting a
        // listening Unix socket down makes a blocked `accept` return (EINVAL).
        let woken = unsafe { libc::shutdown(self.listener.as_raw_fd(), libc::SHUT_RDWR) } == 0;
        if !woken {
            // Wake it the ordinary way: one connection without a request.
            let _ = UnixStream::connect(&self.path);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
        let _ = std::fs::remove_file(&self.path);
    }
}

fn serve(
    listener: &UnixListener,
    status: Arc<Status>,
    tx: Sender<WriterMsg>,
    recorder_stop: Shutdown,
    stop: Shutdown,
    path: PathBuf,
) {
    while !stop.requested() {
        match listener.accept() {
            Ok((conn, _)) => {
                if let Err(e) = handle(conn, &status, &tx, &recorder_stop) {
                    tracing::warn!(socket = %path.display(), "control request failed: {e}");
                }
            }
            Err(_) if stop.requested() => break,
            Err(e) => {
                tracing::warn!(socket = %path.display(), "accept failed: {e}");
                std::thread::sleep(Duration::from_millis(200));
            }
        }
    }
}

fn handle(conn: UnixStream, status: &Status, tx: &Sender<WriterMsg>, recorder_stop: &Shutdown) -> std::io::Result<()> {
    conn.set_nonblocking(false)?;
    conn.set_read_timeout(Some(Duration::from_secs(2)))?;
    conn.set_write_timeout(Some(Duration::from_secs(2)))?;
    let mut line = String::new();
    if BufReader::new((&conn).take(MAX_REQUEST)).read_line(&mut line)? == 0 {
        return Ok(()); // connected and closed without a request: a liveness probe
    }
    let reply = match parse_request(&line) {
        Err(e) => serde_json::json!({"ok": false, "error": e}),
        Ok(req) => answer(req, status, tx, recorder_stop),
    };
    let mut w = &conn;
    writeln!(w, "{reply}")?;
    Ok(())
}

/// A request line as a client sent it, or what is wrong with it (the reply's error).
pub fn parse_request(line: &str) -> std::result::Result<Request, String> {
    serde_json::from_str::<Request>(line.trim()).map_err(|e| format!("bad request: {e}"))
}

fn answer(req: Request, status: &Status, tx: &Sender<WriterMsg>, recorder_stop: &Shutdown) -> serde_json::Value {
    let send = |m: WriterMsg| tx.send(m).map_err(|_| "the writer has stopped");
    let result = match req {
        Request::Status => {
            let started_ns = status.started_ns.load(std::sync::atomic::Ordering::Relaxed);
            let reply = StatusReply {
                ok: true,
                started_ns,
                uptime_s: now_ns().saturating_sub(started_ns) as f64 / 1e9,
                writer: lock(&status.writer).clone(),
                buses: status.snapshot(),
                live: status.live.get().map(|h| h.snapshot()),
                signals: lock(&status.signals).clone(),
                health: lock(&status.health).clone(),
            };
            return serde_json::to_value(reply)
                .unwrap_or_else(|e| serde_json::json!({"ok": false, "error": format!("status: {e}")}));
        }
        Request::Mark { text } => {
            let text: String = text.chars().take(MAX_MARK).collect();
            send(WriterMsg::Event(Event::now(recording::layout::EventKind::Mark, None, text, 0)))
        }
        Request::Split => send(WriterMsg::Split),
        Request::ResetStats => {
            status.reset_generation.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            Ok(())
        }
        Request::Stop => {
            recorder_stop.request();
            Ok(())
        }
    };
    match result {
        Ok(()) => serde_json::json!({"ok": true}),
        Err(e) => serde_json::json!({"ok": false, "error": e}),
    }
}

/// The reply to `{"cmd":"status"}`: what `bellows ctl status` shows, and its `--json`.
/// Written by the recorder and read back by the CLI through this one type.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StatusReply {
    /// Always true (a failed request is `{"ok":false,"error":...}`).
    pub ok: bool,
    /// When the recorder started, ns since the epoch.
    pub started_ns: u64,
    /// Seconds since then.
    pub uptime_s: f64,
    /// The writer: its file, the run's files, its error.
    pub writer: WriterStatus,
    /// One per bus.
    pub buses: Vec<BusSnapshot>,
    /// The live view, when it runs.
    pub live: Option<LiveSnapshot>,
    /// The decoded signals the monitor follows (last, min, max).
    pub signals: Vec<SignalValue>,
    /// Per bus: load, error state and errors, and the messages' cycle times.
    #[serde(default)]
    pub health: Vec<crate::health::HealthSnapshot>,
}

/// Ask the recorder at `path` for its status.
pub fn status(path: &Path) -> Result<StatusReply> {
    let v = request(path, &Request::Status)?;
    serde_json::from_value(v).map_err(|e| {
        control_err(path, format!("unexpected status reply ({e}): is the recorder the same version as this bellows?"))
    })
}

/// Send one request to a running recorder and return its reply.
pub fn request(path: &Path, req: &Request) -> Result<serde_json::Value> {
    let mut conn = UnixStream::connect(path).map_err(|e| {
        control_err(
            path,
            format!("cannot connect: {e} (is `bellows record` running? pass --socket if it uses another one)"),
        )
    })?;
    conn.set_read_timeout(Some(Duration::from_secs(5))).map_err(|e| control_err(path, e.to_string()))?;
    let line = serde_json::to_string(req).map_err(|e| control_err(path, e.to_string()))?;
    writeln!(conn, "{line}").map_err(|e| control_err(path, format!("cannot send: {e}")))?;
    let mut reply = String::new();
    BufReader::new(conn.take(16 << 20))
        .read_line(&mut reply)
        .map_err(|e| control_err(path, format!("no reply: {e}")))?;
    let v: serde_json::Value =
        serde_json::from_str(&reply).map_err(|e| control_err(path, format!("bad reply: {e}")))?;
    if v["ok"] == serde_json::Value::Bool(true) {
        Ok(v)
    } else {
        Err(control_err(path, v["error"].as_str().unwrap_or("request failed").to_string()))
    }
}
