//! CARE by the ordered real Schur form of the Hamiltonian (Laub's method),
//! with symplectic balancing, scaling and Newton–Kleinman refinement.

use super::checks::{
    accepted_solution, check_psd, pbh_diagnosis, signed_columns, solve_with_recovery, Evaluated,
    Prepared, Scaled,
};
use super::dense::symmetrize;
use super::dense::{self, product};
use super::problem::{
    CareMethod, Equation, Problem, RiccatiOptions, RiccatiSolution, HAMILTONIAN_AXIS_TOLERANCE,
    SOLUTION_PSD_TOLERANCE, SUBSPACE_CONDITION_LIMIT,
};
use super::schur::{quasi_triangular_eigenvalues, real_schur, reorder};
use super::sign;
use crate::error::{Error, Result};
use crate::lyapunov::{solve_lyapunov_unchecked, Kind};
use nalgebra::DMatrix;

/// Relative distance of a Hamiltonian eigenvalue from the axis below which the
/// PBH tests run (about √ε, the perturbation of a Jordan pair on the axis).
const NEAR_AXIS: f64 = 1e-7;

/// Residual of the scaled CARE $\hat A^\mathsf{T}X + X\hat A - X\hat B\hat B^\mathsf{T}X + \hat Q$
/// and its relative size.
fn residual(s: &Scaled, x: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
    let m = product(&s.a, true, x, false);
    let f = product(&s.bh, true, x, false);
    let quad = product(
        &f,
        true,
        &super::checks::signed_rows(&f, s.sigma.as_deref()),
        false,
    );
    let mut res = &m + m.transpose() + &s.q - &quad;
    symmetrize(&mut res);
    let denom = s.q.norm() + 2.0 * m.norm() + quad.norm();
    let rel = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    (res, rel)
}

/// Relative residual at which Newton–Kleinman refinement stops after its first
/// step (the accuracy promised for well-conditioned problems).
pub const REFINEMENT_TARGET: f64 = 1e-12;

/// Residual above which stalled Newton–Kleinman steps are redone with the
/// Bartels–Stewart Lyapunov solve, below 48 states (where it is cheap): a
/// little above the rounding floor of the badly scaled problems, so that it
/// runs only where the sign-function solve limited the step (CAREX 2.8).
const SMALL_SCHUR_RETRY: f64 = 1e-11;

/// The same from 48 states, where a Schur form costs several sign-function
/// solves: only short of the 1e-10 promised there.
const LARGE_SCHUR_RETRY: f64 = 1e-10;

