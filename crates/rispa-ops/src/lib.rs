//! Every user-level step of rispa as one typed request and one report.
//!
//! The front ends (the `rispa` CLI, the Python module) only build requests
//! from their arguments and show the reports; this crate resolves the files a
//! request names (parameters, calibrations, targets, rig configurations),
//! builds the provenance, and calls the library crate that owns the step.

// Checks are written `!(x > 0.0)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod arrays;
pub mod generate;
pub mod info;

pub use generate::{generate_file, generate_trajectory, GenerateInputs, GenerateReport};
pub use rispa_mcap::TrajectoryFile;
