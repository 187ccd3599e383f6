//! `rispa.care`, `rispa.lqr`, `rispa.dare` and `rispa.dlqr` with python-control's
//! signatures and return order.

use nalgebra::DMatrix;
use num_complex::Complex64;
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::{PyTypeError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyTuple};
use rispa_core::riccati::{self, CareMethod, LqrProblem, RiccatiOptions, RiccatiSolution, Scalar};

use crate::convert::{self, float_array, matrix_to_numpy, type_name};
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
    positional: usize,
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
        if next >= positional {
            return Err(PyTypeError::new_err(format!(
                "{func}() takes at most {positional} positional arguments ({} given)",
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

fn dims<T: nalgebra::Scalar>(m: &DMatrix<T>) -> String {
    format!("({}, {})", m.nrows(), m.ncols())
}

/// The element types the solvers take, each read from any array-like.
trait Element: Scalar + numpy::Element {
    /// The finite matrix `obj` (a 2-D array as it is, a 0-D one as 1×1, a 1-D
    /// one as a column when `column_ok`), naming `name` if it is not one.
    fn read(name: &str, obj: &Bound<'_, PyAny>, column_ok: bool) -> Result<DMatrix<Self>>;
}

impl Element for f64 {
    fn read(name: &str, obj: &Bound<'_, PyAny>, column_ok: bool) -> Result<DMatrix<f64>> {
        let array = float_array(name, obj)?;
        array.ensure_finite(name)?;
        if array.ndim() == 1 && column_ok {
            return Ok(DMatrix::from_column_slice(array.data.len(), 1, &array.data));
        }
        array.into_matrix(name)
    }
}

impl Element for Complex64 {
    fn read(name: &str, obj: &Bound<'_, PyAny>, column_ok: bool) -> Result<DMatrix<Complex64>> {
        let array = convert::asarray::<Complex64>(name, obj, "complex128")?;
        let readonly = array.readonly();
        let view = readonly.as_array();
        let data: Vec<Complex64> = view.iter().copied().collect();
        if let Some(v) = data
            .iter()
            .find(|v| !(v.re.is_finite() && v.im.is_finite()))
        {
            return Err(input(format!("{name} must be finite, got {v}")));
        }
        let (rows, cols) = match view.shape() {
            [] => (1, 1),
            [rows] if column_ok => (*rows, 1),
            [rows, cols] => (*rows, *cols),
            shape => {
                return Err(input(format!(
                    "{name}: expected a 2-D array (matrix), got shape {}",
                    crate::convert::shape_text(shape)
                )))
            }
        };
        Ok(DMatrix::from_row_slice(rows, cols, &data))
    }
}

/// Whether `obj` holds complex numbers (a float64 array is read without asking numpy).
fn holds_complex(obj: &Bound<'_, PyAny>) -> Result<bool> {
    if obj.downcast::<PyArrayDyn<f64>>().is_ok() {
        return Ok(false);
    }
    let numpy = obj.py().import("numpy")?;
    Ok(numpy.call_method1("iscomplexobj", (obj,))?.is_truthy()?)
}

/// [`Element::read`].
fn matrix_of<T: Element>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    column_ok: bool,
) -> Result<DMatrix<T>> {
    T::read(name, obj, column_ok)
}

/// A finite non-empty square matrix (a scalar counts as 1×1).
fn square_of<T: Element>(name: &str, obj: &Bound<'_, PyAny>) -> Result<DMatrix<T>> {
    let m = matrix_of::<T>(name, obj, false)?;
    if m.nrows() != m.ncols() || m.nrows() == 0 {
        return Err(input(format!(
            "{name}: expected a non-empty square matrix, got shape {}",
            dims(&m)
        )));
    }
    Ok(m)
}

/// A finite matrix of `rows` × `cols`; a 1-D array of length `rows` counts as
/// a column when `cols` is not fixed (or is 1).
fn shaped_of<T: Element>(
    name: &str,
    obj: &Bound<'_, PyAny>,
    rows: usize,
    cols: Option<usize>,
    why: &str,
) -> Result<DMatrix<T>> {
    let m = matrix_of::<T>(name, obj, cols.is_none_or(|c| c == 1))?;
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

/// A: a finite square matrix (a scalar counts as 1×1).
pub(crate) fn square(name: &str, obj: &Bound<'_, PyAny>) -> Result<DMatrix<f64>> {
    square_of::<f64>(name, obj)
}

/// A finite real matrix of `rows` × `cols` (see [`shaped_of`]).
pub(crate) fn shaped(
    name: &str,
    obj: &Bound<'_, PyAny>,
    rows: usize,
    cols: Option<usize>,
    why: &str,
) -> Result<DMatrix<f64>> {
    shaped_of::<f64>(name, obj, rows, cols, why)
}

/// The checked matrices of a Riccati call: A (n×n), B (n×m), Q (n×n),
/// R (m×m), the cross weight (n×m) and E (n×n).
struct Matrices<T: nalgebra::Scalar> {
    a: DMatrix<T>,
    b: DMatrix<T>,
    q: DMatrix<T>,
    r: DMatrix<T>,
    s: Option<DMatrix<T>>,
    e: Option<DMatrix<T>>,
}

/// The names of a bound call's matrices: A, B, Q, R, then the cross weight
/// (S or N) and, for care/dare, E.
fn matrices_of<T: Element>(
    func: &str,
    names: &[&str],
    call: &CallArgs<'_>,
    integrators: usize,
) -> Result<Matrices<T>> {
    let cross = names[4];
    let a = square_of::<T>("A", call.required(func, names, "A")?)?;
    let n = a.nrows();
    let b = shaped_of::<T>(
        "B",
        call.required(func, names, "B")?,
        n,
        None,
        &format!("(one per state of A, which is {n}×{n})"),
    )?;
    let m = b.ncols();
    // Q is of the augmented size with integral action.
    let nq = n + integrators;
    let why_q = if nq == n {
        format!("(A is {n}×{n})")
    } else {
        format!("(A is {n}×{n}, plus {} integrators)", nq - n)
    };
    let q = shaped_of::<T>("Q", call.required(func, names, "Q")?, nq, Some(nq), &why_q)?;
    let r = match call.get(names, "R") {
        None => DMatrix::identity(m, m),
        Some(r) => shaped_of::<T>("R", r, m, Some(m), &format!("(B has {m} columns)"))?,
    };
    let s = match call.get(names, cross) {
        None => None,
        Some(s) => Some(shaped_of::<T>(
            cross,
            s,
            nq,
            Some(m),
            &format!("(Q is {nq}×{nq}, B has {m} columns)"),
        )?),
    };
    let e = match call.get(names, "E") {
        None => None,
        Some(e) => Some(shaped_of::<T>(
            "E",
            e,
            n,
            Some(n),
            &format!("(A is {n}×{n})"),
        )?),
    };
    Ok(Matrices { a, b, q, r, s, e })
}

/// Whether any matrix argument of the call holds complex numbers.
fn any_complex(names: &[&str], call: &CallArgs<'_>) -> Result<bool> {
    for name in ["A", "B", "Q", "R", names[4], "E"] {
        if let Some(v) = call.get(names, name) {
            if holds_complex(v)? {
                return Ok(true);
            }
        }
    }
    Ok(false)
}

/// `stabilizing` and `method` as solver options.
fn options(names: &[&str], call: &CallArgs<'_>) -> Result<RiccatiOptions> {
    let mut options = RiccatiOptions::default();
    if let Some(v) = call.get(names, "stabilizing") {
        if !v.is_instance_of::<PyBool>() {
            return Err(input(format!(
                "stabilizing: expected True or False, got {} {}",
                type_name(v),
                v.repr().map(|r| r.to_string()).unwrap_or_default()
            )));
        }
        options.stabilizing = v.extract::<bool>()?;
    }
    if let Some(v) = call.get(names, "method") {
        let name: String = v.extract().map_err(|_| {
            input(format!(
                "method: expected a method name ({}), got {}",
                CareMethod::NAMES.join(", "),
                type_name(v)
            ))
        })?;
        options.method = CareMethod::from_name(&name).ok_or_else(|| {
            input(format!(
                "method: expected one of {}, got '{name}'",
                CareMethod::NAMES.join(", ")
            ))
        })?;
    }
    Ok(options)
}

/// Which Riccati equation.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Equation {
    Care,
    Dare,
}

/// Solves a care/dare call (real or complex) and returns `(X, L, G)`.
fn solve_riccati<'py>(
    py: Python<'py>,
    func: &str,
    equation: Equation,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments(func, &CARE_NAMES, CARE_NAMES.len(), args, kwargs)?;
    let options = options(&CARE_NAMES, &call)?;
    if any_complex(&CARE_NAMES, &call)? {
        let m = matrices_of::<Complex64>(func, &CARE_NAMES, &call, 0)?;
        let sol = py.detach(|| {
            guarded(|| {
                let (s, e) = (m.s.as_ref(), m.e.as_ref());
                match equation {
                    Equation::Care => riccati::care_complex(&m.a, &m.b, &m.q, &m.r, s, e, &options),
                    Equation::Dare => riccati::dare_complex(&m.a, &m.b, &m.q, &m.r, s, e, &options),
                }
                .map_err(|e| Error::Core(python_names(e)))
            })
        })?;
        let x = complex_to_numpy(py, &sol.x);
        let l = Array1::from_vec(sol.closed_loop_eigenvalues)
            .into_pyarray(py)
            .into_any();
        let g = complex_to_numpy(py, &sol.gain);
        return Ok(PyTuple::new(py, [x, l, g])?);
    }
    let m = matrices_of::<f64>(func, &CARE_NAMES, &call, 0)?;
    let solved = py.detach(|| {
        guarded(|| {
            let (s, e) = (m.s.as_ref(), m.e.as_ref());
            match equation {
                Equation::Care => riccati::care_generalized(&m.a, &m.b, &m.q, &m.r, s, e, &options),
                Equation::Dare => riccati::dare_generalized(&m.a, &m.b, &m.q, &m.r, s, e, &options),
            }
            .map(Solved::from)
            .map_err(|e| Error::Core(python_names(e)))
        })
    })?;
    let (x, l, g) = care_result(py, &solved);
    Ok(PyTuple::new(py, [x, l, g])?)
}

/// Solves an lqr/dlqr call and returns `(K, S, E)`; warns when the cost is
/// not positive semidefinite (the Riccati equation is solved anyway).
fn solve_lqr<'py>(
    py: Python<'py>,
    func: &str,
    discrete: bool,
    call: &CallArgs<'py>,
) -> Result<Bound<'py, PyTuple>> {
    for name in ["A", "B", "Q", "R", "N"] {
        if let Some(v) = call.get(&LQR_NAMES, name) {
            if holds_complex(v)? {
                return Err(input(format!(
                    "{name}: complex values are not allowed in {func} (care and dare take them)"
                )));
            }
        }
    }
    let options = options(&LQR_NAMES, call)?;
    // Integral action adds one state per row of C; Q is of the augmented size.
    let integrators = match call.get(&LQR_NAMES, "integral_action") {
        None => 0,
        Some(c) => matrix_of::<f64>("integral_action", c, false)?.nrows(),
    };
    let m = matrices_of::<f64>(func, &LQR_NAMES, call, integrators)?;
    let n = m.a.nrows();
    let integral_action = match call.get(&LQR_NAMES, "integral_action") {
        None => None,
        Some(c) => Some(shaped(
            "integral_action",
            c,
            integrators,
            Some(n),
            &format!("(one column per state of A, which is {n}×{n})"),
        )?),
    };
    let problem = LqrProblem {
        n: m.s.as_ref(),
        integral_action: integral_action.as_ref(),
        discrete,
        options,
        ..LqrProblem::new(&m.a, &m.b, &m.q, &m.r)
    };
    if !problem.cost_is_convex() {
        PyErr::warn(
            py,
            &py.get_type::<PyUserWarning>(),
            &std::ffi::CString::new(format!(
                "{func}: the cost [[Q, N], [Nᵀ, R]] is not positive semidefinite; the gain \
                 solves the Riccati equation but minimizes no cost"
            ))
            .unwrap_or_default(),
            1,
        )?;
    }
    let solved = py.detach(|| {
        guarded(|| {
            problem
                .solve()
                .map(Solved::from)
                .map_err(|e| Error::Core(python_names(e)))
        })
    })?;
    let (x, l, g) = care_result(py, &solved);
    Ok(PyTuple::new(py, [g, x, l])?)
}

/// A complex matrix as a numpy array.
fn complex_to_numpy<'py>(py: Python<'py>, m: &DMatrix<Complex64>) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((m.nrows(), m.ncols()), |(i, j)| m[(i, j)])
        .into_pyarray(py)
        .into_any()
}

