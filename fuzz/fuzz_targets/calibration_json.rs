//! Fuzz target: see [`rispa_fuzz::calibration_json`].
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| rispa_fuzz::calibration_json(bytes));
