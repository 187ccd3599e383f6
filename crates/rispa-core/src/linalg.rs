//! Small dense linear-algebra helpers shared by the solvers and integrators.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{Error, Result};
use crate::riccati::dense::{view, BLOCKED_ORDER};
use crate::riccati::schur::{schur_eigenvalues, SchurNoConvergence};

/// Balances a square matrix by a diagonal similarity $D^{-1} A D$ with powers
/// of two (Parlett–Reinsch), so that rows and columns have comparable norms.
///
/// Returns the balanced matrix and the diagonal of $D$. Eigenvalues are
/// unchanged and exactly representable scalings mean no rounding is added.
/// Badly scaled models (the ring's $A$ has entries from 1 to $4\cdot10^4$)
/// need this before an eigenvalue iteration.
pub fn balance(a: &DMatrix<f64>) -> (DMatrix<f64>, DVector<f64>) {
    let n = a.nrows();
    let mut m = a.clone();
    let mut d = DVector::from_element(n, 1.0);
    const RADIX: f64 = 2.0;
    for _sweep in 0..100 {
        let mut converged = true;
        for i in 0..n {
            let mut column_norm = 0.0;
            let mut row_norm = 0.0;
            for j in 0..n {
                if j != i {
                    column_norm += m[(j, i)].abs();
                    row_norm += m[(i, j)].abs();
                }
            }
            if column_norm == 0.0 || row_norm == 0.0 {
                continue;
            }
            let total = column_norm + row_norm;
            let mut f = 1.0;
            let mut c = column_norm;
            while c < row_norm / RADIX {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            while c >= row_norm * RADIX {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + row_norm) / f < 0.95 * total {
                converged = false;
                d[i] *= f;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (m, d)
}

/// Eigenvalues of a real square matrix: balanced first (see [`balance`]),
/// then from its real Schur form.
///
/// Below 48 states the project's own double-shift QR (with exceptional
/// shifts, so that it also converges on the repeated eigenvalues of identical
/// subsystems, where nalgebra's `complex_eigenvalues` was seen to spin
/// forever: never call that one directly); from 48 states `faer`'s multishift
/// QR, with the own QR as its fallback. Complex pairs come as $p + i\omega$
/// followed by $p - i\omega$.
///
/// # Errors
/// [`Error::DimensionMismatch`] if `a` is not square, [`Error::NotFinite`]
/// for non-finite entries, [`Error::NoConvergence`] if the QR iteration does
/// not converge.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let e = rispa_core::linalg::eigenvalues(&dmatrix![0.0, 1.0; -4.0, 0.0]).unwrap();
/// assert!((e[0].im.abs() - 2.0).abs() < 1e-15 && e[0].re.abs() < 1e-15);
/// ```
pub fn eigenvalues(a: &DMatrix<f64>) -> Result<Vec<Complex64>> {
    if !a.is_square() {
        return Err(Error::dimension(
            "matrix",
            "a square matrix",
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    if let Some(bad) = a.iter().find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "matrix".into(),
            value: *bad,
        });
    }
    if a.nrows() == 0 {
        return Ok(Vec::new());
    }
    spectrum(a).map_err(|e| Error::NoConvergence {
        method: "real Schur decomposition (double-shift QR)".into(),
        iterations: e.iterations,
        last_change: f64::NAN,
    })
}

/// The eigenvalues of [`eigenvalues`] without its checks (the Riccati
/// solvers' closed loops, whose entries are finite by construction). Always
/// balanced: a closed loop $A - BK$ with a large gain can have a norm many
/// orders above its eigenvalues, which an unbalanced QR computes only to
/// $\varepsilon\lVert A - BK\rVert$ (and may then put on the wrong side of the axis).
pub(crate) fn spectrum(
    m: &DMatrix<f64>,
) -> std::result::Result<Vec<Complex64>, SchurNoConvergence> {
    let (balanced, _) = balance(m);
    if m.nrows() < BLOCKED_ORDER {
        return schur_eigenvalues(&balanced);
    }
    match view(&balanced).eigenvalues() {
        Ok(values) if values.iter().all(|v| v.re.is_finite() && v.im.is_finite()) => Ok(values
            .into_iter()
            .map(|v| Complex64::new(v.re, v.im))
            .collect()),
        _ => schur_eigenvalues(&balanced),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn badly_scaled_mass_spring_damper_converges() {
        let (k, c, m) = (785.4, 706.9, 0.02);
        let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]);
        let mut eig = eigenvalues(&a).unwrap();
        eig.sort_by(|x, y| y.re.total_cmp(&x.re));
        // Roots of m s² + c s + k.
        let disc = (c * c - 4.0 * m * k).sqrt();
        assert!((eig[0].re - (-c + disc) / (2.0 * m)).abs() < 1e-8 * eig[0].re.abs());
        assert!((eig[1].re - (-c - disc) / (2.0 * m)).abs() < 1e-8 * eig[1].re.abs());
    }

    #[test]
    fn balancing_keeps_a_similarity() {
        let a = DMatrix::from_row_slice(3, 3, &[1.0, 1e6, 0.0, 1e-6, 2.0, 1e4, 0.0, 1e-4, 3.0]);
        let (b, d) = balance(&a);
        let back = DMatrix::from_diagonal(&d) * b * DMatrix::from_diagonal(&d.map(|v| 1.0 / v));
        assert!((back - &a).amax() < 1e-9 * a.amax());
    }
}