/// Newton–Kleinman refinement with exact line search (Benner and Byers, 1998):
/// $\Delta$ solves $A_c^\mathsf{T}\Delta + \Delta A_c + \mathcal R(X) = 0$ with
/// $A_c = \hat A - \hat G X$, and then
/// $\mathcal R(X + t\Delta) = (1 - t)\mathcal R(X) - t^2\Delta\hat G\Delta$, so the step
/// length $t \in (0, 2]$ minimizing $\lVert\mathcal R(X + t\Delta)\rVert_F$ is found from
/// a quartic. The plain Newton step ($t = 1$) converges quadratically near the
/// solution; the line search makes it converge from the poor starting points of
/// ill-conditioned problems too. A step is kept only if the residual falls.
pub(crate) fn newton_kleinman(
    s: &Scaled,
    mut x: DMatrix<f64>,
    max_steps: usize,
    stop_ratio: f64,
) -> (DMatrix<f64>, f64) {
    let (mut res, mut rel) = residual(s, &x);
    // The sign-function Lyapunov solve is cheap but, on an ill-conditioned
    // closed loop, only as accurate as that conditioning allows; once its
    // steps stall above `schur_retry`, the steps use Bartels–Stewart.
    let n = s.a.nrows();
    let schur_retry = if n < dense::BLOCKED_ORDER {
        SMALL_SCHUR_RETRY
    } else {
        LARGE_SCHUR_RETRY
    };
    let mut bartels_stewart = false;
    for step in 0..max_steps {
        // After the first step, one that already reached the target accuracy
        // ends the refinement: a further Newton step rarely gains below it
        // (the rounding floor of ill-conditioned problems).
        if !(rel > 2.0 * f64::EPSILON) || (step > 0 && rel <= REFINEMENT_TARGET) {
            break;
        }
        let ac = &s.a
            - product(
                &s.bh_signed(),
                false,
                &product(&s.bh, true, &x, false),
                false,
            );
        let by_sign = if bartels_stewart {
            None
        } else {
            dense::lyapunov_sign(&ac, &res)
        };
        let dx = match by_sign {
            Some(dx) => dx,
            None => {
                let sol = solve_lyapunov_unchecked(
                    &ac.transpose(),
                    &res,
                    Kind::Continuous,
                    "Newton–Kleinman",
                );
                let Ok((dx, _)) = sol else {
                    break;
                };
                dx
            }
        };
        let db = product(&dx, false, &s.bh, false);
        let v = product(&signed_columns(&db, s.sigma.as_deref()), false, &db, true);
        let t = line_search(&res, &v);
        let mut x_new = &x + dx * t;
        symmetrize(&mut x_new);
        let (res_new, rel_new) = residual(s, &x_new);
        let improved = rel_new < rel;
        let ratio = rel_new / rel;
        if improved {
            x = x_new;
            res = res_new;
            rel = rel_new;
        }
        // Quadratic convergence shows as a large drop; stop once steps gain little.
        if !improved || ratio > stop_ratio {
            if !bartels_stewart && rel > schur_retry {
                bartels_stewart = true;
                #[cfg(test)]
                super::problem::test_hooks::BARTELS_STEWART_RETRIES
                    .set(super::problem::test_hooks::BARTELS_STEWART_RETRIES.get() + 1);
                continue;
            }
            break;
        }
    }
    (x, rel)
}

/// The $t \in (0, 2]$ minimizing $f(t) = \lVert(1 - t)R - t^2V\rVert_F^2
/// = \alpha(1-t)^2 - 2\beta t^2(1-t) + \gamma t^4$, with $\alpha = \lVert R\rVert^2$,
/// $\beta = \langle R, V\rangle$, $\gamma = \lVert V\rVert^2$; 1 if that is as good.
fn line_search(r: &DMatrix<f64>, v: &DMatrix<f64>) -> f64 {
    let alpha = r.norm_squared();
    let beta = r.dot(v);
    let gamma = v.norm_squared();
    let f = |t: f64| alpha * (1.0 - t).powi(2) - 2.0 * beta * t * t * (1.0 - t) + gamma * t.powi(4);
    // f'(t) = 4γt³ + 6βt² + (2α − 4β)t − 2α: bracket its roots on a grid, bisect.
    let df = |t: f64| {
        4.0 * gamma * t.powi(3) + 6.0 * beta * t * t + (2.0 * alpha - 4.0 * beta) * t - 2.0 * alpha
    };
    let mut best = 1.0;
    let mut best_f = f(1.0);
    let grid = 64;
    let mut lo = 0.0;
    let mut dlo = df(lo);
    for i in 1..=grid {
        let hi = 2.0 * i as f64 / grid as f64;
        let dhi = df(hi);
        if dlo < 0.0 && dhi >= 0.0 {
            let (mut a, mut b) = (lo, hi);
            for _ in 0..60 {
                let mid = 0.5 * (a + b);
                if df(mid) < 0.0 {
                    a = mid;
                } else {
                    b = mid;
                }
            }
            let t = 0.5 * (a + b);
            if f(t) < best_f {
                best = t;
                best_f = f(t);
            }
        }
        lo = hi;
        dlo = dhi;
    }
    if f(2.0) < best_f {
        best = 2.0;
    }
    best
}

