//! CARE by the matrix sign function of the Hamiltonian (Roberts; Byers 1987).
//!
//! The Newton iteration $Z_{k+1} = \tfrac12(c_kZ_k + (c_kZ_k)^{-1})$ from
//! $Z_0 = H$ converges quadratically to $S = \mathrm{sign}(H)$ when $H$ has no
//! eigenvalues on the imaginary axis; the determinant scaling
//! $c_k = |\det Z_k|^{-1/2n}$ (Byers) cuts the initial linear phase to a few
//! steps. Every iterate is Hamiltonian ($JZ_k$ symmetric), which is restored
//! exactly after each step. The stable invariant subspace $[I; X]$ of $H$ is the
//! null space of $S + I$, so $X$ solves the consistent overdetermined system
//! $\begin{bmatrix}S_{12}\\\\ S_{22} + I\end{bmatrix}X = -\begin{bmatrix}S_{11} + I\\\\ S_{21}\end{bmatrix}$
//! (least squares by QR). The work is about ten inverses of the 2n×2n iterate
//! (`dense::Inverter`: Gauss–Jordan, blocked from order 48 so that its flops
//! are matrix products) and one QR, which is why it beats the Schur method at
//! every size measured.

use super::checks::Scaled;
use super::dense::Inverter;
use crate::error::{Error, Result};
use faer::linalg::solvers::SolveLstsq;
use faer::Mat;
use nalgebra::DMatrix;

/// Most Newton steps of the sign iteration. With determinant scaling a
/// well-separated spectrum needs about ten.
pub const MAX_SIGN_STEPS: usize = 60;

/// The iteration stops after the step whose change
/// $\lVert Z_{k+1} - Z_k\rVert_1 / \lVert Z_{k+1}\rVert_1$ falls to `SIGN_TOLERANCE`:
/// the change of a step is about the error before it, and the convergence is
/// quadratic, so the error left is about its square (1e-12). The
/// Newton–Kleinman step that follows removes the rest; iterating to rounding
/// level would cost one or two more inverses of the 2n×2n iterate for nothing.
pub const SIGN_TOLERANCE: f64 = 1e-6;

