//! The generalized forms: descriptor systems ($E$), the anti-stabilizing
//! solution, and complex data, each reduced to the real stabilizing problem
//! that `care.rs` and `dare.rs` solve, and checked again on its own data.
//!
//! - **E.** With $E$ nonsingular, $Y = E^\mathsf{T}XE$ solves the standard
//!   equation of $(E^{-1}A, E^{-1}B, Q, R, S)$ (CARE and DARE alike, substitute
//!   $XE = E^{-\mathsf{T}}Y$); then $X = E^{-\mathsf{T}}YE^{-1}$, with the same
//!   gain and closed loop (the eigenvalues of $E^{-1}(A - BK)$, i.e. of the
//!   pencil $(A - BK, E)$).
//! - **Anti-stabilizing CARE.** $X$ solves the CARE of $(A, B, Q, R, S)$ iff
//!   $-X$ solves that of $(-A, B, Q, R, -S)$, with closed loop
//!   $A - BK = -(-A - BK')$: the anti-stabilizing $X$ is minus the stabilizing
//!   solution of the negated problem.
//! - **Anti-stabilizing DARE.** The stabilizing solution $Y$ of the dual DARE
//!   (the filter equation of $(\tilde A^\mathsf{T}, \cdot)$ with the roles of
//!   $G = BR^{-1}B^\mathsf{T}$ and $\tilde Q$ exchanged) gives the anti-stabilizing
//!   $X = -Y^{-1}$ (both are the graph of the same invariant subspace of the
//!   symplectic pencil; $Y$ must be invertible).
//! - **Complex data.** The real embedding
//!   $\phi(M) = \begin{bmatrix}\mathrm{Re}\,M & -\mathrm{Im}\,M\\\\ \mathrm{Im}\,M & \mathrm{Re}\,M\end{bmatrix}$
//!   keeps products and turns $M^\mathsf{H}$ into $\phi(M)^\mathsf{T}$, so the
//!   Hermitian equation becomes a real one of twice the size whose stabilizing
//!   solution is $\phi(X)$.
//!
//! Every result is checked on the data the caller gave: the residual of the
//! generalized (complex) equation, the closed loop, and the definiteness of X.

use super::checks;
use super::dense::{symmetrize, symmetrized, Descriptor};
use super::problem::{
    Equation, Problem, RiccatiOptions, RiccatiSolution, Scalar, SOLUTION_PSD_TOLERANCE,
};
use super::residual;
use super::{care, dare};
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use num_complex::Complex64;

/// The standard stabilizing solver of a problem without E, given data that
/// passed `checks::validate`.
pub(crate) type StandardSolve<'a> =
    dyn Fn(&Problem<'_>, &RiccatiOptions) -> Result<RiccatiSolution> + 'a;

/// Solves a real problem densely, E and the anti-stabilizing solution
/// included, without looking for structure: the solver of every block and
/// frequency of the structured paths and of the dual DARE. Validates first,
/// with the cross term called `s_name` in messages.
///
/// # Errors
/// As [`super::care_generalized`] and [`super::dare_generalized`].
pub(crate) fn solve_unstructured(
    problem: &Problem<'_>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    options.validate()?;
    problem.validate(s_name)?;
    solve_generalized(problem, options, &|p, options| {
        solve_dense(p, s_name, options)
    })
}

/// The dense stabilizing solver of a validated standard (E-free) problem:
/// `care.rs` or `dare.rs`.
///
/// # Errors
/// As [`super::care`] and [`super::dare`].
pub(crate) fn solve_dense(
    problem: &Problem<'_>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    match problem.equation {
        Equation::Care => {
            let p = problem.prepare(s_name)?;
            care::solve(&p, problem.a, problem.b, problem.s, options)
        }
        Equation::Dare => dare::solve_checked(problem, s_name, options),
    }
}

