//! The shared types of the Riccati solvers: the typed [`Problem`] with its
//! [`Equation`], the [`RiccatiOptions`] and the [`RiccatiSolution`], and the
//! tolerances every solver uses.
//!
//! This module sits at the bottom of `riccati/` (see the layering in the
//! module docs of `riccati/mod.rs`): it uses no other part of it.

use crate::error::{Error, Result};
use nalgebra::{ComplexField, DMatrix};
use num_complex::Complex64;

/// The scalars the Riccati solvers take: `f64` and `Complex64`.
pub trait Scalar: ComplexField<RealField = f64> + Copy {}
impl<T: ComplexField<RealField = f64> + Copy> Scalar for T {}

/// Which algebraic Riccati equation: the continuous (CARE) or the discrete
/// (DARE) one. The two differ in their Hamiltonian (symplectic) pencil,
/// their residual, their gain and their stability region, and in nothing
/// else: checks, scaling and structure detection are shared (SLICOT's
/// `SB02MD` takes `DICO = 'C' | 'D'` likewise).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Equation {
    /// $A^\mathsf{T}X + XA - (XB + S)R^{-1}(B^\mathsf{T}X + S^\mathsf{T}) + Q = 0$;
    /// stable means the open left half-plane.
    Care,
    /// $A^\mathsf{T}XA - X - (A^\mathsf{T}XB + S)(R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T}) + Q = 0$;
    /// stable means the open unit disc.
    Dare,
}

impl Equation {
    /// The equation's name in messages: `"CARE"` or `"DARE"`.
    pub fn name(self) -> &'static str {
        match self {
            Equation::Care => "CARE",
            Equation::Dare => "DARE",
        }
    }

    /// Signed distance of the eigenvalue λ from the stability boundary
    /// (the imaginary axis or the unit circle): negative inside.
    pub fn margin(self, eigenvalue: Complex64) -> f64 {
        match self {
            Equation::Care => eigenvalue.re,
            Equation::Dare => eigenvalue.norm() - 1.0,
        }
    }
}

impl std::fmt::Display for Equation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A Riccati problem: the equation and its data, real (`T = f64`) or
/// complex (`T = Complex64`, Hermitian Q and R).
///
/// `a` is n×n, `b` n×m, `q` n×n, `r` m×m, `s` (the cross weight, default 0)
/// n×m and `e` (the descriptor matrix, default the identity) n×n; the
/// equation is [`Equation::Care`] or [`Equation::Dare`] with E (see
/// [`care_generalized`](super::care_generalized) and
/// [`dare_generalized`](super::dare_generalized)). Every solver of the module,
/// dense, structured, descriptor and complex, runs through this one type, so
/// that the checks, the preparation, the residual and the structure detection
/// exist once for both equations.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// use rispa_core::riccati::{Equation, Problem, RiccatiOptions};
/// let (a, b, q, r) = (dmatrix![1.2], dmatrix![1.0], dmatrix![1.0], dmatrix![1.0]);
/// let problem = Problem::new(Equation::Dare, &a, &b, &q, &r);
/// let sol = problem.solve(&RiccatiOptions::default())?;
/// assert!(problem.relative_residual(&sol.x)? < 1e-14);
/// assert!(sol.closed_loop_eigenvalues[0].norm() < 1.0);
/// # Ok::<(), rispa_core::Error>(())
/// ```
#[derive(Debug, Clone, Copy)]
pub struct Problem<'a, T: Scalar = f64> {
    /// The CARE or the DARE.
    pub equation: Equation,
    /// State matrix A (n×n).
    pub a: &'a DMatrix<T>,
    /// Input matrix B (n×m).
    pub b: &'a DMatrix<T>,
    /// State weight Q (n×n, symmetric or Hermitian).
    pub q: &'a DMatrix<T>,
    /// Input weight R (m×m, symmetric or Hermitian).
    pub r: &'a DMatrix<T>,
    /// Cross weight S (n×m); None is zero.
    pub s: Option<&'a DMatrix<T>>,
    /// Descriptor matrix E (n×n); None is the identity.
    pub e: Option<&'a DMatrix<T>>,
}

impl<'a, T: Scalar> Problem<'a, T> {
    /// The problem of `equation` without cross weight or descriptor matrix.
    pub fn new(
        equation: Equation,
        a: &'a DMatrix<T>,
        b: &'a DMatrix<T>,
        q: &'a DMatrix<T>,
        r: &'a DMatrix<T>,
    ) -> Self {
        Problem {
            equation,
            a,
            b,
            q,
            r,
            s: None,
            e: None,
        }
    }

    /// The same problem with the cross weight `s` (None: zero).
    pub fn with_s(self, s: Option<&'a DMatrix<T>>) -> Self {
        Problem { s, ..self }
    }

    /// The same problem with the descriptor matrix `e` (None: the identity).
    pub fn with_e(self, e: Option<&'a DMatrix<T>>) -> Self {
        Problem { e, ..self }
    }

    /// Number of states n.
    pub fn nstates(&self) -> usize {
        self.a.nrows()
    }

    /// Number of inputs m.
    pub fn ninputs(&self) -> usize {
        self.b.ncols()
    }
}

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
/// [`care`](super::care), [`lqr`](super::lqr), [`dare`](super::dare) and [`dlqr`](super::dlqr) use.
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
    /// (default `true`); `false` forces the dense path. See [`detect_structure`](super::detect_structure).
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
    /// Fails on a setting out of its range.
    pub(crate) fn validate(&self) -> Result<()> {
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
/// [`care`](super::care), [`lqr`](super::lqr), [`dare`](super::dare), [`dlqr`](super::dlqr) and the structured paths all return
/// it; only the gain formula and the meaning of "stable" differ between the
/// continuous and the discrete equation.
///
/// `T` is `f64`, or `Complex64` for [`care_complex`](super::care_complex) and [`dare_complex`](super::dare_complex)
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
    /// [`care_residual`](super::care_residual) and [`dare_residual`](super::dare_residual) evaluate the same for any X.
    pub relative_residual: f64,
    /// The rounding floor of that residual, relative like it: [`FLOOR_MARGIN`](super::FLOOR_MARGIN)
    /// times the worst-case error $F$ of evaluating the residual of this X in
    /// double precision, from the magnitudes of its terms (for the CARE
    /// $\varepsilon(2(n+2)(\lVert|A^\mathsf{T}||X|\rVert + \lVert|K^\mathsf{T}||B^\mathsf{T}||X|\rVert) +
    /// (m+2)\kappa_S(R)\lVert|F^\mathsf{T}||K|\rVert + 2\lVert Q\rVert)$,
    /// $F = B^\mathsf{T}X + S^\mathsf{T}$; the DARE's likewise), over the
    /// residual's denominator. The solvers refine until their own evaluation
    /// is below $F$ (or fail with [`Error::ResidualTooLarge`]), so that any
    /// evaluation of the residual of the returned X, such as [`care_residual`](super::care_residual),
    /// is below `residual_floor`. Ill-conditioned data raise it, well-scaled
    /// data of n states give about $10^{-15}n$.
    pub residual_floor: f64,
}

/// A random generator with a seed of its own per run: the seed is returned
/// to be printed with every failure.
#[cfg(test)]
pub(crate) fn seeded_rng() -> (u64, rand_chacha::ChaCha8Rng) {
    use rand::SeedableRng;
    let seed = rand::random();
    (seed, rand_chacha::ChaCha8Rng::seed_from_u64(seed))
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
