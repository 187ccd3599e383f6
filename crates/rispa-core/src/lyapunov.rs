//! Lyapunov and Sylvester equations, continuous and discrete.
//!
//! All four solvers use the Bartels–Stewart method: reduce the coefficient
//! matrices to real Schur form, solve the quasi-triangular equation by block
//! back-substitution (1×1 and 2×2 diagonal blocks), transform back, then check
//! the result and refine it once or twice against its own residual.
//!
//! | function | equation | matches |
//! | --- | --- | --- |
//! | [`lyap`] | $AX + XA^\mathsf{T} + Q = 0$ | python-control `lyap(A, Q)` |
//! | [`dlyap`] | $AXA^\mathsf{T} - X + Q = 0$ | python-control `dlyap(A, Q)` |
//! | [`sylvester`] | $AX + XB = C$ | SciPy `solve_sylvester(A, B, C)` |
//! | [`dsylvester`] | $AXB - X + C = 0$ | python-control `dlyap(A, Bᵀ, C)` |
//! | [`lyap_generalized`] | $AXE^\mathsf{T} + EXA^\mathsf{T} + Q = 0$ | python-control `lyap(A, Q, E=E)` |
//! | [`dlyap_generalized`] | $AXA^\mathsf{T} - EXE^\mathsf{T} + Q = 0$ | python-control `dlyap(A, Q, E=E)` |
//!
//! Every solution is checked: its *relative residual* (defined on each
//! function) must not exceed [`RESIDUAL_TOLERANCE`], otherwise the call fails
//! with [`Error::ResidualTooLarge`]. On well-conditioned problems it is about
//! `1e-15`.

// The checks compare with `!(x <= tol)` on purpose: a NaN must fail them.
#![allow(clippy::neg_cmp_op_on_partial_ord)]
// Index loops mirror the matrix formulas.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
pub(crate) use crate::riccati::dense::symmetrize;
use crate::riccati::dense::{finite, shape};
use crate::riccati::schur::{blocks, real_schur, solve_tiny, RealSchur};
use nalgebra::DMatrix;

/// The names the Python API's `method` takes for these solvers: rispa has
/// one method (Bartels–Stewart), which python-control's names select too.
pub const METHOD_NAMES: [&str; 3] = ["auto", "slycot", "scipy"];

/// Largest relative residual accepted from a Lyapunov or Sylvester solve.
pub const RESIDUAL_TOLERANCE: f64 = 1e-8;

/// Continuous ($AX + XB$) or discrete ($AXB - X$) form of the operator.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Kind {
    Continuous,
    Discrete,
}

/// Solves $AX + XA^\mathsf{T} + Q = 0$ for $X$ (continuous Lyapunov equation).
///
/// This is python-control's `lyap(A, Q)`; SciPy's `solve_continuous_lyapunov(A, -Q)`.
/// If $Q$ is symmetric the returned $X$ is exactly symmetric. A unique solution
/// exists when no two eigenvalues of $A$ satisfy $\lambda_i + \lambda_j = 0$; if
/// $A$ is stable and $Q \succeq 0$, then $X \succeq 0$.
///
/// The relative residual is
/// $\lVert AX + XA^\mathsf{T} + Q\rVert_F / (2\lVert AX\rVert_F + \lVert Q\rVert_F)$.
///
/// # Errors
/// [`Error::DimensionMismatch`] if `a` is not square or `q` not of its size;
/// [`Error::NotFinite`] for NaN or infinite entries; [`Error::SingularEquation`] if
/// $\lambda_i + \lambda_j \approx 0$; [`Error::NoConvergence`] if the Schur
/// decomposition fails; [`Error::ResidualTooLarge`] if the check fails.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let a = dmatrix![-1.0, 2.0; 0.0, -3.0];
/// let q = dmatrix![1.0, 0.0; 0.0, 1.0];
/// let x = rispa_core::lyapunov::lyap(&a, &q).unwrap();
/// let residual = &a * &x + &x * a.transpose() + &q;
/// assert!(residual.norm() < 1e-14);
/// ```
pub fn lyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    standard(a, q, Kind::Continuous)
}

