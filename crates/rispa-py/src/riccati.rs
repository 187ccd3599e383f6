//! `rispa.care`, `rispa.lqr`, `rispa.dare` and `rispa.dlqr` with python-control's
//! signatures and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use pyo3::exceptions::PyTypeError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyTuple};
use rispa_core::riccati::{self, RiccatiSolution};

use crate::convert::{float_array, matrix_to_numpy};
use crate::errors::{guarded, input, Error, Result};

/// What every Riccati entry point returns: solution, gain, closed-loop eigenvalues.
pub struct Solved {
    pub x: DMatrix<f64>,
    pub gain: DMatrix<f64>,
    pub eigenvalues: Vec<Complex64>,
}

impl From<RiccatiSolution> for Solved {
    fn from(s: RiccatiSolution) -> Self {
        Solved {
            x: s.x,
            gain: s.gain,
            eigenvalues: s.closed_loop_eigenvalues,
        }
    }
}

/// A call's arguments by parameter name, as python-control takes them: in
/// `names` order, except that a first positional argument with `.A` and `.B`
/// (a python-control `StateSpace`, a `rispa.Ring`) stands for the first two
/// (A and B), and the rest follow from the third name on.
struct CallArgs<'py> {
    values: Vec<Option<Bound<'py, PyAny>>>,
    /// The system object, if one was given.
    system: Option<Bound<'py, PyAny>>,
}

/// Whether `obj` is a system object: it has both `.A` and `.B`.
fn is_system(obj: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(obj.hasattr("A")? && obj.hasattr("B")?)
}

/// Binds `args` and `kwargs` to `names` (see [`CallArgs`]), raising Python's
/// own `TypeError` texts for unknown, repeated or surplus arguments.
fn bind_arguments<'py>(
    func: &str,
    names: &[&str],
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<CallArgs<'py>> {
    let mut values: Vec<Option<Bound<'py, PyAny>>> = vec![None; names.len()];
    let mut system = None;
    let mut next = 0;
    for (i, arg) in args.iter().enumerate() {
        if i == 0 && is_system(&arg)? {
            values[0] = Some(arg.getattr("A")?);
            values[1] = Some(arg.getattr("B")?);
            system = Some(arg);
            next = 2;
            continue;
        }
        if next >= names.len() {
            return Err(PyTypeError::new_err(format!(
                "{func}() takes at most {} positional arguments ({} given)",
                names.len(),
                args.len()
            ))
            .into());
        }
        values[next] = Some(arg);
        next += 1;
    }
    if let Some(kwargs) = kwargs {
        for (key, value) in kwargs.iter() {
            let key: String = key.extract()?;
            let Some(at) = names.iter().position(|n| *n == key) else {
                return Err(PyTypeError::new_err(format!(
                    "{func}() got an unexpected keyword argument '{key}'"
                ))
                .into());
            };
            if values[at].is_some() {
                let why = if system.is_some() && at < 2 {
                    " (A and B come from the system object)"
                } else {
                    ""
                };
                return Err(PyTypeError::new_err(format!(
                    "{func}() got multiple values for argument '{key}'{why}"
                ))
                .into());
            }
            values[at] = Some(value);
        }
    }
    Ok(CallArgs { values, system })
}

impl<'py> CallArgs<'py> {
    /// The argument `name` (one of the names bound), if given and not None.
    fn get(&self, names: &[&str], name: &str) -> Option<&Bound<'py, PyAny>> {
        let at = names.iter().position(|n| *n == name)?;
        self.values[at].as_ref().filter(|v| !v.is_none())
    }

    /// The argument `name`, which the call must give.
    fn required(&self, func: &str, names: &[&str], name: &str) -> Result<&Bound<'py, PyAny>> {
        self.get(names, name).ok_or_else(|| {
            let form = if names[2] == "Q" {
                "(A, B, Q, ...) or (sys, Q, ...)"
            } else {
                "(A, B, ...)"
            };
            PyTypeError::new_err(format!(
                "{func}() missing required argument '{name}': call it as {func}{form}"
            ))
            .into()
        })
    }

    /// Whether the system object says it is discrete-time: python-control's
    /// `dt` is 0 for continuous time, True or a period for discrete time and
    /// None (or absent, as on `rispa.Ring`) when unspecified.
    fn time_domain(&self) -> Result<Option<bool>> {
        let Some(system) = &self.system else {
            return Ok(None);
        };
        if !system.hasattr("dt")? {
            return Ok(None);
        }
        let dt = system.getattr("dt")?;
        if dt.is_none() {
            return Ok(None);
        }
        Ok(Some(dt.is_truthy()?))
    }
}