/// Solves the real generalized equation for validated data: E reduced away,
/// the anti-stabilizing solution by its transformation, the rest by `solve`
/// (the standard stabilizing solver with `options` as given). Checked on the
/// original data whenever a transformation was applied.
///
/// # Errors
/// As [`super::care_generalized`] and [`super::dare_generalized`].
pub(crate) fn solve_generalized(
    problem: &Problem<'_>,
    options: &RiccatiOptions,
    solve: &StandardSolve<'_>,
) -> Result<RiccatiSolution> {
    let descriptor = Descriptor::new(problem.e, problem.nstates())?;
    if descriptor.is_none() && options.stabilizing {
        return solve(
            &Problem {
                e: None,
                ..*problem
            },
            options,
        );
    }
    let stabilizing = RiccatiOptions {
        stabilizing: true,
        ..*options
    };
    // The reduced data: E⁻¹A and E⁻¹B.
    let (ar, br) = match &descriptor {
        Some(d) => (d.solve(problem.a)?, d.solve(problem.b)?),
        None => (problem.a.clone(), problem.b.clone()),
    };
    let reduced = Problem {
        a: &ar,
        b: &br,
        e: None,
        ..*problem
    };
    // `solve` takes validated data; E⁻¹A and E⁻¹B may have overflowed.
    reduced.validate("s")?;
    let mut x = if options.stabilizing {
        solve(&reduced, &stabilizing)?.x
    } else {
        anti_stabilizing(&reduced, &stabilizing, solve)?
    };
    if let Some(d) = &descriptor {
        x = d.unreduce(&x)?;
    }
    let original = Problem {
        e: descriptor.as_ref().map(|d| &d.e),
        ..*problem
    };
    verify(&original, x, options)
}

/// The anti-stabilizing X of the standard (E-free) equation.
fn anti_stabilizing(
    problem: &Problem<'_>,
    options: &RiccatiOptions,
    solve: &StandardSolve<'_>,
) -> Result<DMatrix<f64>> {
    match problem.equation {
        Equation::Care => {
            // −X solves the CARE of (−A, B, Q, R, −S).
            let neg_a = -problem.a;
            let neg_s = problem.s.map(|s| -s);
            let negated = Problem {
                a: &neg_a,
                s: neg_s.as_ref(),
                ..*problem
            };
            Ok(-solve(&negated, options)?.x)
        }
        Equation::Dare => anti_stabilizing_dare(problem, options),
    }
}

/// The anti-stabilizing X of the standard DARE, from its dual.
fn anti_stabilizing_dare(problem: &Problem<'_>, options: &RiccatiOptions) -> Result<DMatrix<f64>> {
    // X = −Y⁻¹, Y the stabilizing solution of the dual DARE
    // Y = ÃYÃᵀ − ÃYC̃ᵀ(Σ + C̃YC̃ᵀ)⁻¹C̃YÃᵀ + G with Q̃ = C̃ᵀΣC̃.
    let p = checks::prepare(problem.a, problem.b, problem.q, problem.r, problem.s, "s")?;
    let (c, sigma) = signed_factor(&p.q_tilde);
    let (g, a_dual, b_dual) = (p.g(), p.a_tilde.transpose(), c.transpose());
    let dual = Problem::new(Equation::Dare, &a_dual, &b_dual, &g, &sigma);
    let dual = solve_unstructured(
        &dual,
        "s",
        &RiccatiOptions {
            exploit_structure: false,
            ..*options
        },
    )
    .map_err(|e| match e {
        Error::NotStabilizable { .. } | Error::NotDetectable { .. } => {
            Error::EigenvaluesOnBoundary {
                distance: 0.0,
                tolerance: f64::EPSILON,
            }
        }
        other => other,
    })?;
    let inverse = dual.x.clone().try_inverse().ok_or(Error::Singular {
        what: "the dual DARE's solution (the anti-stabilizing X = −Y⁻¹ does not exist)".into(),
        reciprocal_condition: 0.0,
    })?;
    let mut x = -inverse;
    symmetrize(&mut x);
    // The inverse costs digits that Newton (Hewer) steps on the data
    // itself restore; they converge to the anti-stabilizing solution
    // as to any other near which they start.
    let original = dare::Original {
        a: problem.a,
        b: problem.b,
        q: symmetrized(problem.q),
        r: symmetrized(problem.r),
        s: problem.s,
        weight_psd: false,
    };
    Ok(dare::hewer_original(
        &original,
        x,
        options.max_refinement_steps,
    ))
}

