//! Algebraic Riccati equations (CARE, DARE) and the LQR gains built on them.
//!
//! Every solver validates its input, solves, and then checks its answer on the
//! original data; it returns the stabilizing solution or a typed [`Error`](crate::Error)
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
//!
//! # Layout
//!
//! Every solve is one typed [`Problem`] (the [`Equation`], CARE or DARE, and
//! its data A, B, Q, R, S, E) and runs one path: [`Problem::solve`] validates,
//! reduces E and the anti-stabilizing solution (`general.rs`), looks for
//! structure (`structure.rs`, `circulant.rs`) and solves densely (`care.rs`,
//! `dare.rs`); the functions below are thin wrappers over it, written once
//! for both equations (`entry_points!`). The CARE and
//! the DARE differ only in their pencil (`care.rs`/`sign.rs` against
//! `dare.rs`), their residual and gain (`residual.rs`) and their stability
//! region ([`Equation::margin`]); validation, preparation, scaling, PBH
//! diagnosis, the closed-loop check and structure detection are shared.
//!
//! The modules form layers, each using only those below it (and this module
//! only re-exports and wraps):
//!
//! 1. kernels: `schur.rs` (real Schur form, reordering), `dense.rs` (blocked
//!    products, inverses, Lyapunov and Stein iterations, E, balancing); then
//!    [`crate::linalg`] and [`crate::lyapunov`], which build on them;
//! 2. shared types: `problem.rs` ([`Problem`], [`Equation`],
//!    [`RiccatiOptions`], [`RiccatiSolution`], tolerances);
//! 3. checks and preparation: `residual.rs` (residuals, rounding floors,
//!    acceptance), then `checks.rs` (validation, the folded cross term, the
//!    scaled Hamiltonian, PBH tests, the closed-loop check);
//! 4. per-equation dense solvers: `sign.rs`, then `care.rs`; `dare.rs`;
//! 5. transformed problems: `general.rs` (E, anti-stabilizing, complex data;
//!    the unstructured solve of one problem);
//! 6. structure: `circulant.rs`, then `structure.rs` (detection and the
//!    structured solves, whose blocks and frequencies go to layer 5);
//! 7. the entry point `solve.rs` ([`Problem::solve`]), and on it `finite.rs`
//!    ([`differential_care`]) and `lqr.rs` ([`LqrProblem`]).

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
mod general;
mod lqr;
mod problem;
mod residual;
pub(crate) mod schur;
mod sign;
mod solve;
mod structure;

pub use checks::{PBH_TOLERANCE, PSD_TOLERANCE, R_DEFINITENESS_TOLERANCE, SYMMETRY_TOLERANCE};
pub use circulant::{
    care_block_circulant, dare_block_circulant, BlockCirculantProblem, BlockCirculantSolution,
    Generator,
};
pub use dare::{MAX_DOUBLING_STEPS, SDA_TOLERANCE};
pub use dense::E_CONDITION_LIMIT;
pub use finite::{differential_care, FiniteHorizonSolution, FINITE_HORIZON_TOLERANCE};
pub use lqr::LqrProblem;
pub use problem::{
    CareMethod, Equation, Problem, RiccatiOptions, RiccatiSolution, Scalar,
    HAMILTONIAN_AXIS_TOLERANCE, MAX_REFINEMENT_STEPS, RESIDUAL_TOLERANCE, SOLUTION_PSD_TOLERANCE,
    SUBSPACE_CONDITION_LIMIT,
};
pub use residual::FLOOR_MARGIN;
pub use sign::{MAX_SIGN_STEPS, SIGN_TOLERANCE};
pub use structure::{detect_structure, Block, Structure};

use crate::error::Result;
use nalgebra::DMatrix;
use num_complex::Complex64;

