//! CARE by the matrix sign function of the Hamiltonian (Roberts; Byers 1987).
//!
//! The Newton iteration $Z_{k+1} = \tfrac12(c_kZ_k + (c_kZ_k)^{-1})$ from
//! $Z_0 = H$ converges quadratically to $S = \mathrm{sign}(H)$ when $H$ has no
//! eigenvalues on the imaginary axis; the determinant scaling
//! $c_k = |\det Z_k|^{-1/2n}$ (Byers) cuts the initial linear phase to a few
//! steps. Every iterate is Hamiltonian ($JZ_k$ symmetric), which is restored
//! exactly after each step. The stable invariant subspace $[I; X]$ of $H$ is the
//! null space of $S + I$, so $X$ solves the consistent overdetermined system
//! $\begin{bmatrix}S_{12}\\ S_{22} + I\end{bmatrix}X = -\begin{bmatrix}S_{11} + I\\ S_{21}\end{bmatrix}$
//! (least squares by QR). The work is about ten LU-based inverses and one QR, all
//! blocked matrix-product-rich kernels of `faer`, which is why it beats the
//! Schur method from about a hundred states on.

use super::care::Scaled;
use crate::error::{Error, Result};
use faer::linalg::solvers::{DenseSolveCore, SolveLstsq};
use faer::Mat;
use nalgebra::DMatrix;

/// Most Newton steps of the sign iteration. With determinant scaling a
/// well-separated spectrum needs about ten.
pub const MAX_SIGN_STEPS: usize = 60;

/// The iteration has converged once $\lVert Z_{k+1} - Z_k\rVert_1 \le$
/// `SIGN_TOLERANCE` $\lVert Z_{k+1}\rVert_1$; one more (quadratically convergent)
/// step follows.
pub const SIGN_TOLERANCE: f64 = 1e-9;

/// Solves the scaled CARE $\hat A^\mathsf{T}X + X\hat A - X\hat G X + \hat Q = 0$
/// by the sign function of its Hamiltonian.
///
/// Fails with [`Error::EigenvaluesOnBoundary`] when an iterate is singular or
/// the limit does not split the spectrum evenly, [`Error::NoConvergence`] when
/// the iteration stalls (eigenvalues near the axis), and
/// [`Error::IllConditioned`] when the subspace system is (nearly) rank deficient.
pub(crate) fn solve(s: &Scaled) -> Result<DMatrix<f64>> {
    let n = s.a.nrows();
    let nn = 2 * n;
    let g = &s.bh * s.bh.transpose();
    let mut z = Mat::<f64>::from_fn(nn, nn, |i, j| match (i < n, j < n) {
        (true, true) => s.a[(i, j)],
        (true, false) => -g[(i, j - n)],
        (false, true) => -s.q[(i - n, j)],
        (false, false) => -s.a[(j - n, i - n)],
    });
    let mut scaling = true;
    let mut finishing = false;
    let mut last_change = f64::INFINITY;
    let mut converged = false;
    for _ in 0..MAX_SIGN_STEPS {
        let lu = z.partial_piv_lu();
        let u = lu.U();
        let mut log_det = 0.0;
        for i in 0..nn {
            let d = u[(i, i)].abs();
            if !(d > 0.0 && d.is_finite()) {
                return Err(Error::EigenvaluesOnBoundary {
                    distance: 0.0,
                    tolerance: f64::EPSILON,
                });
            }
            log_det += d.ln();
        }
        let c = if scaling {
            (-log_det / nn as f64).exp()
        } else {
            1.0
        };
        let inv = lu.inverse();
        let mut next = Mat::<f64>::from_fn(nn, nn, |i, j| 0.5 * (c * z[(i, j)] + inv[(i, j)] / c));
        restore_hamiltonian(&mut next, n);
        let diff = Mat::<f64>::from_fn(nn, nn, |i, j| next[(i, j)] - z[(i, j)]);
        let norm = next.norm_l1();
        let change = diff.norm_l1() / norm;
        z = next;
        if !change.is_finite() {
            break;
        }
        last_change = change;
        if finishing {
            converged = true;
            break;
        }
        if change < 1e-2 {
            // Scaling only helps far from the limit; near it, it slows the
            // quadratic convergence down.
            scaling = false;
        }
        if change <= SIGN_TOLERANCE {
            finishing = true;
        }
    }
    if !converged {
        return Err(Error::NoConvergence {
            method: "matrix sign function (scaled Newton iteration)".into(),
            iterations: MAX_SIGN_STEPS,
            last_change,
        });
    }
    // trace(sign H) = (#unstable − #stable) eigenvalues: 0 for a split n/n.
    let trace: f64 = (0..nn).map(|i| z[(i, i)]).sum();
    if !(trace.abs() < 0.5) {
        return Err(Error::EigenvaluesOnBoundary {
            distance: 0.0,
            tolerance: f64::EPSILON,
        });
    }
    // [S₁₂; S₂₂ + I] X = −[S₁₁ + I; S₂₁].
    let lhs = Mat::<f64>::from_fn(nn, n, |i, j| {
        z[(i, j + n)] + if i == j + n { 1.0 } else { 0.0 }
    });
    let mut rhs = Mat::<f64>::from_fn(nn, n, |i, j| -(z[(i, j)] + if i == j { 1.0 } else { 0.0 }));
    let qr = lhs.qr();
    // Rank check on R: its diagonal relative to its largest entry.
    let r = qr.R();
    let (mut rmin, mut rmax) = (f64::INFINITY, 0.0f64);
    for i in 0..n {
        let d = r[(i, i)].abs();
        rmin = rmin.min(d);
        rmax = rmax.max(d);
    }
    let condition = rmax / rmin;
    if !(condition < super::SUBSPACE_CONDITION_LIMIT) {
        return Err(Error::IllConditioned { condition });
    }
    qr.solve_lstsq_in_place(rhs.as_mut());
    let mut x = DMatrix::from_fn(n, n, |i, j| 0.5 * (rhs[(i, j)] + rhs[(j, i)]));
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::IllConditioned { condition });
    }
    crate::lyapunov::symmetrize(&mut x);
    Ok(x)
}

/// Makes $Z = \begin{bmatrix}E & F\\ G & H\end{bmatrix}$ exactly Hamiltonian:
/// $H = -E^\mathsf{T}$, $F = F^\mathsf{T}$, $G = G^\mathsf{T}$ (the nearest such matrix).
fn restore_hamiltonian(z: &mut Mat<f64>, n: usize) {
    for j in 0..n {
        for i in 0..n {
            // E and −Hᵀ averaged.
            let e = 0.5 * (z[(i, j)] - z[(j + n, i + n)]);
            z[(i, j)] = e;
            z[(j + n, i + n)] = -e;
        }
        for i in (j + 1)..n {
            let f = 0.5 * (z[(i, j + n)] + z[(j, i + n)]);
            z[(i, j + n)] = f;
            z[(j, i + n)] = f;
            let g = 0.5 * (z[(i + n, j)] + z[(j + n, i)]);
            z[(i + n, j)] = g;
            z[(j + n, i)] = g;
        }
    }
}