/// `(X, L, G)` as numpy arrays: solution, closed-loop eigenvalues (complex), gain.
pub fn care_result<'py>(
    py: Python<'py>,
    solved: &Solved,
) -> (Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>) {
    (
        matrix_to_numpy(py, &solved.x).into_any(),
        Array1::from_vec(solved.eigenvalues.clone())
            .into_pyarray(py)
            .into_any(),
        matrix_to_numpy(py, &solved.gain).into_any(),
    )
}

fn dims(m: &DMatrix<f64>) -> String {
    format!("({}, {})", m.nrows(), m.ncols())
}

/// A: a finite square matrix (a scalar counts as 1×1).
pub(crate) fn square(name: &str, obj: &Bound<'_, PyAny>) -> Result<DMatrix<f64>> {
    let array = float_array(name, obj)?;
    array.ensure_finite(name)?;
    let m = array.into_matrix(name)?;
    if m.nrows() != m.ncols() || m.nrows() == 0 {
        return Err(input(format!(
            "{name}: expected a non-empty square matrix, got shape {}",
            dims(&m)
        )));
    }
    Ok(m)
}

/// A finite matrix of `rows` × `cols`; a 1-D array of length `rows` counts as
/// a column when `cols` is not fixed and `column_ok`.
pub(crate) fn shaped(
    name: &str,
    obj: &Bound<'_, PyAny>,
    rows: usize,
    cols: Option<usize>,
    why: &str,
) -> Result<DMatrix<f64>> {
    let array = float_array(name, obj)?;
    array.ensure_finite(name)?;
    let m = if array.ndim() == 1 && cols.is_none_or(|c| c == 1) {
        DMatrix::from_column_slice(array.data.len(), 1, &array.data)
    } else {
        array.into_matrix(name)?
    };
    let ok = m.nrows() == rows && cols.is_none_or(|c| m.ncols() == c) && m.ncols() > 0;
    if !ok {
        let expected = match cols {
            Some(c) => format!("shape ({rows}, {c})"),
            None => format!("{rows} rows"),
        };
        return Err(input(format!(
            "{name}: expected {expected} {why}, got shape {}",
            dims(&m)
        )));
    }
    Ok(m)
}

/// The checked arguments of a CARE: A (n×n), B (n×m), Q (n×n), R (m×m), S (n×m).
struct CareArgs {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    s: Option<DMatrix<f64>>,
}

fn care_args(
    a: &Bound<'_, PyAny>,
    b: &Bound<'_, PyAny>,
    q: &Bound<'_, PyAny>,
    r: Option<&Bound<'_, PyAny>>,
    s: Option<&Bound<'_, PyAny>>,
    s_name: &str,
) -> Result<CareArgs> {
    let a = square("A", a)?;
    let n = a.nrows();
    let b = shaped(
        "B",
        b,
        n,
        None,
        &format!("(one per state of A, which is {n}×{n})"),
    )?;
    let m = b.ncols();
    let q = shaped("Q", q, n, Some(n), &format!("(A is {n}×{n})"))?;
    let r = match r.filter(|r| !r.is_none()) {
        None => DMatrix::identity(m, m),
        Some(r) => shaped("R", r, m, Some(m), &format!("(B has {m} columns)"))?,
    };
    let s = match s.filter(|s| !s.is_none()) {
        None => None,
        Some(s) => Some(shaped(
            s_name,
            s,
            n,
            Some(m),
            &format!("(A is {n}×{n}, B has {m} columns)"),
        )?),
    };
    Ok(CareArgs { a, b, q, r, s })
}

