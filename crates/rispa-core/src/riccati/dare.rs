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

use super::checks::{
    accepted_solution, check_psd, pbh_diagnosis, solve_lower, solve_lower_transposed,
    solve_with_recovery, Evaluated, Prepared, Scaled,
};
use super::dense::{self, product, reciprocal_condition, symmetrize, symmetrized};
use super::problem::{Equation, Problem, RiccatiOptions, RiccatiSolution, SOLUTION_PSD_TOLERANCE};
use crate::error::{Error, Result};
use crate::lyapunov::{solve_lyapunov_unchecked, Kind};
use nalgebra::DMatrix;

/// Most doubling steps. Convergence needs about $\log_2(36/(1-\rho))$ of them,
/// so 64 covers any closed-loop spectral radius ρ that is distinguishable from 1.
pub const MAX_DOUBLING_STEPS: usize = 64;

/// SDA stops when $\lVert H_{k+1} - H_k\rVert_F \le$ `SDA_TOLERANCE` $\lVert H_{k+1}\rVert_F$.
pub const SDA_TOLERANCE: f64 = 1e-13;

/// The doubling iteration on the scaled problem.
fn doubling(s: &Scaled) -> Result<DMatrix<f64>> {
    // The DARE is prepared with R ≻ 0 (an indefinite R is shifted first).
    debug_assert!(s.sigma.is_none());
    #[cfg(test)]
    if super::problem::test_hooks::FAIL_DOUBLING.get() > 0 {
        super::problem::test_hooks::FAIL_DOUBLING
            .set(super::problem::test_hooks::FAIL_DOUBLING.get() - 1);
        return Err(Error::NoConvergence {
            method: "structure-preserving doubling (failed on purpose by a test)".into(),
            iterations: 0,
            last_change: f64::NAN,
        });
    }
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

/// The correction Δ of a Hewer step: $A_c^\mathsf{T}\Delta A_c - \Delta + \mathcal R = 0$, by
/// Smith's doubling (blocked products; `exact` = false) with Bartels–Stewart
/// if that does not converge, or by Bartels–Stewart alone (`exact`).
fn stein(ac: &DMatrix<f64>, res: &DMatrix<f64>, exact: bool) -> Option<DMatrix<f64>> {
    if !exact {
        if let Some(dx) = dense::stein_smith(ac, res) {
            return Some(dx);
        }
    }
    solve_lyapunov_unchecked(&ac.transpose(), res, Kind::Discrete, "Hewer (Newton)")
        .ok()
        .map(|(dx, _)| dx)
}

/// Hewer's Newton steps: $X \leftarrow X + \Delta$ with
/// $A_c^\mathsf{T}\Delta A_c - \Delta + \mathcal R(X) = 0$, $A_c = \hat A - \hat BK(X)$,
/// each kept only if it lowers the residual. Smith's doubling solves the
/// correction to the few digits a Newton step needs; once steps stall, they
/// are redone with Bartels–Stewart (an ill-conditioned closed loop limits
/// Smith's answer, not the Newton step).
fn hewer(s: &Scaled, mut x: DMatrix<f64>, max_steps: usize) -> DMatrix<f64> {
    let Some((mut res, mut rel, mut k)) = residual(s, &x) else {
        return x;
    };
    let mut exact = false;
    for _ in 0..max_steps {
        if !(rel > 2.0 * f64::EPSILON) {
            break;
        }
        let ac = &s.a - product(&s.bh, false, &k, false);
        let Some(dx) = stein(&ac, &res, exact) else {
            break;
        };
        let mut x_new = &x + dx;
        symmetrize(&mut x_new);
        let Some((res_new, rel_new, k_new)) = residual(s, &x_new) else {
            break;
        };
        let improved = rel_new < rel;
        let ratio = rel_new / rel;
        if improved {
            x = x_new;
            res = res_new;
            rel = rel_new;
            k = k_new;
        }
        // Quadratic convergence shows as a large drop; stop once steps gain little.
        if !improved || ratio > 0.9 {
            if !exact {
                exact = true;
                continue;
            }
            break;
        }
    }
    x
}

/// Most Hewer steps from a stabilizing gain in the fallback.
const FALLBACK_HEWER_STEPS: usize = 60;

/// Hewer's iteration from a stabilizing gain (the DARE's Kleinman iteration),
/// for data where doubling is inaccurate (a huge, ill-conditioned X): $K_0$
/// from the DARE with the well-scaled weights $Q_0 = I$ and inputs scaled to
/// unit norm, then $X_{j+1}$ from
/// $A_c^\mathsf{T}XA_c - X + \hat Q + K_j^\mathsf{T}K_j = 0$, $A_c = \hat A - \hat BK_j$
/// (Bartels–Stewart), which decreases monotonically to the stabilizing X from
/// any stabilizing start; Newton steps polish the result.
fn hewer_fallback(s: &Scaled, max_steps: usize) -> Option<DMatrix<f64>> {
    let n = s.a.nrows();
    let b_norm = s.bh.norm();
    if !(b_norm > 0.0) {
        return None;
    }
    let aux = Scaled {
        a: s.a.clone(),
        bh: &s.bh / b_norm,
        q: DMatrix::identity(n, n),
        t: vec![1.0; n],
        alpha: 1.0,
        sigma: None,
    };
    let x0 = doubling(&aux).ok()?;
    let (_, _, k0) = residual(&aux, &x0)?;
    let mut k = k0 / b_norm;
    // Hewer's iteration needs a stabilizing start.
    let start = crate::linalg::spectrum(&(&s.a - product(&s.bh, false, &k, false))).ok()?;
    if !start.iter().all(|e| e.norm() < 1.0) {
        return None;
    }
    let mut x = DMatrix::zeros(n, n);
    for _ in 0..FALLBACK_HEWER_STEPS {
        let ac = &s.a - product(&s.bh, false, &k, false);
        let rhs = &s.q + k.transpose() * &k;
        let x_new = stein(&ac, &rhs, true)?;
        if !x_new.iter().all(|v| v.is_finite()) {
            return None;
        }
        let change = (&x_new - &x).norm() / x_new.norm().max(f64::MIN_POSITIVE);
        x = x_new;
        symmetrize(&mut x);
        let (_, _, k_new) = residual(s, &x)?;
        k = k_new;
        if change < 1e-13 {
            break;
        }
    }
    Some(hewer(s, x, max_steps))
}

/// The original data of a DARE, which every answer is checked on (`q` and `r`
/// symmetrized).
pub(crate) struct Original<'a> {
    pub a: &'a DMatrix<f64>,
    pub b: &'a DMatrix<f64>,
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub s: Option<&'a DMatrix<f64>>,
    /// Whether $\begin{bmatrix}Q & S\\\\ S^\mathsf{T} & R\end{bmatrix} \succeq 0$ (then X ⪰ 0 is checked).
    pub weight_psd: bool,
}