/// Writes the public entry points of one equation, every one a thin wrapper
/// over [`Problem`]: the CARE's and the DARE's are the same functions with
/// another [`Equation`] (and other docs), so they are written once, here.
macro_rules! entry_points {
    (
        equation: $equation:expr;
        $(#[$plain_doc:meta])* plain: $plain:ident;
        $(#[$with_doc:meta])* with: $with:ident;
        $(#[$generalized_doc:meta])* generalized: $generalized:ident;
        $(#[$complex_doc:meta])* complex: $complex:ident;
        $(#[$regulator_doc:meta])* regulator: $regulator:ident;
        $(#[$structured_doc:meta])* structured: $structured:ident;
        $(#[$residual_doc:meta])* residual: $residual:ident;
    ) => {
        $(#[$plain_doc])*
        pub fn $plain(
            a: &DMatrix<f64>,
            b: &DMatrix<f64>,
            q: &DMatrix<f64>,
            r: &DMatrix<f64>,
            s: Option<&DMatrix<f64>>,
        ) -> Result<RiccatiSolution> {
            $with(a, b, q, r, s, &RiccatiOptions::default())
        }

        $(#[$with_doc])*
        pub fn $with(
            a: &DMatrix<f64>,
            b: &DMatrix<f64>,
            q: &DMatrix<f64>,
            r: &DMatrix<f64>,
            s: Option<&DMatrix<f64>>,
            options: &RiccatiOptions,
        ) -> Result<RiccatiSolution> {
            $generalized(a, b, q, r, s, None, options)
        }

        $(#[$generalized_doc])*
        pub fn $generalized(
            a: &DMatrix<f64>,
            b: &DMatrix<f64>,
            q: &DMatrix<f64>,
            r: &DMatrix<f64>,
            s: Option<&DMatrix<f64>>,
            e: Option<&DMatrix<f64>>,
            options: &RiccatiOptions,
        ) -> Result<RiccatiSolution> {
            Problem::new($equation, a, b, q, r)
                .with_s(s)
                .with_e(e)
                .solve(options)
        }

        $(#[$complex_doc])*
        pub fn $complex(
            a: &DMatrix<Complex64>,
            b: &DMatrix<Complex64>,
            q: &DMatrix<Complex64>,
            r: &DMatrix<Complex64>,
            s: Option<&DMatrix<Complex64>>,
            e: Option<&DMatrix<Complex64>>,
            options: &RiccatiOptions,
        ) -> Result<RiccatiSolution<Complex64>> {
            Problem::new($equation, a, b, q, r)
                .with_s(s)
                .with_e(e)
                .solve(options)
        }

        $(#[$regulator_doc])*
        pub fn $regulator(
            a: &DMatrix<f64>,
            b: &DMatrix<f64>,
            q: &DMatrix<f64>,
            r: &DMatrix<f64>,
            n: Option<&DMatrix<f64>>,
        ) -> Result<RiccatiSolution> {
            Problem::new($equation, a, b, q, r)
                .with_s(n)
                .solve_named("n", &RiccatiOptions::default())
        }

        $(#[$structured_doc])*
        pub fn $structured(
            a: &DMatrix<f64>,
            b: &DMatrix<f64>,
            q: &DMatrix<f64>,
            r: &DMatrix<f64>,
            s: Option<&DMatrix<f64>>,
            structure: &Structure,
            options: &RiccatiOptions,
        ) -> Result<RiccatiSolution> {
            let problem = Problem::new($equation, a, b, q, r).with_s(s);
            structure::solve_structured(&problem, structure, options)
        }

        $(#[$residual_doc])*
        pub fn $residual<T: Scalar>(
            a: &DMatrix<T>,
            b: &DMatrix<T>,
            q: &DMatrix<T>,
            r: &DMatrix<T>,
            s: Option<&DMatrix<T>>,
            e: Option<&DMatrix<T>>,
            x: &DMatrix<T>,
        ) -> Result<f64> {
            let problem = Problem::new($equation, a, b, q, r).with_s(s).with_e(e);
            problem.relative_residual(x)
        }
    };
}

entry_points! {
    equation: Equation::Care;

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
    /// - [`Error::DimensionMismatch`](crate::Error::DimensionMismatch), [`Error::NotFinite`](crate::Error::NotFinite), [`Error::NotSymmetric`](crate::Error::NotSymmetric):
    ///   malformed input;
    /// - [`Error::Singular`](crate::Error::Singular): $R$ is (numerically) singular;
    /// - [`Error::NotPositiveSemidefinite`](crate::Error::NotPositiveSemidefinite): for a positive semidefinite weight,
    ///   the computed X was (numerically) not;
    /// - [`Error::NotStabilizable`](crate::Error::NotStabilizable): a mode of A with $\mathrm{Re}\,\lambda \ge 0$ cannot
    ///   be moved by B;
    /// - [`Error::NotDetectable`](crate::Error::NotDetectable): a mode on the imaginary axis is not seen by $\tilde Q$,
    ///   so no stabilizing solution exists;
    /// - [`Error::EigenvaluesOnBoundary`](crate::Error::EigenvaluesOnBoundary): the Hamiltonian has eigenvalues on, or
    ///   numerically indistinguishable from, the imaginary axis;
    /// - [`Error::IllConditioned`](crate::Error::IllConditioned): the stable-subspace basis is (nearly) singular;
    /// - [`Error::NoConvergence`](crate::Error::NoConvergence): an eigenvalue iteration failed;
    /// - [`Error::ResidualTooLarge`](crate::Error::ResidualTooLarge), [`Error::UnstableClosedLoop`](crate::Error::UnstableClosedLoop): the answer failed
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
    plain: care;

    /// [`care`] with explicit [`RiccatiOptions`].
    ///
    /// # Errors
    /// As [`care`], and [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a non-positive tolerance.
    with: care_with;

    /// The generalized (descriptor) CARE with [`RiccatiOptions`]:
    /// $$A^\mathsf{T}XE + E^\mathsf{T}XA - (E^\mathsf{T}XB + S)R^{-1}(B^\mathsf{T}XE + S^\mathsf{T}) + Q = 0,$$
    /// gain $K = R^{-1}(B^\mathsf{T}XE + S^\mathsf{T})$, closed loop the pencil
    /// $(A - BK, E)$. `e` = None is the identity. SciPy's
    /// `solve_continuous_are(a, b, q, r, e=e, s=s)`, python-control's
    /// `care(A, B, Q, R, S, E)`.
    ///
    /// # Errors
    /// As [`care`], and [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) / [`Error::NotFinite`](crate::Error::NotFinite) for a
    /// bad E, [`Error::Singular`](crate::Error::Singular) for a numerically singular one (reciprocal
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
    generalized: care_generalized;

    /// The CARE of complex data (Hermitian Q and R), with [`RiccatiOptions`]:
    /// [`care_generalized`] with conjugate transposes, as SciPy's
    /// `solve_continuous_are` takes complex arrays. Solved through the real
    /// embedding of twice the size (see the module docs of `general.rs`) and
    /// checked on the complex data.
    ///
    /// # Errors
    /// As [`care_generalized`]; [`Error::NotSymmetric`](crate::Error::NotSymmetric) for Q or R not Hermitian.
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
    complex: care_complex;

    /// The continuous-time linear-quadratic regulator: [`care`] with python-control's naming.
    ///
    /// Minimizes $\int_0^\infty x^\mathsf{T}Qx + u^\mathsf{T}Ru + 2x^\mathsf{T}Nu \,dt$ for
    /// $\dot x = Ax + Bu$ with $u = -Kx$. python-control's `lqr(A, B, Q, R, N)`
    /// returns `(K, S, E)` = (`gain`, `x`, `closed_loop_eigenvalues`).
    ///
    /// # Errors
    /// As [`care`]; the cross term is named `n` in messages.
    regulator: lqr;

    /// Solves a CARE through `structure`.
    ///
    /// Block-diagonal: each distinct block by the dense solver, identical blocks
    /// once, assembled into the full $X$, gain and spectrum. Block circulant: by the
    /// DFT ([`care_block_circulant`]), assembled likewise. The relative
    /// residual is that of the assembled solution on the whole problem (computed
    /// from the blocks, whose residuals are orthogonal pieces of the whole); every
    /// block was checked by its own solve.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) if `structure` does not describe the data (a
    /// grouping that is not a partition, or an entry that couples two blocks /
    /// breaks the circulant pattern), and everything [`care`] reports, from
    /// the first block that fails.
    ///
    /// # Examples
    /// ```
    /// use rispa_core::{control::bryson_weights, model::RingModel, params::RingParams};
    /// use rispa_core::riccati::{care_structured, detect_structure, RiccatiOptions};
    /// let model = RingModel::new(RingParams::paper(4)?)?;
    /// let (q, r) = bryson_weights(4, &model.params().weights);
    /// let ss = model.state_space();
    /// let structure = detect_structure(&ss.a, &ss.b, &q, &r, None);
    /// let sol = care_structured(&ss.a, &ss.b, &q, &r, None, &structure, &RiccatiOptions::default())?;
    /// assert!(sol.relative_residual < 1e-12);
    /// # Ok::<(), rispa_core::Error>(())
    /// ```
    structured: care_structured;

    /// The relative CARE residual of `x` (defined on
    /// [`RiccatiSolution::relative_residual`]) for the data of
    /// [`care_generalized`] (`e` = None: the identity), real or complex:
    /// [`Problem::relative_residual`] of the CARE.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) for shapes that do not fit together.
    ///
    /// # Examples
    /// ```
    /// use nalgebra::dmatrix;
    /// use rispa_core::riccati::{care, care_residual};
    /// let (a, b, q, r) = (dmatrix![0.0, 1.0; 0.0, 0.0], dmatrix![0.0; 1.0], dmatrix![1.0, 0.0; 0.0, 1.0], dmatrix![1.0]);
    /// let sol = care(&a, &b, &q, &r, None)?;
    /// assert!(care_residual(&a, &b, &q, &r, None, None, &sol.x)? < 1e-15);
    /// # Ok::<(), rispa_core::Error>(())
    /// ```
    residual: care_residual;
}

entry_points! {
    equation: Equation::Dare;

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
    /// [`Error::NotStabilizable`](crate::Error::NotStabilizable) for an uncontrollable mode with $|\lambda| \ge 1$,
    /// [`Error::NotDetectable`](crate::Error::NotDetectable) for an unobservable mode on the unit circle,
    /// [`Error::NoConvergence`](crate::Error::NoConvergence) if the doubling iteration does not converge within
    /// [`MAX_DOUBLING_STEPS`] (symplectic eigenvalues on or too near the unit
    /// circle), and [`Error::UnstableClosedLoop`](crate::Error::UnstableClosedLoop) carrying $\rho(A - BK) - 1$.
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
    plain: dare;

    /// [`dare`] with explicit [`RiccatiOptions`].
    ///
    /// # Errors
    /// As [`dare`], and [`Error::InvalidParameter`](crate::Error::InvalidParameter) for a non-positive tolerance.
    with: dare_with;

    /// The generalized (descriptor) DARE with [`RiccatiOptions`]:
    /// $$A^\mathsf{T}XA - E^\mathsf{T}XE - (A^\mathsf{T}XB + S)(R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T}) + Q = 0,$$
    /// gain $K = (R + B^\mathsf{T}XB)^{-1}(B^\mathsf{T}XA + S^\mathsf{T})$, closed loop
    /// the pencil $(A - BK, E)$. SciPy's `solve_discrete_are(a, b, q, r, e=e, s=s)`,
    /// python-control's `dare(A, B, Q, R, S, E)`.
    ///
    /// # Errors
    /// As [`dare`], and as [`care_generalized`] for a bad E.
    generalized: dare_generalized;

    /// The DARE of complex data (Hermitian Q and R), with [`RiccatiOptions`]: as
    /// [`care_complex`] for [`dare_generalized`], as SciPy's `solve_discrete_are`
    /// takes complex arrays.
    ///
    /// # Errors
    /// As [`dare_generalized`]; [`Error::NotSymmetric`](crate::Error::NotSymmetric) for Q or R not Hermitian.
    complex: dare_complex;

    /// The discrete-time linear-quadratic regulator: [`dare`] with python-control's naming.
    ///
    /// Minimizes $\sum_k x_k^\mathsf{T}Qx_k + u_k^\mathsf{T}Ru_k + 2x_k^\mathsf{T}Nu_k$ for
    /// $x_{k+1} = Ax_k + Bu_k$ with $u_k = -Kx_k$. python-control's `dlqr(A, B, Q, R, N)`
    /// returns `(K, S, E)` = (`gain`, `x`, `closed_loop_eigenvalues`).
    ///
    /// # Errors
    /// As [`dare`]; the cross term is named `n` in messages.
    regulator: dlqr;

    /// Solves a DARE through `structure`, as [`care_structured`] the CARE
    /// (block circulant by [`dare_block_circulant`]).
    ///
    /// # Errors
    /// As [`care_structured`], with [`dare`]'s errors.
    ///
    /// # Examples
    /// ```
    /// use nalgebra::dmatrix;
    /// use rispa_core::riccati::{dare_structured, detect_structure, RiccatiOptions};
    /// let a = dmatrix![0.9, 0.0; 0.0, 0.9];
    /// let b = dmatrix![1.0, 0.0; 0.0, 1.0];
    /// let q = dmatrix![1.0, 0.0; 0.0, 1.0];
    /// let r = q.clone();
    /// let structure = detect_structure(&a, &b, &q, &r, None);
    /// let sol = dare_structured(&a, &b, &q, &r, None, &structure, &RiccatiOptions::default())?;
    /// assert!(sol.relative_residual < 1e-14);
    /// # Ok::<(), rispa_core::Error>(())
    /// ```
    structured: dare_structured;

    /// The relative DARE residual of `x` (defined on
    /// [`RiccatiSolution::relative_residual`]) for the data of
    /// [`dare_generalized`], real or complex: [`Problem::relative_residual`]
    /// of the DARE.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`](crate::Error::DimensionMismatch) for shapes that do not fit together.
    residual: dare_residual;
}

#[cfg(test)]
pub(crate) use problem::{seeded_rng, test_hooks};

#[cfg(test)]
mod tests;
