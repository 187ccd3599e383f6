//! The relative residuals of [`super::RiccatiSolution::relative_residual`],
//! evaluated directly on the original data for any X.
//!
//! The solvers check their own answers on their own (scaled, factored) path;
//! these plain evaluations (an LU solve with $R$ or $R + B^\mathsf{T}XB$, no
//! scaling) assemble the structured solutions from their blocks, and are what
//! the tests use to recompute a residual independently of the solver that
//! produced X, or to rate an X from another solver (SciPy, slycot).

use super::RiccatiOptions;
use crate::error::{Error, Result};
use nalgebra::DMatrix;

/// The relative CARE residual of `x` (defined on
/// [`super::RiccatiSolution::relative_residual`]) for the data of [`super::care`].
///
/// # Errors
/// [`Error::DimensionMismatch`] for shapes that do not fit together.
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// use rispa_core::riccati::{care, care_residual};
/// let (a, b, q, r) = (dmatrix![0.0, 1.0; 0.0, 0.0], dmatrix![0.0; 1.0], dmatrix![1.0, 0.0; 0.0, 1.0], dmatrix![1.0]);
/// let sol = care(&a, &b, &q, &r, None)?;
/// assert!(care_residual(&a, &b, &q, &r, None, &sol.x)? < 1e-15);
/// # Ok::<(), rispa_core::Error>(())
/// ```
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> Result<f64> {
    shapes(a, b, q, r, s, x)?;
    Ok(relative_from_parts(care_residual_parts(a, b, q, r, s, x)))
}

/// The relative DARE residual of `x` (defined on
/// [`super::RiccatiSolution::relative_residual`]) for the data of [`super::dare`].
///
/// # Errors
/// [`Error::DimensionMismatch`] for shapes that do not fit together.
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> Result<f64> {
    shapes(a, b, q, r, s, x)?;
    Ok(dare_relative_from_parts(&dare_residual_parts(
        a, b, q, r, s, x,
    )))
}

fn shapes(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> Result<()> {
    let (n, m) = (a.nrows(), b.ncols());
    let want = [
        ("a", a.shape(), (n, n)),
        ("b", b.shape(), (n, m)),
        ("q", q.shape(), (n, n)),
        ("r", r.shape(), (m, m)),
        ("x", x.shape(), (n, n)),
    ];
    for (what, got, expected) in want.into_iter().chain(s.map(|s| ("s", s.shape(), (n, m)))) {
        if got != expected {
            return Err(Error::dimension(
                what,
                format!("{}×{}", expected.0, expected.1),
                format!("{}×{}", got.0, got.1),
            ));
        }
    }
    Ok(())
}

/// Squared Frobenius norms of the CARE residual and of the three terms of its
/// relative-residual denominator, on the original data.
pub(crate) fn care_residual_parts(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> [f64; 4] {
    let mut f = b.transpose() * x;
    if let Some(s) = s {
        f += s.transpose();
    }
    // R ≻ 0 was checked by the block's own solve.
    let rf = r
        .clone()
        .lu()
        .solve(&f)
        .unwrap_or_else(|| f.clone() * f64::NAN);
    let quad = f.transpose() * rf;
    let ax = a.transpose() * x;
    let res = &ax + ax.transpose() - &quad + q;
    [
        res.norm_squared(),
        q.norm_squared(),
        ax.norm_squared(),
        quad.norm_squared(),
    ]
}

/// The relative residual from summed squared parts (see [`care_residual_parts`]).
pub(crate) fn relative_from_parts(parts: [f64; 4]) -> f64 {
    let denom = parts[1].sqrt() + 2.0 * parts[2].sqrt() + parts[3].sqrt();
    if denom > 0.0 {
        parts[0].sqrt() / denom
    } else {
        0.0
    }
}

/// The relative DARE residual from summed squared parts (as from
/// [`dare_residual_parts`]), failing with [`Error::ResidualTooLarge`] above the
/// tolerance of `options`.
pub(crate) fn checked_dare_residual(
    parts: &[f64],
    what: &str,
    options: &RiccatiOptions,
) -> Result<f64> {
    let relative_residual = dare_relative_from_parts(parts);
    if !(relative_residual <= options.residual_tolerance) {
        return Err(Error::ResidualTooLarge {
            what: what.into(),
            residual: relative_residual,
            tolerance: options.residual_tolerance,
        });
    }
    Ok(relative_residual)
}

/// Squared norms of the DARE residual and its denominator terms
/// ($Q$, $A^\mathsf{T}XA$, $X$, the quadratic term).
pub(crate) fn dare_residual_parts(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> [f64; 5] {
    let xa = x * a;
    let ata = a.transpose() * &xa;
    let mut f = b.transpose() * &xa;
    if let Some(s) = s {
        f += s.transpose();
    }
    let mm = r + b.transpose() * x * b;
    let rf = mm.lu().solve(&f).unwrap_or_else(|| f.clone() * f64::NAN);
    let quad = f.transpose() * rf;
    let res = &ata - x - &quad + q;
    [
        res.norm_squared(),
        q.norm_squared(),
        ata.norm_squared(),
        x.norm_squared(),
        quad.norm_squared(),
    ]
}

/// The relative DARE residual from summed squared parts (see [`dare_residual_parts`]).
pub(crate) fn dare_relative_from_parts(parts: &[f64]) -> f64 {
    let denom = parts[1].sqrt() + parts[2].sqrt() + parts[3].sqrt() + parts[4].sqrt();
    if denom > 0.0 {
        parts[0].sqrt() / denom
    } else {
        0.0
    }
}
