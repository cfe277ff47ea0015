//! Bellows validation: simulation versus measurement, metrics and reports.
//!
//! - [`analyze`]: the analysis commands' library side (read and check signals, run
//!   the identification, draw);
//! - [`metrics`] (ISO/TS 18571, NRMSE, Sprague & Geers, Russell) and [`compare`], one
//!   measured signal against one simulated, every metric and the overlay plots;
//! - [`model`]: built-in model runs over a test's own input; [`external`]: Adams or
//!   Simulink results read through a column mapping;
//! - [`report`]: `bellows validate --config`, pairs against tolerances, HTML, JSON,
//!   Markdown, with the Cai & Gu table sections; [`seeds`]: the seed papers as a
//!   regression;
//! - [`plot`]: line charts as SVG, or PNG with a bundled font; [`html`]: the one
//!   HTML path (maud templates, one stylesheet); [`paper`]: the seed tables, parsed once.

pub mod analyze;
pub mod campaign;
pub mod compare;
pub mod external;
pub mod frf;
pub mod metrics;
pub mod model;
pub mod number;
pub mod options;
pub mod plot;
pub mod report;
pub mod seeds;
mod uniform;

pub mod html;
pub mod paper;

use std::path::PathBuf;

/// Errors of validation and reporting. Each carries the error beneath it as its
/// source, so `main` can print the whole chain.
#[derive(Debug, thiserror::Error)]
pub enum ValidateError {
    /// A plot could not be drawn or written.
    #[error("{path}: cannot write the plot: {message}")]
    Plot {
        /// The plot file.
        path: PathBuf,
        /// plotters' error.
        message: String,
    },
    /// A config or input file says something that cannot be used.
    #[error("{path}: {message}")]
    Input {
        /// The file.
        path: PathBuf,
        /// What is wrong and what to do.
        message: String,
    },
    /// A signal cannot be analysed as asked (a gap, NaN, a window without samples).
    #[error("{path}: {signal}: {message}")]
    Data {
        /// The file.
        path: PathBuf,
        /// The signal.
        signal: String,
        /// What is wrong and what to do.
        message: String,
    },
    /// The numerics refused a signal.
    #[error("{path}: {signal}: {source}")]
    Identify {
        /// The file.
        path: PathBuf,
        /// The signal (or the test, for a fit).
        signal: String,
        /// identify's error.
        #[source]
        source: identify::IdentifyError,
    },
    /// A file could not be read or written.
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
    /// The arguments do not make sense together.
    #[error("{0}")]
    Usage(String),
    /// A recording or table could not be read (the error names the file).
    #[error(transparent)]
    Read(#[from] export::ExportError),
    /// A recording could not be read or written (the error names the file).
    #[error(transparent)]
    Recording(#[from] recording::RecordingError),
    /// The simulator refused a test (a model run).
    #[error(transparent)]
    Sim(#[from] datasets::sim::SimError),
}

impl ValidateError {
    pub(crate) fn io(path: &std::path::Path, action: &'static str, source: std::io::Error) -> ValidateError {
        ValidateError::Io { path: path.to_path_buf(), action, source }
    }
}

/// A result with a [`ValidateError`].
pub type Result<T, E = ValidateError> = std::result::Result<T, E>;
