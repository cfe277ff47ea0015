//! MTS RPC III time histories from memory: the header's counts and sizes are the
//! file's words, checked against the bytes there are before anything is allocated.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = export::rpc3::Header::read_all(data);
});