/// Solves $AXA^\mathsf{T} - X + Q = 0$ for $X$ (discrete Lyapunov or Stein equation).
///
/// This is python-control's `dlyap(A, Q)` and SciPy's
/// `solve_discrete_lyapunov(A, Q)`. A unique solution exists when no two
/// eigenvalues of $A$ satisfy $\lambda_i\lambda_j = 1$. If $Q$ is symmetric the
/// returned $X$ is exactly symmetric.
///
/// The relative residual is
/// $\lVert AXA^\mathsf{T} - X + Q\rVert_F / (\lVert AXA^\mathsf{T}\rVert_F + \lVert X\rVert_F + \lVert Q\rVert_F)$.
///
/// # Errors
/// As [`lyap`], with [`Error::SingularEquation`] when $\lambda_i\lambda_j \approx 1$.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let a = dmatrix![0.5, 1.0; 0.0, -0.3];
/// let q = dmatrix![1.0, 0.0; 0.0, 2.0];
/// let x = rispa_core::lyapunov::dlyap(&a, &q).unwrap();
/// let residual = &a * &x * a.transpose() - &x + &q;
/// assert!(residual.norm() < 1e-14);
/// ```
pub fn dlyap(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    standard(a, q, Kind::Discrete)
}

impl Kind {
    /// The Lyapunov equation's name in messages.
    fn lyapunov_name(self) -> &'static str {
        match self {
            Kind::Continuous => "Lyapunov",
            Kind::Discrete => "discrete Lyapunov",
        }
    }
}

/// Checks that `a` is square and not empty and `q` of its size, both finite;
/// returns the size.
fn validate_lyapunov(a: &DMatrix<f64>, q: &DMatrix<f64>) -> Result<usize> {
    let n = square("a", a)?;
    shape("q", q, n, n)?;
    finite("a", a)?;
    finite("q", q)?;
    Ok(n)
}

/// [`lyap`] or [`dlyap`]: validates, solves and checks.
fn standard(a: &DMatrix<f64>, q: &DMatrix<f64>, kind: Kind) -> Result<DMatrix<f64>> {
    validate_lyapunov(a, q)?;
    Ok(solve_lyapunov(a, q, kind, kind.lyapunov_name())?.0)
}

/// Solves the generalized Lyapunov equation $AXE^\mathsf{T} + EXA^\mathsf{T} + Q = 0$.
///
/// python-control's `lyap(A, Q, E=E)`. With $E$ nonsingular it is the standard
/// equation of $\hat A = E^{-1}A$ and $\hat Q = E^{-1}QE^{-\mathsf{T}}$, solved as [`lyap`]
/// does and checked on the original data: the relative residual
/// $\lVert AXE^\mathsf{T} + EXA^\mathsf{T} + Q\rVert_F / (2\lVert AXE^\mathsf{T}\rVert_F + \lVert Q\rVert_F)$
/// must not exceed [`RESIDUAL_TOLERANCE`]. `e` = None is [`lyap`].
///
/// # Errors
/// As [`lyap`]; [`Error::DimensionMismatch`] / [`Error::NotFinite`] for a bad
/// E and [`Error::Singular`] for a numerically singular one.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let (a, q, e) = (dmatrix![-1.0, 2.0; 0.0, -3.0], dmatrix![1.0, 0.0; 0.0, 1.0], dmatrix![2.0, 1.0; 0.0, 1.0]);
/// let x = rispa_core::lyapunov::lyap_generalized(&a, &q, Some(&e)).unwrap();
/// let residual = &a * &x * e.transpose() + &e * &x * a.transpose() + &q;
/// assert!(residual.norm() < 1e-14);
/// ```
pub fn lyap_generalized(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    e: Option<&DMatrix<f64>>,
) -> Result<DMatrix<f64>> {
    generalized(a, q, e, Kind::Continuous)
}

/// Solves the generalized Stein equation $AXA^\mathsf{T} - EXE^\mathsf{T} + Q = 0$.
///
/// python-control's `dlyap(A, Q, E=E)`: the discrete Lyapunov equation of
/// $\hat A = E^{-1}A$ and $\hat Q = E^{-1}QE^{-\mathsf{T}}$, checked on the original data
/// by $\lVert AXA^\mathsf{T} - EXE^\mathsf{T} + Q\rVert_F / (\lVert AXA^\mathsf{T}\rVert_F + \lVert EXE^\mathsf{T}\rVert_F + \lVert Q\rVert_F)$.
///
/// # Errors
/// As [`lyap_generalized`], with [`Error::SingularEquation`] when
/// $\lambda_i\lambda_j \approx 1$ for the eigenvalues of the pencil $(A, E)$.
pub fn dlyap_generalized(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    e: Option<&DMatrix<f64>>,
) -> Result<DMatrix<f64>> {
    generalized(a, q, e, Kind::Discrete)
}

