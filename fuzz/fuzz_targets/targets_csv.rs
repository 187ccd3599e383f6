//! Fuzz target: see [`rispa_fuzz::targets_csv`].
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| rispa_fuzz::targets_csv(bytes));
