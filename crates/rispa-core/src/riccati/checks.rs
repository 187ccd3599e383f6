//! Input validation, the reduction of the cross term, and PBH diagnosis.

use super::dense::{balance, finite, product, shape};
use super::problem::{Equation, Problem, RiccatiOptions, RiccatiSolution};
use super::schur::{quasi_triangular_eigenvalues, real_schur};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, SymmetricEigen, SVD};
use num_complex::Complex64;

/// Largest relative asymmetry $\lVert M - M^\mathsf{T}\rVert_F / \lVert M\rVert_F$
/// accepted for $Q$ and $R$ (they are symmetrized afterwards).
pub const SYMMETRY_TOLERANCE: f64 = 1e-10;

/// $R$ is accepted as positive definite when
/// $\lambda_{\min}(R) > $ `R_DEFINITENESS_TOLERANCE` $\cdot\, m\, \lambda_{\max}(R)$,
/// and counts as singular when some $|\lambda_i(R)|$ is not above that.
pub const R_DEFINITENESS_TOLERANCE: f64 = 100.0 * f64::EPSILON;

/// A weight $W$ that must be positive semidefinite is accepted when
/// $\lambda_{\min}(W) \ge -$ `PSD_TOLERANCE` $\cdot \lVert W\rVert_F$.
pub const PSD_TOLERANCE: f64 = 1e-10;

/// The data of a Riccati problem, validated, with the cross term folded in.
#[derive(Debug, Clone)]
pub(crate) struct Prepared {
    pub n: usize,
    pub m: usize,
    /// Symmetrized $Q$.
    pub q: DMatrix<f64>,
    /// Symmetrized $R$.
    pub r: DMatrix<f64>,
    /// The factor $R = L\Sigma L^\mathsf{T}$ (after symmetrizing $R$).
    pub r_factor: RFactor,
    /// $B L^{-\mathsf{T}}$, so that $G = BR^{-1}B^\mathsf{T} = B_r \Sigma B_r^\mathsf{T}$.
    pub br: DMatrix<f64>,
    /// $\tilde A = A - BR^{-1}S^\mathsf{T}$.
    pub a_tilde: DMatrix<f64>,
    /// $\tilde Q = Q - SR^{-1}S^\mathsf{T}$, symmetric (indefinite allowed).
    pub q_tilde: DMatrix<f64>,
    /// Skeel's condition number of R (for the rounding floor of the residual).
    pub r_skeel: f64,
    /// Whether the whole weight $\begin{bmatrix}Q & S\\\\ S^\mathsf{T} & R\end{bmatrix}$ is
    /// positive semidefinite ($\tilde Q \succeq 0$ within [`PSD_TOLERANCE`]):
    /// then the stabilizing X is positive semidefinite too, and is checked to be.
    pub weight_psd: bool,
}

/// $R = L\Sigma L^\mathsf{T}$: the Cholesky factor with Σ = I when R ≻ 0,
/// otherwise (a CARE's indefinite R) $L = V|D|^{1/2}$ from $R = VDV^\mathsf{T}$
/// with Σ = sign(D).
#[derive(Debug, Clone)]
pub(crate) enum RFactor {
    /// Lower-triangular L, Σ = I.
    Cholesky(DMatrix<f64>),
    /// $L^{-1} = |D|^{-1/2}V^\mathsf{T}$ and the signs Σ.
    Signed {
        l_inv: DMatrix<f64>,
        sigma: Vec<f64>,
    },
}

impl RFactor {
    /// $L^{-1}C$.
    pub(crate) fn solve(&self, c: &DMatrix<f64>) -> DMatrix<f64> {
        match self {
            RFactor::Cholesky(l) => solve_lower(l, c),
            RFactor::Signed { l_inv, .. } => l_inv * c,
        }
    }

    /// $L^{-\mathsf{T}}C$.
    pub(crate) fn solve_transposed(&self, c: &DMatrix<f64>) -> DMatrix<f64> {
        match self {
            RFactor::Cholesky(l) => solve_lower_transposed(l, c),
            RFactor::Signed { l_inv, .. } => l_inv.tr_mul(c),
        }
    }

    /// Σ, or None for the identity.
    pub(crate) fn signature(&self) -> Option<&[f64]> {
        match self {
            RFactor::Cholesky(_) => None,
            RFactor::Signed { sigma, .. } => Some(sigma),
        }
    }

    /// $R^{-1}C = L^{-\mathsf{T}}\Sigma L^{-1}C$, and the quadratic form
    /// $C^\mathsf{T}R^{-1}C = W^\mathsf{T}\Sigma W$ with $W = L^{-1}C$.
    pub(crate) fn inverse_and_form(&self, c: &DMatrix<f64>) -> (DMatrix<f64>, DMatrix<f64>) {
        let w = self.solve(c);
        let sw = signed_rows(&w, self.signature());
        (self.solve_transposed(&sw), w.transpose() * sw)
    }
}

/// Σ·W (the rows of W times the signs), W itself for Σ = I.
pub(crate) fn signed_rows(w: &DMatrix<f64>, sigma: Option<&[f64]>) -> DMatrix<f64> {
    match sigma {
        None => w.clone(),
        Some(sigma) => DMatrix::from_fn(w.nrows(), w.ncols(), |i, j| sigma[i] * w[(i, j)]),
    }
}

/// W·Σ (the columns of W times the signs), W itself for Σ = I.
pub(crate) fn signed_columns(w: &DMatrix<f64>, sigma: Option<&[f64]>) -> DMatrix<f64> {
    match sigma {
        None => w.clone(),
        Some(sigma) => DMatrix::from_fn(w.nrows(), w.ncols(), |i, j| sigma[j] * w[(i, j)]),
    }
}

impl Prepared {
    /// $G = BR^{-1}B^\mathsf{T} = B_r\Sigma B_r^\mathsf{T}$.
    pub(crate) fn g(&self) -> DMatrix<f64> {
        signed_columns(&self.br, self.r_factor.signature()) * self.br.transpose()
    }
}

/// The CARE after the state scaling $x = T\hat x$ and the weight scaling by α:
/// it is solved for $\hat X = \alpha T X T$ with $\hat A = T^{-1}\tilde A T$,
/// $\hat G = \hat B\Sigma\hat B^\mathsf{T} = T^{-1} G T^{-1}/\alpha$, $\hat Q = \alpha T\tilde Q T$.
/// Every factor is a power of two, so the scaling itself is exact.
pub(crate) struct Scaled {
    pub a: DMatrix<f64>,
    pub bh: DMatrix<f64>,
    pub q: DMatrix<f64>,
    /// Diagonal of T.
    pub t: Vec<f64>,
    pub alpha: f64,
    /// The signs Σ of an indefinite R (None: R ≻ 0, Σ = I).
    pub sigma: Option<Vec<f64>>,
}

impl Scaled {
    pub(crate) fn new(p: &Prepared, balance_states: bool) -> Scaled {
        let n = p.n;
        let g = p.g();
        let t = if balance_states {
            balance(&p.a_tilde, &g, &p.q_tilde)
        } else {
            vec![1.0; n]
        };
        let a = DMatrix::from_fn(n, n, |i, j| p.a_tilde[(i, j)] * t[j] / t[i]);
        let mut bh = DMatrix::from_fn(n, p.m, |i, j| p.br[(i, j)] / t[i]);
        let mut q = DMatrix::from_fn(n, n, |i, j| p.q_tilde[(i, j)] * t[i] * t[j]);
        let g_norm = (&bh * bh.transpose()).norm();
        let q_norm = q.norm();
        // α = 4^k so that ‖Ĝ‖ ≈ ‖Q̂‖; √α = 2^k scales B̂ exactly.
        let mut alpha = 1.0;
        if g_norm > 0.0 && q_norm > 0.0 {
            let k = (0.5 * (g_norm / q_norm).log2() * 0.5)
                .round()
                .clamp(-200.0, 200.0);
            let sqrt_alpha = 2f64.powi(k as i32);
            alpha = sqrt_alpha * sqrt_alpha;
            bh /= sqrt_alpha;
            q *= alpha;
        }
        Scaled {
            a,
            bh,
            q,
            t,
            alpha,
            sigma: p.r_factor.signature().map(<[f64]>::to_vec),
        }
    }