fn generalized(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    e: Option<&DMatrix<f64>>,
    kind: Kind,
) -> Result<DMatrix<f64>> {
    let n = validate_lyapunov(a, q)?;
    let Some(descriptor) = crate::riccati::dense::Descriptor::new(e, n)? else {
        return standard(a, q, kind);
    };
    let a_hat = descriptor.solve(a)?;
    // Q̂ = E⁻¹QE⁻ᵀ = E⁻¹(E⁻¹Qᵀ)ᵀ.
    let mut q_hat = descriptor.solve(&descriptor.solve(&q.transpose())?.transpose())?;
    if q == &q.transpose() {
        symmetrize(&mut q_hat);
    }
    let x = standard(&a_hat, &q_hat, kind)?;
    let e = &descriptor.e;
    let (res, scale) = match kind {
        Kind::Continuous => {
            let axe = a * &x * e.transpose();
            let exa = e * &x * a.transpose();
            let scale = 2.0 * axe.norm() + q.norm();
            (axe + exa + q, scale)
        }
        Kind::Discrete => {
            let axa = a * &x * a.transpose();
            let exe = e * &x * e.transpose();
            let scale = axa.norm() + exe.norm() + q.norm();
            (axa - exe + q, scale)
        }
    };
    let rel = if scale > 0.0 { res.norm() / scale } else { 0.0 };
    within_tolerance(&format!("generalized {}", kind.lyapunov_name()), rel)?;
    Ok(x)
}

/// Solves $AX + XB = C$ for $X$ (continuous Sylvester equation).
///
/// This is SciPy's `solve_sylvester(A, B, C)` (python-control's `lyap(A, B, -C)`).
/// `a` is m×m, `b` is n×n, `c` and $X$ are m×n. A unique solution exists when
/// no eigenvalues satisfy $\lambda_i(A) + \mu_j(B) = 0$.
///
/// The relative residual is
/// $\lVert AX + XB - C\rVert_F / (\lVert AX\rVert_F + \lVert XB\rVert_F + \lVert C\rVert_F)$.
///
/// # Errors
/// [`Error::DimensionMismatch`], [`Error::NotFinite`], [`Error::SingularEquation`],
/// [`Error::NoConvergence`] and [`Error::ResidualTooLarge`], as for [`lyap`].
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let a = dmatrix![1.0, 2.0; 0.0, 3.0];
/// let b = dmatrix![4.0];
/// let c = dmatrix![1.0; 2.0];
/// let x = rispa_core::lyapunov::sylvester(&a, &b, &c).unwrap();
/// assert!((&a * &x + &x * &b - &c).norm() < 1e-14);
/// ```
pub fn sylvester(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    validate_sylvester(a, b, c)?;
    Ok(solve_sylvester(a, b, c, Kind::Continuous, "Sylvester")?.0)
}

/// Solves $AXB - X + C = 0$ for $X$ (discrete Sylvester or Stein equation).
///
/// python-control's `dlyap(A, Q, C)` solves $AXQ^\mathsf{T} - X + C = 0$, which is
/// `dsylvester(A, Qᵀ, C)`. `a` is m×m, `b` is n×n, `c` and $X$ are m×n. A
/// unique solution exists when no eigenvalues satisfy $\lambda_i(A)\mu_j(B) = 1$.
///
/// The relative residual is
/// $\lVert AXB - X + C\rVert_F / (\lVert AXB\rVert_F + \lVert X\rVert_F + \lVert C\rVert_F)$.
///
/// # Errors
/// As [`sylvester`], with [`Error::SingularEquation`] when $\lambda_i\mu_j \approx 1$.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// let a = dmatrix![0.5, 0.1; 0.0, 0.2];
/// let b = dmatrix![-0.4];
/// let c = dmatrix![1.0; 1.0];
/// let x = rispa_core::lyapunov::dsylvester(&a, &b, &c).unwrap();
/// assert!((&a * &x * &b - &x + &c).norm() < 1e-14);
/// ```
pub fn dsylvester(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    validate_sylvester(a, b, c)?;
    let minus_c = -c;
    Ok(solve_sylvester(a, b, &minus_c, Kind::Discrete, "discrete Sylvester")?.0)
}

