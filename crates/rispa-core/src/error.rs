//! The error type of `rispa-core`.

/// Everything that can go wrong in the core: bad input or a numerical failure.
///
/// Variants carry the numbers the caller needs to act on them. The `Display`
/// text is one line that says what was wrong and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A matrix or vector had the wrong size.
    #[error("{what}: expected {expected}, got {got}")]
    DimensionMismatch {
        what: String,
        expected: String,
        got: String,
    },
    /// A number was NaN or infinite.
    #[error("{what} must be finite, got {}", compact(*value))]
    NotFinite { what: String, value: f64 },
    /// A parameter was outside its allowed range.
    #[error("{name} = {} is not allowed: {allowed}", compact(*value))]
    InvalidParameter {
        name: String,
        value: f64,
        allowed: String,
    },
    /// The input weight R (or the whole weight [[Q, S], [Sᵀ, R]]) is not positive definite.
    #[error("{what} must be symmetric positive definite (smallest eigenvalue {min_eigenvalue:e})")]
    NotPositiveDefinite { what: String, min_eigenvalue: f64 },
    /// A weight that must be symmetric positive semidefinite is not.
    #[error(
        "{what} must be symmetric positive semidefinite (smallest eigenvalue {min_eigenvalue:e})"
    )]
    NotPositiveSemidefinite { what: String, min_eigenvalue: f64 },
    /// A matrix that must be invertible is singular or numerically so (E of a
    /// descriptor system, R of a CARE).
    #[error("{what} must be nonsingular (reciprocal condition number {reciprocal_condition:e})")]
    Singular {
        what: String,
        reciprocal_condition: f64,
    },
    /// A matrix that must be symmetric is not.
    #[error("{what} must be symmetric (relative asymmetry {asymmetry:e})")]
    NotSymmetric { what: String, asymmetry: f64 },
    /// (A, B) has an unstable (or marginal) mode that no input reaches.
    #[error("(A, B) is not stabilizable: the mode at {eigenvalue_re:+e}{eigenvalue_im:+e}i cannot be moved by B")]
    NotStabilizable {
        eigenvalue_re: f64,
        eigenvalue_im: f64,
    },
    /// (Q, A) has an unobservable mode on the stability boundary, so no stabilizing X exists.
    #[error("(Q, A) is not detectable: the mode at {eigenvalue_re:+e}{eigenvalue_im:+e}i is not seen by Q")]
    NotDetectable {
        eigenvalue_re: f64,
        eigenvalue_im: f64,
    },
    /// The Hamiltonian (or symplectic) matrix has eigenvalues on, or too close to,
    /// the imaginary axis (unit circle), so the stable subspace is not well defined.
    #[error("the Hamiltonian has eigenvalues within {distance:e} of the stability boundary (tolerance {tolerance:e}); no stabilizing solution")]
    EigenvaluesOnBoundary { distance: f64, tolerance: f64 },
    /// The basis of the stable invariant subspace is too ill-conditioned to solve for X.
    #[error("the stable-subspace basis is ill-conditioned (condition number {condition:e}); the Riccati solution would be inaccurate")]
    IllConditioned { condition: f64 },
    /// A computed result's a-posteriori error estimate exceeds what the
    /// method promises: the method cannot resolve this problem.
    #[error("{what}: estimated relative error {estimate:e} exceeds {tolerance:e}; {remedy}")]
    Inaccurate {
        what: String,
        estimate: f64,
        tolerance: f64,
        remedy: String,
    },
    /// An iteration did not converge.
    #[error(
        "{method} did not converge after {iterations} iterations (last change {last_change:e})"
    )]
    NoConvergence {
        method: String,
        iterations: usize,
        last_change: f64,
    },
    /// A solution was computed but failed its own check.
    #[error("{what} failed its check: relative residual {residual:e} exceeds {tolerance:e}")]
    ResidualTooLarge {
        what: String,
        residual: f64,
        tolerance: f64,
    },
    /// The closed loop of a computed gain is not stable.
    #[error("the closed loop is not stable: spectral abscissa {spectral_abscissa:+e}")]
    UnstableClosedLoop { spectral_abscissa: f64 },
    /// A Sylvester or Lyapunov equation is singular (λᵢ(A) + λⱼ(B) ≈ 0, or λᵢλⱼ ≈ 1).
    #[error("the {what} equation is singular or nearly so (separation {separation:e})")]
    SingularEquation { what: String, separation: f64 },
    /// An explicit integrator step is outside its stability region.
    #[error("integration step {step_secs:e} s exceeds the RK4 stability limit {limit_secs:e} s for the fastest mode ({fastest_rate_per_sec:e} 1/s)")]
    StepTooLarge {
        step_secs: f64,
        limit_secs: f64,
        fastest_rate_per_sec: f64,
    },
    /// Integration produced a non-finite state.
    #[error("integration diverged at t = {time_secs} s")]
    Diverged { time_secs: f64 },
    /// A text input (e.g. a TOML parameter file) does not parse.
    #[error("{}{message}", line.map(|l| format!("line {l}: ")).unwrap_or_default())]
    Parse {
        line: Option<usize>,
        message: String,
    },
    /// A scenario or target table was malformed.
    #[error("{0}")]
    InvalidScenario(String),
    /// A controller that does not exist or does not fit the request (the
    /// message says which and what is allowed).
    #[error("{0}")]
    InvalidController(String),
}

