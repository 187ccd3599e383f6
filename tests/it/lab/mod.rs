//! Experiments on rigs (rispa-lab) and the analysis of their recordings
//! (rispa-analysis), end to end on the mock rig and the simulated bus.

mod controllers;
mod coverage;
mod faults;
mod identify;
pub mod replay;
mod sim_rig;
mod slow_valve;
mod stop_paths;