/// Checks that `a` (m×m) and `b` (n×n) are square and not empty and `c` is
/// m×n, all finite.
fn validate_sylvester(a: &DMatrix<f64>, b: &DMatrix<f64>, c: &DMatrix<f64>) -> Result<()> {
    let m = square("a", a)?;
    let n = square("b", b)?;
    shape("c", c, m, n)?;
    finite("a", a)?;
    finite("b", b)?;
    finite("c", c)
}

/// Fails with [`Error::ResidualTooLarge`] unless the relative residual `rel`
/// of the `what` solution is at most [`RESIDUAL_TOLERANCE`] (a NaN fails).
fn within_tolerance(what: &str, rel: f64) -> Result<()> {
    if !(rel <= RESIDUAL_TOLERANCE) {
        return Err(Error::ResidualTooLarge {
            what: format!("{what} solution"),
            residual: rel,
            tolerance: RESIDUAL_TOLERANCE,
        });
    }
    Ok(())
}

/// Solves the Lyapunov form $AX + XA^\mathsf{T} + Q = 0$ or $AXA^\mathsf{T} - X + Q = 0$
/// without input validation; returns $X$ and its relative residual.
///
/// The Riccati refinement (Newton–Kleinman and Hewer steps) falls back to it
/// when its sign-function or Smith solve does not converge or stalls.
pub(crate) fn solve_lyapunov(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    kind: Kind,
    what: &str,
) -> Result<(DMatrix<f64>, f64)> {
    let (x, rel) = lyapunov_refined(a, q, kind, what, Singularity::Normwise)?;
    within_tolerance(what, rel)?;
    Ok((x, rel))
}

/// As [`solve_lyapunov`], but returns the (refined) solution and its relative
/// residual whatever that is: the Riccati refinement decides by the Riccati residual.
pub(crate) fn solve_lyapunov_unchecked(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    kind: Kind,
    what: &str,
) -> Result<(DMatrix<f64>, f64)> {
    lyapunov_refined(a, q, kind, what, Singularity::Local)
}

/// The Lyapunov form as the Sylvester form of $A$ and $A^\mathsf{T}$ (one
/// Schur form for both sides), refined; no check of the residual.
fn lyapunov_refined(
    a: &DMatrix<f64>,
    q: &DMatrix<f64>,
    kind: Kind,
    what: &str,
    singularity: Singularity,
) -> Result<(DMatrix<f64>, f64)> {
    let s = schur(a)?;
    let rhs = -q;
    let symmetric = q == &q.transpose();
    let at = a.transpose();
    solve_refined(a, &at, &s, &s, &rhs, kind, what, symmetric, singularity)
}

/// Solves $AX + XB = C$ (continuous) or $AXB - X = C$ (discrete) without input validation.
fn solve_sylvester(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    c: &DMatrix<f64>,
    kind: Kind,
    what: &str,
) -> Result<(DMatrix<f64>, f64)> {
    let s1 = schur(a)?;
    let s2 = schur(&b.transpose())?;
    let (x, rel) = solve_refined(a, b, &s1, &s2, c, kind, what, false, Singularity::Normwise)?;
    within_tolerance(what, rel)?;
    Ok((x, rel))
}

fn schur(m: &DMatrix<f64>) -> Result<RealSchur> {
    real_schur(m).map_err(|e| Error::NoConvergence {
        method: "real Schur decomposition (Francis QR)".into(),
        iterations: e.iterations,
        last_change: f64::NAN,
    })
}

