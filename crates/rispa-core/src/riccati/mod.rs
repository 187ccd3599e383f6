//! Algebraic Riccati equations (CARE, DARE) and the LQR gains built on them.
//!
//! Every solver validates its input, solves, and then checks its answer on the
//! original data; it returns the stabilizing solution or a typed [`Error`]
//! saying which condition failed, never a wrong $X$.
//!
//! # Method
//!
//! **CARE** ([`care`], [`lqr`]): the cross term is folded in
//! ($\tilde A = A - BR^{-1}S^\mathsf{T}$, $\tilde Q = Q - SR^{-1}S^\mathsf{T}$), the
//! Hamiltonian $H = \begin{bmatrix}\tilde A & -G\\\\ -\tilde Q & -\tilde A^\mathsf{T}\end{bmatrix}$,
//! $G = BR^{-1}B^\mathsf{T}$, is balanced by a diagonal symplectic similarity and
//! its two off-diagonal blocks are brought to equal norm (all by powers of two,
//! so exactly), then reduced to real Schur form, reordered so that its $n$
//! stable eigenvalues come first, and $X = U_{21}U_{11}^{-1}$ is read off the
//! stable invariant subspace (Laub's method, as in SLICOT `SB02MD`). Newton–Kleinman
//! steps (one Lyapunov solve of the closed loop each) then refine $X$ until the
//! residual stops falling. This handles repeated eigenvalues (identical SPAs)
//! where eigenvector methods fail.
//!
//! By default ([`CareMethod::Auto`]) the direct solve is the matrix sign
//! function of the same balanced Hamiltonian (scaled Newton iteration, about
//! ten inverses, see `sign.rs`), stopped once quadratic convergence has left
//! about 1e-12, which measured faster than the Schur method at every size; the
//! Schur method runs whenever the sign function's answer fails a check. Both
//! are callable by name through [`RiccatiOptions::method`]. The Newton–Kleinman
//! correction solves its Lyapunov equation by the sign function too (a
//! correction needs only a few digits; Bartels–Stewart if it does not
//! converge), and from 48 states products, inverses and the closed-loop
//! eigenvalues run on `faer`'s blocked kernels (`dense.rs`).
//!
//! **Structure** ([`detect_structure`], [`care_structured`],
//! [`care_block_circulant`], [`dare_structured`], [`dare_block_circulant`]):
//! [`care`] and [`dare`] first look for decoupled blocks (solved one by one,
//! identical blocks once) and for block-circulant rings (solved by the DFT, one
//! small complex problem per frequency); each agrees with the dense path to a
//! relative 1e-10 in the tests. Detection compares entries exactly, so a ring
//! discretized by a matrix exponential (whose rounding differs from block to
//! block) is solved densely unless its generators are given by name.
//!
//! **Finite horizon** ([`differential_care`]): the differential Riccati
//! equation in closed form from the stabilizing solution, for a time-varying gain.
//!
//! **DARE** ([`dare`], [`dlqr`]): the structure-preserving doubling algorithm
//! (SDA), which needs no inverse of $A$, followed by Newton (Hewer) steps, each
//! a discrete Lyapunov (Stein) solve by Smith's doubling (Bartels–Stewart if
//! it does not converge). An R that is not positive definite (singular, even
//! zero) is first shifted: the DARE of $(Q + c(A^\mathsf{T}A - I), R + cB^\mathsf{T}B,
//! S + cA^\mathsf{T}B)$ has the solutions $X - cI$ (same gain, same closed
//! loop), and some $c > 0$ makes its R positive definite whenever R is so on
//! the null space of B; Hewer steps on the original data restore the digits
//! of $X$ below $c$.
//!
//! **Generalized forms** ([`care_generalized`], [`dare_generalized`],
//! [`care_complex`], [`dare_complex`], [`RiccatiOptions::stabilizing`],
//! [`LqrProblem`]): a nonsingular descriptor matrix E is reduced away
//! ($E^{-1}A$, $E^{-1}B$), the anti-stabilizing solution comes from a negated
//! (CARE) or dual (DARE) problem, complex data through the real embedding
//! of twice the size; each is checked again on the data given (see `general.rs`).
//!
//! # Checks
//!
//! After the solve, on the original data: the relative residual (defined on
//! [`RiccatiSolution::relative_residual`])
//! must be at most its rounding floor ([`RiccatiSolution::residual_floor`]:
//! the solvers refine until it is, or fail) and any cap set in
//! [`RiccatiOptions::residual_tolerance`], the closed loop $A - BK$ must be
//! stable, and $X$ must be positive semidefinite when the weight is (it is
//! returned exactly symmetric). When the solve fails, PBH rank tests on $A$
//! tell an unstabilizable (A, B) or an undetectable boundary mode of
//! $(\tilde Q, \tilde A)$ apart from a purely numerical failure; a mode counts
//! as on the boundary only within what rounding does to it (its eigenvalue
//! condition number times $\varepsilon\lVert\tilde A\rVert$), so that a mode the
//! data put at $-10^{-8}$ or $1 - 10^{-8}$ is inside.
//!
//! # Requirements on the data
//!
//! $Q$ and $R$ symmetric (within [`SYMMETRY_TOLERANCE`]); for the CARE $R$
//! nonsingular (its eigenvalues above [`R_DEFINITENESS_TOLERANCE`]$\cdot m$
//! times the largest in modulus), for the DARE $R + B^\mathsf{T}XB$ invertible.
//! Neither $Q$ nor the whole weight
//! $\begin{bmatrix}Q & S\\\\ S^\mathsf{T} & R\end{bmatrix}$ need be definite: the
//! equation needs only a Hamiltonian (symplectic pencil) without eigenvalues
//! on the stability boundary, and is refused exactly when that, or
//! stabilizability, fails. (An indefinite weight makes the LQR a saddle point
//! rather than a minimum; [`LqrProblem::cost_is_convex`] tells.)

