//! The socketcand ASCII protocol: bytes from the network, split into `< ... >`
//! messages (in pieces, as TCP delivers them) and parsed. The recorder's fast path
//! (`parse_raw`) must agree with the general parser on every message.
#![no_main]
use daq::source::socketcand::{Framer, parse_message, parse_raw};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut framer = Framer::default();
    for piece in data.chunks(7) {
        framer.push(piece);
        loop {
            match framer.next_raw() {
                Ok(Some(raw)) => {
                    let fast = parse_raw(raw);
                    match std::str::from_utf8(raw) {
                        Ok(text) => assert_eq!(fast, parse_message(text.trim()), "{text:?}"),
                        // The fast path takes only ASCII, so this is the general error.
                        Err(_) => assert_eq!(fast, Err("message is not ASCII".to_string())),
                    }
                }
                Ok(None) | Err(_) => break,
            }
        }
    }
});
