//! Frame sources. Each source is one self-contained module with its config, its
//! construction and its tests; they share only the push interface below.
//!
//! # Push model
//! A source owns its reading loop. [`Source::run`] reads until the input is exhausted,
//! shutdown is requested, or the input fails, and pushes every frame into an
//! [`Output`] as soon as it has it. The source never waits for the writer: the output
//! decides what back-pressure means (file sources wait, live sources count drops), so
//! a source stays a plain loop over its input with no knowledge of threads or files.
//!
//! A source that fails returns an error saying why (interface down, connection refused,
//! parse error at line N). Whether and when to retry is the recorder's decision, not the
//! source's: `run` is simply called again, and reopens its input.

pub mod log;
pub mod socketcan;
pub mod socketcand;

use crate::error::Result;
#[cfg(test)]
use recording::frame::Frame;
use recording::shutdown::Shutdown;

pub use canlog::End;
// The text fields of the socketcand protocol are those of the text logs.
pub(crate) use canlog::{hex_pairs, hex_val, next_field, parse_decimal_ns, parse_hex_u32};
pub use recording::frame::BusId;
pub use recording::layout::signals::Clock;
pub use recording::time::now_ns;

/// What a source pushes into: a log reader's [`canlog::Sink`], and the kernel's loss
/// counts a live bus has.
pub trait Output: canlog::Sink {
    /// `count` more frames were lost before they reached us (the kernel's socket
    /// receive-queue overflow counter).
    fn lost_upstream(&mut self, bus: BusId, count: u64);
}

/// A CAN input.
pub trait Source: Send {
    /// How the source is named in logs, events and status (`candump:rig.log`).
    fn describe(&self) -> String;
    /// Live sources lose frames when not read in time; file sources do not.
    fn is_live(&self) -> bool;
    /// The clock its frames are stamped from, for the frames channel's metadata.
    fn clock(&self) -> Clock;
    /// A file source paced in real time (standing in for a live bus).
    fn is_paced(&self) -> bool {
        false
    }
    /// Read and push frames until the input ends, fails or shutdown is requested.
    fn run(&mut self, out: &mut dyn Output, shutdown: &Shutdown) -> Result<End>;
}

/// Picks from lists of test pieces: a seeded xorshift, so a failing case repeats.
#[cfg(test)]
pub(crate) struct Pick(pub u64);

#[cfg(test)]
impl Pick {
    /// The next pick below `n`.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        let x = &mut self.0;
        *x ^= *x << 13;
        *x ^= *x >> 7;
        *x ^= *x << 17;
        (*x % n as u64) as usize
    }
}

/// An [`Output`] that keeps everything, for source unit tests.
#[cfg(test)]
#[derive(Debug, Default)]
pub(crate) struct Collect {
    pub buses: Vec<String>,
    pub frames: Vec<(BusId, Frame)>,
    pub lost: u64,
    pub events: Vec<(String, String)>,
}

#[cfg(test)]
impl canlog::Sink for Collect {
    fn open_bus(&mut self, name: &str) -> BusId {
        match self.buses.iter().position(|b| b == name) {
            Some(i) => i as BusId,
            None => {
                self.buses.push(name.into());
                (self.buses.len() - 1) as BusId
            }
        }
    }
    fn frame(&mut self, bus: BusId, frame: &Frame) {
        self.frames.push((bus, *frame));
    }
    fn event(&mut self, kind: recording::layout::EventKind, _bus: Option<BusId>, text: &str, _count: u64) {
        self.events.push((kind.as_str().into(), text.into()));
    }
    fn flush(&mut self) {}
}

#[cfg(test)]
impl Output for Collect {
    fn lost_upstream(&mut self, _bus: BusId, count: u64) {
        self.lost += count;
    }
}