// The checks compare with `!(x <= tol)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the matrix formulas.
#![allow(clippy::needless_range_loop)]

mod care;
mod checks;
mod circulant;
mod dare;
pub(crate) mod dense;
mod finite;
pub(crate) mod general;
mod lqr;
mod residual;
pub(crate) mod schur;
mod sign;
mod structure;

pub use checks::{PBH_TOLERANCE, PSD_TOLERANCE, R_DEFINITENESS_TOLERANCE, SYMMETRY_TOLERANCE};
pub use circulant::{
    care_block_circulant, dare_block_circulant, BlockCirculantProblem, BlockCirculantSolution,
    Generator,
};
pub use dare::{MAX_DOUBLING_STEPS, SDA_TOLERANCE};
pub use finite::{differential_care, FiniteHorizonSolution, FINITE_HORIZON_TOLERANCE};
pub use general::E_CONDITION_LIMIT;
pub use lqr::LqrProblem;
pub use residual::{care_residual, dare_residual, Scalar, FLOOR_MARGIN};
pub use sign::{MAX_SIGN_STEPS, SIGN_TOLERANCE};
pub use structure::{care_structured, dare_structured, detect_structure, Block, Structure};

use crate::error::{Error, Result};
use nalgebra::DMatrix;
use num_complex::Complex64;

/// The default cap on a solution's relative residual: none. What a solve
/// must reach is its rounding floor ([`RiccatiSolution::residual_floor`]),
/// which ill-conditioned data raise; a cap set in
/// [`RiccatiOptions::residual_tolerance`] refuses what lies above it too.
pub const RESIDUAL_TOLERANCE: f64 = f64::INFINITY;

/// A computed $X$ is accepted as positive semidefinite when
/// $\lambda_{\min}(X) \ge -$ `SOLUTION_PSD_TOLERANCE` $\cdot\lVert X\rVert_F$.
pub const SOLUTION_PSD_TOLERANCE: f64 = 1e-8;