/// Which core entry point: `care`/`dare` (cross term S) or `lqr`/`dlqr` (cross term N).
#[derive(Clone, Copy)]
enum Entry {
    Care,
    Lqr,
    Dare,
    Dlqr,
}

fn solve(py: Python<'_>, args: &CareArgs, entry: Entry) -> Result<Solved> {
    py.detach(|| {
        guarded(|| {
            let (a, b, q, r, s) = (&args.a, &args.b, &args.q, &args.r, args.s.as_ref());
            let solved: rispa_core::Result<Solved> = match entry {
                Entry::Care => riccati::care(a, b, q, r, s).map(Solved::from),
                Entry::Lqr => riccati::lqr(a, b, q, r, s).map(Solved::from),
                Entry::Dare => riccati::dare(a, b, q, r, s).map(Solved::from),
                Entry::Dlqr => riccati::dlqr(a, b, q, r, s).map(Solved::from),
            };
            solved.map_err(|e| Error::Core(python_names(e)))
        })
    })
}

/// The core names matrices in lowercase (`q`, `r`); Python's arguments are uppercase.
fn python_names(error: rispa_core::Error) -> rispa_core::Error {
    use rispa_core::Error as E;
    match error {
        E::NotSymmetric { what, asymmetry } => E::NotSymmetric {
            what: uppercase_letters(&what),
            asymmetry,
        },
        E::NotPositiveDefinite {
            what,
            min_eigenvalue,
        } => E::NotPositiveDefinite {
            what: uppercase_letters(&what),
            min_eigenvalue,
        },
        E::NotPositiveSemidefinite {
            what,
            min_eigenvalue,
        } => E::NotPositiveSemidefinite {
            what: uppercase_letters(&what),
            min_eigenvalue,
        },
        E::NotFinite { what, value } => E::NotFinite {
            what: uppercase_letters(&what),
            value,
        },
        E::DimensionMismatch {
            what,
            expected,
            got,
        } => E::DimensionMismatch {
            what: uppercase_letters(&what),
            expected,
            got,
        },
        other => other,
    }
}

/// Uppercases the one-letter words a, b, q, r, s, n (the matrix names).
fn uppercase_letters(text: &str) -> String {
    let chars: Vec<char> = text.chars().collect();
    let is_word = |c: Option<&char>| c.is_some_and(|c| c.is_ascii_alphanumeric() || *c == '_');
    chars
        .iter()
        .enumerate()
        .map(|(i, &c)| {
            let alone =
                !is_word(i.checked_sub(1).and_then(|j| chars.get(j))) && !is_word(chars.get(i + 1));
            if alone && matches!(c, 'a' | 'b' | 'q' | 'r' | 's' | 'n') {
                c.to_ascii_uppercase()
            } else {
                c
            }
        })
        .collect()
}

/// The parameters of `care` and `dare`, in python-control's order.
const CARE_NAMES: [&str; 5] = ["A", "B", "Q", "R", "S"];
/// The parameters of `lqr` and `dlqr`, in python-control's order.
const LQR_NAMES: [&str; 5] = ["A", "B", "Q", "R", "N"];

/// Converts a bound call of `care`/`dare` (`names` = [`CARE_NAMES`]) or
/// `lqr`/`dlqr` ([`LQR_NAMES`]) into checked matrices.
fn matrices(func: &str, names: &[&str], call: &CallArgs<'_>) -> Result<CareArgs> {
    let cross = names[4];
    care_args(
        call.required(func, names, "A")?,
        call.required(func, names, "B")?,
        call.required(func, names, "Q")?,
        call.get(names, "R"),
        call.get(names, cross),
        cross,
    )
}

