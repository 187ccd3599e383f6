//! rispa's integration tests, one binary with a module per area.

mod arbitrary_inputs;
mod controllers;
mod integrate;
mod mcap;
mod pipeline;
mod riccati;
mod riccati_finite;
mod riccati_general;
mod riccati_reference;
mod riccati_structure;
mod support;
