//! Facade over the rispa workspace: re-exports the crates so that the top-level
//! `tests/` and `benches/` targets can reach every part of the toolkit.
pub use rispa_analysis as analysis;
pub use rispa_core as core;
pub use rispa_figures as figures;
pub use rispa_hw as hw;
pub use rispa_lab as lab;
pub use rispa_mcap as mcap;
pub use rispa_ops as ops;
