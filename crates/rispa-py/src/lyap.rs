//! `rispa.lyap` and `rispa.dlyap` with python-control's signatures.

use pyo3::prelude::*;

use crate::convert::matrix_to_numpy;
use crate::errors::{guarded, Result};
use crate::riccati::{shaped, square};

/// Solves a continuous Lyapunov or Sylvester equation.
///
/// ``lyap(A, Q)`` solves ``A X + X A^T + Q = 0``; ``lyap(A, Q, C)`` solves
/// the Sylvester equation ``A X + X Q + C = 0`` (python-control's ``lyap``).
///
/// Parameters
/// ----------
/// A : array_like
///     Shape (n, n).
/// Q : array_like
///     Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
/// C : array_like, optional
///     Shape (n, m); selects the Sylvester equation.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Shape (n, n) or (n, m).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or non-finite entries.
/// SolverError
///     A singular equation (eigenvalues with λi(A) + λj(Q) ≈ 0).
#[pyfunction]
#[pyo3(name = "lyap", signature = (A, Q, C=None))]
#[allow(non_snake_case)]
pub fn py_lyap<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    C: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let a = square("A", A)?;
    let n = a.nrows();
    let x = match C.filter(|c| !c.is_none()) {
        None => {
            let q = shaped("Q", Q, n, Some(n), &format!("(A is {n}×{n})"))?;
            py.detach(|| guarded(|| Ok(rispa_core::lyapunov::lyap(&a, &q)?)))?
        }
        Some(c) => {
            let q = square("Q", Q)?;
            let m = q.nrows();
            let c = shaped("C", c, n, Some(m), &format!("(A is {n}×{n}, Q is {m}×{m})"))?;
            let minus_c = -c;
            py.detach(|| guarded(|| Ok(rispa_core::lyapunov::sylvester(&a, &q, &minus_c)?)))?
        }
    };
    Ok(matrix_to_numpy(py, &x).into_any())
}

/// Solves a discrete Lyapunov (Stein) or Sylvester equation.
///
/// ``dlyap(A, Q)`` solves ``A X A^T - X + Q = 0``; ``dlyap(A, Q, C)`` solves
/// ``A X Q^T - X + C = 0`` (python-control's ``dlyap``).
///
/// Parameters
/// ----------
/// A : array_like
///     Shape (n, n).
/// Q : array_like
///     Shape (n, n) (Lyapunov) or (m, m) (Sylvester).
/// C : array_like, optional
///     Shape (n, m); selects the Sylvester equation.
///
/// Returns
/// -------
/// X : numpy.ndarray
///     Shape (n, n) or (n, m).
///
/// Raises
/// ------
/// InvalidInputError
///     Wrong shapes or non-finite entries.
/// SolverError
///     A singular equation (eigenvalues with λi(A) λj(Q) ≈ 1).
#[pyfunction]
#[pyo3(name = "dlyap", signature = (A, Q, C=None))]
#[allow(non_snake_case)]
pub fn py_dlyap<'py>(
    py: Python<'py>,
    A: &Bound<'py, PyAny>,
    Q: &Bound<'py, PyAny>,
    C: Option<&Bound<'py, PyAny>>,
) -> Result<Bound<'py, PyAny>> {
    let a = square("A", A)?;
    let n = a.nrows();
    let x = match C.filter(|c| !c.is_none()) {
        None => {
            let q = shaped("Q", Q, n, Some(n), &format!("(A is {n}×{n})"))?;
            py.detach(|| guarded(|| Ok(rispa_core::lyapunov::dlyap(&a, &q)?)))?
        }
        Some(c) => {
            let q = square("Q", Q)?;
            let m = q.nrows();
            let c = shaped("C", c, n, Some(m), &format!("(A is {n}×{n}, Q is {m}×{m})"))?;
            let q_t = q.transpose();
            py.detach(|| guarded(|| Ok(rispa_core::lyapunov::dsylvester(&a, &q_t, &c)?)))?
        }
    };
    Ok(matrix_to_numpy(py, &x).into_any())
}
