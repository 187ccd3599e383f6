//! Every user-level step of rispa as one typed request and one report.
//!
//! The front ends (the `rispa` CLI, the Python module) only build requests
//! from their arguments and show the reports; this crate resolves the files a
//! request names (parameters, calibrations, targets, rig configurations),
//! builds the provenance, and calls the library crate that owns the step.

pub mod analyze;
pub mod arrays;
pub mod calibrate;
pub mod context;
pub mod design;
pub mod error;
pub mod fields;
#[cfg(feature = "figures")]
pub mod figures;
pub mod generate;
pub mod identify;
pub mod info;
pub mod inputs;
pub mod recover;
pub mod replay;
pub mod rig;

pub use analyze::Analyze;
pub use calibrate::{Calibrate, CalibrateReport};
pub use context::{Context, Progress, Status, Step};
pub use design::Design;
pub use error::{Error, Result};
#[cfg(feature = "figures")]
pub use figures::{Layout, LayoutReport, Plot, Report};
pub use generate::{
    generate_file, generate_trajectory, Destination, Generate, GenerateInputs, GenerateReport,
    InitialOcclusion, ScenarioInput,
};
pub use identify::Identify;
pub use info::Info;
pub use recover::Recover;
pub use replay::{Replay, ReplayReport};
pub use rig::{RigBus, RigCheck, RigPrepare, RigTemplate};
pub use rispa_mcap::TrajectoryFile;
