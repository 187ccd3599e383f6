//! Riccati solvers (placeholder: being written).
use crate::error::Result;
use nalgebra::DMatrix;
use num_complex::Complex64;

/// The stabilizing solution of a CARE and what follows from it.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// The stabilizing solution X (symmetric, positive semidefinite).
    pub x: DMatrix<f64>,
    /// The optimal gain K = R⁻¹(BᵀX + Sᵀ), so that u = −Kx.
    pub gain: DMatrix<f64>,
    /// Eigenvalues of A − BK.
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// ‖AᵀX + XA − (XB + S)R⁻¹(BᵀX + Sᵀ) + Q‖_F / (‖Q‖_F + ‖AᵀX + XA‖_F + ‖X B R⁻¹ Bᵀ X‖_F)
    pub relative_residual: f64,
}

/// Solves the continuous algebraic Riccati equation.
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<CareSolution> {
    let _ = (a, b, q, r, s);
    unimplemented!("being written")
}
