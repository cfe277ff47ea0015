//! Bellows tables, in and out: the only crate that depends on polars (kept apart so
//! that polars, by far the slowest dependency to build, is in nobody else's build).
//!
//! - [`table`]: the one reader of tables (CSV and other text through the `csv` crate,
//!   Parquet through polars);
//! - [`input`]: the input of every analysis, a recording or a table;
//! - [`units`]: the units of columns and signals (brackets, name suffixes, DBC units)
//!   and their conversion to SI;
//! - [`rpc3`]: MTS RPC III time histories, read (as a table, or group by group) and
//!   written;
//! - this module: `bellows export`, the decoded channels of a recording as tables.
//!
//! One table per decoded message: a `time_s` column (seconds since the recording's
//! start) and one column per signal, named `signal [unit]`. A multiplexed signal that a
//! frame did not carry is null (an empty CSV cell), never 0. The absolute start goes
//! into `recording.json` beside the tables and, for Parquet, into each file's key-value
//! metadata (`bellows.start_ns`, `bellows.source`).
//!
//! Exports stream ([`Recording::stream_tables`](recording::Recording::stream_tables)):
//! rows are written as the chunks are read, so memory does not grow with the
//! recording (MAT, whose arrays state their length first, reads it twice).

use std::path::PathBuf;

#[cfg(feature = "polars")]
pub mod dataset;
pub mod input;
pub mod mat;
#[cfg(feature = "polars")]
mod mf4;
pub mod mts;
pub mod rpc3;
#[cfg(feature = "polars")]
mod rpc3_export;
pub mod table;
pub mod units;
#[cfg(feature = "polars")]
mod write;

#[cfg(feature = "polars")]
use polars::prelude::PolarsError;
#[cfg(feature = "polars")]
pub use write::{ExportReport, Format, Selection, TableReport, dataframe, export, to_dataframe};

/// Export errors: what, and which file.
#[derive(Debug, thiserror::Error)]
pub enum ExportError {
    /// Reading the recording failed.
    #[error(transparent)]
    Read(#[from] recording::RecordingError),
    /// A file could not be read or written.
    #[error("{path}: {action}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What was tried.
        action: &'static str,
        /// The OS error.
        source: std::io::Error,
    },
    /// polars could not write a table.
    #[cfg(feature = "polars")]
    #[error("{path}: cannot write the table: {source}")]
    Polars {
        /// The table.
        path: PathBuf,
        /// polars' error.
        source: PolarsError,
    },
    /// polars could not read a table.
    #[cfg(feature = "polars")]
    #[error("{path}: cannot read the table: {source}")]
    PolarsRead {
        /// The table.
        path: PathBuf,
        /// polars' error.
        source: PolarsError,
    },
    /// A text table is malformed (the message names the line and column).
    #[error("{path}: {message}")]
    Table {
        /// The table.
        path: PathBuf,
        /// What is wrong and where.
        message: String,
    },
    /// A window or choice that the input cannot give.
    #[error("{0}")]
    Selection(String),
    /// A signal, column or message that the input does not have (the message lists
    /// what it has).
    #[error("{0}")]
    NotFound(String),
}

/// A result with an [`ExportError`].
pub type Result<T, E = ExportError> = std::result::Result<T, E>;