/// Solves the scaled CARE $\hat A^\mathsf{T}X + X\hat A - X\hat G X + \hat Q = 0$
/// by the sign function of its Hamiltonian.
///
/// Fails with [`Error::EigenvaluesOnBoundary`] when an iterate is singular or
/// the limit does not split the spectrum evenly, [`Error::NoConvergence`] when
/// the iteration stalls (eigenvalues near the axis), and
/// [`Error::IllConditioned`] when the subspace system is (nearly) rank deficient.
#[allow(clippy::too_many_lines)] // numerical kernel: the scaled Newton iteration of the matrix sign function
pub(crate) fn solve(s: &Scaled) -> Result<DMatrix<f64>> {
    #[cfg(test)]
    if super::problem::test_hooks::FAIL_SIGN.get() {
        return Err(Error::NoConvergence {
            method: "matrix sign function (failed on purpose by a test)".into(),
            iterations: 0,
            last_change: f64::NAN,
        });
    }
    let n = s.a.nrows();
    let nn = 2 * n;
    let g = s.g();
    // Column-major 2n×2n iterate.
    let mut z = vec![0.0; nn * nn];
    for j in 0..nn {
        for i in 0..nn {
            z[j * nn + i] = match (i < n, j < n) {
                (true, true) => s.a[(i, j)],
                (true, false) => -g[(i, j - n)],
                (false, true) => -s.q[(i - n, j)],
                (false, false) => -s.a[(j - n, i - n)],
            };
        }
    }
    let mut inv = vec![0.0; nn * nn];
    let mut work = Inverter::new(nn);
    let mut scaling = true;
    let mut last_change = f64::INFINITY;
    let mut converged = false;
    for _ in 0..MAX_SIGN_STEPS {
        inv.copy_from_slice(&z);
        let Some(log_det) = work.invert(&mut inv) else {
            return Err(Error::EigenvaluesOnBoundary {
                distance: 0.0,
                tolerance: f64::EPSILON,
            });
        };
        let c = if scaling {
            (-log_det / nn as f64).exp()
        } else {
            1.0
        };
        let (half_c, half_inv_c) = (0.5 * c, 0.5 / c);
        let (mut diff, mut norm) = (0.0, 0.0);
        for (zi, vi) in z.iter_mut().zip(&inv) {
            let next = half_c * *zi + half_inv_c * vi;
            diff += (next - *zi).abs();
            norm += next.abs();
            *zi = next;
        }
        restore_hamiltonian(&mut z, n);
        let change = diff / norm;
        if !change.is_finite() {
            break;
        }
        last_change = change;
        if change <= SIGN_TOLERANCE {
            converged = true;
            break;
        }
        if change < 1e-2 {
            // Scaling only helps far from the limit; near it, it slows the
            // quadratic convergence down.
            scaling = false;
        }
    }
    if !converged {
        return Err(Error::NoConvergence {
            method: "matrix sign function (scaled Newton iteration)".into(),
            iterations: MAX_SIGN_STEPS,
            last_change,
        });
    }
    let at = |i: usize, j: usize| z[j * nn + i];
    // trace(sign H) = (#unstable − #stable) eigenvalues: 0 for a split n/n.
    let trace: f64 = (0..nn).map(|i| at(i, i)).sum();
    if !(trace.abs() < 0.5) {
        return Err(Error::EigenvaluesOnBoundary {
            distance: 0.0,
            tolerance: f64::EPSILON,
        });
    }
    // [S₁₂; S₂₂ + I] X = −[S₁₁ + I; S₂₁].
    if n < super::dense::BLOCKED_ORDER {
        return small_subspace_solve(&z, n);
    }
    let lhs = Mat::<f64>::from_fn(nn, n, |i, j| {
        at(i, j + n) + if i == j + n { 1.0 } else { 0.0 }
    });
    let mut rhs = Mat::<f64>::from_fn(nn, n, |i, j| -(at(i, j) + if i == j { 1.0 } else { 0.0 }));
    let qr = lhs.qr();
    // Rank check on R: its diagonal relative to its largest entry.
    let r = qr.R();
    let condition = subspace_condition((0..n).map(|i| r[(i, i)]))?;
    qr.solve_lstsq_in_place(rhs.as_mut());
    let x = DMatrix::from_fn(n, n, |i, j| 0.5 * (rhs[(i, j)] + rhs[(j, i)]));
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::IllConditioned { condition });
    }
    Ok(x)
}

/// The rank check of the subspace system: the spread of R's diagonal (from
/// its QR factorization), which must stay below the subspace condition limit.
fn subspace_condition(diagonal: impl Iterator<Item = f64>) -> Result<f64> {
    let (mut rmin, mut rmax) = (f64::INFINITY, 0.0f64);
    for d in diagonal {
        rmin = rmin.min(d.abs());
        rmax = rmax.max(d.abs());
    }
    let condition = rmax / rmin;
    if !(condition < super::problem::SUBSPACE_CONDITION_LIMIT) {
        return Err(Error::IllConditioned { condition });
    }
    Ok(condition)
}

/// The subspace least-squares solve of [`solve`] by nalgebra's Householder QR,
/// which below [`super::dense::BLOCKED_ORDER`] states costs less than
/// `faer`'s set-up. Same rank check, same symmetrization.
fn small_subspace_solve(z: &[f64], n: usize) -> Result<DMatrix<f64>> {
    let nn = 2 * n;
    let at = |i: usize, j: usize| z[j * nn + i];
    let lhs = DMatrix::from_fn(nn, n, |i, j| {
        at(i, j + n) + if i == j + n { 1.0 } else { 0.0 }
    });
    let rhs = DMatrix::from_fn(nn, n, |i, j| -(at(i, j) + if i == j { 1.0 } else { 0.0 }));
    let qr = lhs.qr();
    let r = qr.r();
    let condition = subspace_condition(r.diagonal().iter().copied())?;
    let qt_rhs = qr.q().tr_mul(&rhs);
    let y = r
        .solve_upper_triangular(&qt_rhs)
        .ok_or(Error::IllConditioned { condition })?;
    let x = DMatrix::from_fn(n, n, |i, j| 0.5 * (y[(i, j)] + y[(j, i)]));
    if !x.iter().all(|v| v.is_finite()) {
        return Err(Error::IllConditioned { condition });
    }
    Ok(x)
}