/// $\tilde Q = C^\mathsf{T}\Sigma C$ with Σ = diag(±1) over the nonzero
/// eigenvalues of $\tilde Q$ (the rows of C scaled by $\sqrt{|\lambda|}$).
fn signed_factor(q: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
    let n = q.nrows();
    let eig = q.clone().symmetric_eigen();
    let floor = 100.0 * n as f64 * f64::EPSILON * eig.eigenvalues.amax();
    let keep: Vec<usize> = (0..n)
        .filter(|&k| eig.eigenvalues[k].abs() > floor)
        .collect();
    let c = DMatrix::from_fn(keep.len().max(1), n, |i, j| match keep.get(i) {
        Some(&k) => eig.eigenvectors[(j, k)] * eig.eigenvalues[k].abs().sqrt(),
        None => 0.0,
    });
    let sigma = DMatrix::from_fn(keep.len().max(1), keep.len().max(1), |i, j| {
        match (i == j, keep.get(i)) {
            (true, Some(&k)) => eig.eigenvalues[k].signum(),
            (true, None) => 1.0,
            _ => 0.0,
        }
    });
    (c, sigma)
}

/// The checks of a transformed solve, on the data the caller gave: the gain,
/// the relative residual, the closed loop (stable, or anti-stable), and X ⪰ 0
/// (⪯ 0 when anti-stabilizing) for a positive semidefinite weight.
fn verify(
    problem: &Problem<'_>,
    x: DMatrix<f64>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let (gain, closed) = gain_and_closed_loop(problem, &x)?;
    let closed_loop_eigenvalues = crate::linalg::eigenvalues(&pencil_solved(closed, problem.e)?)?;
    let (relative_residual, residual_floor) = check(
        problem,
        "solution",
        (&x, &gain),
        &closed_loop_eigenvalues,
        options,
    )?;
    if checks::weight_is_psd(problem.q, problem.r, problem.s) {
        let signed = if options.stabilizing { x.clone() } else { -&x };
        checks::check_psd("the computed X", &signed, SOLUTION_PSD_TOLERANCE)?;
    }
    Ok(RiccatiSolution {
        x,
        gain,
        closed_loop_eigenvalues,
        relative_residual,
        residual_floor,
    })
}

/// The relative residual of the generalized equation, its denominator, and
/// the absolute rounding floor $F$ of its evaluation (see `residual.rs`).
fn residual_and_floor<T: Scalar>(
    problem: &Problem<'_, T>,
    x: &DMatrix<T>,
    gain: &DMatrix<T>,
) -> (f64, f64, f64) {
    let parts = problem.residual_parts(x);
    let denom = residual::denominator(&parts, problem.equation);
    let f = problem.gain_numerator(x);
    let skeel = match problem.equation {
        Equation::Care => residual::skeel(problem.r),
        Equation::Dare => residual::skeel(&(problem.r + problem.b.adjoint() * x * problem.b)),
    };
    let floor = residual::rounding_floor(problem, x, &f, gain, skeel);
    (
        residual::relative_from_parts(&parts, problem.equation),
        denom,
        floor,
    )
}

