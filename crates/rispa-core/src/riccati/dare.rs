//! DARE by the structure-preserving doubling algorithm (SDA) with Newton
//! (Hewer) refinement.
//!
//! With the cross term folded in and $G = BR^{-1}B^\mathsf{T}$, the DARE reads
//! $X = \tilde A^\mathsf{T} X (I + GX)^{-1}\tilde A + \tilde Q$. SDA iterates
//! $$W_k = I + G_kH_k,\quad A_{k+1} = A_kW_k^{-1}A_k,\quad
//! G_{k+1} = G_k + A_kW_k^{-1}G_kA_k^\mathsf{T},\quad
//! H_{k+1} = H_k + A_k^\mathsf{T}H_kW_k^{-1}A_k$$
//! from $(\tilde A, G, \tilde Q)$; $H_k$ converges quadratically to the stabilizing
//! $X$ when the symplectic pencil has no eigenvalues on the unit circle, with
//! error $O(\rho^{2^k})$, ρ the spectral radius of the closed loop. $W_k$ is
//! always invertible ($G_k, H_k \succeq 0$) and $A$ may be singular.

use super::care::Scaled;
use super::checks::{
    check_psd, pbh_diagnosis, solve_lower, solve_lower_transposed, Domain, Prepared,
};
use super::dense::{self, product};
use super::{RiccatiOptions, RiccatiSolution, SOLUTION_PSD_TOLERANCE};
use crate::error::{Error, Result};
use crate::lyapunov::{solve_lyapunov_unchecked, symmetrize, Kind};
use nalgebra::DMatrix;

/// Most doubling steps. Convergence needs about $\log_2(36/(1-\rho))$ of them,
/// so 64 covers any closed-loop spectral radius ρ that is distinguishable from 1.
pub const MAX_DOUBLING_STEPS: usize = 64;

/// SDA stops when $\lVert H_{k+1} - H_k\rVert_F \le$ `SDA_TOLERANCE` $\lVert H_{k+1}\rVert_F$.
pub const SDA_TOLERANCE: f64 = 1e-13;

/// The doubling iteration on the scaled problem.
fn doubling(s: &Scaled) -> Result<DMatrix<f64>> {
    let n = s.a.nrows();
    let mut ak = s.a.clone();
    let mut gk = product(&s.bh, false, &s.bh, true);
    let mut hk = s.q.clone();
    let mut last_change = f64::INFINITY;
    for _ in 0..MAX_DOUBLING_STEPS {
        let w = DMatrix::identity(n, n) + product(&gk, false, &hk, false);
        let Some(mut solved) = dense::lu_solve(&w, &[&ak, &gk]) else {
            return Err(Error::NoConvergence {
                method: "structure-preserving doubling (singular I + GH)".into(),
                iterations: 0,
                last_change,
            });
        };
        let v2 = solved.pop().expect("two right-hand sides");
        let v1 = solved.pop().expect("two right-hand sides");
        let a_next = product(&ak, false, &v1, false);
        let mut g_next = &gk + product(&product(&ak, false, &v2, false), false, &ak, true);
        let mut h_next = &hk + product(&ak, true, &product(&hk, false, &v1, false), false);
        symmetrize(&mut g_next);
        symmetrize(&mut h_next);
        let norm = h_next.norm();
        let change = (&h_next - &hk).norm();
        last_change = if norm > 0.0 { change / norm } else { change };
        if !last_change.is_finite() || !norm.is_finite() {
            break;
        }
        ak = a_next;
        gk = g_next;
        hk = h_next;
        if last_change <= SDA_TOLERANCE {
            return Ok(hk);
        }
    }
    Err(Error::NoConvergence {
        method: "structure-preserving doubling (SDA)".into(),
        iterations: MAX_DOUBLING_STEPS,
        last_change,
    })
}

/// Residual of the scaled DARE
/// $\hat A^\mathsf{T}X\hat A - X - \hat A^\mathsf{T}X\hat B(I + \hat B^\mathsf{T}X\hat B)^{-1}\hat B^\mathsf{T}X\hat A + \hat Q$,
/// its relative size, and the gain $K = (I + \hat B^\mathsf{T}X\hat B)^{-1}\hat B^\mathsf{T}X\hat A$.
fn residual(s: &Scaled, x: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64, DMatrix<f64>)> {
    let m = s.bh.ncols();
    let xa = product(x, false, &s.a, false);
    let ata = product(&s.a, true, &xa, false);
    let f = product(&s.bh, true, &xa, false);
    let mm = DMatrix::identity(m, m) + s.bh.transpose() * x * &s.bh;
    let l = mm.cholesky()?.unpack();
    let w = solve_lower(&l, &f);
    let k = solve_lower_transposed(&l, &w);
    let quad = w.transpose() * &w;
    let mut res = &ata - x - &quad + &s.q;
    symmetrize(&mut res);
    let denom = s.q.norm() + ata.norm() + x.norm() + quad.norm();
    let rel = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    Some((res, rel, k))
}