    /// $\hat B\Sigma$ ($\hat B$ itself for R ≻ 0).
    pub(crate) fn bh_signed(&self) -> std::borrow::Cow<'_, DMatrix<f64>> {
        match &self.sigma {
            None => std::borrow::Cow::Borrowed(&self.bh),
            Some(sigma) => std::borrow::Cow::Owned(signed_columns(&self.bh, Some(sigma))),
        }
    }

    /// $\hat G = \hat B\Sigma\hat B^\mathsf{T}$.
    pub(crate) fn g(&self) -> DMatrix<f64> {
        product(&self.bh_signed(), false, &self.bh, true)
    }

    /// $X = T^{-1}\hat X T^{-1}/\alpha$.
    pub(crate) fn unscale(&self, xh: &DMatrix<f64>) -> DMatrix<f64> {
        let n = xh.nrows();
        DMatrix::from_fn(n, n, |i, j| {
            xh[(i, j)] / (self.alpha * self.t[i] * self.t[j])
        })
    }
}

impl Problem<'_> {
    /// Checks dimensions, finiteness and the symmetry of Q and R (see
    /// [`validate`]), with the cross term called `s_name` in messages.
    pub(crate) fn validate(&self, s_name: &str) -> Result<()> {
        validate(self.a, self.b, self.q, self.r, self.s, s_name)
    }

    /// Validates and prepares the data (see [`prepare_with`]): the CARE
    /// accepts a nonsingular indefinite R, the DARE needs R ≻ 0 here (and
    /// shifts a singular one first, see `dare.rs`).
    pub(crate) fn prepare(&self, s_name: &str) -> Result<Prepared> {
        let indefinite_r = self.equation == Equation::Care;
        prepare_with(self.a, self.b, self.q, self.r, self.s, s_name, indefinite_r)
    }
}

