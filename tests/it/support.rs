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
