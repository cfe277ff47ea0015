//! Bellows data acquisition: CAN sources (SocketCAN, socketcand, logs replayed), the
//! recorder daemon with its writer thread, monitor, live view and control API, and
//! the socketcand server the simulator and `gen --serve` speak through.
//!
//! What a recording is (the frame, DBC decoding, the MCAP layout, reading and writing
//! files) is the `recording` crate; log formats are `canlog`. Crates that only read
//! recordings depend on those, not on this one.

pub mod clock;
pub mod config;
pub mod control;
pub mod deliver;
pub(crate) mod direct;
pub mod error;
pub mod health;
pub mod import;
pub mod live;
pub mod monitor;
pub mod notify;
pub mod recorder;
pub mod retention;
pub(crate) mod socketcand_server;
pub mod source;
pub mod stall;
pub mod status;
pub(crate) mod writer;

pub use config::RecorderConfig;
pub use error::{DaqError, Result};
pub use recorder::{RunSummary, run};
pub use recording::{Frame, Recording, Shutdown};