/// Hamiltonian eigenvalues with $|\mathrm{Re}\,\lambda| \le$
/// `HAMILTONIAN_AXIS_TOLERANCE` $\cdot \lVert H\rVert_1$ (of the balanced,
/// scaled Hamiltonian) count as on the imaginary axis.
pub const HAMILTONIAN_AXIS_TOLERANCE: f64 = 1000.0 * f64::EPSILON;

/// The stable-subspace basis $U_{11}$ is rejected as singular when its condition
/// number exceeds this.
pub const SUBSPACE_CONDITION_LIMIT: f64 = 1e14;

/// Most refinement (Newton–Kleinman or Hewer) steps taken after the direct solve.
pub const MAX_REFINEMENT_STEPS: usize = 6;

/// Settings of the Riccati solvers; [`RiccatiOptions::default`] is what
/// [`care`], [`lqr`], [`dare`] and [`dlqr`] use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RiccatiOptions {
    /// Largest relative residual accepted, on top of the rounding floor
    /// (default [`RESIDUAL_TOLERANCE`]: no cap).
    pub residual_tolerance: f64,
    /// Most refinement (Newton–Kleinman or Hewer) steps after the direct solve
    /// (default [`MAX_REFINEMENT_STEPS`]); 0 returns the direct solution.
    pub max_refinement_steps: usize,
    /// Scale the states by powers of two before solving (default `true`). If the
    /// balanced solve fails, an unbalanced one is tried before reporting the error.
    pub balance: bool,
    /// The dense CARE method (default [`CareMethod::Auto`]); DARE ignores it.
    pub method: CareMethod,
    /// Look for block-diagonal or block-circulant structure and solve through it
    /// (default `true`); `false` forces the dense path. See [`detect_structure`].
    pub exploit_structure: bool,
    /// The stabilizing solution (default `true`), or with `false` the
    /// anti-stabilizing one, whose closed loop has all its eigenvalues in the
    /// right half-plane (outside the unit circle): python-control's
    /// `stabilizing=False`.
    pub stabilizing: bool,
    /// How many rounding floors above [`RiccatiSolution::residual_floor`]'s
    /// $F$ a solution's own residual may be and still be accepted (default 1:
    /// the solvers refine until they reach the floor, or fail). Raise it (up
    /// to infinity) to accept ill-conditioned problems at lower accuracy; the
    /// returned `residual_floor` then no longer bounds `relative_residual`.
    pub floor_factor: f64,
}

/// How the dense CARE is solved directly (before refinement).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CareMethod {
    /// The sign function, then the Schur method if that answer fails a check
    /// (the sign function was the faster at every size measured).
    #[default]
    Auto,
    /// Laub's ordered real Schur form of the Hamiltonian.
    Schur,
    /// The matrix sign function of the Hamiltonian with determinant scaling.
    SignFunction,
}