/// Hewer's Newton steps: $X \leftarrow X + \Delta$ with
/// $A_c^\mathsf{T}\Delta A_c - \Delta + \mathcal R(X) = 0$, $A_c = \hat A - \hat BK(X)$,
/// each kept only if it lowers the residual.
fn hewer(s: &Scaled, mut x: DMatrix<f64>, max_steps: usize) -> DMatrix<f64> {
    let Some((mut res, mut rel, mut k)) = residual(s, &x) else {
        return x;
    };
    for _ in 0..max_steps {
        if !(rel > 2.0 * f64::EPSILON) {
            break;
        }
        let ac = &s.a - product(&s.bh, false, &k, false);
        // Smith's doubling (blocked products) first; Bartels–Stewart if it
        // does not converge.
        let dx = match dense::stein_smith(&ac, &res) {
            Some(dx) => dx,
            None => {
                let Ok((dx, _)) = solve_lyapunov_unchecked(
                    &ac.transpose(),
                    &res,
                    Kind::Discrete,
                    "Hewer (Newton)",
                ) else {
                    break;
                };
                dx
            }
        };
        let mut x_new = &x + dx;
        symmetrize(&mut x_new);
        let Some((res_new, rel_new, k_new)) = residual(s, &x_new) else {
            break;
        };
        if !(rel_new < rel) {
            break;
        }
        let ratio = rel_new / rel;
        x = x_new;
        res = res_new;
        rel = rel_new;
        k = k_new;
        // Quadratic convergence shows as a large drop; stop once steps gain little.
        if ratio > 0.9 {
            break;
        }
    }
    x
}

/// Gain, closed loop and checks on the original data.
fn finish(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: DMatrix<f64>,
    tolerance: f64,
) -> Result<RiccatiSolution> {
    let xa = product(&x, false, a, false);
    let ata = product(a, true, &xa, false);
    let mut f = product(b, true, &xa, false);
    if let Some(s) = s {
        f += s.transpose();
    }
    // X ⪰ 0 (checked first) and R ≻ 0 make R + BᵀXB ≻ 0.
    check_psd("the computed X", &x, SOLUTION_PSD_TOLERANCE)?;
    let mut mm = b.transpose() * &x * b;
    mm += r;
    symmetrize(&mut mm);
    let l = mm
        .clone()
        .cholesky()
        .ok_or_else(|| Error::NotPositiveDefinite {
            what: "r + bᵀ x b (at the computed x)".into(),
            min_eigenvalue: mm.clone().symmetric_eigen().eigenvalues.min(),
        })?
        .unpack();
    let w = solve_lower(&l, &f);
    let gain = solve_lower_transposed(&l, &w);
    let quad = w.transpose() * &w;
    let res = &ata - &x - &quad + &p.q;
    let denom = p.q.norm() + ata.norm() + x.norm() + quad.norm();
    let relative_residual = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    if !(relative_residual <= tolerance) {
        return Err(Error::ResidualTooLarge {
            what: "DARE solution".into(),
            residual: relative_residual,
            tolerance,
        });
    }
    let ac = a - product(b, false, &gain, false);
    let closed_loop_eigenvalues =
        crate::linalg::spectrum(&ac).map_err(|e| Error::NoConvergence {
            method: "real Schur decomposition of the closed loop".into(),
            iterations: e.iterations,
            last_change: f64::NAN,
        })?;
    let radius = closed_loop_eigenvalues
        .iter()
        .map(|e| e.norm())
        .fold(0.0, f64::max);
    if !(radius < 1.0) {
        return Err(Error::UnstableClosedLoop {
            spectral_abscissa: radius - 1.0,
        });
    }
    Ok(RiccatiSolution {
        x,
        gain,
        closed_loop_eigenvalues,
        relative_residual,
    })
}

/// Solves the DARE for validated data.
pub(crate) fn solve(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    // SDA gives no eigenvalues to look at, so the boundary PBH tests run first.
    if let Some(e) = pbh_diagnosis(p, Domain::Discrete, false) {
        return Err(e);
    }
    let attempt = |balance_states: bool| -> Result<RiccatiSolution> {
        let scaled = Scaled::new(p, balance_states);
        let xh = doubling(&scaled)?;
        let xh = hewer(&scaled, xh, options.max_refinement_steps);
        finish(
            p,
            a,
            b,
            r,
            s,
            scaled.unscale(&xh),
            options.residual_tolerance,
        )
    };
    let first = match attempt(options.balance) {
        Ok(sol) => return Ok(sol),
        Err(e) => e,
    };
    if options.balance {
        if let Ok(sol) = attempt(false) {
            return Ok(sol);
        }
    }
    Err(pbh_diagnosis(p, Domain::Discrete, true).unwrap_or(first))
}
