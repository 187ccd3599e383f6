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
//! - **The end** ([`release`]): the valves released through themselves,
//!   the vent, and the check that every channel came down.

pub mod error;
pub mod faults;
pub mod logging;
mod record;
pub mod release;
pub mod replay;
pub mod staircase;
mod vent;

pub use error::{Error, Result};