/// `Result` with the core's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    /// Whether the error is about the caller's input (a bad value, shape or
    /// text) rather than a numerical failure on well-formed input.
    ///
    /// The front ends use it to choose the exception or exit path: Python
    /// raises `InvalidInputError` for these and `SolverError` for the rest.
    pub fn is_input(&self) -> bool {
        match self {
            Error::DimensionMismatch { .. }
            | Error::NotFinite { .. }
            | Error::InvalidParameter { .. }
            | Error::NotPositiveDefinite { .. }
            | Error::NotPositiveSemidefinite { .. }
            | Error::NotSymmetric { .. }
            | Error::Singular { .. }
            | Error::StepTooLarge { .. }
            | Error::Parse { .. }
            | Error::InvalidScenario(_)
            | Error::InvalidController(_) => true,
            Error::NotStabilizable { .. }
            | Error::NotDetectable { .. }
            | Error::EigenvaluesOnBoundary { .. }
            | Error::IllConditioned { .. }
            | Error::Inaccurate { .. }
            | Error::NoConvergence { .. }
            | Error::ResidualTooLarge { .. }
            | Error::UnstableClosedLoop { .. }
            | Error::SingularEquation { .. }
            | Error::Diverged { .. } => false,
        }
    }

    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(name: impl Into<String>, value: f64, allowed: impl Into<String>) -> Self {
        Error::InvalidParameter {
            name: name.into(),
            value,
            allowed: allowed.into(),
        }
    }

    /// Shorthand for [`Error::DimensionMismatch`].
    pub fn dimension(
        what: impl Into<String>,
        expected: impl std::fmt::Display,
        got: impl std::fmt::Display,
    ) -> Self {
        Error::DimensionMismatch {
            what: what.into(),
            expected: expected.to_string(),
            got: got.to_string(),
        }
    }
}

/// Checks that a number is finite.
pub fn ensure_finite(what: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::NotFinite {
            what: what.to_string(),
            value,
        })
    }
}

/// A file that could not be read or written: the path and what the operating
/// system said, as one line (`calib.json: No such file or directory`).
///
/// The crates that read and write files wrap it in their `Io` variant.
///
/// # Examples
///
/// ```
/// use rispa_core::error::FileError;
///
/// let source = std::io::Error::from(std::io::ErrorKind::NotFound);
/// let error = FileError::new("calib.json", source);
/// assert_eq!(error.to_string(), "calib.json: entity not found");
/// ```
#[derive(Debug, thiserror::Error)]
#[error("{}: {}", path.display(), os_text(source))]
pub struct FileError {
    /// The file.
    pub path: std::path::PathBuf,
    /// What the operating system said.
    pub source: std::io::Error,
}

impl FileError {
    /// The error of `source` on `path`.
    pub fn new(path: impl Into<std::path::PathBuf>, source: std::io::Error) -> Self {
        Self {
            path: path.into(),
            source,
        }
    }
}

/// A number as a message shows it: as Rust prints it while that is short
/// (`0.5`, `-12`, `5000`, `250000`), in scientific notation from a million up
/// and below 1e-4 (`1e9`, `1e308` rather than 309 digits, `1e-308`).
///
/// # Examples
///
/// ```
/// use rispa_core::error::compact;
///
/// assert_eq!(compact(0.5), "0.5");
/// assert_eq!(compact(250_000.0), "250000");
/// assert_eq!(compact(1e9), "1e9");
/// assert_eq!(compact(1e308), "1e308");
/// assert_eq!(compact(-1e-308), "-1e-308");
/// assert_eq!(compact(f64::NAN), "NaN");
/// ```
pub fn compact(value: f64) -> String {
    let magnitude = value.abs();
    if value.is_finite() && magnitude != 0.0 && !(1e-4..1e6).contains(&magnitude) {
        format!("{value:e}")
    } else {
        format!("{value}")
    }
}

/// The operating system's text of an I/O error without its " (os error N)"
/// suffix, for the messages of the crates that read and write files.
pub fn os_text(error: &std::io::Error) -> String {
    let text = error.to_string();
    match text.rfind(" (os error ") {
        Some(at) => text[..at].to_string(),
        None => text,
    }
}
