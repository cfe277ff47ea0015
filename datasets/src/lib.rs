//! Bellows datasets: reference traffic for tests, benchmarks and the demo.
//!
//! [`traffic`] generates deterministic CAN traffic whose every frame carries its bus,
//! its stream and a sequence number, so a recording of it can be checked frame for
//! frame: nothing lost, nothing duplicated, nothing reordered within a stream.

pub mod deliver;
pub mod samples;
pub mod sim;
pub mod traffic;
