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

use super::residual::{
    care_residual_parts, dare_relative_from_parts, dare_residual_parts, relative_from_parts, Scalar,
};
use super::{RiccatiOptions, RiccatiSolution, SOLUTION_PSD_TOLERANCE};
use crate::error::{Error, Result};
use crate::lyapunov::symmetrize;
use nalgebra::{DMatrix, LU};
use num_complex::Complex64;

/// The reciprocal condition number below which E counts as singular
/// ($n\varepsilon$ times this; the residual check on the original data judges the rest).
pub const E_CONDITION_LIMIT: f64 = 1e3;

/// The standard stabilizing solver of `(A, B, S, options)` (Q and R fixed),
/// given data that passed `checks::validate`.
pub(crate) type StandardSolve<'a> = dyn Fn(
        &DMatrix<f64>,
        &DMatrix<f64>,
        Option<&DMatrix<f64>>,
        &RiccatiOptions,
    ) -> Result<RiccatiSolution>
    + 'a;

/// Which equation.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Equation {
    Care,
    Dare,
}

/// A checked, nonsingular E (None when absent or exactly the identity) with its LU.
pub(crate) struct Descriptor {
    pub e: DMatrix<f64>,
    lu: LU<f64, nalgebra::Dyn, nalgebra::Dyn>,
}

impl Descriptor {
    /// Checks E: n×n, finite, nonsingular. The identity gives None.
    pub(crate) fn new(e: Option<&DMatrix<f64>>, n: usize) -> Result<Option<Descriptor>> {
        let Some(e) = e else {
            return Ok(None);
        };
        if e.shape() != (n, n) {
            return Err(Error::dimension(
                "e",
                format!("{n}×{n}"),
                format!("{}×{}", e.nrows(), e.ncols()),
            ));
        }
        if let Some(v) = e.iter().find(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                what: "e".into(),
                value: *v,
            });
        }
        if *e == DMatrix::identity(n, n) {
            return Ok(None);
        }
        let rcond = super::dare::reciprocal_condition(e);
        if !(rcond > E_CONDITION_LIMIT * n as f64 * f64::EPSILON) {
            return Err(Error::Singular {
                what: "e".into(),
                reciprocal_condition: rcond,
            });
        }
        Ok(Some(Descriptor {
            e: e.clone(),
            lu: e.clone().lu(),
        }))
    }

    /// $E^{-1}M$.
    pub(crate) fn solve(&self, m: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        self.lu.solve(m).ok_or_else(|| Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        })
    }

    /// $X = E^{-\mathsf{T}}YE^{-1}$, symmetric.
    fn unreduce(&self, y: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        // Z = E⁻ᵀY, then X = Z E⁻¹ = (E⁻ᵀ Zᵀ)ᵀ.
        let z = self.lu.solve_transposed(y)?;
        let mut x = self.lu.solve_transposed(&z.transpose())?.transpose();
        symmetrize(&mut x);
        Ok(x)
    }
}

/// `LU::solve` of the transposed system, which nalgebra does not offer directly.
trait SolveTransposed {
    fn solve_transposed(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>>;
}

impl SolveTransposed for LU<f64, nalgebra::Dyn, nalgebra::Dyn> {
    fn solve_transposed(&self, b: &DMatrix<f64>) -> Result<DMatrix<f64>> {
        // Aᵀy = b with PA = LU: Uᵀ Lᵀ P y = b.
        let (p, l, u) = self.clone().unpack();
        let mut w = b.clone();
        let singular = || Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        };
        if !u.tr_solve_upper_triangular_mut(&mut w) {
            return Err(singular());
        }
        if !l.tr_solve_lower_triangular_mut(&mut w) {
            return Err(singular());
        }
        p.inv_permute_rows(&mut w);
        Ok(w)
    }
}

/// Solves the real generalized equation for validated data: E reduced away,
/// the anti-stabilizing solution by its transformation, the rest by `solve`
/// (the standard stabilizing solver with `options` as given). Checked on the
/// original data whenever a transformation was applied.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_generalized(
    equation: Equation,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
    solve: &StandardSolve<'_>,
) -> Result<RiccatiSolution> {
    let n = a.nrows();
    let descriptor = Descriptor::new(e, n)?;
    if descriptor.is_none() && options.stabilizing {
        return solve(a, b, s, options);
    }
    let stabilizing = RiccatiOptions {
        stabilizing: true,
        ..*options
    };
    // The reduced data: E⁻¹A and E⁻¹B.
    let (ar, br) = match &descriptor {
        Some(d) => (d.solve(a)?, d.solve(b)?),
        None => (a.clone(), b.clone()),
    };
    // `solve` takes validated data; E⁻¹A and E⁻¹B may have overflowed.
    super::checks::validate(&ar, &br, q, r, s, "s")?;
    let mut x = if options.stabilizing {
        solve(&ar, &br, s, &stabilizing)?.x
    } else {
        anti_stabilizing(equation, &ar, &br, q, r, s, &stabilizing, solve)?
    };
    if let Some(d) = &descriptor {
        x = d.unreduce(&x)?;
    }
    verify(
        equation,
        a,
        b,
        q,
        r,
        s,
        descriptor.as_ref().map(|d| &d.e),
        x,
        options,
    )
}

