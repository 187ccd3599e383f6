//! Input validation, the reduction of the cross term, and PBH diagnosis.

use super::schur::{quasi_triangular_eigenvalues, real_schur};
use crate::error::{Error, Result};
use nalgebra::{DMatrix, SymmetricEigen};
use num_complex::Complex64;

/// Largest relative asymmetry $\lVert M - M^\mathsf{T}\rVert_F / \lVert M\rVert_F$
/// accepted for $Q$ and $R$ (they are symmetrized afterwards).
pub const SYMMETRY_TOLERANCE: f64 = 1e-10;

/// $R$ is accepted as positive definite when
/// $\lambda_{\min}(R) > $ `R_DEFINITENESS_TOLERANCE` $\cdot\, m\, \lambda_{\max}(R)$.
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
    /// Lower Cholesky factor $L$ of $R = LL^\mathsf{T}$ (after symmetrizing $R$).
    pub l: DMatrix<f64>,
    /// $B L^{-\mathsf{T}}$, so that $G = BR^{-1}B^\mathsf{T} = B_r B_r^\mathsf{T}$.
    pub br: DMatrix<f64>,
    /// $\tilde A = A - BR^{-1}S^\mathsf{T}$.
    pub a_tilde: DMatrix<f64>,
    /// $\tilde Q = Q - SR^{-1}S^\mathsf{T}$, symmetric positive semidefinite.
    pub q_tilde: DMatrix<f64>,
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
    symmetric("q", q)?;
    symmetric("r", r)?;
    Ok(())
}

