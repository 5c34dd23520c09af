//! The PLY reader on arbitrary bytes: it may return an error, never panic, and never hold
//! more points than the bytes can encode.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    if let Ok(c) = omav_perception::read_ply::<f64>(data) {
        assert!(c.len() <= data.len());
    }
});