/// The checks of X and its gain on the data of `problem` (real or complex):
/// the residual tolerance and rounding floor, and the closed-loop test
/// (stable, or all eigenvalues outside when anti-stabilizing); returns the
/// relative residual and the reported residual floor.
fn check<T: Scalar>(
    problem: &Problem<'_, T>,
    what: &str,
    (x, gain): (&DMatrix<T>, &DMatrix<T>),
    eigenvalues: &[Complex64],
    options: &RiccatiOptions,
) -> Result<(f64, f64)> {
    let equation = problem.equation;
    let (relative_residual, denom, floor) = residual_and_floor(problem, x, gain);
    let residual_floor = residual::accept(
        &format!("{equation} {what}"),
        relative_residual,
        floor,
        denom,
        options,
    )?;
    let margin = |e: &Complex64| equation.margin(*e);
    if options.stabilizing {
        let worst = eigenvalues
            .iter()
            .map(margin)
            .fold(f64::NEG_INFINITY, f64::max);
        if !(worst < 0.0) {
            return Err(Error::UnstableClosedLoop {
                spectral_abscissa: worst,
            });
        }
    } else {
        let least = eigenvalues.iter().map(margin).fold(f64::INFINITY, f64::min);
        if !(least > 0.0) {
            // Reported as the distance inside the boundary of the least unstable mode.
            return Err(Error::UnstableClosedLoop {
                spectral_abscissa: least,
            });
        }
    }
    Ok((relative_residual, residual_floor))
}

/// The gain of X and the closed loop $A - BK$ (complex or real).
#[allow(clippy::type_complexity)]
fn gain_and_closed_loop<T: Scalar>(
    problem: &Problem<'_, T>,
    x: &DMatrix<T>,
) -> Result<(DMatrix<T>, DMatrix<T>)> {
    let singular = |what: &str| Error::Singular {
        what: what.into(),
        reciprocal_condition: 0.0,
    };
    let (a, b, r) = (problem.a, problem.b, problem.r);
    let f = problem.gain_numerator(x);
    let gain = match problem.equation {
        // K = R⁻¹(BᴴXE + Sᴴ).
        Equation::Care => r.clone().lu().solve(&f).ok_or_else(|| singular("r"))?,
        // K = (R + BᴴXB)⁻¹(BᴴXA + Sᴴ).
        Equation::Dare => (r + b.adjoint() * x * b)
            .lu()
            .solve(&f)
            .ok_or_else(|| singular("r + bᴴ x b (at the computed x)"))?,
    };
    let closed = a - b * &gain;
    Ok((gain, closed))
}

/// $E^{-1}\cdot$closed, whose eigenvalues are those of the pencil (closed, E)
/// (real or complex; `closed` itself without E).
fn pencil_solved<T: Scalar>(closed: DMatrix<T>, e: Option<&DMatrix<T>>) -> Result<DMatrix<T>> {
    match e {
        Some(e) => e.clone().lu().solve(&closed).ok_or(Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        }),
        None => Ok(closed),
    }
}

/// $\phi(M)$, the real embedding of a complex matrix.
pub(crate) fn embed(m: &DMatrix<Complex64>) -> DMatrix<f64> {
    let (r, c) = m.shape();
    DMatrix::from_fn(2 * r, 2 * c, |i, j| {
        let v = m[(i % r, j % c)];
        match (i < r, j < c) {
            (true, true) | (false, false) => v.re,
            (true, false) => -v.im,
            (false, true) => v.im,
        }
    })
}

/// The complex matrix whose embedding is closest to `m` (the two copies of
/// each part averaged).
pub(crate) fn unembed(m: &DMatrix<f64>, rows: usize, cols: usize) -> DMatrix<Complex64> {
    DMatrix::from_fn(rows, cols, |i, j| {
        Complex64::new(
            0.5 * (m[(i, j)] + m[(rows + i, cols + j)]),
            0.5 * (m[(rows + i, j)] - m[(i, cols + j)]),
        )
    })
}

