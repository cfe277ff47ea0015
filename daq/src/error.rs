//! The daq error type. Every variant names what went wrong, where (file, line,
//! interface, address or byte offset) and, where there is one, what to do about it.

use std::path::PathBuf;

/// Errors from sources, the MCAP writer and reader, configuration and control.
#[derive(Debug, thiserror::Error)]
pub enum DaqError {
    /// A file or socket could not be read, written or made.
    #[error("{path}: {action}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was tried.
        action: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },

    /// The recorder config is wrong (the message names the line and what to change).
    #[error("{path}: config error: {message}")]
    Config {
        /// The config file (or "command line").
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },

    /// A `--source` shorthand or import input that cannot be used.
    #[error(
        "invalid source spec `{spec}`: {message} (expected socketcan:IFACE, socketcand:HOST[:PORT]/BUS, candump:FILE, asc:FILE, blf:FILE or csv:FILE)"
    )]
    SourceSpec {
        /// The spec as given.
        spec: String,
        /// What is wrong.
        message: String,
    },

    /// A DBC file that cannot be parsed.
    #[error("{path}: malformed DBC: {message}")]
    Dbc {
        /// The DBC file.
        path: PathBuf,
        /// What is wrong and where (line and column).
        message: String,
    },

    /// A line of a text log that cannot be parsed.
    #[error("{path}:{line}: malformed {format} line: {message}: `{text}`")]
    LogLine {
        /// The log.
        path: PathBuf,
        /// The line, from 1.
        line: u64,
        /// The log format.
        format: &'static str,
        /// What is wrong.
        message: String,
        /// The line as read.
        text: String,
    },

    /// A binary log that cannot be parsed.
    #[error("{path}: {format} log, byte {offset}: {message}")]
    BadLog {
        /// The log.
        path: PathBuf,
        /// The log format.
        format: &'static str,
        /// Where, in bytes from the start.
        offset: u64,
        /// What is wrong.
        message: String,
    },

    /// A socketcand server that cannot be reached or talks nonsense.
    #[error("socketcand {addr}: {message}")]
    Socketcand {
        /// The server's address.
        addr: String,
        /// What went wrong.
        message: String,
    },

    /// A SocketCAN interface that cannot be opened or read.
    #[error("socketcan {interface}: {action}: {source}{hint}")]
    SocketCan {
        /// The interface.
        interface: String,
        /// What was tried.
        action: &'static str,
        /// The OS error.
        #[source]
        source: std::io::Error,
        /// What to do about it, when known.
        hint: &'static str,
    },

    /// Writing or reading MCAP failed.
    #[error("{path}: MCAP {action} failed: {}", mcap_cause(source))]
    Mcap {
        /// The file.
        path: PathBuf,
        /// What was tried.
        action: &'static str,
        /// The mcap crate's error.
        #[source]
        source: mcap::McapError,
    },

    /// A file that is not MCAP, or damaged past reading.
    #[error("{path}: not a readable MCAP file: {message}")]
    BadMcap {
        /// The file.
        path: PathBuf,
        /// What is wrong and where.
        message: String,
    },

    /// A readable recording that lacks what was asked for (a signal, a bus), or has
    /// a signal on several messages; the message lists what the file has.
    #[error("{path}: {message}")]
    NotInFile {
        /// The file.
        path: PathBuf,
        /// What is missing, and what the file has.
        message: String,
    },

    /// A reader's sink stopped the read. The caller keeps its own reason and reports
    /// that instead; this is never a user's message on its own.
    #[error("the read was stopped by its caller")]
    Stopped,

    /// The control socket cannot be used (no recorder, or another one has it).
    #[error("control socket {path}: {message}")]
    Control {
        /// The socket.
        path: PathBuf,
        /// What went wrong and what to do.
        message: String,
    },

    /// The live view cannot start (a bad address, a port in use, a missing token).
    #[error("live view {address}: {message}")]
    Live {
        /// The configured address.
        address: String,
        /// What went wrong and what to do.
        message: String,
    },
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

/// A result with a [`DaqError`].
pub type Result<T, E = DaqError> = std::result::Result<T, E>;

/// An error and its causes in one line, as the CLI prints them (and the Python
/// package raises them): each cause after a `: `, but a cause whose text the line
/// already holds is left out (the library errors put their OS error into their own
/// message, so a log line is complete, and also give it as their source).
pub fn chain_text(e: &(dyn std::error::Error + 'static)) -> String {
    let mut text = String::new();
    let mut cause = Some(e);
    while let Some(c) = cause {
        let t = c.to_string();
        if !text.contains(&t) {
            if !text.is_empty() {
                text.push_str(": ");
            }
            text.push_str(&t);
        }
        cause = c.source();
    }
    text
}
