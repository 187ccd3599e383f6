//! Experiments on a rig: a trajectory replayed (open or closed loop),
//! repeated and recorded, and the calibration staircase.
//!
//! Every experiment runs on a [`rispa_hw::SafeRig`], so every way out vents
//! the valves, and records everything it did — rest and settling included —
//! into one MCAP file, with fault detection on the valves and sensors.
//!
//! - **Replay** ([`replay`]): on absolute deadlines ([`rispa_hw::pacing`]),
//!   open loop (the recorded pressures) or closed loop
//!   ([`rispa_core::closed_loop`] on the calibrated sensors).
//! - **Staircase** ([`staircase`]): the paper's −80 → 140 kPa steps, sampled,
//!   then fitted by [`rispa_analysis::calibration::fit`].
//! - **Faults** ([`faults`]): the valve and consistency monitors.

// Checks are written `!(x > 0.0)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod error;
pub mod faults;
mod record;
pub mod replay;
pub mod staircase;

pub use error::{Error, Result};