/// The anti-stabilizing X of the standard (E-free) equation.
#[allow(clippy::too_many_arguments)]
fn anti_stabilizing(
    equation: Equation,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
    solve: &StandardSolve<'_>,
) -> Result<DMatrix<f64>> {
    match equation {
        Equation::Care => {
            // −X solves the CARE of (−A, B, Q, R, −S).
            let neg_s = s.map(|s| -s);
            Ok(-solve(&-a, b, neg_s.as_ref(), options)?.x)
        }
        Equation::Dare => {
            // X = −Y⁻¹, Y the stabilizing solution of the dual DARE
            // Y = ÃYÃᵀ − ÃYC̃ᵀ(Σ + C̃YC̃ᵀ)⁻¹C̃YÃᵀ + G with Q̃ = C̃ᵀΣC̃.
            let p = super::checks::prepare(a, b, q, r, s, "s")?;
            let (c, sigma) = signed_factor(&p.q_tilde);
            let g = p.g();
            let dual = super::dare_with(
                &p.a_tilde.transpose(),
                &c.transpose(),
                &g,
                &sigma,
                None,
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
                what: "the dual DARE's solution (the anti-stabilizing X = −Y⁻¹ does not exist)"
                    .into(),
                reciprocal_condition: 0.0,
            })?;
            let mut x = -inverse;
            symmetrize(&mut x);
            // The inverse costs digits that Newton (Hewer) steps on the data
            // itself restore; they converge to the anti-stabilizing solution
            // as to any other near which they start.
            let original = super::dare::Original {
                a,
                b,
                q: super::dare::symmetrized(q),
                r: super::dare::symmetrized(r),
                s,
                weight_psd: false,
            };
            Ok(super::dare::hewer_original(
                &original,
                x,
                options.max_refinement_steps,
            ))
        }
    }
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
#[allow(clippy::too_many_arguments)]
fn verify(
    equation: Equation,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    x: DMatrix<f64>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let (gain, closed) = gain_and_closed_loop(equation, a, b, r, s, e, &x)?;
    let closed_loop_eigenvalues = closed_loop_spectrum(&closed, e)?;
    let evaluated = residual_and_floor(equation, a, b, q, r, s, e, &x, &gain);
    let relative_residual = evaluated.0;
    let residual_floor = check(
        equation,
        "solution",
        evaluated,
        &closed_loop_eigenvalues,
        options,
    )?;
    if super::checks::weight_is_psd(q, r, s) {
        let signed = if options.stabilizing { x.clone() } else { -&x };
        super::checks::check_psd("the computed X", &signed, SOLUTION_PSD_TOLERANCE)?;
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
#[allow(clippy::too_many_arguments)]
fn residual_and_floor<T: Scalar>(
    equation: Equation,
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
    gain: &DMatrix<T>,
) -> (f64, f64, f64) {
    match equation {
        Equation::Care => {
            let parts = care_residual_parts(a, b, q, r, s, e, x);
            let denom = parts[1].sqrt() + 2.0 * parts[2].sqrt() + parts[3].sqrt();
            let xe = match e {
                Some(e) => x * e,
                None => x.clone(),
            };
            let mut f = b.adjoint() * xe;
            if let Some(s) = s {
                f += s.adjoint();
            }
            let floor =
                super::residual::care_floor(a, b, q, e, x, &f, gain, super::residual::skeel(r));
            (relative_from_parts(parts), denom, floor)
        }
        Equation::Dare => {
            let parts = dare_residual_parts(a, b, q, r, s, e, x);
            let denom = parts[1].sqrt() + parts[2].sqrt() + parts[3].sqrt() + parts[4].sqrt();
            let mut f = b.adjoint() * x * a;
            if let Some(s) = s {
                f += s.adjoint();
            }
            let mm = r + b.adjoint() * x * b;
            let floor = super::residual::dare_floor(
                a,
                b,
                q,
                r,
                e,
                x,
                &f,
                gain,
                super::residual::skeel(&mm),
            );
            (dare_relative_from_parts(&parts), denom, floor)
        }
    }
}

/// The residual tolerance and rounding floor, and the closed-loop test
/// (stable, or all eigenvalues outside when anti-stabilizing); returns the
/// reported residual floor.
fn check(
    equation: Equation,
    what: &str,
    (relative_residual, denom, floor): (f64, f64, f64),
    eigenvalues: &[Complex64],
    options: &RiccatiOptions,
) -> Result<f64> {
    let name = match equation {
        Equation::Care => "CARE",
        Equation::Dare => "DARE",
    };
    let residual_floor = super::residual::accept(
        &format!("{name} {what}"),
        relative_residual,
        floor,
        denom,
        options,
    )?;
    let margin = |e: &Complex64| match equation {
        Equation::Care => e.re,
        Equation::Dare => e.norm() - 1.0,
    };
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
    Ok(residual_floor)
}

/// The gain of X and the closed loop $A - BK$ (complex or real).
#[allow(clippy::type_complexity)]
fn gain_and_closed_loop<T: Scalar>(
    equation: Equation,
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> Result<(DMatrix<T>, DMatrix<T>)> {
    let singular = |what: &str| Error::Singular {
        what: what.into(),
        reciprocal_condition: 0.0,
    };
    let gain = match equation {
        Equation::Care => {
            // K = R⁻¹(BᴴXE + Sᴴ).
            let xe = match e {
                Some(e) => x * e,
                None => x.clone(),
            };
            let mut f = b.adjoint() * xe;
            if let Some(s) = s {
                f += s.adjoint();
            }
            r.clone().lu().solve(&f).ok_or_else(|| singular("r"))?
        }
        Equation::Dare => {
            // K = (R + BᴴXB)⁻¹(BᴴXA + Sᴴ).
            let mut f = b.adjoint() * x * a;
            if let Some(s) = s {
                f += s.adjoint();
            }
            (r + b.adjoint() * x * b)
                .lu()
                .solve(&f)
                .ok_or_else(|| singular("r + bᴴ x b (at the computed x)"))?
        }
    };
    let closed = a - b * &gain;
    Ok((gain, closed))
}

/// Eigenvalues of the pencil (closed, E): of $E^{-1}\cdot$closed.
fn closed_loop_spectrum(closed: &DMatrix<f64>, e: Option<&DMatrix<f64>>) -> Result<Vec<Complex64>> {
    let m = match e {
        Some(e) => e.clone().lu().solve(closed).ok_or(Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        })?,
        None => closed.clone(),
    };
    crate::linalg::eigenvalues(&m)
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

/// Solves the complex (Hermitian) generalized equation through its real
/// embedding, and checks the result on the complex data.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_complex(
    equation: Equation,
    a: &DMatrix<Complex64>,
    b: &DMatrix<Complex64>,
    q: &DMatrix<Complex64>,
    r: &DMatrix<Complex64>,
    s: Option<&DMatrix<Complex64>>,
    e: Option<&DMatrix<Complex64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution<Complex64>> {
    validate_complex(a, b, q, r, s, e)?;
    let n = a.nrows();
    let embedded_s = s.map(embed);
    let embedded_e = e.map(embed);
    let inner = RiccatiOptions {
        exploit_structure: false,
        ..*options
    };
    let real = match equation {
        Equation::Care => super::care_generalized(
            &embed(a),
            &embed(b),
            &embed(q),
            &embed(r),
            embedded_s.as_ref(),
            embedded_e.as_ref(),
            &inner,
        ),
        Equation::Dare => super::dare_generalized(
            &embed(a),
            &embed(b),
            &embed(q),
            &embed(r),
            embedded_s.as_ref(),
            embedded_e.as_ref(),
            &inner,
        ),
    }?;
    let mut x = unembed(&real.x, n, n);
    hermitize(&mut x);
    let (gain, closed) = gain_and_closed_loop(equation, a, b, r, s, e, &x)?;
    let shifted = match e {
        Some(e) => e.clone().lu().solve(&closed).ok_or(Error::Singular {
            what: "e".into(),
            reciprocal_condition: 0.0,
        })?,
        None => closed,
    };
    let closed_loop_eigenvalues = complex_eigenvalues(&shifted)?;
    let evaluated = residual_and_floor(equation, a, b, q, r, s, e, &x, &gain);
    let relative_residual = evaluated.0;
    let residual_floor = check(
        equation,
        "solution (complex)",
        evaluated,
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
fn hermitize(m: &mut DMatrix<Complex64>) {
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
fn validate_complex(
    a: &DMatrix<Complex64>,
    b: &DMatrix<Complex64>,
    q: &DMatrix<Complex64>,
    r: &DMatrix<Complex64>,
    s: Option<&DMatrix<Complex64>>,
    e: Option<&DMatrix<Complex64>>,
) -> Result<()> {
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
        if norm > 0.0 && asym > super::SYMMETRY_TOLERANCE * norm {
            return Err(Error::NotSymmetric {
                what: format!("{what} (Hermitian)"),
                asymmetry: asym / norm,
            });
        }
    }
    Ok(())
}
