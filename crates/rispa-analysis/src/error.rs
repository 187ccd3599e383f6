//! The crate's error type: what can go wrong when a rig's files are read,
//! fitted and summarised.

/// `Result` with the analysis' [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything the analysis of rig files can refuse or fail at.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option that is not allowed (a window, a plateau length, …).
    #[error("{0}")]
    Options(String),
    /// A recording or trajectory without what the analysis needs.
    #[error("{0}")]
    Trajectory(String),
    /// A calibration that cannot be used: another rig, a bad file, a failed fit.
    #[error("{0}")]
    Calibration(String),
    /// Recordings from which no model can be identified, or a fit that failed.
    #[error("identify: {0}")]
    Identify(String),
    /// A file that could not be read or written.
    #[error(transparent)]
    Io(#[from] rispa_core::error::FileError),
    /// A recording could not be read or written.
    #[error(transparent)]
    Mcap(#[from] rispa_mcap::Error),
    /// The model failed.
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
}
