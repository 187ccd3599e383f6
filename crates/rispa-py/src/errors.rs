//! The Python exceptions of rispa and the mapping from the Rust errors.
//!
//! The hierarchy (all importable from `rispa`):
//!
//! ```text
//! RispaError(Exception)
//! ├── InvalidInputError(RispaError, ValueError)      bad shape, bad value, bad parameter
//! │   └── InvalidFileError(InvalidInputError)        not an MCAP file, not a rispa file, truncated
//! ├── SolverError(RispaError, numpy.linalg.LinAlgError)  no stabilizing solution, no convergence
//! └── FileError(RispaError, OSError, ValueError)     the operating system refused a file
//!     └── MissingFileError(FileError, FileNotFoundError)
//! ```
//!
//! `SolverError` derives from NumPy's `LinAlgError` (itself a `ValueError`) so
//! that code written for `scipy.linalg.solve_continuous_are` keeps catching
//! the same failures. Exceptions with two bases cannot be made by
//! `create_exception!`, so each class is built once by calling `type(...)`.

use std::any::Any;

use pyo3::exceptions::{PyException, PyFileNotFoundError, PyOSError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyTuple, PyType};

/// The module the classes claim to live in (their public home).
const MODULE: &str = "rispa";

/// One lazily built exception class.
struct ExceptionClass {
    cell: PyOnceLock<Py<PyType>>,
    name: &'static str,
    doc: &'static str,
}

impl ExceptionClass {
    const fn new(name: &'static str, doc: &'static str) -> Self {
        ExceptionClass {
            cell: PyOnceLock::new(),
            name,
            doc,
        }
    }

    fn get<'py>(
        &self,
        py: Python<'py>,
        bases: impl FnOnce(Python<'py>) -> PyResult<Vec<Bound<'py, PyType>>>,
    ) -> PyResult<Bound<'py, PyType>> {
        self.cell
            .get_or_try_init(py, || {
                let namespace = PyDict::new(py);
                namespace.set_item("__module__", MODULE)?;
                namespace.set_item("__doc__", self.doc)?;
                let bases = PyTuple::new(py, bases(py)?)?;
                let class = py
                    .get_type::<PyType>()
                    .call1((self.name, bases, namespace))?
                    .downcast_into::<PyType>()?;
                Ok::<_, PyErr>(class.unbind())
            })
            .map(|class| class.bind(py).clone())
    }
}

static RISPA_ERROR: ExceptionClass =
    ExceptionClass::new("RispaError", "Base class of every error rispa raises.");
static INVALID_INPUT_ERROR: ExceptionClass = ExceptionClass::new(
    "InvalidInputError",
    "An argument had the wrong shape, type or value; the message names it.\n\n\
     Also a ``ValueError``.",
);
static INVALID_FILE_ERROR: ExceptionClass = ExceptionClass::new(
    "InvalidFileError",
    "A file could be opened but is not a usable rispa trajectory (not MCAP, \
     foreign topics, truncated or corrupt).\n\nAlso a ``ValueError``.",
);
static SOLVER_ERROR: ExceptionClass = ExceptionClass::new(
    "SolverError",
    "A numerical method failed: no stabilizing Riccati solution (not \
     stabilizable, not detectable, eigenvalues on the imaginary axis), an \
     ill-conditioned basis, no convergence, an unstable closed loop or a \
     diverging simulation.\n\nAlso a ``numpy.linalg.LinAlgError`` (and so a \
     ``ValueError``), the class SciPy's Riccati solvers raise.",
);
static FILE_ERROR: ExceptionClass = ExceptionClass::new(
    "FileError",
    "The operating system refused to open, read or write a file.\n\n\
     Also an ``OSError`` (``errno``, ``strerror`` and ``filename`` are set) \
     and a ``ValueError``.",
);
static MISSING_FILE_ERROR: ExceptionClass = ExceptionClass::new(
    "MissingFileError",
    "A file (or the directory it should be written in) does not exist.\n\n\
     Also a ``FileNotFoundError`` and a ``ValueError``.",
);

/// `rispa.RispaError`.
pub fn rispa_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    RISPA_ERROR.get(py, |py| Ok(vec![py.get_type::<PyException>()]))
}

/// `rispa.InvalidInputError`.
pub fn invalid_input_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    INVALID_INPUT_ERROR.get(py, |py| {
        Ok(vec![rispa_error(py)?, py.get_type::<PyValueError>()])
    })
}

/// `rispa.InvalidFileError`.
pub fn invalid_file_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    INVALID_FILE_ERROR.get(py, |py| Ok(vec![invalid_input_error(py)?]))
}

