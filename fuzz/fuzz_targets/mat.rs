//! MATLAB MAT-files (v5 to v7, zlib-compressed variables too) from memory: every tag,
//! length and dimension is the file's word, checked against the bytes there are.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = export::mat::parse("fuzz.mat".as_ref(), data);
});