/// Solves the scaled CARE by the ordered Schur form of its Hamiltonian.
///
/// `p` is used only when Hamiltonian eigenvalues come within `√ε‖H‖₁` of the
/// axis: then PBH tests look for the axis modes of A that put them there.
fn schur_method(s: &Scaled, p: &Prepared) -> Result<DMatrix<f64>> {
    let n = s.a.nrows();
    let g = s.g();
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&s.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&s.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-s.a.transpose()));
    let h_norm = h.column_iter().map(|c| c.lp_norm(1)).fold(0.0, f64::max);

    let mut schur = real_schur(&h).map_err(|e| Error::NoConvergence {
        method: "real Schur decomposition of the Hamiltonian".into(),
        iterations: e.iterations,
        last_change: f64::NAN,
    })?;
    let eig = quasi_triangular_eigenvalues(&schur.t);
    let distance = eig.iter().map(|e| e.re.abs()).fold(f64::INFINITY, f64::min);
    let tolerance = HAMILTONIAN_AXIS_TOLERANCE * h_norm;
    let stable = eig.iter().filter(|e| e.re < 0.0).count();
    // Uncontrollable or unobservable modes on the imaginary axis are exact
    // Hamiltonian eigenvalues there, perturbed by up to about √ε‖H‖ when they
    // come in Jordan pairs; a PBH test on A names them.
    if !(distance > NEAR_AXIS * h_norm) {
        if let Some(e) = pbh_diagnosis(p, Equation::Care, false) {
            return Err(e);
        }
    }
    if !(distance > tolerance) || stable != n {
        return Err(Error::EigenvaluesOnBoundary {
            distance,
            tolerance,
        });
    }
    let selected =
        reorder(&mut schur, |e| e.re < 0.0).map_err(|_| Error::EigenvaluesOnBoundary {
            distance,
            tolerance,
        })?;
    if selected != n {
        return Err(Error::EigenvaluesOnBoundary {
            distance,
            tolerance,
        });
    }
    let u11 = schur.z.view((0, 0), (n, n)).clone_owned();
    let u21 = schur.z.view((n, 0), (n, n)).clone_owned();
    let iterations = super::checks::svd_iterations(n);
    let condition =
        nalgebra::SVD::try_new_unordered(u11.clone(), false, false, f64::EPSILON, iterations)
            .map_or(f64::NAN, |svd| {
                svd.singular_values.max() / svd.singular_values.min()
            });
    if !(condition < SUBSPACE_CONDITION_LIMIT) {
        return Err(Error::IllConditioned { condition });
    }
    // X = U₂₁U₁₁⁻¹, i.e. U₁₁ᵀ Xᵀ = U₂₁ᵀ.
    let xt = u11
        .transpose()
        .lu()
        .solve(&u21.transpose())
        .ok_or(Error::IllConditioned { condition })?;
    let mut x = xt.transpose();
    symmetrize(&mut x);
    Ok(x)
}

/// The direct (unrefined) solution of the scaled CARE by `method`
/// ([`CareMethod::Auto`] is resolved by the caller). A failed sign iteration
/// asked for by name (`explain`) is explained by PBH tests when they find a
/// cause; under `Auto` the Schur method gets its turn first.
fn direct_solve(
    s: &Scaled,
    p: &Prepared,
    method: CareMethod,
    explain: bool,
) -> Result<DMatrix<f64>> {
    match method {
        CareMethod::Schur | CareMethod::Auto => schur_method(s, p),
        CareMethod::SignFunction if explain => {
            sign::solve(s).map_err(|e| pbh_diagnosis(p, Equation::Care, true).unwrap_or(e))
        }
        CareMethod::SignFunction => sign::solve(s),
    }
}