impl CareMethod {
    /// The names [`CareMethod::from_name`] takes (the Python API's `method`):
    /// rispa's own, then python-control's, which select the default.
    pub const NAMES: [&'static str; 5] = ["auto", "schur", "sign", "slycot", "scipy"];

    /// The method of a name in [`CareMethod::NAMES`]: `"auto"`, `"schur"`,
    /// `"sign"`, or python-control's `"slycot"` and `"scipy"` (both mean
    /// [`CareMethod::Auto`]: rispa has its own implementation of each).
    ///
    /// # Examples
    /// ```
    /// use rispa_core::riccati::CareMethod;
    /// assert_eq!(CareMethod::from_name("schur"), Some(CareMethod::Schur));
    /// assert_eq!(CareMethod::from_name("slycot"), Some(CareMethod::Auto));
    /// assert_eq!(CareMethod::from_name("qz"), None);
    /// ```
    pub fn from_name(name: &str) -> Option<CareMethod> {
        match name {
            "auto" | "slycot" | "scipy" => Some(CareMethod::Auto),
            "schur" => Some(CareMethod::Schur),
            "sign" => Some(CareMethod::SignFunction),
            _ => None,
        }
    }
}

impl Default for RiccatiOptions {
    fn default() -> Self {
        RiccatiOptions {
            residual_tolerance: RESIDUAL_TOLERANCE,
            max_refinement_steps: MAX_REFINEMENT_STEPS,
            balance: true,
            method: CareMethod::Auto,
            exploit_structure: true,
            stabilizing: true,
            floor_factor: 1.0,
        }
    }
}

impl RiccatiOptions {
    fn validate(&self) -> Result<()> {
        if !(self.residual_tolerance > 0.0) {
            return Err(Error::invalid(
                "residual_tolerance",
                self.residual_tolerance,
                "a positive number (or infinity: no cap)",
            ));
        }
        if !(self.floor_factor >= 1.0) {
            return Err(Error::invalid(
                "floor_factor",
                self.floor_factor,
                "at least 1 (infinity accepts any residual up to the tolerance)",
            ));
        }
        Ok(())
    }
}

/// The stabilizing solution of a CARE or a DARE and what follows from it.
///
/// [`care`], [`lqr`], [`dare`], [`dlqr`] and the structured paths all return
/// it; only the gain formula and the meaning of "stable" differ between the
/// continuous and the discrete equation.
///
/// `T` is `f64`, or `Complex64` for [`care_complex`] and [`dare_complex`]
/// (then X is Hermitian and every transpose below is the conjugate transpose).
#[derive(Debug, Clone)]
pub struct RiccatiSolution<T: nalgebra::Scalar = f64> {
    /// The stabilizing solution X (symmetric; positive semidefinite when the
    /// weight $\begin{bmatrix}Q & S\\\\ S^\mathsf{T} & R\end{bmatrix}$ is). With
    /// [`RiccatiOptions::stabilizing`] off, the anti-stabilizing one.
    pub x: DMatrix<T>,
    /// The optimal gain, so that $u = -Kx$: $K = R^{-1}(B^\mathsf{T}X + S^\mathsf{T})$
    /// for the CARE, $K = (R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T})$
    /// for the DARE (with E: $R^{-1}(B^\mathsf{T}XE + S^\mathsf{T})$ for the CARE).
    pub gain: DMatrix<T>,
    /// Eigenvalues of $A - BK$ (with E: of the pencil $(A - BK, E)$): all with
    /// negative real part (CARE) or all inside the unit circle (DARE); all
    /// outside for the anti-stabilizing solution.
    pub closed_loop_eigenvalues: Vec<Complex64>,
    /// Relative residual of the returned X, evaluated on the original data
    /// (0 if the denominator is 0). For the CARE
    /// $\lVert \mathcal R\rVert_F / (\lVert Q\rVert_F + 2\lVert A^\mathsf{T}X\rVert_F + \lVert (XB+S)R^{-1}(B^\mathsf{T}X+S^\mathsf{T})\rVert_F)$
    /// with $\mathcal R = A^\mathsf{T}X + XA - (XB+S)R^{-1}(B^\mathsf{T}X+S^\mathsf{T}) + Q$;
    /// for the DARE
    /// $\lVert \mathcal R\rVert_F / (\lVert Q\rVert_F + \lVert A^\mathsf{T}XA\rVert_F + \lVert X\rVert_F + \lVert (A^\mathsf{T}XB+S)(R+B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA+S^\mathsf{T})\rVert_F)$
    /// with $\mathcal R = A^\mathsf{T}XA - X - (A^\mathsf{T}XB+S)(R+B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA+S^\mathsf{T}) + Q$.
    /// [`care_residual`] and [`dare_residual`] evaluate the same for any X.
    pub relative_residual: f64,
    /// The rounding floor of that residual, relative like it: [`FLOOR_MARGIN`]
    /// times the worst-case error $F$ of evaluating the residual of this X in
    /// double precision, from the magnitudes of its terms (for the CARE
    /// $\varepsilon(2(n+2)(\lVert|A^\mathsf{T}||X|\rVert + \lVert|K^\mathsf{T}||B^\mathsf{T}||X|\rVert) +
    /// (m+2)\kappa_S(R)\lVert|F^\mathsf{T}||K|\rVert + 2\lVert Q\rVert)$,
    /// $F = B^\mathsf{T}X + S^\mathsf{T}$; the DARE's likewise), over the
    /// residual's denominator. The solvers refine until their own evaluation
    /// is below $F$ (or fail with [`Error::ResidualTooLarge`]), so that any
    /// evaluation of the residual of the returned X, such as [`care_residual`],
    /// is below `residual_floor`. Ill-conditioned data raise it, well-scaled
    /// data of n states give about $10^{-15}n$.
    pub residual_floor: f64,
}

/// Solves the continuous algebraic Riccati equation for its stabilizing solution.
///
/// $$A^\mathsf{T}X + XA - (XB + S)R^{-1}(B^\mathsf{T}X + S^\mathsf{T}) + Q = 0,$$
/// with gain $K = R^{-1}(B^\mathsf{T}X + S^\mathsf{T})$ such that $A - BK$ is stable.
/// `a` is n×n, `b` n×m, `q` n×n, `r` m×m and `s` (the cross weight, default 0)
/// n×m. This is python-control's `care(A, B, Q, R, S)` (which returns
/// `(X, L, G)` = (`x`, `closed_loop_eigenvalues`, `gain`)) and SciPy's
/// `solve_continuous_are(a, b, q, r, s=s)`.
///
/// # Errors
/// - [`Error::DimensionMismatch`], [`Error::NotFinite`], [`Error::NotSymmetric`]:
///   malformed input;
/// - [`Error::Singular`]: $R$ is (numerically) singular;
/// - [`Error::NotPositiveSemidefinite`]: for a positive semidefinite weight,
///   the computed X was (numerically) not;
/// - [`Error::NotStabilizable`]: a mode of A with $\mathrm{Re}\,\lambda \ge 0$ cannot
///   be moved by B;
/// - [`Error::NotDetectable`]: a mode on the imaginary axis is not seen by $\tilde Q$,
///   so no stabilizing solution exists;
/// - [`Error::EigenvaluesOnBoundary`]: the Hamiltonian has eigenvalues on, or
///   numerically indistinguishable from, the imaginary axis;
/// - [`Error::IllConditioned`]: the stable-subspace basis is (nearly) singular;
/// - [`Error::NoConvergence`]: an eigenvalue iteration failed;
/// - [`Error::ResidualTooLarge`], [`Error::UnstableClosedLoop`]: the answer failed
///   its checks.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// // Scalar case: x = (a + √(a² + b²q/r)) r / b².
/// let (a, b, q, r) = (1.0, 2.0, 3.0, 4.0);
/// let sol = rispa_core::riccati::care(
///     &dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r], None,
/// ).unwrap();
/// let exact = (a + (a * a + b * b * q / r).sqrt()) * r / (b * b);
/// assert!((sol.x[(0, 0)] - exact).abs() < 1e-14 * exact);
/// assert!(sol.closed_loop_eigenvalues[0].re < 0.0);
/// ```
pub fn care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution> {
    care_with(a, b, q, r, s, &RiccatiOptions::default())
}

/// [`care`] with explicit [`RiccatiOptions`].
///
/// # Errors
/// As [`care`], and [`Error::InvalidParameter`] for a non-positive tolerance.
pub fn care_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    care_generalized(a, b, q, r, s, None, options)
}