/// The real solver that [`solve_complex`] hands the embedded problem to.
pub(crate) type RealSolve<'a> =
    dyn Fn(&Problem<'_>, &RiccatiOptions) -> Result<RiccatiSolution> + 'a;

/// Solves the complex (Hermitian) generalized equation through its real
/// embedding (by `solve`, the real generalized solver), and checks the
/// result on the complex data.
///
/// # Errors
/// As [`super::care_complex`] and [`super::dare_complex`].
pub(crate) fn solve_complex(
    problem: &Problem<'_, Complex64>,
    options: &RiccatiOptions,
    solve: &RealSolve<'_>,
) -> Result<RiccatiSolution<Complex64>> {
    validate_complex(problem)?;
    let n = problem.nstates();
    let [a, b, q, r] = [problem.a, problem.b, problem.q, problem.r].map(embed);
    let embedded_s = problem.s.map(embed);
    let embedded_e = problem.e.map(embed);
    let inner = RiccatiOptions {
        exploit_structure: false,
        ..*options
    };
    let embedded = Problem::new(problem.equation, &a, &b, &q, &r)
        .with_s(embedded_s.as_ref())
        .with_e(embedded_e.as_ref());
    let real = solve(&embedded, &inner)?;
    let mut x = unembed(&real.x, n, n);
    hermitize(&mut x);
    let (gain, closed) = gain_and_closed_loop(problem, &x)?;
    let closed_loop_eigenvalues = complex_eigenvalues(&pencil_solved(closed, problem.e)?)?;
    let (relative_residual, residual_floor) = check(
        problem,
        "solution (complex)",
        (&x, &gain),
        &closed_loop_eigenvalues,
        options,
    )?;
    Ok(RiccatiSolution {
        x,
        gain,
        closed_loop_eigenvalues,
        relative_residual,
        residual_floor,
    })
}

/// Eigenvalues of a complex square matrix (`faer`'s complex QR).
fn complex_eigenvalues(m: &DMatrix<Complex64>) -> Result<Vec<Complex64>> {
    let view = faer::MatRef::from_column_major_slice(m.as_slice(), m.nrows(), m.ncols());
    view.eigenvalues().map_err(|_| Error::NoConvergence {
        method: "complex Schur decomposition of the closed loop".into(),
        iterations: 0,
        last_change: f64::NAN,
    })
}

/// Replaces `m` by $(M + M^\mathsf{H})/2$.
pub(crate) fn hermitize(m: &mut DMatrix<Complex64>) {
    let n = m.nrows();
    for j in 0..n {
        m[(j, j)].im = 0.0;
        for i in (j + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)].conj());
            m[(i, j)] = v;
            m[(j, i)] = v.conj();
        }
    }
}

/// Shapes, finiteness, and Hermitian Q and R (the embedding checks the rest).
fn validate_complex(problem: &Problem<'_, Complex64>) -> Result<()> {
    let Problem {
        a, b, q, r, s, e, ..
    } = *problem;
    let n = a.nrows();
    if !a.is_square() || n == 0 {
        return Err(Error::dimension(
            "a",
            "a non-empty square matrix",
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    let m = b.ncols();
    let shapes = [
        ("b", b.shape(), (n, m)),
        ("q", q.shape(), (n, n)),
        ("r", r.shape(), (m, m)),
    ];
    for (what, got, want) in shapes
        .into_iter()
        .chain(s.map(|s| ("s", s.shape(), (n, m))))
        .chain(e.map(|e| ("e", e.shape(), (n, n))))
    {
        if got != want || m == 0 {
            return Err(Error::dimension(
                what,
                format!("{}×{}", want.0, want.1),
                format!("{}×{}", got.0, got.1),
            ));
        }
    }
    for (what, mat) in [("a", a), ("b", b), ("q", q), ("r", r)]
        .into_iter()
        .chain(s.map(|s| ("s", s)))
        .chain(e.map(|e| ("e", e)))
    {
        if let Some(v) = mat.iter().find(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(Error::NotFinite {
                what: what.into(),
                value: if v.re.is_finite() { v.im } else { v.re },
            });
        }
    }
    for (what, mat) in [("q", q), ("r", r)] {
        let norm = mat.norm();
        let asym = (mat - mat.adjoint()).norm();
        if norm > 0.0 && asym > checks::SYMMETRY_TOLERANCE * norm {
            return Err(Error::NotSymmetric {
                what: format!("{what} (Hermitian)"),
                asymmetry: asym / norm,
            });
        }
    }
    Ok(())
}
