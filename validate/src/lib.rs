//! Bellows validation: simulation versus measurement, metrics and reports.
//!
//! So far it holds [`analyze`], the analysis commands' library side (read and check
//! signals, run the identification, draw), and [`plot`], the SVG charts they and the
//! reports draw; the metrics and the report writer come with the validation issue.

pub mod analyze;
pub mod compare;
pub mod demo;
pub mod metrics;
pub mod plot;
pub mod report;
pub mod seeds;

/// Errors of validation and reporting.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    #[error("{path}: cannot write the plot: {message}")]
    Plot { path: std::path::PathBuf, message: String },
    #[error("{path}: {message}")]
    Input { path: std::path::PathBuf, message: String },
    #[error("{path}: {signal}: {message}")]
    Data { path: std::path::PathBuf, signal: String, message: String },
    #[error("{path}: {action}: {message}")]
    Io { path: std::path::PathBuf, action: &'static str, message: String },
    #[error("{0}")]
    Usage(String),
    /// An error from reading a recording or table, which already names the file.
    #[error("{0}")]
    Read(String),
}

pub type Result<T, E = ValidateError> = std::result::Result<T, E>;