/// Checks dimensions, finiteness and the symmetry of Q and R: the $O(n^2)$ part
/// of [`prepare`], which the structured paths run on the whole problem.
pub(crate) fn validate(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
) -> Result<()> {
    let n = a.nrows();
    if !a.is_square() {
        return Err(Error::dimension(
            "a",
            "a square matrix",
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    if n == 0 {
        return Err(Error::dimension("a", "at least one state", "0×0"));
    }
    if b.nrows() != n {
        return Err(Error::dimension(
            "b",
            format!("{n} rows (one per state)"),
            format!("{}×{}", b.nrows(), b.ncols()),
        ));
    }
    let m = b.ncols();
    if m == 0 {
        return Err(Error::dimension(
            "b",
            "at least one input column",
            "0 columns",
        ));
    }
    shape("q", q, n, n)?;
    shape("r", r, m, m)?;
    if let Some(s) = s {
        shape(s_name, s, n, m)?;
    }
    finite("a", a)?;
    finite("b", b)?;
    finite("q", q)?;
    finite("r", r)?;
    if let Some(s) = s {
        finite(s_name, s)?;
    }
    check_symmetric("q", q)?;
    check_symmetric("r", r)?;
    Ok(())
}

/// Checks dimensions, finiteness, symmetry and the definiteness of R, and folds
/// the cross term $S$ into $\tilde A$ and $\tilde Q$. $\tilde Q$ may be
/// indefinite: the Riccati equation needs only a Hamiltonian (or symplectic
/// pencil) without eigenvalues on the stability boundary; [`Prepared::weight_psd`]
/// records whether it is semidefinite.
pub(crate) fn prepare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
) -> Result<Prepared> {
    prepare_with(a, b, q, r, s, s_name, false)
}

/// The factor of R the solvers use and whether R ≻ 0: its Cholesky factor
/// when R ≻ 0 (with a scaled tolerance), a signed factor of a nonsingular
/// indefinite R when `indefinite_r`; a numerically singular R is named as such.
fn factor_r(r: &DMatrix<f64>, indefinite_r: bool) -> Result<(RFactor, bool)> {
    let m = r.nrows();
    let eig = SymmetricEigen::new(r.clone()).eigenvalues;
    let min = eig.min();
    let largest = eig.amax();
    // The floor is never negative, so every |λ| above it means largest > 0.
    let floor = R_DEFINITENESS_TOLERANCE * m as f64 * largest;
    if !eig.iter().all(|v| v.abs() > floor) {
        let smallest = eig.iter().fold(f64::INFINITY, |acc, v| acc.min(v.abs()));
        return Err(Error::Singular {
            what: "r".into(),
            reciprocal_condition: if largest > 0.0 {
                smallest / largest
            } else {
                0.0
            },
        });
    }
    let definite = min > floor;
    let cholesky = if definite { r.clone().cholesky() } else { None };
    let r_factor = match cholesky {
        Some(chol) => RFactor::Cholesky(chol.unpack()),
        None if indefinite_r => {
            let e = SymmetricEigen::new(r.clone());
            let l_inv = DMatrix::from_fn(m, m, |i, j| {
                e.eigenvectors[(j, i)] / e.eigenvalues[i].abs().sqrt()
            });
            RFactor::Signed {
                l_inv,
                sigma: e.eigenvalues.iter().map(|v| v.signum()).collect(),
            }
        }
        None => {
            return Err(Error::NotPositiveDefinite {
                what: "r".into(),
                min_eigenvalue: min,
            })
        }
    };
    Ok((r_factor, definite))
}

/// [`prepare`], accepting a nonsingular indefinite R when `indefinite_r` (the
/// CARE; the DARE shifts R instead).
pub(crate) fn prepare_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
    indefinite_r: bool,
) -> Result<Prepared> {
    validate(a, b, q, r, s, s_name)?;
    let n = a.nrows();
    let m = b.ncols();
    let q = symmetric("q", q)?;
    let r = symmetric("r", r)?;

    let (r_factor, definite) = factor_r(&r, indefinite_r)?;
    // B_r = B L⁻ᵀ.
    let br = r_factor.solve(&b.transpose()).transpose();
    let (a_tilde, q_tilde) = match s {
        None => (a.clone(), q.clone()),
        Some(s) => {
            // Ã = A − B R⁻¹ Sᵀ = A − B_r Σ S_rᵀ, Q̃ = Q − S_r Σ S_rᵀ.
            let sr = r_factor.solve(&s.transpose()).transpose();
            let srs = signed_columns(&sr, r_factor.signature());
            let mut q_tilde = &q - &srs * sr.transpose();
            super::dense::symmetrize(&mut q_tilde);
            (a - &br * srs.transpose(), q_tilde)
        }
    };
    let weight_psd = definite && check_psd("q", &q_tilde, PSD_TOLERANCE).is_ok();
    let r_skeel = super::residual::skeel(&r);
    Ok(Prepared {
        n,
        m,
        q,
        r,
        r_skeel,
        r_factor,
        br,
        a_tilde,
        q_tilde,
        weight_psd,
    })
}

/// Whether $\begin{bmatrix}Q & S\\\\ S^\mathsf{T} & R\end{bmatrix} \succeq 0$ within
/// [`PSD_TOLERANCE`] (for an R that need not be invertible).
pub(crate) fn weight_is_psd(q: &DMatrix<f64>, r: &DMatrix<f64>, s: Option<&DMatrix<f64>>) -> bool {
    let Some(s) = s else {
        // Block diagonal: each block on its own, with the tolerance relative
        // to the norm of the whole.
        let whole = q.norm().hypot(r.norm());
        return [q, r].iter().all(|w| {
            let mut w = (*w).clone();
            super::dense::symmetrize(&mut w);
            let norm = w.norm();
            norm == 0.0 || check_psd("weight", &w, PSD_TOLERANCE * whole / norm).is_ok()
        });
    };
    let (n, m) = (q.nrows(), r.nrows());
    let mut w = DMatrix::<f64>::zeros(n + m, n + m);
    w.view_mut((0, 0), (n, n)).copy_from(q);
    w.view_mut((n, n), (m, m)).copy_from(r);
    w.view_mut((0, n), (n, m)).copy_from(s);
    w.view_mut((n, 0), (m, n)).copy_from(&s.transpose());
    super::dense::symmetrize(&mut w);
    check_psd("weight", &w, PSD_TOLERANCE).is_ok()
}

/// The eigenvalues of the closed loop $A - BK$ of `gain`, which must all be
/// inside the stability region of `equation`.
///
/// # Errors
/// [`Error::NoConvergence`] if the eigenvalue iteration fails, and
/// [`Error::UnstableClosedLoop`] carrying the largest real part (CARE) or
/// the spectral radius less 1 (DARE).
pub(crate) fn stable_closed_loop(
    equation: Equation,
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    gain: &DMatrix<f64>,
) -> Result<Vec<Complex64>> {
    let ac = a - product(b, false, gain, false);
    let eigenvalues = crate::linalg::spectrum(&ac).map_err(|e| Error::NoConvergence {
        method: "real Schur decomposition of the closed loop".into(),
        iterations: e.iterations,
        last_change: f64::NAN,
    })?;
    let worst = eigenvalues
        .iter()
        .map(|e| equation.margin(*e))
        .fold(f64::NEG_INFINITY, f64::max);
    if !(worst < 0.0) {
        return Err(Error::UnstableClosedLoop {
            spectral_abscissa: worst,
        });
    }
    Ok(eigenvalues)
}

/// The residual of X evaluated on the original data by a dense solver (CARE
/// or DARE), with what its rounding floor and the refinement need.
pub(crate) struct Evaluated {
    /// The residual $\mathcal R(X)$ (symmetrized).
    pub res: DMatrix<f64>,
    /// Its relative size, $\lVert\mathcal R\rVert_F$ over `denom`.
    pub relative_residual: f64,
    /// The relative residual's denominator.
    pub denom: f64,
    /// The gain numerator $F$ ($B^\mathsf{T}X + S^\mathsf{T}$; DARE: $B^\mathsf{T}XA + S^\mathsf{T}$).
    pub f: DMatrix<f64>,
    /// The gain K.
    pub gain: DMatrix<f64>,
    /// Skeel's condition number of the matrix the gain solves with (R; DARE:
    /// $R + B^\mathsf{T}XB$).
    pub skeel: f64,
}

impl Evaluated {
    /// The absolute rounding floor of this evaluation of `x` on `problem`
    /// (the data it was evaluated on), see [`super::residual::rounding_floor`].
    pub(crate) fn floor(&self, problem: &Problem<'_>, x: &DMatrix<f64>) -> f64 {
        super::residual::rounding_floor(problem, x, &self.f, &self.gain, self.skeel)
    }
}

/// The last checks of a dense solve on the original data, the same for the
/// CARE and the DARE: the solver's own relative residual (with its
/// denominator and absolute rounding floor, see [`super::residual::accept`])
/// against `options`, then the closed loop $A - BK$ of `gain` (see
/// [`stable_closed_loop`]); returns the solution.
pub(crate) fn accepted_solution(
    equation: Equation,
    (a, b): (&DMatrix<f64>, &DMatrix<f64>),
    x: DMatrix<f64>,
    gain: DMatrix<f64>,
    (relative_residual, denom, floor_abs): (f64, f64, f64),
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    let residual_floor = super::residual::accept(
        &format!("{equation} solution"),
        relative_residual,
        floor_abs,
        denom,
        options,
    )?;
    let closed_loop_eigenvalues = stable_closed_loop(equation, a, b, &gain)?;
    Ok(RiccatiSolution {
        x,
        gain,
        closed_loop_eigenvalues,
        relative_residual,
        residual_floor,
    })
}

/// Solves $LY = C$ for lower-triangular $L$.
pub(crate) fn solve_lower(l: &DMatrix<f64>, c: &DMatrix<f64>) -> DMatrix<f64> {
    let mut y = c.clone();
    // L comes from a successful Cholesky factorization, so its diagonal is non-zero.
    let ok = l.solve_lower_triangular_mut(&mut y);
    debug_assert!(ok);
    y
}

/// Solves $L^\mathsf{T} Y = C$ for lower-triangular $L$.
pub(crate) fn solve_lower_transposed(l: &DMatrix<f64>, c: &DMatrix<f64>) -> DMatrix<f64> {
    let mut y = c.clone();
    let ok = l.tr_solve_lower_triangular_mut(&mut y);
    debug_assert!(ok);
    y
}

/// Fails unless `w` is positive semidefinite within `tolerance` (relative to its norm).
pub(crate) fn check_psd(what: &str, w: &DMatrix<f64>, tolerance: f64) -> Result<()> {
    let n = w.nrows();
    let norm = w.norm();
    // The zero matrix is diagonally dominant.
    if diagonally_dominant(w) {
        return Ok(());
    }
    let shifted = w + DMatrix::identity(n, n) * (tolerance * norm);
    if shifted.cholesky().is_some() {
        return Ok(());
    }
    let min = SymmetricEigen::new(w.clone()).eigenvalues.min();
    if min >= -tolerance * norm {
        return Ok(());
    }
    Err(Error::NotPositiveSemidefinite {
        what: what.to_string(),
        min_eigenvalue: min,
    })
}

/// Whether the symmetric `w` has a nonnegative diagonal that dominates each
/// row ($w_{ii} \ge \sum_{j \ne i}|w_{ij}|$): positive semidefinite by
/// Gershgorin's theorem, found in $O(n^2)$ (diagonal weights, the common case).
fn diagonally_dominant(w: &DMatrix<f64>) -> bool {
    (0..w.nrows()).all(|i| {
        let off: f64 = (0..w.ncols())
            .filter(|&j| j != i)
            .map(|j| w[(i, j)].abs())
            .sum();
        w[(i, i)] >= off
    })
}

/// Checks symmetry within [`SYMMETRY_TOLERANCE`]: $\lVert A - A^\mathsf{T}\rVert_F$
/// against $\lVert A\rVert_F$, without forming either matrix.
fn check_symmetric(what: &str, a: &DMatrix<f64>) -> Result<()> {
    let n = a.nrows();
    let (mut norm2, mut asym2) = (0.0, 0.0);
    for j in 0..n {
        norm2 += a[(j, j)] * a[(j, j)];
        for i in 0..j {
            let (upper, lower) = (a[(i, j)], a[(j, i)]);
            norm2 += upper * upper + lower * lower;
            asym2 += 2.0 * (upper - lower) * (upper - lower);
        }
    }
    let (norm, asym) = (norm2.sqrt(), asym2.sqrt());
    // A zero matrix has asym = norm = 0 and passes.
    if asym > SYMMETRY_TOLERANCE * norm {
        return Err(Error::NotSymmetric {
            what: what.to_string(),
            asymmetry: asym / norm,
        });
    }
    Ok(())
}

/// Checks symmetry (see [`check_symmetric`]) and returns the symmetric part.
fn symmetric(what: &str, a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    check_symmetric(what, a)?;
    let mut s = a.clone();
    super::dense::symmetrize(&mut s);
    Ok(s)
}

/// Relative rank tolerance of the PBH tests (the smallest singular value of
/// $[A - \lambda I,\ B]$ or $[A - \lambda I;\ \tilde Q]$ relative to its norm).
pub const PBH_TOLERANCE: f64 = 1.5e-8;

/// How many units of ε·κ(λ)·n‖Ã‖ an eigenvalue on the stability boundary may be
/// moved off it by rounding, in the PBH tests.
const BOUNDARY_ROUNDING: f64 = 100.0;

/// The condition number $1/|u^\mathsf{H}v|$ of the eigenvalue λ of `shifted`
/// $= \tilde A - \lambda I$, from the left and right singular vectors of its
/// smallest singular value (which approximate the left and right
/// eigenvectors), at most $1/\varepsilon$.
fn eigenvalue_condition(shifted: &DMatrix<Complex64>) -> f64 {
    // nalgebra's SVD never converges on non-finite data (and its sorting
    // panics on NaN): such data, or an SVD that stops at its iteration bound,
    // counts as the worst condition.
    if shifted
        .iter()
        .any(|z| !(z.re.is_finite() && z.im.is_finite()))
    {
        return 1.0 / f64::EPSILON;
    }
    let iterations = svd_iterations(shifted.nrows());
    let Some(svd) = SVD::try_new_unordered(shifted.clone(), true, true, f64::EPSILON, iterations)
    else {
        return 1.0 / f64::EPSILON;
    };
    let (Some(u), Some(v_t)) = (&svd.u, &svd.v_t) else {
        return 1.0 / f64::EPSILON;
    };
    let k = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|x, y| x.1.total_cmp(y.1))
        .map_or(0, |(k, _)| k);
    // v_t's row k is vᴴ, so uᴴv = Σ conj(u_i) conj(v_t[k, i]).
    let dot: Complex64 = (0..shifted.nrows())
        .map(|i| u[(i, k)].conj() * v_t[(k, i)].conj())
        .sum();
    (1.0 / dot.norm()).min(1.0 / f64::EPSILON)
}

