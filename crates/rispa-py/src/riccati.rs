//! `rispa.care`, `rispa.lqr`, `rispa.dare` and `rispa.dlqr` with python-control's
//! signatures and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::ndarray::Array1;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyTuple;
use rispa_core::riccati::{self, CareSolution, DareSolution};

use crate::convert::{float_array, matrix_to_numpy};
use crate::errors::{guarded, input, Error, Result};

/// What every Riccati entry point returns: solution, gain, closed-loop eigenvalues.
pub struct Solved {
    pub x: DMatrix<f64>,
    pub gain: DMatrix<f64>,
    pub eigenvalues: Vec<Complex64>,
}

impl From<CareSolution> for Solved {
    fn from(s: CareSolution) -> Self {
        Solved {
            x: s.x,
            gain: s.gain,
            eigenvalues: s.closed_loop_eigenvalues,
        }
    }
}

impl From<DareSolution> for Solved {
    fn from(s: DareSolution) -> Self {
        Solved {
            x: s.x,
            gain: s.gain,
            eigenvalues: s.closed_loop_eigenvalues,
        }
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

/// Solves the continuous algebraic Riccati equation.
///
/// Finds the stabilizing solution X of
/// ``A^T X + X A - (X B + S) R^-1 (B^T X + S^T) + Q = 0``,
/// as python-control's ``control.care`` (and SciPy's
/// ``scipy.linalg.solve_continuous_are``) does.
///
/// Parameters
/// ----------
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
#[pyo3(name = "care", signature = (A, B, Q, R=None, S=None))]
#[allow(non_snake_case)]
pub fn py_care<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: Option<&Bound<'py, PyAny>>,
    S: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyTuple>> {
    let args = care_args(A, B, Q, R, S, "S")?;
    let solution = solve(py, &args, Entry::Care)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [x, l, g])?)
}

/// Linear-quadratic regulator of a continuous-time system.
///
/// Minimises ``integral(x^T Q x + u^T R u + 2 x^T N u) dt`` for
/// ``dx/dt = A x + B u`` with ``u = -K x``, as python-control's
/// ``control.lqr(A, B, Q, R[, N])`` does, and returns the same tuple.
///
/// Parameters
/// ----------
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
#[pyo3(name = "lqr", signature = (A, B, Q, R=None, N=None))]
#[allow(non_snake_case)]
pub fn py_lqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyTuple>> {
    let args = care_args(A, B, Q, R, N, "N")?;
    let solution = solve(py, &args, Entry::Lqr)?;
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
#[pyo3(name = "dare", signature = (A, B, Q, R=None, S=None))]
#[allow(non_snake_case)]
pub fn py_dare<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: Option<&Bound<'py, PyAny>>,
    S: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyTuple>> {
    let args = care_args(A, B, Q, R, S, "S")?;
    let solution = solve(py, &args, Entry::Dare)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [x, l, g])?)
}

/// Linear-quadratic regulator of a discrete-time system.
///
/// Minimises ``sum(x[k]^T Q x[k] + u[k]^T R u[k] + 2 x[k]^T N u[k])`` for
/// ``x[k+1] = A x[k] + B u[k]`` with ``u[k] = -K x[k]``, as python-control's
/// ``control.dlqr(A, B, Q, R[, N])`` does, and returns the same tuple.
///
/// Parameters
/// ----------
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
#[pyo3(name = "dlqr", signature = (A, B, Q, R=None, N=None))]
#[allow(non_snake_case)]
pub fn py_dlqr<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    B: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    R: Option<&Bound<'py, PyAny>>,
    N: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyTuple>> {
    let args = care_args(A, B, Q, R, N, "N")?;
    let solution = solve(py, &args, Entry::Dlqr)?;
    let (x, l, g) = care_result(py, &solution);
    Ok(PyTuple::new(py, [g, x, l])?)
}