/// The core names matrices in lowercase (`q`, `r`); Python's arguments are uppercase.
pub(crate) fn python_names(error: rispa_core::Error) -> rispa_core::Error {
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
        E::Singular {
            what,
            reciprocal_condition,
        } => E::Singular {
            what: uppercase_letters(&what),
            reciprocal_condition,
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
            if alone && matches!(c, 'a' | 'b' | 'q' | 'r' | 's' | 'n' | 'e' | 'x') {
                c.to_ascii_uppercase()
            } else {
                c
            }
        })
        .collect()
}

/// The parameters of `care` and `dare`, in python-control's order (all
/// positional).
const CARE_NAMES: [&str; 8] = ["A", "B", "Q", "R", "S", "E", "stabilizing", "method"];
/// The parameters of `lqr` and `dlqr`: five positional, then keywords.
const LQR_NAMES: [&str; 7] = ["A", "B", "Q", "R", "N", "integral_action", "method"];

/// Solves the continuous algebraic Riccati equation.
///
/// Finds the stabilizing solution X of
/// ``A^T X E + E^T X A - (E^T X B + S) R^-1 (B^T X E + S^T) + Q = 0``
/// (E the identity by default), as python-control's ``control.care`` and
/// SciPy's ``scipy.linalg.solve_continuous_are(a, b, q, r, e=e, s=s)`` do.
/// Complex matrices give the Hermitian equation (with conjugate transposes),
/// as SciPy takes them.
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
///     State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
/// R : array_like, optional
///     Input weight, symmetric (Hermitian) and nonsingular, shape (m, m).
///     Default identity.
/// S : array_like, optional
///     Cross weight, shape (n, m). Default zero.
/// E : array_like, optional
///     Descriptor matrix of ``E dx/dt = A x + B u``, nonsingular, shape (n, n).
///     Default identity.
/// stabilizing : bool, optional
///     True (default) for the stabilizing solution, False for the
///     anti-stabilizing one (closed-loop eigenvalues in the right half-plane).
/// method : str, optional
///     ``"auto"`` (default: the matrix sign function, the Schur method if it
///     fails), ``"schur"`` or ``"sign"``; python-control's ``"slycot"`` and
///     ``"scipy"`` select the default.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Stabilizing solution, shape (n, n), symmetric (Hermitian).
/// L : numpy.ndarray
///     Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
///     complex, shape (n,).
/// G : numpy.ndarray
///     Gain ``R^-1 (B^T X E + S^T)``, shape (m, n).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries, Q or R not symmetric, R or E singular,
///     a bad ``stabilizing`` or ``method`` (also a ``ValueError``).
/// SolverError
///     No stabilizing solution: (A, B) not stabilizable, an undetectable mode on
///     the imaginary axis, Hamiltonian eigenvalues on the imaginary axis, an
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
#[pyo3(
    name = "care",
    signature = (*args, **kwargs),
    text_signature = "(A, B, Q, R=None, S=None, E=None, stabilizing=True, method=None)"
)]
pub fn py_care<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    solve_riccati(py, "care", Equation::Care, args, kwargs)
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
///     python-control ``StateSpace``, a :class:`rispa.Ring`).
/// A : array_like
///     State matrix, shape (n, n).
/// B : array_like
///     Input matrix, shape (n, m) (a 1-D array of length n is one column).
/// Q : array_like
///     State weight, shape (n, n) (or (n + k, n + k) with k integrators).
/// R : array_like, optional
///     Input weight, shape (m, m). Default identity.
/// N : array_like, optional
///     Cross weight, shape (n, m) (or (n + k, m)). Default zero.
/// integral_action : array_like, optional (keyword)
///     C, shape (k, n): the controller also feeds back the integrals of C x
///     (the states are augmented with dz/dt = C x, as in python-control).
/// method : str, optional (keyword)
///     As for :func:`care`.
///
/// Returns
/// -------
/// K : numpy.ndarray
///     State-feedback gain, shape (m, n) (or (m, n + k)).
/// S : numpy.ndarray
///     Stabilizing solution of the Riccati equation.
/// E : numpy.ndarray
///     Closed-loop eigenvalues of A - B K, complex.
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or invalid weights (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
///
/// Warns
/// -----
/// UserWarning
///     When the cost [[Q, N], [N^T, R]] is not positive semidefinite: the
///     gain then solves the Riccati equation but minimizes no cost.
///
/// See Also
/// --------
/// care, Ring.lqr
#[pyfunction]
#[pyo3(
    name = "lqr",
    signature = (*args, **kwargs),
    text_signature = "(A, B, Q, R=None, N=None, *, integral_action=None, method=None)"
)]
pub fn py_lqr<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("lqr", &LQR_NAMES, 5, args, kwargs)?;
    // A discrete-time system object gets the discrete LQR, as in python-control.
    let discrete = call.time_domain()? == Some(true);
    solve_lqr(py, if discrete { "dlqr" } else { "lqr" }, discrete, &call)
}

