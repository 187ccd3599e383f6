//! Fuzz target: see [`rispa_fuzz::mcap`].
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| rispa_fuzz::mcap(bytes));