/// The smallest singular value of a complex matrix.
fn sigma_min(m: DMatrix<Complex64>) -> f64 {
    // nalgebra's SVD panics on NaN; data that overflowed here (entries near
    // f64::MAX) has no rank to test, and the solve that follows reports it.
    if m.iter().any(|z| !(z.re.is_finite() && z.im.is_finite())) {
        return f64::NAN;
    }
    let iterations = svd_iterations(m.nrows().max(m.ncols()));
    SVD::try_new_unordered(m, false, false, f64::EPSILON, iterations)
        .map_or(f64::NAN, |svd| svd.singular_values.min())
}

/// A bound on the QR sweeps of an SVD of an n×n matrix (a few per singular
/// value converge it; without a bound, bad data would hang the caller: the
/// bound 0 of `nalgebra::SVD::try_new_unordered`, which `svd()` uses, is none).
pub(crate) fn svd_iterations(n: usize) -> usize {
    1000 + 100 * n
}

/// The recovery chain the dense CARE and DARE solvers share, after the
/// direct solve `attempt(balance_states)` failed with balancing as asked:
/// once more without balancing (balancing can hurt in rare cases), then the
/// PBH tests, which name an unstabilizable or undetectable problem, and last
/// `fallback` on the scaled problem (Newton from a stabilizing gain; `None`
/// when it found none), for a stabilizable problem whose direct solve lost
/// the solution.
///
/// An unstabilizable or undetectable problem reported by the first attempt
/// is final. When the fallback fails too, the first attempt's error is
/// reported, unless the fallback's answer failed only its residual check,
/// which says more.
pub(crate) fn solve_with_recovery(
    p: &Prepared,
    equation: Equation,
    balance: bool,
    attempt: impl Fn(bool) -> Result<RiccatiSolution>,
    fallback: impl FnOnce(&Scaled) -> Option<Result<RiccatiSolution>>,
) -> Result<RiccatiSolution> {
    let first = match attempt(balance) {
        Ok(sol) => return Ok(sol),
        Err(e @ (Error::NotStabilizable { .. } | Error::NotDetectable { .. })) => return Err(e),
        Err(e) => e,
    };
    if balance {
        if let Ok(sol) = attempt(false) {
            return Ok(sol);
        }
    }
    if let Some(e) = pbh_diagnosis(p, equation, true) {
        return Err(e);
    }
    match fallback(&Scaled::new(p, balance)) {
        Some(Ok(sol)) => Ok(sol),
        Some(Err(e @ Error::ResidualTooLarge { .. })) => Err(e),
        Some(Err(_)) | None => Err(first),
    }
}

/// Ã, B_r and Q̃ as the PBH tests read them: balanced (a diagonal similarity
/// by powers of two, as the solvers use), with B_r's columns and Q̃ scaled to
/// Ã's size.
fn balanced_for_pbh(p: &Prepared) -> (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>) {
    let n = p.n;
    // The tests run on the balanced data (a diagonal similarity by powers of
    // two, as the solvers use): rank tolerances relative to norms are
    // meaningless for a badly scaled state, and scaling changes neither the
    // eigenvalues nor controllability or observability.
    let t = super::dense::balance(&p.a_tilde, &p.g(), &p.q_tilde);
    let a = DMatrix::from_fn(n, n, |i, j| p.a_tilde[(i, j)] * t[j] / t[i]);
    let a_scale = a.norm().max(f64::MIN_POSITIVE);
    // B's columns (and Q̃) are scaled to Ã's size too: that changes no rank,
    // but keeps a large input weight from swamping the tolerance.
    let mut br = DMatrix::from_fn(n, p.m, |i, j| p.br[(i, j)] / t[i]);
    for mut col in br.column_iter_mut() {
        let norm = col.norm();
        if norm > 0.0 {
            col *= a_scale / norm;
        }
    }
    let mut q_tilde = DMatrix::from_fn(n, n, |i, j| p.q_tilde[(i, j)] * t[i] * t[j]);
    let q_norm = q_tilde.norm();
    if q_norm > 0.0 {
        q_tilde *= a_scale / q_norm;
    }
    (a, br, q_tilde)
}