/// Evaluates the DARE residual of `x` on the original data (`Err` if
/// $R + B^\mathsf{T}XB$ is numerically singular).
fn evaluate(o: &Original<'_>, x: &DMatrix<f64>) -> Result<Evaluated> {
    let (a, b) = (o.a, o.b);
    let xa = product(x, false, a, false);
    let ata = product(a, true, &xa, false);
    let mut f = product(b, true, &xa, false);
    if let Some(s) = o.s {
        f += s.transpose();
    }
    let mut mm = b.transpose() * x * b;
    mm += &o.r;
    symmetrize(&mut mm);
    // R + BᵀXB ≻ 0 for a positive semidefinite weight (X ⪰ 0 then); otherwise it
    // need only be invertible.
    let (gain, quad) = match mm.clone().cholesky() {
        Some(chol) => {
            let l = chol.unpack();
            let w = solve_lower(&l, &f);
            (solve_lower_transposed(&l, &w), w.transpose() * &w)
        }
        None => {
            let rcond = reciprocal_condition(&mm);
            let gain = mm
                .clone()
                .lu()
                .solve(&f)
                .filter(|_| rcond > f64::EPSILON * mm.nrows() as f64)
                .ok_or_else(|| Error::Singular {
                    what: "r + bᵀ x b (at the computed x)".into(),
                    reciprocal_condition: rcond,
                })?;
            let mut quad = f.transpose() * &gain;
            symmetrize(&mut quad);
            (gain, quad)
        }
    };
    let mut res = &ata - x - &quad + &o.q;
    symmetrize(&mut res);
    let denom = o.q.norm() + ata.norm() + x.norm() + quad.norm();
    let relative_residual = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    Ok(Evaluated {
        res,
        relative_residual,
        denom,
        f,
        gain,
        skeel: super::residual::skeel(&mm),
    })
}

