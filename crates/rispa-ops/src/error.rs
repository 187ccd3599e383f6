//! The crate's error type: every lower crate's error, as a step meets it,
//! plus what the steps themselves refuse.

/// `Result` with a step's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything a step can refuse (before it starts) or fail at.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A request that is not allowed as a whole (a combination of values).
    #[error("{0}")]
    Options(String),
    /// The model, a controller design or a simulation.
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
    /// A file of the trajectory format, or an input file.
    #[error(transparent)]
    Mcap(#[from] rispa_mcap::Error),
    /// The rig: its configuration, its buses and chips, its safety layer.
    #[error(transparent)]
    Hw(#[from] rispa_hw::Error),
    /// A calibration file, the tables, the identification.
    #[error(transparent)]
    Analysis(#[from] rispa_analysis::Error),
    /// An experiment on a rig.
    #[error(transparent)]
    Lab(#[from] rispa_lab::Error),
    /// The live view could not be served (its address is taken or bad).
    #[error(transparent)]
    Live(#[from] rispa_live::Error),
    /// A figure, the report or a layout.
    #[cfg(feature = "figures")]
    #[error(transparent)]
    Figures(#[from] rispa_figures::Error),
}