/// PBH tests on the eigenvalues of $\tilde A$ on or near the boundary (and, if
/// `unstable_too`, outside it): an uncontrollable mode there means (A, B) is
/// not stabilizable; an unobservable mode of $(\tilde Q, \tilde A)$ on the
/// boundary means no stabilizing solution exists.
///
/// Returns the first failure found, or `None` if all tests pass.
pub(crate) fn pbh_diagnosis(p: &Prepared, domain: Equation, unstable_too: bool) -> Option<Error> {
    let n = p.n;
    let (a, br, q_tilde) = balanced_for_pbh(p);
    let a = &a;
    let eig = match real_schur(a) {
        Ok(s) => quasi_triangular_eigenvalues(&s.t),
        Err(_) => return None,
    };
    let a_norm = a.norm();
    // Eigenvalues farther than this from the boundary are not examined.
    let screen = match domain {
        Equation::Care => PBH_TOLERANCE * a_norm.max(f64::MIN_POSITIVE),
        Equation::Dare => PBH_TOLERANCE * a_norm.max(1.0),
    };
    let ab_norm = a_norm + br.norm();
    let aq_norm = a_norm + q_tilde.norm();
    for e in eig.iter().filter(|e| e.im >= 0.0) {
        let margin = domain.margin(*e);
        if margin < -screen || (margin > screen && !unstable_too) {
            continue;
        }
        let shifted = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { *e } else { Complex64::new(0.0, 0.0) };
            Complex64::new(a[(i, j)], 0.0) - d
        });
        // On the boundary only if its distance is within what rounding does to
        // this eigenvalue (BOUNDARY_ROUNDING · ε · κ(λ) · ‖Ã‖, κ from the
        // singular vectors of Ã − λI): a mode at 1 − 10⁻⁸ or −10⁻⁸ that the data
        // put there is inside, a Jordan pair on the boundary (κ ~ 1/√ε) is on it.
        let tolerance = BOUNDARY_ROUNDING
            * n as f64
            * f64::EPSILON
            * eigenvalue_condition(&shifted)
            * a_norm.max(match domain {
                Equation::Care => f64::MIN_POSITIVE,
                Equation::Dare => 1.0,
            });
        let on_boundary = margin.abs() <= tolerance.min(screen);
        let outside = margin > tolerance.min(screen);
        if !(on_boundary || (unstable_too && outside)) {
            continue;
        }
        // Controllability: [Ã − λI, B_r] loses rank.
        let mut ctrb = DMatrix::<Complex64>::zeros(n, n + p.m);
        ctrb.view_mut((0, 0), (n, n)).copy_from(&shifted);
        for j in 0..p.m {
            for i in 0..n {
                ctrb[(i, n + j)] = Complex64::new(br[(i, j)], 0.0);
            }
        }
        if sigma_min(ctrb) <= PBH_TOLERANCE * ab_norm {
            return Some(Error::NotStabilizable {
                eigenvalue_re: e.re,
                eigenvalue_im: e.im,
            });
        }
        if on_boundary {
            let mut obsv = DMatrix::<Complex64>::zeros(2 * n, n);
            obsv.view_mut((0, 0), (n, n)).copy_from(&shifted);
            for j in 0..n {
                for i in 0..n {
                    obsv[(n + i, j)] = Complex64::new(q_tilde[(i, j)], 0.0);
                }
            }
            if sigma_min(obsv) <= PBH_TOLERANCE * aq_norm {
                return Some(Error::NotDetectable {
                    eigenvalue_re: e.re,
                    eigenvalue_im: e.im,
                });
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::dmatrix;

    fn what_of(e: &Error) -> String {
        match e {
            Error::DimensionMismatch { what, .. }
            | Error::NotFinite { what, .. }
            | Error::NotSymmetric { what, .. } => what.clone(),
            other => panic!("unexpected {other}"),
        }
    }

    /// Data that is not finite (an overflow upstream) gives an answer, not a
    /// hang: nalgebra's SVD iterates forever on NaN or infinite entries.
    #[test]
    fn svds_of_non_finite_data_return() {
        for bad in [f64::NAN, f64::INFINITY] {
            let mut m = DMatrix::from_fn(4, 4, |i, j| Complex64::new((i + 2 * j) as f64, 0.5));
            m[(1, 2)] = Complex64::new(bad, 0.0);
            assert_eq!(eigenvalue_condition(&m), 1.0 / f64::EPSILON, "{bad}");
        }
        let fine = DMatrix::from_fn(3, 3, |i, j| {
            Complex64::new(if i == j { 2.0 + i as f64 } else { 0.0 }, 0.0)
        });
        // A normal matrix: its eigenvalues are perfectly conditioned.
        let shifted = fine - DMatrix::identity(3, 3) * Complex64::new(2.0, 0.0);
        assert!((eigenvalue_condition(&shifted) - 1.0).abs() < 1e-12);
    }

    /// Each input is checked for its shape, finiteness and (Q, R) symmetry,
    /// and the error names it (S under the caller's name).
    #[test]
    fn every_input_is_checked_by_name() {
        let a = dmatrix![0.0, 1.0; -1.0, -1.0];
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        let r = dmatrix![1.0];
        let s = dmatrix![0.5; 0.0];
        let check = |a: &DMatrix<f64>,
                     b: &DMatrix<f64>,
                     q: &DMatrix<f64>,
                     r: &DMatrix<f64>,
                     s: Option<&DMatrix<f64>>| {
            validate(a, b, q, r, s, "n").map(|()| String::new())
        };
        assert_eq!(check(&a, &b, &q, &r, Some(&s)).unwrap(), "");
        let wrong = DMatrix::zeros(3, 3);
        let cases = [
            (check(&DMatrix::zeros(2, 3), &b, &q, &r, None), "a"),
            (check(&DMatrix::zeros(0, 0), &b, &q, &r, None), "a"),
            (check(&a, &DMatrix::zeros(3, 1), &q, &r, None), "b"),
            (check(&a, &DMatrix::zeros(2, 0), &q, &r, None), "b"),
            (check(&a, &b, &wrong, &r, None), "q"),
            (check(&a, &b, &q, &wrong, None), "r"),
            (check(&a, &b, &q, &r, Some(&wrong)), "n"),
        ];
        for (got, name) in cases {
            let e = got.unwrap_err();
            assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
            assert_eq!(what_of(&e), name, "{e}");
        }
        let poisoned = |m: &DMatrix<f64>, i: usize, j: usize| {
            let mut m = m.clone();
            m[(i, j)] = f64::NAN;
            m
        };
        let cases = [
            (check(&poisoned(&a, 1, 0), &b, &q, &r, None), "a[(1, 0)]"),
            (check(&a, &poisoned(&b, 1, 0), &q, &r, None), "b[(1, 0)]"),
            (check(&a, &b, &poisoned(&q, 0, 1), &r, None), "q[(0, 1)]"),
            (check(&a, &b, &q, &poisoned(&r, 0, 0), None), "r[(0, 0)]"),
            (
                check(&a, &b, &q, &r, Some(&poisoned(&s, 1, 0))),
                "n[(1, 0)]",
            ),
        ];
        for (got, name) in cases {
            let e = got.unwrap_err();
            assert!(matches!(e, Error::NotFinite { .. }), "{e}");
            assert_eq!(what_of(&e), name, "{e}");
        }
        let lopsided = dmatrix![1.0, 0.5; 0.0, 1.0];
        let e = check(&a, &b, &lopsided, &r, None).unwrap_err();
        assert_eq!(what_of(&e), "q");
        let b2 = DMatrix::identity(2, 2);
        let e = check(&a, &b2, &q, &lopsided, None).unwrap_err();
        assert_eq!(what_of(&e), "r");
    }

    /// The asymmetry is ‖M − Mᵀ‖_F / ‖M‖_F, and the tolerance is on it.
    #[test]
    fn the_asymmetry_is_the_relative_frobenius_norm_of_the_skew_part() {
        let m = dmatrix![
            2.0, 0.3, -1.0, 4.0;
            0.1, 5.0, 0.7, -2.0;
            -1.5, 0.2, 1.0, 0.0;
            4.0, -2.5, 0.1, 3.0
        ];
        let want = (&m - m.transpose()).norm() / m.norm();
        match check_symmetric("m", &m).unwrap_err() {
            Error::NotSymmetric { what, asymmetry } => {
                assert_eq!(what, "m");
                assert!(
                    (asymmetry - want).abs() < 1e-14 * want,
                    "{asymmetry} vs {want}"
                );
            }
            other => panic!("{other}"),
        }
        // A symmetric matrix plus a skew part of a known relative size.
        let sym = &m + m.transpose();
        let skew = dmatrix![0.0, 1.0, 0.0, -2.0; -1.0, 0.0, 3.0, 0.0; 0.0, -3.0, 0.0, 1.0; 2.0, 0.0, -1.0, 0.0];
        let with = |ratio: f64| &sym + &skew * (ratio * sym.norm() / skew.norm());
        assert!(check_symmetric("m", &with(0.4 * SYMMETRY_TOLERANCE)).is_ok());
        assert!(check_symmetric("m", &with(2.5 * SYMMETRY_TOLERANCE)).is_err());
        // The zero matrix is symmetric; so is a diagonal one of any size.
        assert!(check_symmetric("m", &DMatrix::zeros(3, 3)).is_ok());
        assert!(check_symmetric("m", &DMatrix::from_diagonal_element(3, 3, -7.0)).is_ok());
        // What is returned is the symmetric part.
        let half = symmetric("m", &with(0.4 * SYMMETRY_TOLERANCE)).unwrap();
        assert_eq!(half, half.transpose());
        assert!((&half - &sym).norm() < 1e-15 * sym.norm() * 10.0);
    }

    /// R counts as singular unless every |λ_i(R)| exceeds 100 ε · m · max|λ|,
    /// and the error carries min|λ| / max|λ|.
    #[test]
    fn r_is_singular_below_a_floor_of_m_times_the_tolerance() {
        let a = dmatrix![-1.0, 0.0; 0.0, -2.0];
        let b = DMatrix::identity(2, 2);
        let q = DMatrix::identity(2, 2);
        let big = 1e6;
        let r_with =
            |relative: f64| DMatrix::from_diagonal(&nalgebra::dvector![big, relative * big]);
        let tolerance = R_DEFINITENESS_TOLERANCE;
        // m = 2: the floor is 2 · tolerance relative to the largest eigenvalue.
        assert!(prepare(&a, &b, &q, &r_with(2.5 * tolerance), None, "s").is_ok());
        for relative in [1.5 * tolerance, 1e-15, 0.0] {
            match prepare(&a, &b, &q, &r_with(relative), None, "s").unwrap_err() {
                Error::Singular {
                    what,
                    reciprocal_condition,
                } => {
                    assert_eq!(what, "r");
                    assert!(
                        (reciprocal_condition - relative).abs() <= 1e-15 * relative,
                        "{reciprocal_condition} vs {relative}"
                    );
                }
                other => panic!("{relative}: {other}"),
            }
        }
        match prepare(&a, &b, &q, &DMatrix::zeros(2, 2), None, "s").unwrap_err() {
            Error::Singular {
                reciprocal_condition,
                ..
            } => assert_eq!(reciprocal_condition, 0.0),
            other => panic!("{other}"),
        }
        // A DARE's R must be positive definite; the CARE's may be indefinite.
        let indefinite = dmatrix![2.0, 1.0; 1.0, -3.0];
        let min = SymmetricEigen::new(indefinite.clone()).eigenvalues.min();
        match prepare(&a, &b, &q, &indefinite, None, "s").unwrap_err() {
            Error::NotPositiveDefinite {
                what,
                min_eigenvalue,
            } => {
                assert_eq!(what, "r");
                assert!((min_eigenvalue - min).abs() < 1e-14);
            }
            other => panic!("{other}"),
        }
        assert!(prepare_with(&a, &b, &q, &indefinite, None, "s", true).is_ok());
        assert!(prepare_with(&a, &b, &q, &-&indefinite, None, "s", true).is_ok());
    }

    /// Whatever the factor of R, the prepared data are the textbook ones:
    /// R⁻¹C and CᵀR⁻¹C, G = BR⁻¹Bᵀ, Ã = A − BR⁻¹Sᵀ, Q̃ = Q − SR⁻¹Sᵀ.
    #[test]
    fn the_prepared_problem_is_the_reduced_one_for_definite_and_indefinite_r() {
        let a = dmatrix![0.0, 1.0, 0.0; -2.0, -0.5, 1.0; 0.5, 0.0, -1.0];
        let b = dmatrix![1.0, 0.0; 0.5, 2.0; 0.0, -1.0];
        let q = dmatrix![2.0, 0.5, 0.0; 0.5, 1.0, 0.2; 0.0, 0.2, 3.0];
        let s = dmatrix![0.3, -0.2; 0.0, 0.4; 0.1, 0.0];
        let c = dmatrix![1.0, -2.0, 0.5; 0.25, 1.0, 3.0];
        for (r, cholesky) in [
            (dmatrix![2.0, 0.5; 0.5, 1.0], true),
            (dmatrix![2.0, 1.0; 1.0, -3.0], false),
            (dmatrix![-2.0, 0.5; 0.5, -1.0], false),
        ] {
            let r_inv = r.clone().try_inverse().unwrap();
            let p = prepare_with(&a, &b, &q, &r, Some(&s), "s", true).unwrap();
            assert_eq!(matches!(p.r_factor, RFactor::Cholesky(_)), cholesky, "{r}");
            let close = |got: &DMatrix<f64>, want: &DMatrix<f64>, what: &str| {
                assert!(
                    (got - want).amax() < 1e-13 * want.amax().max(1.0),
                    "{what} for R = {r}: {got} vs {want}"
                );
            };
            let (inverse, form) = p.r_factor.inverse_and_form(&c);
            close(&inverse, &(&r_inv * &c), "R⁻¹C");
            close(&form, &(c.transpose() * &r_inv * &c), "CᵀR⁻¹C");
            close(&p.g(), &(&b * &r_inv * b.transpose()), "G");
            close(&p.a_tilde, &(&a - &b * &r_inv * s.transpose()), "Ã");
            close(&p.q_tilde, &(&q - &s * &r_inv * s.transpose()), "Q̃");
            close(&p.q, &q, "Q");
            assert_eq!((p.n, p.m), (3, 2));
            // The signs of an indefinite R are those of its eigenvalues.
            if let Some(sigma) = p.r_factor.signature() {
                let mut want: Vec<f64> = SymmetricEigen::new(r.clone())
                    .eigenvalues
                    .iter()
                    .map(|v| v.signum())
                    .collect();
                let mut got = sigma.to_vec();
                want.sort_by(f64::total_cmp);
                got.sort_by(f64::total_cmp);
                assert_eq!(got, want);
            }
        }
    }

    /// The weight is called semidefinite only for R ≻ 0 and Q̃ ⪰ 0.
    #[test]
    fn the_weight_is_semidefinite_only_with_a_definite_r_and_q_tilde() {
        let a = dmatrix![-1.0, 0.0; 0.0, -2.0];
        let b = DMatrix::identity(2, 2);
        let q = DMatrix::identity(2, 2);
        let weight_psd = |r: &DMatrix<f64>, s: Option<&DMatrix<f64>>| {
            prepare_with(&a, &b, &q, r, s, "s", true)
                .unwrap()
                .weight_psd
        };
        let definite = DMatrix::identity(2, 2);
        assert!(weight_psd(&definite, None));
        assert!(weight_psd(
            &definite,
            Some(&(DMatrix::identity(2, 2) * 0.5))
        ));
        // Q − S R⁻¹ Sᵀ = (1 − 4) I.
        assert!(!weight_psd(
            &definite,
            Some(&(DMatrix::identity(2, 2) * 2.0))
        ));
        assert!(!weight_psd(&dmatrix![1.0, 0.0; 0.0, -1.0], None));
        assert!(!weight_psd(&-&definite, None));
    }

    #[test]
    fn the_margin_is_the_signed_distance_from_the_boundary() {
        let z = Complex64::new(-3.0, 4.0);
        assert_eq!(Equation::Care.margin(z), -3.0);
        assert_eq!(Equation::Dare.margin(z), 4.0);
        assert!(Equation::Dare.margin(Complex64::new(0.6, 0.8)).abs() < 1e-15);
        assert_eq!(Equation::Dare.margin(Complex64::new(0.0, 0.5)), -0.5);
    }

    /// κ(λ) = 1/|yᴴx| for unit left and right eigenvectors; for
    /// [[λ, c], [0, μ]] that is √(1 + c²/(λ − μ)²) for either eigenvalue.
    #[test]
    fn the_eigenvalue_condition_matches_the_closed_form() {
        let shifted = |m: &DMatrix<f64>, lambda: f64| {
            DMatrix::from_fn(2, 2, |i, j| {
                Complex64::new(m[(i, j)] - if i == j { lambda } else { 0.0 }, 0.0)
            })
        };
        for (lambda, mu, c) in [(1.0, -1.0, 0.0), (2.0, 1.0, 3.0), (-0.5, 0.25, -7.5_f64)] {
            let m = dmatrix![lambda, c; 0.0, mu];
            let want = (1.0_f64 + (c / (lambda - mu)).powi(2)).sqrt();
            for at in [lambda, mu] {
                let got = eigenvalue_condition(&shifted(&m, at));
                assert!(
                    (got - want).abs() < 1e-12 * want,
                    "{m} at {at}: {got} vs {want}"
                );
            }
        }
        // A Jordan block: the condition is infinite, reported as 1/ε.
        let jordan = dmatrix![0.0, 1.0; 0.0, 0.0];
        assert_eq!(
            eigenvalue_condition(&shifted(&jordan, 0.0)),
            1.0 / f64::EPSILON
        );
        // A complex eigenvalue: the rotation is normal, κ = 1.
        let rot = DMatrix::from_fn(2, 2, |i, j| {
            let a = [[0.0, 1.0], [-1.0, 0.0]][i][j];
            Complex64::new(a, 0.0)
                - if i == j {
                    Complex64::new(0.0, 1.0)
                } else {
                    Complex64::new(0.0, 0.0)
                }
        });
        assert!((eigenvalue_condition(&rot) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn sigma_min_is_the_smallest_singular_value_or_nan_for_bad_data() {
        let m = DMatrix::from_fn(2, 3, |i, j| {
            Complex64::new([[3.0, 0.0, 0.0], [0.0, 0.0, 0.5]][i][j], 0.0)
        });
        assert!((sigma_min(m) - 0.5).abs() < 1e-15);
        for bad in [
            Complex64::new(f64::NAN, 0.0),
            Complex64::new(0.0, f64::INFINITY),
        ] {
            let mut m = DMatrix::from_element(2, 2, Complex64::new(1.0, 0.0));
            m[(1, 0)] = bad;
            assert!(sigma_min(m).is_nan());
        }
    }

    fn diagnose(
        a: &DMatrix<f64>,
        b: &DMatrix<f64>,
        q: &DMatrix<f64>,
        domain: Equation,
        unstable_too: bool,
    ) -> Option<Error> {
        let r = DMatrix::identity(b.ncols(), b.ncols());
        let p = prepare(a, b, q, &r, None, "s").unwrap();
        pbh_diagnosis(&p, domain, unstable_too)
    }

    fn mode_of(e: Option<Error>) -> (&'static str, f64, f64) {
        match e {
            Some(Error::NotStabilizable {
                eigenvalue_re,
                eigenvalue_im,
            }) => ("not stabilizable", eigenvalue_re, eigenvalue_im),
            Some(Error::NotDetectable {
                eigenvalue_re,
                eigenvalue_im,
            }) => ("not detectable", eigenvalue_re, eigenvalue_im),
            None => ("fine", 0.0, 0.0),
            Some(other) => panic!("{other}"),
        }
    }

    /// Which modes the PBH tests look at: the boundary always, outside it on
    /// request, inside it never.
    #[test]
    fn pbh_names_the_mode_that_fails_and_only_on_or_beyond_the_boundary() {
        use Equation::{Care as Continuous, Dare as Discrete};
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        // An uncontrollable mode inside the boundary is fine either way.
        for unstable_too in [false, true] {
            let inside = diagnose(
                &dmatrix![-1.0, 0.0; 0.0, 2.0],
                &b,
                &q,
                Continuous,
                unstable_too,
            );
            assert_eq!(mode_of(inside).0, "fine");
            let inside = diagnose(
                &dmatrix![0.5, 0.0; 0.0, 2.0],
                &b,
                &q,
                Discrete,
                unstable_too,
            );
            assert_eq!(mode_of(inside).0, "fine");
        }
        // Beyond the boundary: only when asked.
        let (what, re, im) = mode_of(diagnose(
            &dmatrix![2.0, 0.0; 0.0, -1.0],
            &b,
            &q,
            Continuous,
            true,
        ));
        assert_eq!((what, im), ("not stabilizable", 0.0));
        assert!((re - 2.0).abs() < 1e-12);
        assert_eq!(
            mode_of(diagnose(
                &dmatrix![2.0, 0.0; 0.0, -1.0],
                &b,
                &q,
                Continuous,
                false
            ))
            .0,
            "fine"
        );
        let (what, re, _) = mode_of(diagnose(
            &dmatrix![1.5, 0.0; 0.0, 0.5],
            &b,
            &q,
            Discrete,
            true,
        ));
        assert_eq!(what, "not stabilizable");
        assert!((re - 1.5).abs() < 1e-12);
    }

    /// A mode on the boundary fails the PBH tests when Q does not see it or
    /// B does not reach it, whether or not unstable modes are asked for too.
    #[test]
    fn pbh_names_a_boundary_mode_unseen_by_q_or_out_of_reach() {
        use Equation::{Care as Continuous, Dare as Discrete};
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        let zero = DMatrix::zeros(2, 2);
        let rot = dmatrix![0.0, 1.0; -1.0, 0.0];
        let (c, s) = (0.6, 0.8);
        let disc_rot = dmatrix![c, s; -s, c];
        // On the boundary, unseen by Q: not detectable, with or without the request.
        for unstable_too in [false, true] {
            let (what, re, im) = mode_of(diagnose(&rot, &b, &zero, Continuous, unstable_too));
            assert_eq!(what, "not detectable");
            assert!(re.abs() < 1e-12 && (im - 1.0).abs() < 1e-12, "{re} {im}");
            let (what, re, im) = mode_of(diagnose(&disc_rot, &b, &zero, Discrete, unstable_too));
            assert_eq!(what, "not detectable");
            assert!(
                (re - c).abs() < 1e-12 && (im - s).abs() < 1e-12,
                "{re} {im}"
            );
            // And seen by Q: fine.
            assert_eq!(
                mode_of(diagnose(&rot, &b, &q, Continuous, unstable_too)).0,
                "fine"
            );
            assert_eq!(
                mode_of(diagnose(&disc_rot, &b, &q, Discrete, unstable_too)).0,
                "fine"
            );
        }
        // On the boundary and out of B's reach.
        let (what, _, _) = mode_of(diagnose(
            &dmatrix![0.0, 0.0; 0.0, -1.0],
            &b,
            &q,
            Continuous,
            false,
        ));
        assert_eq!(what, "not stabilizable");
        // A zero input column neither helps nor breaks the test.
        let b_zero = dmatrix![0.0, 0.0; 1.0, 0.0];
        let (what, re, _) = mode_of(diagnose(
            &dmatrix![2.0, 0.0; 0.0, -1.0],
            &b_zero,
            &q,
            Continuous,
            true,
        ));
        assert_eq!(what, "not stabilizable");
        assert!((re - 2.0).abs() < 1e-12);
        assert_eq!(
            mode_of(diagnose(&rot, &b_zero, &q, Continuous, true)).0,
            "fine"
        );
    }

    /// The rank tests do not depend on the scaling of the state or of the inputs.
    #[test]
    fn pbh_is_blind_to_the_scaling_of_states_and_inputs() {
        use Equation::Care as Continuous;
        let zero = DMatrix::zeros(2, 2);
        for scale in [1e-6, 1.0, 1e6] {
            // The rotation with its second state in other units (x₂ → x₂ · scale).
            let a = dmatrix![0.0, 1.0 / scale; -scale, 0.0];
            let b = dmatrix![0.0; scale];
            let qs = DMatrix::from_diagonal(&nalgebra::dvector![1.0, 1.0 / (scale * scale)]);
            assert_eq!(
                mode_of(diagnose(&a, &b, &qs, Continuous, true)).0,
                "fine",
                "{scale}"
            );
            assert_eq!(
                mode_of(diagnose(&a, &b, &zero, Continuous, true)).0,
                "not detectable",
                "{scale}"
            );
            // A large or small input weight changes nothing either.
            let big = dmatrix![0.0; 1e12 * scale];
            assert_eq!(
                mode_of(diagnose(&a, &big, &qs, Continuous, true)).0,
                "fine",
                "{scale}"
            );
            let tiny = dmatrix![0.0; 1e-12 * scale];
            assert_eq!(
                mode_of(diagnose(&a, &tiny, &qs, Continuous, true)).0,
                "fine",
                "{scale}"
            );
            // And a large Q does not hide an unobservable mode of a smaller part.
            let big_q = DMatrix::from_diagonal(&nalgebra::dvector![1e12, 0.0]);
            let a2 = dmatrix![-1.0, 0.0; 0.0, 0.0];
            assert_eq!(
                mode_of(diagnose(
                    &(a2 * scale),
                    &dmatrix![1.0; 1.0],
                    &big_q,
                    Continuous,
                    false
                ))
                .0,
                "not detectable",
                "{scale}"
            );
        }
    }

    /// The tests run on Ã balanced by a diagonal similarity, which changes
    /// neither its eigenvalues nor which of them B reaches: a badly scaled
    /// rotation on the unit circle stays on it, and an input exactly in the
    /// blind spot of an unstable mode's left eigenvector stays blind.
    #[test]
    fn pbh_on_balanced_data_keeps_eigenvalues_and_reachability() {
        use Equation::Dare as Discrete;
        let (c, s) = (0.6, 0.8);
        let k = 1e6;
        let rotation = dmatrix![c, s * k; -s / k, c];
        let b = dmatrix![0.0; 1.0 / k];
        let zero = DMatrix::zeros(2, 2);
        let (what, re, im) = mode_of(diagnose(&rotation, &b, &zero, Discrete, false));
        assert_eq!(what, "not detectable");
        assert!((re - c).abs() < 1e-9 && (im - s).abs() < 1e-9, "{re} {im}");
        let q = DMatrix::from_diagonal(&nalgebra::dvector![1.0, k * k]);
        assert_eq!(
            mode_of(diagnose(&rotation, &b, &q, Discrete, true)).0,
            "fine"
        );
        // A = [[2, 10⁶], [0, 0.5]]: the left eigenvector of 2 is (1.5, 10⁶),
        // and B = (10⁶, −1.5) is orthogonal to it.
        let a = dmatrix![2.0, 1e6; 0.0, 0.5];
        let blind = dmatrix![1e6; -1.5];
        let q = DMatrix::identity(2, 2);
        let (what, re, _) = mode_of(diagnose(&a, &blind, &q, Discrete, true));
        assert_eq!(what, "not stabilizable");
        assert!((re - 2.0).abs() < 1e-9);
        let seeing = dmatrix![1e6; 1.5];
        assert_eq!(mode_of(diagnose(&a, &seeing, &q, Discrete, true)).0, "fine");
        // Q̃ is scaled as a quadratic form: A = [[−1, 10⁶], [0, 0]] has the
        // mode 0 with eigenvector (10⁶, 1), and Q = wwᵀ with w = (1, −10⁶)
        // does not see it.
        let a = dmatrix![-1.0, 1e6; 0.0, 0.0];
        let b = dmatrix![0.0; 1.0];
        let w = dmatrix![1.0; -1e6];
        let (what, re, _) = mode_of(diagnose(
            &a,
            &b,
            &(&w * w.transpose()),
            Equation::Care,
            false,
        ));
        assert_eq!(what, "not detectable");
        assert!(re.abs() < 1e-9);
        let w = dmatrix![1.0; 1e6];
        assert_eq!(
            mode_of(diagnose(
                &a,
                &b,
                &(&w * w.transpose()),
                Equation::Care,
                false
            ))
            .0,
            "fine"
        );
    }

    /// However ill-conditioned a mode (a Jordan pair: κ = 1/ε), the boundary
    /// is never wider than the screen, 1.5e-8 of ‖Ã‖ (of max(‖Ã‖, 1) for the
    /// DARE): a defective mode just inside it counts as on it, one farther in
    /// as inside.
    #[test]
    fn a_defective_mode_is_on_the_boundary_only_within_the_screen() {
        // (Off-diagonal 16 against b = 4, 1 against 1: balancing leaves these as they are.)
        let zero = DMatrix::zeros(2, 2);
        // ‖Ã‖ ≈ 16: the screen is 2.4e-7.
        for (margin, want) in [(1e-6, "fine"), (1.6e-7, "not detectable")] {
            let a = dmatrix![-margin, 16.0; 0.0, -margin];
            let got = mode_of(diagnose(
                &a,
                &dmatrix![0.0; 4.0],
                &zero,
                Equation::Care,
                false,
            ))
            .0;
            assert_eq!(got, want, "continuous, {margin}");
        }
        // ‖Ã‖ ≈ √3: the screen is 2.6e-8.
        for (margin, want) in [(1e-6, "fine"), (1.5e-8, "not detectable")] {
            let a = dmatrix![1.0 - margin, 1.0; 0.0, 1.0 - margin];
            let got = mode_of(diagnose(
                &a,
                &dmatrix![0.0; 1.0],
                &zero,
                Equation::Dare,
                false,
            ))
            .0;
            assert_eq!(got, want, "discrete, {margin}");
        }
    }

    /// The boundary's width grows with the condition of the eigenvalue:
    /// Ã = [[−δ, √3], [0, −1]] has κ(−δ) = 2 (balancing leaves it as it is
    /// with b² = √3 + 1 against Q = diag(0, 1)), so the width is
    /// 100 · 2 · ε · 2 · ‖Ã‖ with ‖Ã‖ = 2.
    #[test]
    fn the_boundary_widens_with_the_eigenvalue_condition() {
        let c = 3f64.sqrt();
        let b = dmatrix![0.0; (c + 1.0).sqrt()];
        let q = DMatrix::from_diagonal(&nalgebra::dvector![0.0, 1.0]);
        let width = BOUNDARY_ROUNDING * 2.0 * f64::EPSILON * 2.0 * 2.0;
        for (units, want) in [(0.6, "not detectable"), (1.6, "fine")] {
            let a = dmatrix![-units * width, c; 0.0, -1.0];
            let got = mode_of(diagnose(&a, &b, &q, Equation::Care, false)).0;
            assert_eq!(got, want, "{units} widths");
        }
    }

    /// A mode beyond the boundary by more than rounding but within the
    /// screen is examined only when the caller asks for unstable modes too.
    #[test]
    fn a_mode_just_outside_is_examined_only_on_request() {
        let a = dmatrix![1e-10, 0.0; 0.0, -1.0];
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        assert_eq!(
            mode_of(diagnose(&a, &b, &q, Equation::Care, false)).0,
            "fine"
        );
        let (what, re, _) = mode_of(diagnose(&a, &b, &q, Equation::Care, true));
        assert_eq!(what, "not stabilizable");
        assert!((re - 1e-10).abs() < 1e-15);
    }

    /// Every input column and every row of Q̃ takes part in the rank tests,
    /// at any number of states.
    #[test]
    fn the_rank_tests_use_every_input_and_every_row_of_q() {
        use Equation::Care as Continuous;
        // Input 0 reaches the unstable mode; input 1 is zero.
        let a = dmatrix![2.0, 0.0; 0.0, -1.0];
        let b = dmatrix![1.0, 0.0; 0.0, 0.0];
        let q = DMatrix::identity(2, 2);
        assert_eq!(mode_of(diagnose(&a, &b, &q, Continuous, true)).0, "fine");
        // The mode 0 is seen by the first row of Q only.
        let a = dmatrix![0.0, 0.0; 0.0, -1.0];
        let q = DMatrix::from_diagonal(&nalgebra::dvector![1.0, 0.0]);
        assert_eq!(
            mode_of(diagnose(&a, &dmatrix![1.0; 0.0], &q, Continuous, false)).0,
            "fine"
        );
        // Three states: a rotation that the last state's weight does not see.
        let a = dmatrix![0.0, 1.0, 0.0; -1.0, 0.0, 0.0; 0.0, 0.0, -1.0];
        let b = dmatrix![0.0; 1.0; 1.0];
        let blind = DMatrix::from_diagonal(&nalgebra::dvector![0.0, 0.0, 1.0]);
        assert_eq!(
            mode_of(diagnose(&a, &b, &blind, Continuous, false)).0,
            "not detectable"
        );
        let seeing = DMatrix::from_diagonal(&nalgebra::dvector![1.0, 0.0, 1.0]);
        assert_eq!(
            mode_of(diagnose(&a, &b, &seeing, Continuous, false)).0,
            "fine"
        );
    }

    /// A mode that Q̃ sees at less than the PBH tolerance times
    /// ‖Ã‖ + ‖Q̃‖ (both scaled to ‖Ã‖ = 1 here, so 3e-8) counts as unseen.
    /// (B = (√q, 0) keeps balancing from rescaling the first state.)
    #[test]
    fn a_mode_barely_seen_by_q_counts_as_unseen() {
        let a = dmatrix![0.0, 0.0; 0.0, -1.0];
        for (weight, want) in [(1.5e-8_f64, "not detectable"), (6e-8, "fine")] {
            let q = DMatrix::from_diagonal(&nalgebra::dvector![weight, 1.0]);
            let b = dmatrix![weight.sqrt(); 0.0];
            let got = mode_of(diagnose(&a, &b, &q, Equation::Care, false)).0;
            assert_eq!(got, want, "{weight}");
        }
    }

    /// A mode counts as on the boundary when it is within
    /// 100 · n · ε · κ(λ) · ‖Ã‖ of it (what rounding can do), and not beyond.
    #[test]
    fn the_boundary_is_as_wide_as_rounding_and_no_wider() {
        // Ã = diag(−δ, −1) · s (normal: κ = 1, ‖Ã‖ = s to rounding): the mode
        // −δ·s is unseen by Q = diag(0, 1).
        let q = DMatrix::from_diagonal(&nalgebra::dvector![0.0, 1.0]);
        let b = dmatrix![1.0; 1.0];
        for scale in [1.0, 1e3, 1e-3] {
            for (units, on) in [(0.6, true), (1.6, false)] {
                let delta = units * BOUNDARY_ROUNDING * 2.0 * f64::EPSILON;
                let a = dmatrix![-delta, 0.0; 0.0, -1.0] * scale;
                let got = mode_of(diagnose(&a, &b, &q, Equation::Care, false)).0;
                let want = if on { "not detectable" } else { "fine" };
                assert_eq!(got, want, "δ = {units} tolerances, scale {scale}");
            }
        }
    }
}