/// Hewer's Newton steps on the original data (used after a shift, whose
/// $X = X' + cI$ loses the digits of $X'$ below $c$), each kept only if it
/// lowers the residual.
pub(crate) fn hewer_original(
    o: &Original<'_>,
    mut x: DMatrix<f64>,
    max_steps: usize,
) -> DMatrix<f64> {
    let Ok(mut now) = evaluate(o, &x) else {
        return x;
    };
    let mut exact = false;
    for _ in 0..max_steps {
        if !(now.relative_residual > 2.0 * f64::EPSILON) {
            break;
        }
        let ac = o.a - product(o.b, false, &now.gain, false);
        let Some(dx) = stein(&ac, &now.res, exact) else {
            break;
        };
        let mut x_new = &x + dx;
        symmetrize(&mut x_new);
        let Ok(next) = evaluate(o, &x_new) else {
            break;
        };
        let improved = next.relative_residual < now.relative_residual;
        let ratio = next.relative_residual / now.relative_residual;
        if improved {
            x = x_new;
            now = next;
        }
        if !improved || ratio > 0.9 {
            if !exact {
                exact = true;
                continue;
            }
            break;
        }
    }
    x
}

/// Gain, closed loop and checks on the original data, with Hewer steps there
/// if the residual is still above its rounding floor.
fn finish(
    o: &Original<'_>,
    mut x: DMatrix<f64>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let problem = Problem::new(Equation::Dare, o.a, o.b, &o.q, &o.r).with_s(o.s);
    let mut now = evaluate(o, &x)?;
    let mut floor_abs = now.floor(&problem, &x);
    if now.relative_residual * now.denom > options.floor_factor * floor_abs {
        x = hewer_original(o, x, options.max_refinement_steps);
        now = evaluate(o, &x)?;
        floor_abs = now.floor(&problem, &x);
    }
    if o.weight_psd {
        check_psd("the computed X", &x, SOLUTION_PSD_TOLERANCE)?;
    }
    let residual = (now.relative_residual, now.denom, floor_abs);
    accepted_solution(Equation::Dare, (o.a, o.b), x, now.gain, residual, options)
}

