//! The validating MCAP walk that `recover`, `decode`, `info --verify` and the index of
//! a file without summary share, over a whole (possibly damaged) file in memory.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut records = 0u64;
    let _ = daq::recording::scan::scan(data, &mut |_| {
        records += 1;
        Ok(())
    });
});
