//! The crate's error type: what a figure, the report or a layout can refuse or fail at.

/// `Result` with the drawing's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything drawing can refuse (before anything is written) or fail at.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// An option that is not allowed (a size, a scale, a kind for this file).
    #[error("{0}")]
    Options(String),
    /// A file that has no data for the figure asked for (nothing is written).
    #[error("{}: no {kind} figure: {why}", path.display())]
    NoFigureData {
        /// The file.
        path: std::path::PathBuf,
        /// The figure kind asked for.
        kind: &'static str,
        /// What the file lacks.
        why: String,
    },
    /// An output name a figure, report or layout cannot be written to (nothing is written).
    #[error("-o {}: {why}", path.display())]
    FigureOutput {
        /// The output asked for.
        path: std::path::PathBuf,
        /// What is wrong and what is allowed.
        why: String,
    },
    /// A figure that cannot be drawn (a drawing failure).
    #[error("{0}")]
    Figure(String),
    /// A file or directory that could not be read or written.
    #[error(transparent)]
    Io(#[from] rispa_core::error::FileError),
    /// A calibration or recording that cannot be analysed.
    #[error(transparent)]
    Analysis(#[from] rispa_analysis::Error),
    /// A file could not be read or written.
    #[error(transparent)]
    Mcap(#[from] rispa_mcap::Error),
    /// The model failed.
    #[error(transparent)]
    Core(#[from] rispa_core::Error),
}
