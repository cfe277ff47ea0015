//! Bellows data acquisition: CAN frame sources, the MCAP layout of a recording, the
//! recorder daemon and its control API, and reading recordings back.
//!
//! This crate is the only one that knows CAN and MCAP. Everything downstream
//! (identification, validation) gets plain series from here.

pub mod config;
pub mod control;
pub mod counter;
pub mod dbc;
pub mod direct;
pub mod error;
pub mod frame;
pub mod import;
pub mod layout;
pub mod live;
pub mod mcap_writer;
pub mod monitor;
pub mod recorder;
pub mod recording;
pub mod series;
pub mod shutdown;
pub mod signals;
pub mod socketcand_server;
pub mod source;
pub mod status;
pub mod writer;

pub use config::RecorderConfig;
pub use error::{DaqError, Result};
pub use frame::Frame;
pub use recorder::{RunSummary, run};
pub use recording::Recording;
pub use shutdown::Shutdown;
