//! Fuzz target: see [`rispa_fuzz::rig_toml`].
#![no_main]

libfuzzer_sys::fuzz_target!(|bytes: &[u8]| rispa_fuzz::rig_toml(bytes));