/// Solves the discrete algebraic Riccati equation.
///
/// Finds the stabilizing solution X of
/// ``A^T X A - E^T X E - (A^T X B + S) (R + B^T X B)^-1 (B^T X A + S^T) + Q = 0``
/// (E the identity by default), as python-control's ``control.dare`` and
/// SciPy's ``scipy.linalg.solve_discrete_are(a, b, q, r, e=e, s=s)`` do.
/// Complex matrices give the Hermitian equation.
///
/// Parameters
/// ----------
/// sys : object, optional
///     In place of A and B: any object with ``.A`` and ``.B``.
/// A : array_like
///     State matrix of ``E x[k+1] = A x[k] + B u[k]``, shape (n, n); may be singular.
/// B : array_like
///     Input matrix, shape (n, m) (a 1-D array of length n is one column).
/// Q : array_like
///     State weight, symmetric (Hermitian), shape (n, n); it may be indefinite.
/// R : array_like, optional
///     Input weight, symmetric (Hermitian), shape (m, m); it may be singular
///     as long as R + B^T X B is invertible. Default identity.
/// S : array_like, optional
///     Cross weight, shape (n, m). Default zero.
/// E : array_like, optional
///     Nonsingular descriptor matrix, shape (n, n). Default identity.
/// stabilizing : bool, optional
///     True (default) for the stabilizing solution, False for the
///     anti-stabilizing one (closed-loop eigenvalues outside the unit circle).
/// method : str, optional
///     Accepted for python-control's signature; the DARE has one method.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Stabilizing solution, shape (n, n), symmetric (Hermitian).
/// L : numpy.ndarray
///     Closed-loop eigenvalues of A - B G (of the pencil (A - B G, E)),
///     complex, shape (n,), inside the unit circle.
/// G : numpy.ndarray
///     Gain ``(R + B^T X B)^-1 (B^T X A + S^T)``, shape (m, n).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries, invalid weights or a singular E
///     (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
#[pyfunction]
#[pyo3(
    name = "dare",
    signature = (*args, **kwargs),
    text_signature = "(A, B, Q, R=None, S=None, E=None, stabilizing=True, method=None)"
)]
pub fn py_dare<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    solve_riccati(py, "dare", Equation::Dare, args, kwargs)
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
///     In place of A and B: any object with ``.A`` and ``.B``.
/// A : array_like
///     State matrix, shape (n, n).
/// B : array_like
///     Input matrix, shape (n, m).
/// Q : array_like
///     State weight, shape (n, n) (or (n + k, n + k) with k integrators).
/// R : array_like, optional
///     Input weight, shape (m, m). Default identity.
/// N : array_like, optional
///     Cross weight, shape (n, m) (or (n + k, m)). Default zero.
/// integral_action : array_like, optional (keyword)
///     C, shape (k, n): integrators z[k+1] = z[k] + C x[k] are added to the
///     states, as in python-control.
/// method : str, optional (keyword)
///     Accepted for python-control's signature.
///
/// Returns
/// -------
/// K : numpy.ndarray
///     State-feedback gain, shape (m, n) (or (m, n + k)).
/// S : numpy.ndarray
///     Stabilizing solution of the Riccati equation.
/// E : numpy.ndarray
///     Closed-loop eigenvalues of A - B K, complex.
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or invalid weights, or a continuous-time system object
///     (also a ``ValueError``).
/// SolverError
///     No stabilizing solution (also a ``numpy.linalg.LinAlgError``).
///
/// Warns
/// -----
/// UserWarning
///     When the cost [[Q, N], [N^T, R]] is not positive semidefinite.
#[pyfunction]
#[pyo3(
    name = "dlqr",
    signature = (*args, **kwargs),
    text_signature = "(A, B, Q, R=None, N=None, *, integral_action=None, method=None)"
)]
pub fn py_dlqr<'py>(
    py: Python<'py>,
    args: &Bound<'py, PyTuple>,
    kwargs: Option<&Bound<'py, PyDict>>,
) -> Result<Bound<'py, PyTuple>> {
    let call = bind_arguments("dlqr", &LQR_NAMES, 5, args, kwargs)?;
    if call.time_domain()? == Some(false) {
        return Err(input(
            "sys: dlqr needs a discrete-time system (dt > 0 or True), got a continuous-time one (dt = 0); \
             discretize it first or call lqr",
        ));
    }
    solve_lqr(py, "dlqr", true, &call)
}
