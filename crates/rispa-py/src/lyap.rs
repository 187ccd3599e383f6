//! `rispa.lyap` and `rispa.dlyap` with python-control's signatures.

use nalgebra::DMatrix;
use pyo3::prelude::*;

use crate::convert::{matrix_to_numpy, type_name};
use crate::errors::{guarded, input, Error, Result};
use crate::riccati::{python_names, shaped, square};
use rispa_core::lyapunov::{self, METHOD_NAMES};

/// `method`: None or one of [`METHOD_NAMES`].
fn check_method(method: Option<&Bound<'_, PyAny>>) -> Result<()> {
    let Some(method) = method.filter(|m| !m.is_none()) else {
        return Ok(());
    };
    let name: Option<String> = method.extract().ok();
    match name {
        Some(name) if METHOD_NAMES.contains(&name.as_str()) => Ok(()),
        Some(name) => Err(input(format!(
            "method: expected one of {}, got '{name}'",
            METHOD_NAMES.join(", ")
        ))),
        None => Err(input(format!(
            "method: expected a method name ({}), got {}",
            METHOD_NAMES.join(", "),
            type_name(method)
        ))),
    }
}

/// The arguments of `lyap`/`dlyap`, checked: Q (Lyapunov, with an optional E)
/// or Q and C (Sylvester).
enum Equation {
    Lyapunov {
        q: DMatrix<f64>,
        e: Option<DMatrix<f64>>,
    },
    Sylvester {
        q: DMatrix<f64>,
        c: DMatrix<f64>,
    },
}

fn equation(
    func: &str,
    n: usize,
    q: &Bound<'_, PyAny>,
    c: Option<&Bound<'_, PyAny>>,
    e: Option<&Bound<'_, PyAny>>,
) -> Result<Equation> {
    match (c.filter(|c| !c.is_none()), e.filter(|e| !e.is_none())) {
        (Some(_), Some(_)) => Err(input(format!(
            "{func}: give C (the Sylvester equation) or E (the generalized Lyapunov equation), not both"
        ))),
        (None, e) => {
            let q = shaped("Q", q, n, Some(n), &format!("(A is {n}×{n})"))?;
            let e = match e {
                None => None,
                Some(e) => Some(shaped("E", e, n, Some(n), &format!("(A is {n}×{n})"))?),
            };
            Ok(Equation::Lyapunov { q, e })
        }
        (Some(c), None) => {
            let q = square("Q", q)?;
            let m = q.nrows();
            let c = shaped("C", c, n, Some(m), &format!("(A is {n}×{n}, Q is {m}×{m})"))?;
            Ok(Equation::Sylvester { q, c })
        }
    }
}

/// Continuous (`lyap`) or discrete (`dlyap`) time: the only difference
/// between the two functions is which solver takes the checked equation.
#[derive(Clone, Copy)]
enum Time {
    Continuous,
    Discrete,
}

impl Time {
    /// Solves `equation` with the solver of this time base.
    fn solve(self, a: &DMatrix<f64>, equation: Equation) -> rispa_core::Result<DMatrix<f64>> {
        match (self, equation) {
            (Time::Continuous, Equation::Lyapunov { q, e }) => {
                lyapunov::lyap_generalized(a, &q, e.as_ref())
            }
            (Time::Continuous, Equation::Sylvester { q, c }) => lyapunov::sylvester(a, &q, &-c),
            (Time::Discrete, Equation::Lyapunov { q, e }) => {
                lyapunov::dlyap_generalized(a, &q, e.as_ref())
            }
            (Time::Discrete, Equation::Sylvester { q, c }) => {
                lyapunov::dsylvester(a, &q.transpose(), &c)
            }
        }
    }

    /// `lyap` or `dlyap`: checks the arguments, solves, returns X.
    #[allow(non_snake_case)]
    fn run<'py>(
        self,
        py: Python<'py>,
        A: &Bound<'py, PyAny>,
        Q: &Bound<'py, PyAny>,
        C: Option<&Bound<'py, PyAny>>,
        E: Option<&Bound<'py, PyAny>>,
        method: Option<&Bound<'py, PyAny>>,
    ) -> Result<Bound<'py, PyAny>> {
        check_method(method)?;
        let func = match self {
            Time::Continuous => "lyap",
            Time::Discrete => "dlyap",
        };
        let a = square("A", A)?;
        let equation = equation(func, a.nrows(), Q, C, E)?;
        let x = py.detach(|| {
            guarded(|| {
                self.solve(&a, equation)
                    .map_err(|e| Error::Core(python_names(e)))
            })
        })?;
        Ok(matrix_to_numpy(py, &x).into_any())
    }
}

/// Solves a continuous Lyapunov or Sylvester equation.
///
/// ``lyap(A, Q)`` solves ``A X + X A^T + Q = 0``; ``lyap(A, Q, C)`` solves
/// the Sylvester equation ``A X + X Q + C = 0``; ``lyap(A, Q, E=E)`` the
/// generalized Lyapunov equation ``A X E^T + E X A^T + Q = 0``
/// (python-control's ``lyap``).
///
/// Parameters
/// ----------
/// A : array_like
///     Shape (n, n).
/// Q : array_like
///     Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
/// C : array_like, optional
///     Shape (n, m); selects the Sylvester equation.
/// E : array_like, optional
///     Nonsingular, shape (n, n); selects the generalized Lyapunov equation.
/// method : str, optional
///     Accepted for python-control's signature (``"slycot"``, ``"scipy"``,
///     ``"auto"``): rispa solves by Bartels–Stewart.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Shape (n, n) or (n, m).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries, C and E together, a singular E.
/// SolverError
///     A singular equation (eigenvalues with λi(A) + λj(Q) ≈ 0).
#[pyfunction]
#[pyo3(name = "lyap", signature = (A, Q, C=None, E=None, method=None))]
#[allow(non_snake_case)]
pub fn py_lyap<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    C: Option<&Bound<'py, PyAny>>,
    E: Option<&Bound<'py, PyAny>>,
    method: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    Time::Continuous.run(py, A, Q, C, E, method)
}

/// Solves a discrete Lyapunov (Stein) or Sylvester equation.
///
/// ``dlyap(A, Q)`` solves ``A X A^T - X + Q = 0``; ``dlyap(A, Q, C)`` solves
/// ``A X Q^T - X + C = 0``; ``dlyap(A, Q, E=E)`` the generalized Stein
/// equation ``A X A^T - E X E^T + Q = 0`` (python-control's ``dlyap``).
///
/// Parameters
/// ----------
/// A : array_like
///     Shape (n, n).
/// Q : array_like
///     Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
/// C : array_like, optional
///     Shape (n, m); selects the Sylvester equation.
/// E : array_like, optional
///     Nonsingular, shape (n, n); selects the generalized equation.
/// method : str, optional
///     Accepted for python-control's signature.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Shape (n, n) or (n, m).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes, non-finite entries, C and E together, a singular E.
/// SolverError
///     A singular equation (eigenvalues with λi(A) λj(Q) ≈ 1).
#[pyfunction]
#[pyo3(name = "dlyap", signature = (A, Q, C=None, E=None, method=None))]
#[allow(non_snake_case)]
pub fn py_dlyap<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    C: Option<&Bound<'py, PyAny>>,
    E: Option<&Bound<'py, PyAny>>,
    method: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    Time::Discrete.run(py, A, Q, C, E, method)
}