/// The generalized (descriptor) CARE with [`RiccatiOptions`]:
/// $$A^\mathsf{T}XE + E^\mathsf{T}XA - (E^\mathsf{T}XB + S)R^{-1}(B^\mathsf{T}XE + S^\mathsf{T}) + Q = 0,$$
/// gain $K = R^{-1}(B^\mathsf{T}XE + S^\mathsf{T})$, closed loop the pencil
/// $(A - BK, E)$. `e` = None is the identity. SciPy's
/// `solve_continuous_are(a, b, q, r, e=e, s=s)`, python-control's
/// `care(A, B, Q, R, S, E)`.
///
/// # Errors
/// As [`care`], and [`Error::DimensionMismatch`] / [`Error::NotFinite`] for a
/// bad E, [`Error::Singular`] for a numerically singular one (reciprocal
/// condition number at most [`E_CONDITION_LIMIT`]·nε).
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// use rispa_core::riccati::{care_generalized, care_residual, RiccatiOptions};
/// let (a, b, q, r) = (dmatrix![0.0, 1.0; -1.0, 0.5], dmatrix![0.0; 1.0], dmatrix![1.0, 0.0; 0.0, 1.0], dmatrix![1.0]);
/// let e = dmatrix![2.0, 0.0; 0.5, 1.0];
/// let sol = care_generalized(&a, &b, &q, &r, None, Some(&e), &RiccatiOptions::default())?;
/// assert!(care_residual(&a, &b, &q, &r, None, Some(&e), &sol.x)? < 1e-14);
/// # Ok::<(), rispa_core::Error>(())
/// ```
pub fn care_generalized(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    care_generalized_named(a, b, q, r, s, e, "s", options)
}

