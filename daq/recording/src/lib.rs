//! Bellows recordings: what everyone reads and writes with, and nothing of
//! acquisition (no sockets, no CAN interfaces, no recorder threads).
//!
//! - [`Frame`], the one in-memory CAN frame;
//! - [`dbc`], DBC files and pure decoding; [`signals`], the decoder behind the
//!   decoded channels (range and sample-counter checks); [`counter`], sample counters;
//! - [`layout`], the recording layout in MCAP, typed (topics, events, the test-run
//!   metadata, the schemas); only this crate spells it out;
//! - `records`, the one sans-io parser of MCAP records (framing, chunks in every
//!   compression the spec names), under the summary reader, the chunk reader and the
//!   scanner; [`mcap_writer`], the MCAP writer;
//! - [`Recording`] (`index`): a recording opened by its summary or one walk;
//!   [`read`], selective parallel reads; [`scan`], the validating walk; [`write`](mod@write), the
//!   layout on top of the writer; [`rewrite`], `recover` and `decode`; [`amend`], a
//!   metadata record added to a closed file (`align --write`);
//! - [`series`], what reads produce; [`time`], time as Bellows keeps it; [`Shutdown`],
//!   the stop flag long work checks.

pub mod amend;
pub mod counter;
pub mod dbc;
pub mod error;
pub mod frame;
pub(crate) mod index;
pub mod j1939;
pub mod layout;
pub mod mcap_writer;
pub mod read;
pub(crate) mod records;
pub mod rewrite;
pub mod scan;
pub mod series;
pub mod shutdown;
pub mod signals;
pub mod time;
pub mod write;

pub use error::{RecordingError, Result, chain_text};
pub use frame::{BusId, Frame};
pub use index::{AttachmentInfo, Channel, FileInfo, IndexSource, Recording, info, info_of};
pub use shutdown::Shutdown;