/// Checks dimensions, finiteness, symmetry and definiteness, and folds the cross
/// term $S$ into $\tilde A$ and $\tilde Q$.
pub(crate) fn prepare(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    s_name: &str,
) -> Result<Prepared> {
    validate(a, b, q, r, s, s_name)?;
    let n = a.nrows();
    let m = b.ncols();
    let q = symmetric("q", q)?;
    let r = symmetric("r", r)?;

    // R ≻ 0 with a scaled tolerance.
    let eig = SymmetricEigen::new(r.clone()).eigenvalues;
    let (min, max) = (eig.min(), eig.max());
    if !(max > 0.0 && min > R_DEFINITENESS_TOLERANCE * m as f64 * max) {
        return Err(Error::NotPositiveDefinite {
            what: "r".into(),
            min_eigenvalue: min,
        });
    }
    let l = r
        .clone()
        .cholesky()
        .ok_or_else(|| Error::NotPositiveDefinite {
            what: "r".into(),
            min_eigenvalue: min,
        })?
        .unpack();
    // B_r = B L⁻ᵀ: solve L B_rᵀ = Bᵀ.
    let br = solve_lower(&l, &b.transpose()).transpose();
    let (a_tilde, q_tilde) = match s {
        None => (a.clone(), q.clone()),
        Some(s) => {
            let sr = solve_lower(&l, &s.transpose()).transpose();
            let mut q_tilde = &q - &sr * sr.transpose();
            super::super::lyapunov::symmetrize(&mut q_tilde);
            (a - &br * sr.transpose(), q_tilde)
        }
    };
    let what = if s.is_some() {
        format!("the weight [[q, {s_name}], [{s_name}ᵀ, r]] (q − {s_name} r⁻¹ {s_name}ᵀ)")
    } else {
        "q".to_string()
    };
    check_psd(&what, &q_tilde, PSD_TOLERANCE)?;
    Ok(Prepared {
        n,
        m,
        q,
        l,
        br,
        a_tilde,
        q_tilde,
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
    if norm == 0.0 {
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

fn shape(what: &str, a: &DMatrix<f64>, rows: usize, cols: usize) -> Result<()> {
    if a.shape() != (rows, cols) {
        return Err(Error::dimension(
            what,
            format!("{rows}×{cols}"),
            format!("{}×{}", a.nrows(), a.ncols()),
        ));
    }
    Ok(())
}

fn finite(what: &str, a: &DMatrix<f64>) -> Result<()> {
    for j in 0..a.ncols() {
        for i in 0..a.nrows() {
            let v = a[(i, j)];
            if !v.is_finite() {
                return Err(Error::NotFinite {
                    what: format!("{what}[({i}, {j})]"),
                    value: v,
                });
            }
        }
    }
    Ok(())
}

/// Checks symmetry within [`SYMMETRY_TOLERANCE`] and returns the symmetric part.
fn symmetric(what: &str, a: &DMatrix<f64>) -> Result<DMatrix<f64>> {
    let norm = a.norm();
    let asym = (a - a.transpose()).norm();
    if norm > 0.0 && asym > SYMMETRY_TOLERANCE * norm {
        return Err(Error::NotSymmetric {
            what: what.to_string(),
            asymmetry: asym / norm,
        });
    }
    let mut s = a.clone();
    super::super::lyapunov::symmetrize(&mut s);
    Ok(s)
}

/// Which stability region a problem lives in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Domain {
    /// Left half-plane (CARE).
    Continuous,
    /// Unit disc (DARE).
    Discrete,
}

impl Domain {
    /// Signed distance of λ from the stability boundary: negative inside.
    pub(crate) fn margin(self, e: Complex64) -> f64 {
        match self {
            Domain::Continuous => e.re,
            Domain::Discrete => e.norm() - 1.0,
        }
    }
}

/// Relative rank tolerance of the PBH tests (the smallest singular value of
/// $[A - \lambda I,\ B]$ or $[A - \lambda I;\ \tilde Q]$ relative to its norm).
pub const PBH_TOLERANCE: f64 = 1.5e-8;

/// The smallest singular value of a complex matrix.
fn sigma_min(m: DMatrix<Complex64>) -> f64 {
    m.singular_values().min()
}

/// PBH tests on the eigenvalues of $\tilde A$ on or near the boundary (and, if
/// `unstable_too`, outside it): an uncontrollable mode there means (A, B) is
/// not stabilizable; an unobservable mode of $(\tilde Q, \tilde A)$ on the
/// boundary means no stabilizing solution exists.
///
/// Returns the first failure found, or `None` if all tests pass.
pub(crate) fn pbh_diagnosis(p: &Prepared, domain: Domain, unstable_too: bool) -> Option<Error> {
    let n = p.n;
    let a = &p.a_tilde;
    let eig = match real_schur(a) {
        Ok(s) => quasi_triangular_eigenvalues(&s.t),
        Err(_) => return None,
    };
    let a_norm = a.norm();
    let boundary_tol = match domain {
        Domain::Continuous => PBH_TOLERANCE * a_norm.max(f64::MIN_POSITIVE),
        Domain::Discrete => PBH_TOLERANCE * a_norm.max(1.0),
    };
    let ab_norm = a_norm + p.br.norm();
    let aq_norm = a_norm + p.q_tilde.norm();
    for e in eig.iter().filter(|e| e.im >= 0.0) {
        let margin = domain.margin(*e);
        let on_boundary = margin.abs() <= boundary_tol;
        let outside = margin > boundary_tol;
        if !(on_boundary || (unstable_too && outside)) {
            continue;
        }
        let shifted = DMatrix::from_fn(n, n, |i, j| {
            let d = if i == j { *e } else { Complex64::new(0.0, 0.0) };
            Complex64::new(a[(i, j)], 0.0) - d
        });
        // Controllability: [Ã − λI, B_r] loses rank.
        let mut ctrb = DMatrix::<Complex64>::zeros(n, n + p.m);
        ctrb.view_mut((0, 0), (n, n)).copy_from(&shifted);
        for j in 0..p.m {
            for i in 0..n {
                ctrb[(i, n + j)] = Complex64::new(p.br[(i, j)], 0.0);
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
                    obsv[(n + i, j)] = Complex64::new(p.q_tilde[(i, j)], 0.0);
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