#[allow(clippy::too_many_arguments)]
fn care_generalized_named(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    options.validate()?;
    checks::validate(a, b, q, r, s, s_name)?;
    general::solve_generalized(
        general::Equation::Care,
        a,
        b,
        q,
        r,
        s,
        e,
        options,
        &|a, b, s, options| care_named(a, b, q, r, s, s_name, options),
    )
}

/// The CARE of complex data (Hermitian Q and R), with [`RiccatiOptions`]:
/// [`care_generalized`] with conjugate transposes, as SciPy's
/// `solve_continuous_are` takes complex arrays. Solved through the real
/// embedding of twice the size (see the module docs of `general.rs`) and
/// checked on the complex data.
///
/// # Errors
/// As [`care_generalized`]; [`Error::NotSymmetric`] for Q or R not Hermitian.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// use num_complex::Complex64 as C;
/// use rispa_core::riccati::{care_complex, care_residual, RiccatiOptions};
/// let a = dmatrix![C::new(1.0, 1.0), C::new(0.0, 2.0); C::new(0.0, 0.0), C::new(-1.0, 0.0)];
/// let b = dmatrix![C::new(0.0, 0.0); C::new(1.0, -1.0)];
/// let q = dmatrix![C::new(1.0, 0.0), C::new(0.0, 0.0); C::new(0.0, 0.0), C::new(1.0, 0.0)];
/// let r = dmatrix![C::new(1.0, 0.0)];
/// let sol = care_complex(&a, &b, &q, &r, None, None, &RiccatiOptions::default())?;
/// assert!(care_residual(&a, &b, &q, &r, None, None, &sol.x)? < 1e-14);
/// assert!(sol.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0));
/// # Ok::<(), rispa_core::Error>(())
/// ```
pub fn care_complex(
    a: &DMatrix<Complex64>,
    b: &DMatrix<Complex64>,
    q: &DMatrix<Complex64>,
    r: &DMatrix<Complex64>,
    s: Option<&DMatrix<Complex64>>,
    e: Option<&DMatrix<Complex64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution<Complex64>> {
    options.validate()?;
    general::solve_complex(general::Equation::Care, a, b, q, r, s, e, options)
}

/// [`care_with`] with the cross term called `s_name` in messages.
fn care_named(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    // `general::solve_generalized` hands over validated data only.
    if options.exploit_structure {
        let found = detect_structure(a, b, q, r, s);
        if found != Structure::Dense {
            return structure::care_structured_validated(a, b, q, r, s, &found, options);
        }
    }
    let p = checks::prepare_with(a, b, q, r, s, s_name, true)?;
    care::solve(&p, a, b, s, options)
}

/// The continuous-time linear-quadratic regulator: [`care`] with python-control's naming.
///
/// Minimizes $\int_0^\infty x^\mathsf{T}Qx + u^\mathsf{T}Ru + 2x^\mathsf{T}Nu \,dt$ for
/// $\dot x = Ax + Bu$ with $u = -Kx$. python-control's `lqr(A, B, Q, R, N)`
/// returns `(K, S, E)` = (`gain`, `x`, `closed_loop_eigenvalues`).
///
/// # Errors
/// As [`care`]; the cross term is named `n` in messages.
pub fn lqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution> {
    care_generalized_named(a, b, q, r, n, None, "n", &RiccatiOptions::default())
}

/// Solves the discrete algebraic Riccati equation for its stabilizing solution.
///
/// $$A^\mathsf{T}XA - X - (A^\mathsf{T}XB + S)(R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T}) + Q = 0,$$
/// with gain $K = (R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T})$ such that
/// $A - BK$ has spectral radius below 1. Shapes as in [`care`]. This is
/// python-control's `dare(A, B, Q, R, S)` (returning `(X, L, G)` =
/// (`x`, `closed_loop_eigenvalues`, `gain`)) and SciPy's
/// `solve_discrete_are(a, b, q, r, s=s)`. $A$ may be singular.
///
/// # Errors
/// As [`care`], with the unit circle in place of the imaginary axis:
/// [`Error::NotStabilizable`] for an uncontrollable mode with $|\lambda| \ge 1$,
/// [`Error::NotDetectable`] for an unobservable mode on the unit circle,
/// [`Error::NoConvergence`] if the doubling iteration does not converge within
/// [`MAX_DOUBLING_STEPS`] (symplectic eigenvalues on or too near the unit
/// circle), and [`Error::UnstableClosedLoop`] carrying $\rho(A - BK) - 1$.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let (a, b, q, r) = (1.2, 1.0, 1.0, 1.0);
/// let sol = rispa_core::riccati::dare(
///     &dmatrix![a], &dmatrix![b], &dmatrix![q], &dmatrix![r], None,
/// ).unwrap();
/// let x = sol.x[(0, 0)];
/// let residual = a * x * a - x - (a * x * b).powi(2) / (r + b * x * b) + q;
/// assert!(residual.abs() < 1e-14);
/// assert!(sol.closed_loop_eigenvalues[0].norm() < 1.0);
/// ```
pub fn dare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution> {
    dare_with(a, b, q, r, s, &RiccatiOptions::default())
}

/// [`dare`] with explicit [`RiccatiOptions`].
///
/// # Errors
/// As [`dare`], and [`Error::InvalidParameter`] for a non-positive tolerance.
pub fn dare_with(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    dare_generalized(a, b, q, r, s, None, options)
}

/// The generalized (descriptor) DARE with [`RiccatiOptions`]:
/// $$A^\mathsf{T}XA - E^\mathsf{T}XE - (A^\mathsf{T}XB + S)(R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T}) + Q = 0,$$
/// gain $K = (R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T})$, closed loop
/// the pencil $(A - BK, E)$. SciPy's `solve_discrete_are(a, b, q, r, e=e, s=s)`,
/// python-control's `dare(A, B, Q, R, S, E)`.
///
/// # Errors
/// As [`dare`], and as [`care_generalized`] for a bad E.
pub fn dare_generalized(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    dare_generalized_named(a, b, q, r, s, e, "s", options)
}

#[allow(clippy::too_many_arguments)]
fn dare_generalized_named(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    e: Option<&DMatrix<f64>>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    options.validate()?;
    checks::validate(a, b, q, r, s, s_name)?;
    general::solve_generalized(
        general::Equation::Dare,
        a,
        b,
        q,
        r,
        s,
        e,
        options,
        &|a, b, s, options| dare_named(a, b, q, r, s, s_name, options),
    )
}

/// The DARE of complex data (Hermitian Q and R), with [`RiccatiOptions`]: as
/// [`care_complex`] for [`dare_generalized`], as SciPy's `solve_discrete_are`
/// takes complex arrays.
///
/// # Errors
/// As [`dare_generalized`]; [`Error::NotSymmetric`] for Q or R not Hermitian.
pub fn dare_complex(
    a: &DMatrix<Complex64>,
    b: &DMatrix<Complex64>,
    q: &DMatrix<Complex64>,
    r: &DMatrix<Complex64>,
    s: Option<&DMatrix<Complex64>>,
    e: Option<&DMatrix<Complex64>>,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution<Complex64>> {
    options.validate()?;
    general::solve_complex(general::Equation::Dare, a, b, q, r, s, e, options)
}

/// [`dare_with`] with the cross term called `s_name` in messages.
fn dare_named(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
    options: &RiccatiOptions,
) -> Result<RiccatiSolution> {
    // `general::solve_generalized` hands over validated data only.
    if options.exploit_structure {
        let found = detect_structure(a, b, q, r, s);
        if found != Structure::Dense {
            return structure::dare_structured_validated(a, b, q, r, s, &found, options);
        }
    }
    dare::solve_checked(a, b, q, r, s, s_name, options)
}

/// The discrete-time linear-quadratic regulator: [`dare`] with python-control's naming.
///
/// Minimizes $\sum_k x_k^\mathsf{T}Qx_k + u_k^\mathsf{T}Ru_k + 2x_k^\mathsf{T}Nu_k$ for
/// $x_{k+1} = Ax_k + Bu_k$ with $u_k = -Kx_k$. python-control's `dlqr(A, B, Q, R, N)`
/// returns `(K, S, E)` = (`gain`, `x`, `closed_loop_eigenvalues`).
///
/// # Errors
/// As [`dare`]; the cross term is named `n` in messages.
pub fn dlqr(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    n: Option<&DMatrix<f64>>,
) -> Result<RiccatiSolution> {
    dare_generalized_named(a, b, q, r, n, None, "n", &RiccatiOptions::default())
}

/// Switches and counters that let the unit tests force, and see, the
/// fallback paths.
#[cfg(test)]
pub(crate) mod test_hooks {
    use std::cell::Cell;
    thread_local! {
        /// Makes the sign function of the dense CARE fail.
        pub static FAIL_SIGN: Cell<bool> = const { Cell::new(false) };
        /// Makes the next this many doublings of the DARE fail.
        pub static FAIL_DOUBLING: Cell<usize> = const { Cell::new(0) };
        /// Counts the Newton–Kleinman refinements that went over to Bartels–Stewart.
        pub static BARTELS_STEWART_RETRIES: Cell<usize> = const { Cell::new(0) };
        /// Counts the frequencies of a block-circulant CARE that the fast
        /// path (Newton from the previous frequency's X) solved.
        pub static FREQUENCIES_BY_NEWTON: Cell<usize> = const { Cell::new(0) };
    }
}

/// A random generator with a seed of its own per run: the seed is returned
/// to be printed with every failure.
#[cfg(test)]
pub(crate) fn seeded_rng() -> (u64, rand_chacha::ChaCha8Rng) {
    use rand::SeedableRng;
    let seed = rand::random();
    (seed, rand_chacha::ChaCha8Rng::seed_from_u64(seed))
}

#[cfg(test)]
mod tests;