/// Applies the operator: $AX + XB$ or $AXB - X$. Returns it and the norms that
/// scale the relative residual.
fn apply(a: &DMatrix<f64>, b: &DMatrix<f64>, x: &DMatrix<f64>, kind: Kind) -> (DMatrix<f64>, f64) {
    match kind {
        Kind::Continuous => {
            let ax = a * x;
            let xb = x * b;
            let scale = ax.norm() + xb.norm();
            (ax + xb, scale)
        }
        Kind::Discrete => {
            let axb = a * x * b;
            let scale = axb.norm() + x.norm();
            (axb - x, scale)
        }
    }
}

/// Solves $L(X) = C$ with the Schur forms $A = U T_1 U^\mathsf{T}$ and
/// $B^\mathsf{T} = V T_2 V^\mathsf{T}$, refines, and returns the relative residual.
#[allow(clippy::too_many_arguments)]
fn solve_refined(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    s1: &RealSchur,
    s2: &RealSchur,
    c: &DMatrix<f64>,
    kind: Kind,
    what: &str,
    symmetric: bool,
    singularity: Singularity,
) -> Result<(DMatrix<f64>, f64)> {
    let solve = |rhs: &DMatrix<f64>| -> Result<DMatrix<f64>> {
        let mut y = s1.z.transpose() * rhs * &s2.z;
        solve_quasi_triangular(&s1.t, &s2.t, &mut y, kind, singularity).map_err(|separation| {
            Error::SingularEquation {
                what: what.to_string(),
                separation,
            }
        })?;
        let mut x = &s1.z * y * s2.z.transpose();
        if symmetric {
            symmetrize(&mut x);
        }
        Ok(x)
    };
    let residual_of = |x: &DMatrix<f64>| -> (DMatrix<f64>, f64) {
        let (lx, scale) = apply(a, b, x, kind);
        let r = c - lx;
        let denom = scale + c.norm();
        let rel = if denom > 0.0 { r.norm() / denom } else { 0.0 };
        (r, rel)
    };
    let mut x = solve(c)?;
    let (mut r, mut rel) = residual_of(&x);
    // Iterative refinement: a correction solve on the residual, kept only if it helps.
    for _ in 0..2 {
        if !(rel > 8.0 * f64::EPSILON) {
            break;
        }
        let dx = solve(&r)?;
        let x_new = &x + dx;
        let (r_new, rel_new) = residual_of(&x_new);
        if rel_new < rel {
            x = x_new;
            r = r_new;
            rel = rel_new;
        } else {
            break;
        }
    }
    Ok((x, rel))
}

/// When a diagonal subsystem of the quasi-triangular equation counts as singular.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Singularity {
    /// Its pivot is below $10\varepsilon$ times the norm of the whole coefficient
    /// matrices: the operator is numerically singular in the normwise sense. The
    /// public solvers use this: a singular equation must not pass as a huge X
    /// with a small relative residual.
    Normwise,
    /// Its pivot is below $10\varepsilon$ times the size of that subsystem only
    /// ($|\lambda_i + \mu_j|$ against $|\lambda_i| + |\mu_j|$), which accepts stiff
    /// spectra; the Riccati refinement uses it and judges steps by their residual.
    Local,
}

