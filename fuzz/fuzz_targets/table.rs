//! The one table reader (`export::table`), on text: the first byte picks the
//! delimiter, the header line and the lines skipped after it, as a validation config's
//! column mapping would; the rest is the file. A table read is also taken apart as an
//! analysis would: each header's unit parsed, each column converted. The same text
//! goes through the MTS 793 / TestSuite export reader (`export::mts`).
#![no_main]
use export::table::{Delimiter, Table, TextOptions};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&pick, rest)) = data.split_first() else { return };
    let delimiter = match pick & 3 {
        0 => Delimiter::Auto,
        1 => Delimiter::Char(b','),
        2 => Delimiter::Char(b';'),
        _ => Delimiter::Whitespace,
    };
    let options = TextOptions {
        delimiter,
        header_line: usize::from((pick >> 2) & 3),
        skip_after_header: usize::from(pick >> 6),
    };
    let text = String::from_utf8_lossy(rest);
    if export::mts::sniff(&text) {
        let _ = export::mts::parse("Specimen.dat".as_ref(), &text);
    }
    let Ok(t) = Table::parse("fuzz.csv".as_ref(), &text, &options) else { return };
    for h in &t.headers {
        let _ = export::units::header(h);
    }
    // As an analysis input: its time_s and every column read as signals.
    if let Ok(input) = export::input::Source::Memory(std::sync::Arc::new(t)).open() {
        let names = input.signal_names();
        let names: Vec<&str> = names.iter().map(String::as_str).collect();
        let _ = input.read(&names, &Default::default());
    }
});