/// Solves the continuous algebraic Riccati equation.
///
/// Finds the stabilizing solution X of
/// ``A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Q = 0``,
/// as python-control's ``control.care`` (and SciPy's
/// ``scipy.linalg.solve_continuous_are``) does.
///
/// Parameters
/// ----------
/// sys : object, optional
///     In place of A and B: any object with ``.A`` and ``.B`` (a
///     python-control ``StateSpace``, a :class:`rispa.Ring`), as in
///     ``care(sys, Q, R)``.
/// A : array_like
///     State matrix, shape (n, n).
/// B : array_like
///     Input matrix, shape (n, m) (a 1-D array of length n is one column).
/// Q : array_like
///     State weight, symmetric positive semidefinite, shape (n, n).
/// R : array_like, optional
///     Input weight, symmetric positive definite, shape (m, m). Default identity.
/// S : array_like, optional
///     Cross weight, shape (n, m). Default zero.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Stabilizing solution, shape (n, n), symmetric.
/// L : numpy.ndarray
///     Closed-loop eigenvalues of A - B G, complex, shape (n,).
/// G : numpy.ndarray
///     Gain ``R^-1 (B^T X + S^T)``, shape (m, n).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries, Q not symmetric positive
///     semidefinite or R not positive definite (also a ``ValueError``).
/// SolverError
///     No stabilizing solution: (A, B) not stabilizable, (Q, A) not
///     detectable, Hamiltonian eigenvalues on the imaginary axis, an
///     ill-conditioned problem or no convergence (also a
///     ``numpy.linalg.LinAlgError``). A wrong X is never returned: every
///     solution's residual and closed loop are checked.
///
/// Examples
/// --------
/// >>> import numpy as np, rispa
/// >>> X, L, G = rispa.care(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), np.eye(2))
/// >>> bool(np.all(L.real < 0))
/// True
#[pyfunction]
#[pyo3(name = "care", signature = (*args, **kwargs), text_signature = "(A, B, Q, R=None, S=None)")]
pub fn py_care<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("care", &CARE_NAMES, args, kwargs)?;
    let args = matrices("care", &CARE_NAMES, &call)?;
    let solution = solve(py, &args, Entry::Care)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [x, l, g])?)
}

/// Linear-quadratic regulator of a continuous-time system.
///
/// Minimises ``integral(x^T Q x + u^T R u + 2 x^T N u) dt`` for
/// ``dx/dt = A x + B u`` with ``u = -K x``, as python-control's
/// ``control.lqr(A, B, Q, R[, N])`` (or ``lqr(sys, Q, R[, N])``) does, and
/// returns the same tuple. A discrete-time system object (``sys.dt`` true or
/// positive) gets :func:`dlqr`, as in python-control.
///
/// Parameters
/// ----------
/// sys : object, optional
///     In place of A and B: any object with ``.A`` and ``.B`` (a
///     python-control ``StateSpace``, a :class:`rispa.Ring`), as in
///     ``lqr(sys, Q, R)``.
/// A : array_like
///     State matrix, shape (n, n).
/// B : array_like
///     Input matrix, shape (n, m) (a 1-D array of length n is one column).
/// Q : array_like
///     State weight, symmetric positive semidefinite, shape (n, n).
/// R : array_like, optional
///     Input weight, symmetric positive definite, shape (m, m). Default identity.
/// N : array_like, optional
///     Cross weight, shape (n, m). Default zero.
///
/// Returns
/// -------
/// K : numpy.ndarray
///     State-feedback gain, shape (m, n).
/// S : numpy.ndarray
///     Stabilizing solution of the Riccati equation, shape (n, n).
/// E : numpy.ndarray
///     Closed-loop eigenvalues of A - B K, complex, shape (n,).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or invalid weights (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
///
/// See Also
/// --------
/// care, Ring.lqr
#[pyfunction]
#[pyo3(name = "lqr", signature = (*args, **kwargs), text_signature = "(A, B, Q, R=None, N=None)")]
pub fn py_lqr<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("lqr", &LQR_NAMES, args, kwargs)?;
    // A discrete-time system object gets the discrete LQR, as in python-control.
    let entry = if call.time_domain()? == Some(true) {
        Entry::Dlqr
    } else {
        Entry::Lqr
    };
    let args = matrices("lqr", &LQR_NAMES, &call)?;
    let solution = solve(py, &args, entry)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [g, x, l])?)
}