/// Solves $T_1 Y + Y T_2^\mathsf{T} = C$ (continuous) or $T_1 Y T_2^\mathsf{T} - Y = C$
/// (discrete) for upper quasi-triangular $T_1$ (m×m) and $T_2$ (n×n); `c` (m×n)
/// is overwritten by $Y$.
///
/// Column blocks are solved last to first, and inside each, row blocks bottom to
/// top; each diagonal block is a Kronecker system of size ≤ 4. Returns
/// `Err(separation)` (smallest pivot relative to the matrices' scale) if one is
/// numerically singular.
#[allow(clippy::too_many_lines)] // numerical kernel: the block back-substitution of the quasi-triangular Sylvester/Stein equation
pub(crate) fn solve_quasi_triangular(
    t1: &DMatrix<f64>,
    t2: &DMatrix<f64>,
    c: &mut DMatrix<f64>,
    kind: Kind,
    singularity: Singularity,
) -> std::result::Result<(), f64> {
    let (m, n) = (t1.nrows(), t2.nrows());
    if m == 0 || n == 0 {
        return Ok(());
    }
    let b1 = blocks(t1);
    let b2 = blocks(t2);
    let scale = match kind {
        Kind::Continuous => t1.amax() + t2.amax(),
        Kind::Discrete => (t1.amax() * t2.amax()).max(1.0),
    };
    if scale == 0.0 {
        return Err(0.0);
    }
    let floor = 10.0 * f64::EPSILON * scale;
    let discrete = kind == Kind::Discrete;
    // Discrete only: W = T₁Y for the columns already solved, and V = T₁Y_J being built.
    let mut w = if discrete {
        DMatrix::zeros(m, n)
    } else {
        DMatrix::zeros(0, 0)
    };
    let mut v = DMatrix::<f64>::zeros(if discrete { m } else { 0 }, 2);
    let t1s = t1.as_slice();
    for &(j0, nj) in b2.iter().rev() {
        let rest = n - (j0 + nj);
        if rest > 0 {
            let t2t = t2.view((j0, j0 + nj), (nj, rest)).transpose();
            if discrete {
                c.columns_mut(j0, nj)
                    .gemm(-1.0, &w.columns(j0 + nj, rest), &t2t, 1.0);
            } else {
                let (mut left, right) = c.columns_range_pair_mut(j0..j0 + nj, j0 + nj..);
                left.gemm(-1.0, &right, &t2t, 1.0);
            }
        }
        if discrete {
            v.fill(0.0);
        }
        for &(i0, ni) in b1.iter().rev() {
            let mut sys = [[0.0; 4]; 4];
            let mut rhs = [0.0; 4];
            for cc in 0..nj {
                for r in 0..ni {
                    let mut val = c[(i0 + r, j0 + cc)];
                    if discrete {
                        for c2 in 0..nj {
                            val -= v[(i0 + r, c2)] * t2[(j0 + cc, j0 + c2)];
                        }
                    }
                    let row = cc * ni + r;
                    rhs[row] = val;
                    for c2 in 0..nj {
                        for r2 in 0..ni {
                            let col = c2 * ni + r2;
                            let t1v = t1[(i0 + r, i0 + r2)];
                            let t2v = t2[(j0 + cc, j0 + c2)];
                            sys[row][col] = if discrete {
                                t1v * t2v - if row == col { 1.0 } else { 0.0 }
                            } else {
                                (if cc == c2 { t1v } else { 0.0 })
                                    + (if r == r2 { t2v } else { 0.0 })
                            };
                        }
                    }
                }
            }
            let (floor, scale) = match singularity {
                Singularity::Normwise => (floor, scale),
                Singularity::Local => {
                    let local = sys
                        .iter()
                        .take(ni * nj)
                        .flat_map(|row| row.iter().take(ni * nj))
                        .fold(0.0f64, |acc, v| acc.max(v.abs()));
                    (10.0 * f64::EPSILON * local, local.max(f64::MIN_POSITIVE))
                }
            };
            let pivot = solve_tiny(&mut sys, &mut rhs, ni * nj, floor);
            if !(pivot >= floor) || !(pivot > 0.0) {
                return Err(pivot / scale);
            }
            let cs = c.as_mut_slice();
            for cc in 0..nj {
                let col = j0 + cc;
                for r in 0..ni {
                    let y = rhs[cc * ni + r];
                    cs[col * m + i0 + r] = y;
                    let t1col = &t1s[(i0 + r) * m..(i0 + r) * m + m];
                    if discrete {
                        let vs = v.as_mut_slice();
                        for (row, t) in t1col.iter().enumerate().take(i0 + ni) {
                            vs[cc * m + row] += t * y;
                        }
                    } else {
                        let target = &mut cs[col * m..col * m + i0];
                        for (dst, t) in target.iter_mut().zip(&t1col[..i0]) {
                            *dst -= t * y;
                        }
                    }
                }
            }
        }
        if discrete {
            w.columns_mut(j0, nj).copy_from(&v.columns(0, nj));
        }
    }
    Ok(())
}