/// The shift that makes the input weight of a DARE positive definite: the DARE
/// of $(A, B, Q, R, S)$ and that of $(A, B, Q + c(A^\mathsf{T}A - I), R + cB^\mathsf{T}B,
/// S + cA^\mathsf{T}B)$ have the same solutions up to $X = X' + cI$, with the same
/// gain and closed loop (substitute $X = X' + cI$). For an R that is singular
/// (or indefinite) but positive definite on the null space of B, some $c > 0$
/// makes $R + cB^\mathsf{T}B \succ 0$; it is chosen to balance the two terms.
///
/// Returns $c$ and the shifted $(Q, R, S)$.
type Shifted = (f64, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

/// See [`Shifted`].
fn shift(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<Shifted> {
    let (n, m) = (a.nrows(), b.ncols());
    let btb = b.transpose() * b;
    let (btb_norm, r_norm) = (btb.norm(), r.norm());
    if !(btb_norm > 0.0) {
        return Err(Error::NotPositiveDefinite {
            what: "r (b is zero, so r + bᵀxb = r)".into(),
            min_eigenvalue: r.clone().symmetric_eigen().eigenvalues.min(),
        });
    }
    let ata = a.transpose() * a;
    // Balance c·BᵀB against R, or (R = 0) the shift of Q against Q.
    let base = if r_norm > 0.0 {
        r_norm / btb_norm
    } else {
        q.norm().max(f64::MIN_POSITIVE) / (ata.norm() + 1.0)
    };
    let mut c = base.max(f64::MIN_POSITIVE);
    for _ in 0..12 {
        let mut rs = r + &btb * c;
        symmetrize(&mut rs);
        let eig = rs.clone().symmetric_eigen().eigenvalues;
        if eig.min() > super::checks::R_DEFINITENESS_TOLERANCE * m as f64 * eig.max() * 1e4 {
            let mut qs = q + (&ata - DMatrix::identity(n, n)) * c;
            symmetrize(&mut qs);
            let ss = match s {
                Some(s) => s + a.transpose() * b * c,
                None => a.transpose() * b * c,
            };
            return Ok((c, qs, rs, ss));
        }
        c *= 10.0;
    }
    Err(Error::NotPositiveDefinite {
        what: "r on the null space of b (r + bᵀxb is singular for every x)".into(),
        min_eigenvalue: r.clone().symmetric_eigen().eigenvalues.min(),
    })
}

/// Solves a validated DARE: directly when R ≻ 0, else through [`shift`].
pub(crate) fn solve_checked(
    problem: &Problem<'_>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let Problem { a, b, q, r, s, .. } = *problem;
    match problem.prepare(s_name) {
        Ok(p) => {
            let original = Original {
                a,
                b,
                q: p.q.clone(),
                r: symmetrized(r),
                s,
                weight_psd: p.weight_psd,
            };
            solve(&p, 0.0, &original, options)
        }
        Err(Error::Singular { .. } | Error::NotPositiveDefinite { .. }) => {
            let original = Original {
                a,
                b,
                q: symmetrized(q),
                r: symmetrized(r),
                s,
                weight_psd: super::checks::weight_is_psd(q, r, s),
            };
            let (c, qs, rs, ss) = shift(a, b, &original.q, &original.r, s)?;
            let p = super::checks::prepare(a, b, &qs, &rs, Some(&ss), s_name)?;
            solve(&p, c, &original, options)
        }
        Err(e) => Err(e),
    }
}

/// Solves the DARE of `p` (the original one, or its shifted form with `shift`
/// $= c$) and checks $X = X' + cI$ on the original data.
pub(crate) fn solve(
    p: &Prepared,
    shift: f64,
    original: &Original<'_>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    // SDA gives no eigenvalues to look at, so the boundary PBH tests run first.
    if let Some(e) = pbh_diagnosis(p, Equation::Dare, false) {
        return Err(e);
    }
    // X = X' + cI of the scaled solution X̂', checked on the original data.
    let finish_scaled = |scaled: &Scaled, xh: &DMatrix<f64>| -> Result<RiccatiSolution> {
        let mut x = scaled.unscale(xh);
        if shift != 0.0 {
            for i in 0..x.nrows() {
                x[(i, i)] += shift;
            }
            x = hewer_original(original, x, options.max_refinement_steps);
        }
        finish(original, x, options)
    };
    let attempt = |balance_states: bool| -> Result<RiccatiSolution> {
        let scaled = Scaled::new(p, balance_states);
        let xh = doubling(&scaled)?;
        let xh = hewer(&scaled, xh, options.max_refinement_steps);
        finish_scaled(&scaled, &xh)
    };
    solve_with_recovery(
        p,
        Equation::Dare,
        options.balance,
        attempt,
        // A stabilizable problem whose doubling lost the solution (a huge X).
        |scaled| {
            hewer_fallback(scaled, options.max_refinement_steps)
                .map(|xh| finish_scaled(scaled, &xh))
        },
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::riccati::checks::prepare;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    /// A random DARE with a stable A (spectral radius 0.9 at most, by the
    /// 2-norm), Q = I, R = I: well conditioned, X of order one.
    fn problem(n: usize, m: usize, rng: &mut ChaCha8Rng) -> [DMatrix<f64>; 4] {
        let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
        let a = &a * (0.9 / a.clone().svd(false, false).singular_values.max());
        let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
        [a, b, DMatrix::identity(n, n), DMatrix::identity(m, m)]
    }

    #[test]
    fn the_reciprocal_condition_is_one_over_the_1_norm_condition() {
        let m = DMatrix::from_diagonal(&nalgebra::dvector![2.0, 1e-3]);
        // ‖M‖₁ = 2, ‖M⁻¹‖₁ = 1000.
        assert!((reciprocal_condition(&m) - 5e-4).abs() < 1e-18);
        let m = nalgebra::dmatrix![1.0, 2.0; 3.0, 4.0];
        // ‖M‖₁ = 6, M⁻¹ = [−2, 1; 1.5, −0.5], ‖M⁻¹‖₁ = 3.5.
        assert!((reciprocal_condition(&m) - 1.0 / 21.0).abs() < 1e-15);
        assert_eq!(reciprocal_condition(&DMatrix::zeros(2, 2)), 0.0);
    }

    /// The shift is the documented transformation, with c balancing c·BᵀB
    /// against R, ten times larger until R + cBᵀB is definite.
    #[test]
    fn the_shift_is_exact_and_balanced() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let [a, b, q, _] = problem(4, 2, &mut rng);
        let s = DMatrix::from_fn(4, 2, |_, _| rng.random_range(-0.1..0.1));
        // R singular: zero on the second input.
        let r = DMatrix::from_diagonal(&nalgebra::dvector![1.0, 0.0]);
        let (c, qs, rs, ss) = shift(&a, &b, &q, &r, Some(&s)).unwrap();
        let btb = b.transpose() * &b;
        let want_c = r.norm() / btb.norm();
        assert!(
            c == want_c || c == 10.0 * want_c || c == 100.0 * want_c,
            "seed {seed}: c = {c}"
        );
        let close =
            |x: &DMatrix<f64>, y: &DMatrix<f64>| (x - y).norm() <= 1e-14 * y.norm().max(1.0);
        assert!(
            close(
                &qs,
                &(&q + (a.transpose() * &a - DMatrix::identity(4, 4)) * c)
            ),
            "seed {seed}"
        );
        assert!(close(&rs, &(&r + &btb * c)), "seed {seed}");
        assert!(close(&ss, &(&s + a.transpose() * &b * c)), "seed {seed}");
        assert!(rs.symmetric_eigen().eigenvalues.min() > 0.0, "seed {seed}");
        // Without a cross term the shifted S is cAᵀB alone.
        let (c, _, _, ss) = shift(&a, &b, &q, &r, None).unwrap();
        assert!(close(&ss, &(a.transpose() * &b * c)), "seed {seed}");
        // R = 0: c balances the shift of Q against Q.
        let (c, ..) = shift(&a, &b, &q, &DMatrix::zeros(2, 2), None).unwrap();
        let base = q.norm() / ((a.transpose() * &a).norm() + 1.0);
        assert!(
            [1.0, 10.0, 100.0, 1e3].iter().any(|f| c == f * base),
            "seed {seed}: c = {c}"
        );
        // B = 0 leaves R as it is.
        let err = shift(&a, &DMatrix::zeros(4, 2), &q, &r, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("b is zero"), "{err}");
        // R negative on the null space of B: no shift helps.
        let b1 = DMatrix::from_fn(4, 2, |i, j| if j == 0 { b[(i, 0)] } else { 0.0 });
        let err = shift(
            &a,
            &b1,
            &q,
            &DMatrix::from_diagonal(&nalgebra::dvector![1.0, -1.0]),
            None,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("null space of b"), "{err}");
    }

    /// Hewer's steps take a perturbed X back to the rounding level, on the
    /// scaled problem and on the original data, keeping only steps that gain.
    #[test]
    fn hewer_polishes_a_perturbed_solution() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for case in 0..10 {
            let [a, b, q, r] = problem(5, 2, &mut rng);
            let p = prepare(&a, &b, &q, &r, None, "s").unwrap();
            let s = Scaled::new(&p, true);
            let exact = hewer(&s, doubling(&s).unwrap(), 10);
            let noise = DMatrix::from_fn(5, 5, |_, _| rng.random_range(-1.0..1.0));
            let mut start = &exact + (&noise + noise.transpose()) * (1e-3 * exact.norm());
            symmetrize(&mut start);
            let (_, rel_start, _) = residual(&s, &start).unwrap();
            let polished = hewer(&s, start.clone(), 10);
            let (_, rel, _) = residual(&s, &polished).unwrap();
            assert!(
                rel < 1e-14,
                "seed {seed}, case {case}: {rel:e} from {rel_start:e}"
            );
            let original = Original {
                a: &a,
                b: &b,
                q: q.clone(),
                r: r.clone(),
                s: None,
                weight_psd: true,
            };
            let x = s.unscale(&exact);
            let mut off = &x + (&noise + noise.transpose()) * (1e-3 * x.norm());
            symmetrize(&mut off);
            let polished = hewer_original(&original, off, 10);
            let rel = evaluate(&original, &polished).unwrap().relative_residual;
            assert!(
                rel < 1e-14,
                "seed {seed}, case {case}: original data, {rel:e}"
            );
        }
    }

    /// The evaluation on the original data is the residual of the module
    /// docs (checked against `dare_residual`, an independent evaluation, at
    /// an X far from the solution), for a definite and for an indefinite
    /// R + BᵀXB (Cholesky, and the LU solve).
    #[test]
    fn the_original_data_evaluation_is_the_dare_residual() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let [a, b, q, r] = problem(4, 2, &mut rng);
        let s = DMatrix::from_fn(4, 2, |_, _| rng.random_range(-0.1..0.1));
        for r in [
            r.clone(),
            DMatrix::from_diagonal(&nalgebra::dvector![1.0, -3.0]),
        ] {
            let original = Original {
                a: &a,
                b: &b,
                q: q.clone(),
                r: r.clone(),
                s: Some(&s),
                weight_psd: false,
            };
            let x = DMatrix::identity(4, 4) * 0.5;
            let got = evaluate(&original, &x).unwrap();
            let want = crate::riccati::dare_residual(&a, &b, &q, &r, Some(&s), None, &x).unwrap();
            assert!(
                (got.relative_residual - want).abs() <= 1e-12 * want,
                "seed {seed}: {:e} vs {want:e}",
                got.relative_residual
            );
            // The gain solves (R + BᵀXB)K = BᵀXA + Sᵀ.
            let mm = &r + b.transpose() * &x * &b;
            let f = b.transpose() * &x * &a + s.transpose();
            assert!(
                (&mm * &got.gain - &f).norm() <= 1e-12 * f.norm(),
                "seed {seed}"
            );
        }
    }

    /// Doubling stops on the change relative to X: an X of order 1e8 (and
    /// one of order 1e-8) converges to the DARE's solution just the same.
    #[test]
    fn doubling_converges_relative_to_the_size_of_x() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let [a, b, q, r] = problem(4, 2, &mut rng);
        // The large X, unscaled, is only as accurate as doubling gets it
        // (the refinement that follows does the rest).
        for (q_scale, bound) in [(1e8, 1e-7), (1e-14, 1e-9)] {
            let q = &q * q_scale;
            let p = prepare(&a, &b, &q, &r, None, "s").unwrap();
            // Unscaled (T = I, α = 1), so that X keeps its size.
            let mut s = Scaled::new(&p, false);
            s.bh *= s.alpha.sqrt();
            s.q /= s.alpha;
            s.alpha = 1.0;
            let x = doubling(&s).unwrap_or_else(|e| panic!("seed {seed}, Q × {q_scale:e}: {e}"));
            let (_, rel, _) = residual(&s, &x).unwrap();
            // An absolute stop would never come for the large X and come far
            // too early for the small one.
            assert!(rel < bound, "seed {seed}, Q × {q_scale:e}: {rel:e}");
        }
    }
}
