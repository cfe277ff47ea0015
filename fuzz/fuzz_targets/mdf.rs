//! Whole MDF 4 files from memory: the block graph, data lists, compressed blocks and
//! the CAN bus-logging records.
#![no_main]
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let config = daq::source::mdf::MdfConfig { path: "fuzz.mf4".into(), bus: None, dbc: None };
    let _ = daq::source::mdf::read(&config, &data, &mut common::Sink::default(), &daq::Shutdown::new());
});
