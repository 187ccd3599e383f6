//! rispa's integration tests, one binary with a module per area.

// A test spells out its cases in full: the function-length lint is for the library.
#![allow(clippy::too_many_lines)]

mod arbitrary_inputs;
mod controllers;
mod inputs_outputs;
mod integrate;
mod lab;
mod mcap;
mod meaning;
mod pipeline;
mod recover_resync;
