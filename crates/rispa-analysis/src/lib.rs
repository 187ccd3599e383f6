//! Offline analysis of a rig's files: the calibration fit, the paper's
//! tables, and system identification. Nothing here touches a rig.
//!
//! - **Calibration** ([`calibration`]): the calibration file (the rig's
//!   identity, the staircase points, the fits of each SPA, pressure →
//!   occlusion, and of each sensor, counts → occlusion) and [`calibration::fit`],
//!   which makes one from staircase points measured on any rig.
//! - **Analysis** ([`analysis`]): a recording grouped by repeat, the paper's
//!   statistics per SPA (median and spread of the final occlusion, error,
//!   settling, tracking); [`final_error`] accumulates its median final
//!   error while a run is recorded, keeping a bounded window, not the run.
//! - **Identification** ([`identify`]): per SPA the static maps, the valve lag
//!   and the time constant fitted to recordings, with standard errors, and
//!   the parameter file that `generate --params` reads.

pub mod analysis;
pub mod calibration;
pub mod error;
pub mod final_error;
pub mod identify;

pub use error::{Error, Result};