/// Solves the discrete algebraic Riccati equation.
///
/// Finds the stabilizing solution X of
/// ``A^T X A - X - (A^T X B + S) (R + B^T X B)^-1 (B^T X A + S^T) + Q = 0``,
/// as python-control's ``control.dare`` (and SciPy's
/// ``scipy.linalg.solve_discrete_are``) does.
///
/// Parameters
/// ----------
/// sys : object, optional
///     In place of A and B: any object with ``.A`` and ``.B`` (a
///     python-control ``StateSpace``, a :class:`rispa.Ring`), as in
///     ``dare(sys, Q, R)``.
/// A : array_like
///     State matrix of ``x[k+1] = A x[k] + B u[k]``, shape (n, n); may be singular.
/// B : array_like
///     Input matrix, shape (n, m) (a 1-D array of length n is one column).
/// Q : array_like
///     State weight, symmetric positive semidefinite, shape (n, n).
/// R : array_like, optional
///     Input weight, symmetric positive definite, shape (m, m). Default identity.
/// S : array_like, optional
///     Cross weight, shape (n, m). Default zero.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Stabilizing solution, shape (n, n), symmetric.
/// L : numpy.ndarray
///     Closed-loop eigenvalues of A - B G, complex, shape (n,), inside the unit circle.
/// G : numpy.ndarray
///     Gain ``(R + B^T X B)^-1 (B^T X A + S^T)``, shape (m, n).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries or invalid weights (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
#[pyfunction]
#[pyo3(name = "dare", signature = (*args, **kwargs), text_signature = "(A, B, Q, R=None, S=None)")]
pub fn py_dare<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("dare", &CARE_NAMES, args, kwargs)?;
    let args = matrices("dare", &CARE_NAMES, &call)?;
    let solution = solve(py, &args, Entry::Dare)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [x, l, g])?)
}

/// Linear-quadratic regulator of a discrete-time system.
///
/// Minimises ``sum(x[k]^T Q x[k] + u[k]^T R u[k] + 2 x[k]^T N u[k])`` for
/// ``x[k+1] = A x[k] + B u[k]`` with ``u[k] = -K x[k]``, as python-control's
/// ``control.dlqr(A, B, Q, R[, N])`` (or ``dlqr(sys, Q, R[, N])``) does, and
/// returns the same tuple. A system object with ``dt = 0`` (continuous time)
/// is refused.
///
/// Parameters
/// ----------
/// sys : object, optional
///     In place of A and B: any object with ``.A`` and ``.B`` (a
///     python-control ``StateSpace``, a :class:`rispa.Ring`), as in
///     ``dlqr(sys, Q, R)``.
/// A : array_like
///     State matrix, shape (n, n).
/// B : array_like
///     Input matrix, shape (n, m).
/// Q : array_like
///     State weight, shape (n, n).
/// R : array_like, optional
///     Input weight, shape (m, m). Default identity.
/// N : array_like, optional
///     Cross weight, shape (n, m). Default zero.
///
/// Returns
/// -------
/// K : numpy.ndarray
///     State-feedback gain, shape (m, n).
/// S : numpy.ndarray
///     Stabilizing solution of the Riccati equation, shape (n, n).
/// E : numpy.ndarray
///     Closed-loop eigenvalues of A - B K, complex, shape (n,).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or invalid weights (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
#[pyfunction]
#[pyo3(name = "dlqr", signature = (*args, **kwargs), text_signature = "(A, B, Q, R=None, N=None)")]
pub fn py_dlqr<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("dlqr", &LQR_NAMES, args, kwargs)?;
    if call.time_domain()? == Some(false) {
        return Err(input(
            "sys: dlqr needs a discrete-time system (dt > 0 or True), got a continuous-time one (dt = 0); \
             discretize it first or call lqr",
        ));
    }
    let args = matrices("dlqr", &LQR_NAMES, &call)?;
    let solution = solve(py, &args, Entry::Dlqr)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [g, x, l])?)
}
