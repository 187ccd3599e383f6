//! The crate's error type: what an experiment on a rig can refuse or fail at.

/// `Result` with an experiment's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything a replay or a staircase can refuse (before any valve moves)
/// or fail at.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A run option that is not allowed (e.g. real time from a caller that cannot pace it).
    #[error("{0}")]
    Options(String),
    /// A trajectory that cannot be replayed on this rig (checked before any valve moves).
    #[error("{0}")]
    Trajectory(String),
    /// A calibration that does not fit this rig or this run.
    #[error("{0}")]
    Calibration(String),
    /// The rig faulted during a run (a valve, a sensor, the hardware); it was vented.
    #[error("{message}")]
    RigFault {
        /// What was seen, and what was done.
        message: String,
    },
    /// The check after a vent found a channel still holding pressure, or
    /// could not read the feedback ([`crate::vent::VentCheck::failure`]
    /// is the message). Whatever else ended the run, this comes first.
    #[error("{message}{}", kept_in(.recording.as_deref()))]
    VentFailed {
        /// The failure line and what ended the run.
        message: String,
        /// What the check found.
        check: Box<crate::vent::VentCheck>,
        /// Where the run's recording is, if it was finished.
        recording: Option<std::path::PathBuf>,
    },
    /// A recording that could not be finished; what was recorded is in the temporary.
    #[error("{cause}; what was recorded is in {}: `rispa recover {} -o FIXED.mcap` restores it", partial.display(), partial.display())]
    Unfinished {
        /// Why the file could not be finished.
        cause: String,
        /// The temporary that holds the recording.
        partial: std::path::PathBuf,
    },
    /// The rig refused or failed: its configuration, a bus or chip, the safety layer.
    #[error(transparent)]
    Hw(#[from] rispa_hw::Error),
    /// A calibration file or the analysis of the recording.
    #[error(transparent)]
    Analysis(#[from] rispa_analysis::Error),
    /// The trajectory could not be read, or the recording written.
    #[error(transparent)]
    Mcap(#[from] rispa_mcap::Error),
    /// The controller design or the model of the run failed.
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
}

/// `; the recording is in PATH`, or nothing.
fn kept_in(recording: Option<&std::path::Path>) -> String {
    recording
        .map(|p| format!("; the recording is in {}", p.display()))
        .unwrap_or_default()
}

impl Error {
    /// Whether the error is the rig's hardware failing (see
    /// [`rispa_hw::Error::is_rig_fault`]).
    pub fn is_rig_fault(&self) -> bool {
        matches!(self, Self::Hw(e) if e.is_rig_fault())
    }
}