/// `rispa.SolverError`.
pub fn solver_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    SOLVER_ERROR.get(py, |py| {
        let lin_alg_error = py
            .import("numpy.linalg")?
            .getattr("LinAlgError")?
            .downcast_into::<PyType>()?;
        Ok(vec![rispa_error(py)?, lin_alg_error])
    })
}

/// `rispa.FileError`.
pub fn file_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    FILE_ERROR.get(py, |py| {
        Ok(vec![
            rispa_error(py)?,
            py.get_type::<PyOSError>(),
            py.get_type::<PyValueError>(),
        ])
    })
}

/// `rispa.MissingFileError`.
pub fn missing_file_error(py: Python<'_>) -> PyResult<Bound<'_, PyType>> {
    MISSING_FILE_ERROR.get(py, |py| {
        Ok(vec![file_error(py)?, py.get_type::<PyFileNotFoundError>()])
    })
}

/// Adds every exception class to the module.
pub fn register(module: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = module.py();
    module.add("RispaError", rispa_error(py)?)?;
    module.add("InvalidInputError", invalid_input_error(py)?)?;
    module.add("InvalidFileError", invalid_file_error(py)?)?;
    module.add("SolverError", solver_error(py)?)?;
    module.add("FileError", file_error(py)?)?;
    module.add("MissingFileError", missing_file_error(py)?)?;
    Ok(())
}

/// Everything the bindings can fail with, turned into the right Python
/// exception at the boundary (`From<Error> for PyErr`).
#[derive(Debug)]
pub enum Error {
    /// An error of the core (model, solvers, scenarios).
    Core(rispa_core::Error),
    /// An error of the file format.
    Mcap(rispa_mcap::Error),
    /// An error of the rig layer (the mock rig, its twin).
    Hw(rispa_hw::Error),
    /// An error of the offline analysis (calibration files, tables, identification).
    Analysis(Box<rispa_analysis::Error>),
    /// An error of an experiment on a rig (replay, the staircase).
    Lab(Box<rispa_lab::Error>),
    /// An error of a step (what it refused, or a lower crate's error).
    Ops(Box<rispa_ops::Error>),
    /// A bad argument found by the bindings themselves; the text names it.
    Input(String),
    /// A file that the bindings could not open.
    Io {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// A Rust panic, caught before it reached Python (a bug in rispa).
    Internal(String),
    /// A Python exception raised while talking to Python; passed on as it is.
    Python(PyErr),
}

/// `Result` with the bindings' [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl From<rispa_core::Error> for Error {
    fn from(error: rispa_core::Error) -> Self {
        Error::Core(error)
    }
}

impl From<rispa_mcap::Error> for Error {
    fn from(error: rispa_mcap::Error) -> Self {
        Error::Mcap(error)
    }
}

impl From<rispa_hw::Error> for Error {
    fn from(error: rispa_hw::Error) -> Self {
        Error::Hw(error)
    }
}

impl From<rispa_analysis::Error> for Error {
    fn from(error: rispa_analysis::Error) -> Self {
        Error::Analysis(Box::new(error))
    }
}

impl From<rispa_lab::Error> for Error {
    fn from(error: rispa_lab::Error) -> Self {
        Error::Lab(Box::new(error))
    }
}

impl From<rispa_ops::Error> for Error {
    fn from(error: rispa_ops::Error) -> Self {
        use rispa_ops::Error as E;
        match error {
            E::Core(e) => Error::Core(e),
            E::Mcap(e) => Error::Mcap(e),
            E::Hw(e) => Error::Hw(e),
            E::Analysis(e) => Error::Analysis(Box::new(e)),
            E::Lab(e) => Error::Lab(Box::new(e)),
            other => Error::Ops(Box::new(other)),
        }
    }
}

impl From<PyErr> for Error {
    fn from(error: PyErr) -> Self {
        Error::Python(error)
    }
}

/// Shorthand for [`Error::Input`].
pub fn input(message: impl Into<String>) -> Error {
    Error::Input(message.into())
}

/// The exception for an I/O error on `path`, with errno, text and file name.
fn io_exception(py: Python<'_>, path: &std::path::Path, source: &std::io::Error) -> PyErr {
    let class = if source.kind() == std::io::ErrorKind::NotFound {
        missing_file_error(py)
    } else {
        file_error(py)
    };
    match class {
        Ok(class) => {
            let errno = source.raw_os_error().unwrap_or(0);
            let text = rispa_core::error::os_text(source);
            PyErr::from_type(class, (errno, text, path.display().to_string()))
        }
        Err(err) => err,
    }
}

fn raise(class: PyResult<Bound<'_, PyType>>, message: String) -> PyErr {
    match class {
        Ok(class) => PyErr::from_type(class, keywords(&message)),
        Err(err) => err,
    }
}

/// The library's field names (`` `repeats` ``) in a message as this front
/// end's keyword arguments (`repeats = 0 is not allowed`).
fn keywords(message: &str) -> String {
    rispa_ops::fields::render(message, keyword, " = ")
}

/// The keyword argument that sets a request's field.
fn keyword(field: &str) -> String {
    match field {
        "output" => "output_path",
        "trajectory" => "trajectory_path",
        "rig_config" => "config",
        "fault" => "faults",
        other => other,
    }
    .to_string()
}

impl From<Error> for PyErr {
    fn from(error: Error) -> PyErr {
        Python::attach(|py| match error {
            Error::Core(error) => {
                let class = if error.is_input() {
                    invalid_input_error(py)
                } else {
                    solver_error(py)
                };
                raise(class, error.to_string())
            }
            Error::Mcap(error) => mcap_exception(py, error),
            Error::Hw(error) => hw_exception(py, error),
            Error::Analysis(error) => analysis_exception(py, *error),
            Error::Lab(error) => lab_exception(py, *error),
            Error::Ops(error) => raise(invalid_input_error(py), error.to_string()),
            Error::Input(message) => raise(invalid_input_error(py), message),
            Error::Io { path, source } => io_exception(py, &path, &source),
            Error::Internal(message) => raise(
                rispa_error(py),
                format!("internal error (a bug in rispa, please report it): {message}"),
            ),
            Error::Python(err) => err,
        })
    }
}

fn mcap_exception(py: Python<'_>, error: rispa_mcap::Error) -> PyErr {
    use rispa_mcap::Error as E;
    match &error {
        E::Io { path, source } => io_exception(py, path, source),
        E::Core(core) => PyErr::from(Error::Core(core.clone())),
        E::Mcap { .. }
        | E::Json { .. }
        | E::NotRispa { .. }
        | E::Truncated { .. }
        | E::Oversized { .. }
        | E::Unrecoverable { .. } => raise(invalid_file_error(py), error.to_string()),
        E::Serialize { .. } => raise(rispa_error(py), error.to_string()),
        _ => raise(invalid_input_error(py), error.to_string()),
    }
}

fn hw_exception(py: Python<'_>, error: rispa_hw::Error) -> PyErr {
    use rispa_hw::Error as E;
    match error {
        E::Core(error) => PyErr::from(Error::Core(error)),
        E::Io(file) => io_exception(py, &file.path, &file.source),
        E::Options { .. }
        | E::InvalidSetting { .. }
        | E::Config { .. }
        | E::Twin { .. }
        | E::OutOfRange { .. }
        | E::DimensionMismatch { .. } => raise(invalid_input_error(py), error.to_string()),
        other => raise(rispa_error(py), other.to_string()),
    }
}

fn analysis_exception(py: Python<'_>, error: rispa_analysis::Error) -> PyErr {
    use rispa_analysis::Error as E;
    match error {
        E::Mcap(error) => mcap_exception(py, error),
        E::Core(error) => PyErr::from(Error::Core(error)),
        E::Io(file) => io_exception(py, &file.path, &file.source),
        other => raise(invalid_input_error(py), other.to_string()),
    }
}

fn lab_exception(py: Python<'_>, error: rispa_lab::Error) -> PyErr {
    use rispa_lab::Error as E;
    match error {
        E::Hw(error) => hw_exception(py, error),
        E::Analysis(error) => analysis_exception(py, error),
        E::Mcap(error) => mcap_exception(py, error),
        E::Core(error) => PyErr::from(Error::Core(error)),
        E::Trajectory { .. } | E::Calibration { .. } | E::Options { .. } => {
            raise(invalid_input_error(py), error.to_string())
        }
        other => raise(rispa_error(py), other.to_string()),
    }
}

/// Runs `f`, turning a Rust panic into [`Error::Internal`] so that none reaches Python.
pub fn guarded<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => Err(Error::Internal(panic_text(payload.as_ref()))),
    }
}

fn panic_text(payload: &(dyn Any + Send)) -> String {
    if let Some(text) = payload.downcast_ref::<&str>() {
        (*text).to_string()
    } else if let Some(text) = payload.downcast_ref::<String>() {
        text.clone()
    } else {
        "a panic without a message".to_string()
    }
}
