//! Fuzz target: see [`rispa_fuzz::params_toml`].
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| rispa_fuzz::params_toml(bytes));