fn square(what: &str, a: &DMatrix<f64>) -> Result<usize> {
    if !a.is_square() {
        return Err(Error::dimension(
            what,
            "a square matrix",
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    if a.nrows() == 0 {
        return Err(Error::dimension(what, "at least 1×1", "0×0"));
    }
    Ok(a.nrows())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
    }

    fn stable(n: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
        let a = random(n, n, rng);
        // Shift left of the Gershgorin discs.
        let shift = a.abs().row_sum().max() + 0.1;
        a - DMatrix::identity(n, n) * shift
    }

    #[test]
    fn scalar_lyapunov_is_exact() {
        let a = DMatrix::from_element(1, 1, -2.0);
        let q = DMatrix::from_element(1, 1, 3.0);
        let x = lyap(&a, &q).unwrap();
        assert!((x[(0, 0)] - 0.75).abs() < 1e-15);
        let x = dlyap(&DMatrix::from_element(1, 1, 0.5), &q).unwrap();
        assert!((x[(0, 0)] - 4.0).abs() < 1e-14);
    }

    #[test]
    fn random_lyapunov_residuals_are_tiny() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for n in [1, 2, 3, 7, 20] {
            let a = stable(n, &mut rng);
            let g = random(n, n, &mut rng);
            let q = &g * g.transpose();
            let x = lyap(&a, &q).unwrap();
            let r = &a * &x + &x * a.transpose() + &q;
            assert!(r.norm() / (2.0 * (&a * &x).norm() + q.norm()) < 1e-14);
            assert_eq!(x, x.transpose());
            // Stable A and Q ⪰ 0 give X ⪰ 0.
            let min = x.clone().symmetric_eigen().eigenvalues.min();
            assert!(min > -1e-12 * x.norm());

            let ad = &a / (a.norm() * 1.1);
            let x = dlyap(&ad, &q).unwrap();
            let r = &ad * &x * ad.transpose() - &x + &q;
            assert!(r.norm() / (x.norm() + q.norm()) < 1e-14);
        }
    }

    #[test]
    fn sylvester_handles_complex_blocks_on_both_sides() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (m, n) in [(1, 1), (2, 3), (5, 4), (9, 9), (3, 12)] {
            let a = random(m, m, &mut rng) + DMatrix::identity(m, m) * 3.0;
            let b = random(n, n, &mut rng) + DMatrix::identity(n, n) * 3.0;
            let c = random(m, n, &mut rng);
            let x = sylvester(&a, &b, &c).unwrap();
            let r = &a * &x + &x * &b - &c;
            assert!(r.norm() < 1e-13 * c.norm(), "{m}x{n}: {}", r.norm());
            let x = dsylvester(&(&a * 0.1), &(&b * 0.1), &c).unwrap();
            let r = &a * 0.1 * &x * &b * 0.1 - &x + &c;
            assert!(r.norm() < 1e-13 * c.norm(), "{m}x{n}: {}", r.norm());
        }
    }

    #[test]
    fn singular_equations_are_reported() {
        // λ(A) = ±i: λ₁ + λ₂ = 0.
        let a = nalgebra::dmatrix![0.0, 1.0; -1.0, 0.0];
        let q = DMatrix::identity(2, 2);
        assert!(matches!(lyap(&a, &q), Err(Error::SingularEquation { .. })));
        // λ(A) = 1: λ² = 1.
        let a = nalgebra::dmatrix![1.0, 0.0; 0.0, 0.5];
        assert!(matches!(dlyap(&a, &q), Err(Error::SingularEquation { .. })));
        // λ(A) + μ(B) = 0.
        let a = DMatrix::from_element(1, 1, 2.0);
        let b = DMatrix::from_element(1, 1, -2.0);
        let c = DMatrix::from_element(1, 1, 1.0);
        assert!(matches!(
            sylvester(&a, &b, &c),
            Err(Error::SingularEquation { .. })
        ));
    }

    #[test]
    fn bad_input_is_rejected() {
        let a = DMatrix::identity(2, 2) * -1.0;
        let q3 = DMatrix::identity(3, 3);
        assert!(matches!(
            lyap(&a, &q3),
            Err(Error::DimensionMismatch { .. })
        ));
        let rect = DMatrix::zeros(2, 3);
        assert!(matches!(
            lyap(&rect, &q3),
            Err(Error::DimensionMismatch { .. })
        ));
        let mut q = DMatrix::identity(2, 2);
        q[(0, 1)] = f64::NAN;
        assert!(matches!(dlyap(&a, &q), Err(Error::NotFinite { .. })));
        let c = DMatrix::zeros(3, 2);
        assert!(matches!(
            sylvester(&a, &a, &c),
            Err(Error::DimensionMismatch { .. })
        ));
    }
}