/// The residual of X on the original data (validated, R factored in `p`).
fn evaluate(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> Evaluated {
    // F = BᵀX + Sᵀ, W = L⁻¹F, K = L⁻ᵀΣW, so that (XB + S)R⁻¹(BᵀX + Sᵀ) = WᵀΣW.
    let mut f = product(b, true, x, false);
    if let Some(s) = s {
        f += s.transpose();
    }
    let (gain, quad) = p.r_factor.inverse_and_form(&f);
    let m = product(a, true, x, false);
    let mut res = &m + m.transpose() + &p.q - &quad;
    symmetrize(&mut res);
    let denom = p.q.norm() + 2.0 * m.norm() + quad.norm();
    let relative_residual = if denom > 0.0 { res.norm() / denom } else { 0.0 };
    Evaluated {
        res,
        relative_residual,
        denom,
        f,
        gain,
        skeel: p.r_skeel,
    }
}

/// Newton steps on the original data (Bartels–Stewart for the Lyapunov
/// equation of the closed loop), each kept only if it lowers the residual:
/// for the rare X whose residual on the original data is still above its
/// rounding floor after the refinement of the scaled problem.
fn newton_original(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    mut x: DMatrix<f64>,
    mut now: Evaluated,
    max_steps: usize,
) -> (DMatrix<f64>, Evaluated) {
    for _ in 0..max_steps {
        let ac = a - product(b, false, &now.gain, false);
        let Ok((dx, _)) =
            solve_lyapunov_unchecked(&ac.transpose(), &now.res, Kind::Continuous, "Newton")
        else {
            break;
        };
        let mut x_new = &x + dx;
        symmetrize(&mut x_new);
        let next = evaluate(p, a, b, s, &x_new);
        if !(next.relative_residual < now.relative_residual) {
            break;
        }
        let ratio = next.relative_residual / now.relative_residual;
        x = x_new;
        now = next;
        if ratio > 0.9 {
            break;
        }
    }
    (x, now)
}

/// Everything after the solve: the gain, the closed loop, and the checks, on the
/// original (unscaled) data, with Newton steps there if the residual is still
/// above its rounding floor.
pub(crate) fn finish(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    mut x: DMatrix<f64>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let mut now = evaluate(p, a, b, s, &x);
    // The floor of the symmetrized Q that the residual was evaluated with.
    let problem = Problem::new(Equation::Care, a, b, &p.q, &p.r).with_s(s);
    let mut floor_abs = now.floor(&problem, &x);
    if now.relative_residual * now.denom > options.floor_factor * floor_abs {
        (x, now) = newton_original(p, a, b, s, x, now, options.max_refinement_steps);
        floor_abs = now.floor(&problem, &x);
    }
    let residual = (now.relative_residual, now.denom, floor_abs);
    let sol = accepted_solution(Equation::Care, (a, b), x, now.gain, residual, options)?;
    if p.weight_psd {
        check_psd("the computed X", &sol.x, SOLUTION_PSD_TOLERANCE)?;
    }
    Ok(sol)
}

/// Solves the CARE for validated data.
pub(crate) fn solve(
    p: &Prepared,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let explain = options.method != CareMethod::Auto;
    let attempt = |balance_states: bool, method: CareMethod| -> Result<RiccatiSolution> {
        let scaled = Scaled::new(p, balance_states);
        let xh = direct_solve(&scaled, p, method, explain)?;
        let (xh, _) = newton_kleinman(&scaled, xh, options.max_refinement_steps, 0.9);
        let x = scaled.unscale(&xh);
        finish(p, a, b, s, x, options)
    };
    // Auto: the sign function (fastest at every size measured, see
    // `benches/riccati.rs`), and Laub's Schur method if its answer fails a check.
    let method = match options.method {
        CareMethod::Auto => match attempt(options.balance, CareMethod::SignFunction) {
            Ok(sol) => return Ok(sol),
            Err(e @ (Error::NotStabilizable { .. } | Error::NotDetectable { .. })) => {
                return Err(e)
            }
            Err(_) => CareMethod::Schur,
        },
        m => m,
    };
    solve_with_recovery(
        p,
        Equation::Care,
        options.balance,
        |balance_states| attempt(balance_states, method),
        // A stabilizable problem whose Hamiltonian is too ill-conditioned for
        // its Schur form (typically cheap control: ‖G‖, ‖Q‖ ≫ ‖A‖²).
        |scaled| {
            kleinman_fallback(scaled, p, options.max_refinement_steps)
                .map(|xh| finish(p, a, b, s, scaled.unscale(&xh), options))
        },
    )
}

/// Most Kleinman steps of the fallback (far from the solution they gain about a
/// factor of two each).
const FALLBACK_NEWTON_STEPS: usize = 60;

/// Newton–Kleinman with line search from a stabilizing gain $K_0$, found by
/// solving a well-scaled auxiliary CARE
/// ($\hat A$, $\hat B$, $Q_0 = \lVert\hat A\rVert I$, $R_0 = (\lVert\hat B\rVert^2/\lVert\hat A\rVert) I$).
/// The first step is Kleinman's: $(\hat A - \hat BK_0)^\mathsf{T}X + X(\hat A - \hat BK_0) + \hat Q + K_0^\mathsf{T}K_0 = 0$;
/// every iterate after it is stabilizing.
fn kleinman_fallback(s: &Scaled, p: &Prepared, refinement_steps: usize) -> Option<DMatrix<f64>> {
    // Kleinman's iteration needs R ≻ 0 (a convex cost).
    if s.sigma.is_some() {
        return None;
    }
    let n = s.a.nrows();
    let a_norm = s.a.norm().max(f64::MIN_POSITIVE);
    let b_norm = s.bh.norm();
    if !(b_norm > 0.0) {
        return None;
    }
    let r0 = b_norm * b_norm / a_norm;
    let aux = Scaled {
        a: s.a.clone(),
        bh: &s.bh / r0.sqrt(),
        q: DMatrix::identity(n, n) * a_norm,
        t: vec![1.0; n],
        alpha: 1.0,
        sigma: None,
    };
    let x0 = schur_method(&aux, p).ok()?;
    let (x0, _) = newton_kleinman(&aux, x0, refinement_steps, 0.9);
    // K₀ = R₀⁻¹B̂ᵀX₀ = (B̂/√r₀)ᵀX₀/√r₀.
    let k0 = aux.bh.transpose() * &x0 / r0.sqrt();
    let ac = &s.a - &s.bh * &k0;
    let rhs = &s.q + k0.transpose() * &k0;
    let (mut x1, _) =
        solve_lyapunov_unchecked(&ac.transpose(), &rhs, Kind::Continuous, "Kleinman").ok()?;
    symmetrize(&mut x1);
    // Kleinman's iteration decreases X monotonically to the solution from any
    // stabilizing start (the residual norm need not fall), then Newton polishes.
    let mut x = x1;
    for _ in 0..FALLBACK_NEWTON_STEPS {
        let k = s.bh.transpose() * &x;
        let ac = &s.a - &s.bh * &k;
        let rhs = &s.q + k.transpose() * &k;
        let (mut x_new, _) =
            solve_lyapunov_unchecked(&ac.transpose(), &rhs, Kind::Continuous, "Kleinman").ok()?;
        symmetrize(&mut x_new);
        let change = (&x_new - &x).norm() / x_new.norm().max(f64::MIN_POSITIVE);
        x = x_new;
        if !x.iter().all(|v| v.is_finite()) {
            return None;
        }
        if change < 1e-12 {
            break;
        }
    }
    let (x, _) = newton_kleinman(s, x, refinement_steps, 0.9);
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::riccati::checks::prepare_with;
    use crate::riccati::dense::balance;
    use rand::Rng;
    use rand_chacha::ChaCha8Rng;

    /// A random well-conditioned CARE (A stable with a margin of about one,
    /// Q, R ≻ 0) of `n` states and `m` inputs.
    fn problem(n: usize, m: usize, rng: &mut ChaCha8Rng) -> Prepared {
        let mut draw =
            |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
        let a = draw(n, n) - DMatrix::identity(n, n) * (n as f64).sqrt();
        let b = draw(n, m);
        let cq = draw(n, n);
        let q = &cq * cq.transpose() + DMatrix::identity(n, n) * 0.1;
        let cr = draw(m, m);
        let r = &cr * cr.transpose() + DMatrix::identity(m, m) * 0.5;
        prepare_with(&a, &b, &q, &r, None, "s", true).unwrap()
    }

    /// A problem whose states are balanced already (A symmetric, G = Q: each
    /// state's column sums equal its row sums exactly) is left as it is, at
    /// any scale of the entries; and the scaling is always by powers of two
    /// (exact in floating point).
    #[test]
    fn balancing_leaves_a_balanced_problem_alone() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for case in 0..200 {
            let n = rng.random_range(2..=9);
            let off = 10f64.powf(rng.random_range(-4.0..2.0));
            let weight = 10f64.powf(rng.random_range(-6.0..3.0));
            let mut a = DMatrix::from_fn(n, n, |_, _| off * rng.random_range(-1.0..1.0));
            a = &a + a.transpose();
            let c = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let q = (&c * c.transpose()) * weight;
            let t = balance(&a, &q, &q);
            assert!(
                t.iter().all(|&f| f == 1.0),
                "seed {seed}, case {case}: {t:?}"
            );
            // Scaled by powers of two only, whatever it does.
            let g = DMatrix::from_fn(n, n, |i, j| if i == j { 1e6 } else { 0.0 });
            for f in balance(&a, &g, &q) {
                assert_eq!(f, 2f64.powi(f.log2().round() as i32), "seed {seed}: {f}");
            }
        }
    }

    /// States that nothing couples are balanced exactly: t⁴ = G_ii/Q̃_ii (the
    /// diagonal entries scale by t² and 1/t²), in one step each, for ratios up
    /// to 2⁸⁰ either way.
    #[test]
    fn balancing_decoupled_states_is_exact() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for _ in 0..100 {
            let n = rng.random_range(1..=8);
            let exponents: Vec<i32> = (0..n).map(|_| rng.random_range(-20..=20)).collect();
            let a = DMatrix::from_fn(n, n, |i, j| if i == j { -1.0 } else { 0.0 });
            let q = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    2f64.powi(rng.random_range(-8..=8))
                } else {
                    0.0
                }
            });
            let g = DMatrix::from_fn(n, n, |i, j| {
                if i == j {
                    q[(i, i)] * 2f64.powi(4 * exponents[i])
                } else {
                    0.0
                }
            });
            let t = balance(&a, &g, &q);
            let want: Vec<f64> = exponents.iter().map(|&e| 2f64.powi(e)).collect();
            assert_eq!(t, want, "seed {seed}");
        }
    }

    /// The exact line search returns the minimizer of the residual's quartic
    /// over (0, 2]: nothing on a fine grid does better, whichever of the
    /// interior minimum, t = 1 or t = 2 it is.
    #[test]
    fn the_line_search_finds_the_quartics_minimum() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for case in 0..200 {
            let n = 3;
            let r = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            // V from small to large against R: the minimizer moves from 1 towards 0 or 2.
            let size = 10f64.powf(rng.random_range(-3.0..2.0));
            let v = DMatrix::from_fn(n, n, |_, _| size * rng.random_range(-1.0..1.0));
            let f = |t: f64| ((1.0 - t) * &r - t * t * &v).norm_squared();
            let t = line_search(&r, &v);
            assert!(t > 0.0 && t <= 2.0, "seed {seed}, case {case}: t = {t}");
            let best_on_grid = (1..=20_000)
                .map(|i| f(2.0 * f64::from(i) / 20_000.0))
                .fold(f64::INFINITY, f64::min);
            let scale = r.norm_squared() + v.norm_squared();
            assert!(
                f(t) <= best_on_grid + 1e-12 * scale,
                "seed {seed}, case {case}: f({t}) = {} above the grid's {best_on_grid}",
                f(t)
            );
        }
        // V = 0: the plain Newton step t = 1 zeroes the residual.
        let r = DMatrix::from_element(2, 2, 1.0);
        assert_eq!(line_search(&r, &DMatrix::zeros(2, 2)), 1.0);
        // V = −R/4: (1 − t + t²/4)R = (1 − t/2)²R is zero at t = 2 (a double
        // root, which the bisection approaches).
        let t = line_search(&r, &(-&r / 4.0));
        assert!((t - 2.0).abs() < 1e-4, "{t}");
    }

    /// Newton–Kleinman takes a perturbed solution back to the rounding level,
    /// keeping only steps that lower the residual, and reports the residual
    /// of the X it returns.
    #[test]
    fn newton_kleinman_polishes_a_perturbed_solution() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        for case in 0..10 {
            let p = problem(6, 2, &mut rng);
            let s = Scaled::new(&p, true);
            let Ok(x) = schur_method(&s, &p) else {
                continue;
            };
            let (x, _) = newton_kleinman(&s, x, 20, 0.9);
            let noise = DMatrix::from_fn(6, 6, |_, _| rng.random_range(-1.0..1.0));
            let mut start = &x + (&noise + noise.transpose()) * (1e-6 * x.norm());
            symmetrize(&mut start);
            let (_, rel_start) = residual(&s, &start);
            let (polished, rel) = newton_kleinman(&s, start, 20, 0.9);
            assert!(
                rel <= REFINEMENT_TARGET,
                "seed {seed}, case {case}: {rel:e} from {rel_start:e}"
            );
            assert_eq!(residual(&s, &polished).1, rel, "seed {seed}, case {case}");
            // One step, and it is kept only if it gains.
            let bad = &x * 3.0;
            let (_, rel_bad) = residual(&s, &bad);
            let (_, rel_one) = newton_kleinman(&s, bad, 1, 0.9);
            assert!(rel_one <= rel_bad, "seed {seed}, case {case}");
        }
    }

    /// The Newton steps on the original data bring an X that is off (here by
    /// 1e-6) back to its rounding floor there: the bound the solver's own
    /// acceptance uses.
    #[test]
    fn newton_on_the_original_data_polishes_an_x() {
        let (seed, mut rng) = crate::riccati::seeded_rng();
        let options = RiccatiOptions::default();
        for case in 0..10 {
            let (n, m) = (5, 2);
            let a = DMatrix::from_fn(n, n, |_, _| rng.random_range(-1.0..1.0));
            let b = DMatrix::from_fn(n, m, |_, _| rng.random_range(-1.0..1.0));
            let q = DMatrix::identity(n, n);
            let r = DMatrix::identity(m, m);
            let p = prepare_with(&a, &b, &q, &r, None, "s", true).unwrap();
            let Ok(sol) = solve(&p, &a, &b, None, &options) else {
                continue;
            };
            let mut off = &sol.x * (1.0 + 1e-6);
            symmetrize(&mut off);
            let now = evaluate(&p, &a, &b, None, &off);
            let (x, after) = newton_original(&p, &a, &b, None, off, now, 5);
            let problem = Problem::new(Equation::Care, &a, &b, &p.q, &p.r);
            let floor = crate::riccati::residual::care_floor(
                &problem,
                &x,
                &after.f,
                &after.gain,
                p.r_skeel,
            );
            assert!(
                after.relative_residual * after.denom <= options.floor_factor * floor,
                "seed {seed}, case {case}: {:e} above its floor {:e}",
                after.relative_residual,
                floor / after.denom
            );
        }
    }
}
