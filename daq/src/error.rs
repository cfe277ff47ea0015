//! The daq error type. Every variant names what went wrong, where (file, line,
//! interface, address or byte offset) and, where there is one, what to do about it.

use std::path::PathBuf;

/// Errors from sources, the MCAP writer and reader, configuration and control.
#[derive(Debug, thiserror::Error)]
pub enum DaqError {
    #[error("{path}: {action}: {source}")]
    Io {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: std::io::Error,
    },

    #[error("{path}: config error: {message}")]
    Config { path: PathBuf, message: String },

    #[error(
        "invalid source spec `{spec}`: {message} (expected socketcan:IFACE, socketcand:HOST[:PORT]/BUS, candump:FILE, asc:FILE, blf:FILE or csv:FILE)"
    )]
    SourceSpec { spec: String, message: String },

    #[error("{path}: malformed DBC: {message}")]
    Dbc { path: PathBuf, message: String },

    #[error("{path}:{line}: malformed {format} line: {message}: `{text}`")]
    LogLine { path: PathBuf, line: u64, format: &'static str, message: String, text: String },

    #[error("{path}: {format} log, byte {offset}: {message}")]
    BadLog { path: PathBuf, format: &'static str, offset: u64, message: String },

    #[error("socketcand {addr}: {message}")]
    Socketcand { addr: String, message: String },

    #[error("socketcan {interface}: {action}: {source}{hint}")]
    SocketCan {
        interface: String,
        action: &'static str,
        #[source]
        source: std::io::Error,
        hint: &'static str,
    },

    #[error("{path}: MCAP {action} failed: {}", mcap_cause(source))]
    Mcap {
        path: PathBuf,
        action: &'static str,
        #[source]
        source: mcap::McapError,
    },

    #[error("{path}: not a readable MCAP file: {message}")]
    BadMcap { path: PathBuf, message: String },

    /// A readable recording that lacks what was asked for (a signal, a bus), or has
    /// a signal on several messages; the message lists what the file has.
    #[error("{path}: {message}")]
    NotInFile { path: PathBuf, message: String },

    #[error("control socket {path}: {message}")]
    Control { path: PathBuf, message: String },
}

/// An MCAP error with the OS error beneath it (the mcap crate's own message for I/O
/// says only "I/O error from writing"), and what to do about a full disk.
fn mcap_cause(e: &mcap::McapError) -> String {
    let mut text = e.to_string();
    let mut cause = std::error::Error::source(e);
    while let Some(c) = cause {
        text = format!("{text}: {c}");
        if let Some(io) = c.downcast_ref::<std::io::Error>()
            && io.raw_os_error() == Some(libc::ENOSPC)
        {
            text.push_str(" (the disk is full: free space on it, or record elsewhere)");
        }
        cause = c.source();
    }
    text
}

impl DaqError {
    pub(crate) fn io(path: impl Into<PathBuf>, action: &'static str, source: std::io::Error) -> Self {
        DaqError::Io { path: path.into(), action, source }
    }
}

pub type Result<T, E = DaqError> = std::result::Result<T, E>;