/// Makes $Z = \begin{bmatrix}E & F\\\\ G & H\end{bmatrix}$ exactly Hamiltonian:
/// $H = -E^\mathsf{T}$, $F = F^\mathsf{T}$, $G = G^\mathsf{T}$ (the nearest such matrix).
fn restore_hamiltonian(z: &mut [f64], n: usize) {
    let nn = 2 * n;
    let ix = |i: usize, j: usize| j * nn + i;
    for j in 0..n {
        for i in 0..n {
            // E and −Hᵀ averaged.
            let e = 0.5 * (z[ix(i, j)] - z[ix(j + n, i + n)]);
            z[ix(i, j)] = e;
            z[ix(j + n, i + n)] = -e;
        }
        for i in (j + 1)..n {
            let f = 0.5 * (z[ix(i, j + n)] + z[ix(j, i + n)]);
            z[ix(i, j + n)] = f;
            z[ix(j, i + n)] = f;
            let g = 0.5 * (z[ix(i + n, j)] + z[ix(j + n, i)]);
            z[ix(i + n, j)] = g;
            z[ix(j + n, i)] = g;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::riccati::checks::prepare_with;
    use rand::Rng;

    /// The subspace system's condition is the spread of R's diagonal, by
    /// magnitude; at the limit and beyond (and for a zero pivot) it is refused
    /// with that number.
    #[test]
    fn the_subspace_condition_is_the_spread_of_the_diagonal() {
        assert_eq!(
            subspace_condition([2.0, -0.5, 1.0].into_iter()).unwrap(),
            4.0
        );
        let limit = crate::riccati::SUBSPACE_CONDITION_LIMIT;
        for diagonal in [[1.0, 1.0 / limit], [-3.0, 1e-20], [1.0, 0.0]] {
            let want = diagonal[0].abs() / diagonal[1].abs();
            match subspace_condition(diagonal.into_iter()) {
                Err(Error::IllConditioned { condition }) => assert_eq!(condition, want),
                other => panic!("{diagonal:?}: {other:?}"),
            }
        }
    }

    /// The sign function's X before any refinement: its residual is about
    /// the square of the iteration's last change (1e-12), on both subspace
    /// solves (nalgebra's below `BLOCKED_ORDER` states, faer's from there).
    #[test]
    fn the_sign_function_solves_the_care_before_refinement() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for n in [6, super::super::dense::BLOCKED_ORDER + 2] {
            let m = 3;
            let mut draw =
                |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
            // Stable with a margin of about one: a well-conditioned X.
            let a = draw(n, n) - DMatrix::identity(n, n) * (n as f64).sqrt();
            let b = draw(n, m);
            let q = DMatrix::identity(n, n);
            let r = DMatrix::identity(m, m);
            let p = prepare_with(&a, &b, &q, &r, None, "s", true).unwrap();
            let s = Scaled::new(&p, true);
            let x = solve(&s).unwrap_or_else(|e| panic!("seed {seed}, n = {n}: {e}"));
            assert_eq!(x, x.transpose(), "seed {seed}, n = {n}");
            let g = s.g();
            let res = s.a.transpose() * &x + &x * &s.a - &x * &g * &x + &s.q;
            let denom = s.q.norm() + 2.0 * (s.a.transpose() * &x).norm() + (&x * &g * &x).norm();
            let rel = res.norm() / denom;
            assert!(rel < 1e-10, "seed {seed}, n = {n}: {rel:e}");
        }
    }
}
