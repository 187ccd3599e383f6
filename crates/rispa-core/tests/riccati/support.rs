//! Helpers shared by the Riccati test modules: residuals recomputed from a
//! returned X by the library's plain evaluation (an LU solve, no scaling),
//! independently of the solver's own check.

use nalgebra::DMatrix;
use rispa_core::riccati;

/// The relative CARE residual of `x` (as on `RiccatiSolution::relative_residual`).
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> f64 {
    riccati::care_residual(a, b, q, r, s, None, x).expect("shapes fit")
}

/// The relative DARE residual of `x` (as on `RiccatiSolution::relative_residual`).
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> f64 {
    riccati::dare_residual(a, b, q, r, s, None, x).expect("shapes fit")
}

/// The worst eigenvalue margin of the closed loop A − BK, recomputed from the
/// gain (not the solver's own list): the largest real part, or modulus − 1
/// when `discrete`. Negative for a stable closed loop.
pub fn closed_loop_margin(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    discrete: bool,
) -> f64 {
    rispa_core::linalg::eigenvalues(&(a - b * k))
        .expect("closed-loop eigenvalues")
        .iter()
        .map(|e| if discrete { e.norm() - 1.0 } else { e.re })
        .fold(f64::NEG_INFINITY, f64::max)
}
