//! rispa's integration tests, one binary with a module per area.

mod arbitrary_inputs;
mod controllers;
mod integrate;
mod lab;
mod mcap;
mod pipeline;
