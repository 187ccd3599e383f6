//! Helpers shared by the Riccati test modules: residuals recomputed from a
//! returned X by the library's plain evaluation (an LU solve, no scaling),
//! independently of the solver's own check.

use nalgebra::DMatrix;
use rispa_core::riccati;

/// The relative CARE residual of `x` (as on `RiccatiSolution::relative_residual`).
pub fn care_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> f64 {
    riccati::care_residual(a, b, q, r, s, None, x).expect("shapes fit")
}

/// The relative DARE residual of `x` (as on `RiccatiSolution::relative_residual`).
pub fn dare_residual(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    x: &DMatrix<f64>,
) -> f64 {
    riccati::dare_residual(a, b, q, r, s, None, x).expect("shapes fit")
}

/// The worst eigenvalue margin of the closed loop A − BK, recomputed from the
/// gain (not the solver's own list): the largest real part, or modulus − 1
/// when `discrete`. Negative for a stable closed loop.
pub fn closed_loop_margin(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    discrete: bool,
) -> f64 {
    rispa_core::linalg::eigenvalues(&(a - b * k))
        .expect("closed-loop eigenvalues")
        .iter()
        .map(|e| if discrete { e.norm() - 1.0 } else { e.re })
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Each reported eigenvalue matches a distinct recomputed one to within
/// `tolerance` (absolute), and there are as many of each.
pub fn assert_same_spectrum(
    reported: &[nalgebra::Complex<f64>],
    recomputed: &[nalgebra::Complex<f64>],
    tolerance: f64,
    what: &str,
) {
    assert_eq!(reported.len(), recomputed.len(), "{what}");
    let mut left = recomputed.to_vec();
    for l in reported {
        let (i, d) = left
            .iter()
            .enumerate()
            .map(|(i, m)| (i, (l - m).norm()))
            .min_by(|x, y| x.1.total_cmp(&y.1))
            .unwrap();
        assert!(d <= tolerance, "{what}: {l} is {d:e} from the nearest");
        left.swap_remove(i);
    }
}
