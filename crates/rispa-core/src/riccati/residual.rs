//! The relative residuals of [`super::RiccatiSolution::relative_residual`],
//! evaluated directly on the original data for any X.
//!
//! The solvers check their own answers on their own (scaled, factored) path;
//! these plain evaluations (an LU solve with $R$ or $R + B^\mathsf{H}XB$, no
//! scaling) check the transformed problems (descriptor, anti-stabilizing,
//! complex) on their original data, assemble the structured solutions from
//! their blocks, and are what the tests use to recompute a residual
//! independently of the solver that produced X, or to rate an X from another
//! solver (SciPy, slycot).

use super::RiccatiOptions;
use crate::error::{Error, Result};
use nalgebra::{ComplexField, DMatrix};

/// The scalars the Riccati solvers take: `f64` and `Complex64`.
pub trait Scalar: ComplexField<RealField = f64> + Copy {}
impl<T: ComplexField<RealField = f64> + Copy> Scalar for T {}

/// The relative CARE residual of `x` (defined on
/// [`super::RiccatiSolution::relative_residual`]) for the data of
/// [`super::care_generalized`] (`e` = None: the identity), real or complex.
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
/// assert!(care_residual(&a, &b, &q, &r, None, None, &sol.x)? < 1e-15);
/// # Ok::<(), rispa_core::Error>(())
/// ```
pub fn care_residual<T: Scalar>(
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> Result<f64> {
    shapes(a, b, q, r, s, e, x)?;
    Ok(relative_from_parts(care_residual_parts(
        a, b, q, r, s, e, x,
    )))
}

/// The relative DARE residual of `x` (defined on
/// [`super::RiccatiSolution::relative_residual`]) for the data of
/// [`super::dare_generalized`], real or complex.
///
/// # Errors
/// [`Error::DimensionMismatch`] for shapes that do not fit together.
pub fn dare_residual<T: Scalar>(
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> Result<f64> {
    shapes(a, b, q, r, s, e, x)?;
    Ok(dare_relative_from_parts(&dare_residual_parts(
        a, b, q, r, s, e, x,
    )))
}

fn shapes<T: Scalar>(
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> Result<()> {
    let (n, m) = (a.nrows(), b.ncols());
    let want = [
        ("a", a.shape(), (n, n)),
        ("b", b.shape(), (n, m)),
        ("q", q.shape(), (n, n)),
        ("r", r.shape(), (m, m)),
        ("x", x.shape(), (n, n)),
    ];
    for (what, got, expected) in want
        .into_iter()
        .chain(s.map(|s| ("s", s.shape(), (n, m))))
        .chain(e.map(|e| ("e", e.shape(), (n, n))))
    {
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

/// Squared Frobenius norms of the CARE residual
/// $A^\mathsf{H}XE + E^\mathsf{H}XA - (E^\mathsf{H}XB + S)R^{-1}(B^\mathsf{H}XE + S^\mathsf{H}) + Q$
/// and of the three terms of its relative-residual denominator
/// ($Q$, $A^\mathsf{H}XE$, the quadratic term).
pub(crate) fn care_residual_parts<T: Scalar>(
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> [f64; 4] {
    let xe = match e {
        Some(e) => x * e,
        None => x.clone(),
    };
    // F = BᴴXE + Sᴴ (m×n), so the quadratic term is Fᴴ R⁻¹ F.
    let mut f = b.adjoint() * &xe;
    if let Some(s) = s {
        f += s.adjoint();
    }
    // A singular R gives NaN parts, which fail every check.
    let rf = r
        .clone()
        .lu()
        .solve(&f)
        .unwrap_or_else(|| f.map(|_| T::from_real(f64::NAN)));
    let quad = f.adjoint() * rf;
    let ax = a.adjoint() * &xe;
    let res = &ax + ax.adjoint() - &quad + q;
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

/// Squared norms of the DARE residual
/// $A^\mathsf{H}XA - E^\mathsf{H}XE - (A^\mathsf{H}XB + S)(R + B^\mathsf{H}XB)^{-1}(B^\mathsf{H}XA + S^\mathsf{H}) + Q$
/// and its denominator terms ($Q$, $A^\mathsf{H}XA$, $E^\mathsf{H}XE$, the quadratic term).
pub(crate) fn dare_residual_parts<T: Scalar>(
    a: &DMatrix<T>,
    b: &DMatrix<T>,
    q: &DMatrix<T>,
    r: &DMatrix<T>,
    s: Option<&DMatrix<T>>,
    e: Option<&DMatrix<T>>,
    x: &DMatrix<T>,
) -> [f64; 5] {
    let xa = x * a;
    let ata = a.adjoint() * &xa;
    let exe = match e {
        Some(e) => e.adjoint() * x * e,
        None => x.clone(),
    };
    let mut f = b.adjoint() * &xa;
    if let Some(s) = s {
        f += s.adjoint();
    }
    let mm = r + b.adjoint() * x * b;
    let rf = mm
        .lu()
        .solve(&f)
        .unwrap_or_else(|| f.map(|_| T::from_real(f64::NAN)));
    let quad = f.adjoint() * rf;
    let res = &ata - &exe - &quad + q;
    [
        res.norm_squared(),
        q.norm_squared(),
        ata.norm_squared(),
        exe.norm_squared(),
        quad.norm_squared(),
    ]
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

/// The relative DARE residual from summed squared parts (see [`dare_residual_parts`]).
pub(crate) fn dare_relative_from_parts(parts: &[f64]) -> f64 {
    let denom = parts[1].sqrt() + parts[2].sqrt() + parts[3].sqrt() + parts[4].sqrt();
    if denom > 0.0 {
        parts[0].sqrt() / denom
    } else {
        0.0
    }
}
