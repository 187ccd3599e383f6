//! The differential Riccati equation (finite-horizon LQR): closed forms, the
//! infinite-horizon limit, and agreement with a fine RK4 integration.

use nalgebra::{dmatrix, DMatrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::riccati::{care, differential_care, FINITE_HORIZON_TOLERANCE};
use rispa_core::Error;

#[test]
fn scalar_matches_the_closed_form() {
    // dx/dτ = −(x − p)(x − m) with p, m the CARE roots: (x − p)/(x − m) decays
    // like e^{−(p − m)τ}.
    for &(a, b, q, r, f) in &[
        (1.0, 1.0, 1.0, 1.0, 0.0),
        (-2.0, 0.5, 3.0, 0.2, 5.0),
        (0.3, 2.0, 0.0, 1.0, 1.0),
    ] {
        let gamma: f64 = b * b / r;
        let disc = (a * a + gamma * q).sqrt();
        let (p, m) = ((a + disc) / gamma, (a - disc) / gamma);
        let horizon = 3.0;
        let times: Vec<f64> = (0..=12).map(|i| 0.25 * i as f64).collect();
        let sol = differential_care(
            &dmatrix![a],
            &dmatrix![b],
            &dmatrix![q],
            &dmatrix![r],
            None,
            &dmatrix![f],
            horizon,
            &times,
        )
        .unwrap();
        for (t, x) in times.iter().zip(&sol.x) {
            let tau = horizon - t;
            let c = (f - p) / (f - m) * (-(p - m) * gamma * tau).exp();
            let exact = (p - m * c) / (1.0 - c);
            assert!(
                (x[(0, 0)] - exact).abs() <= 1e-12 * exact.abs().max(1.0),
                "a={a} t={t}: {} vs {exact}",
                x[(0, 0)]
            );
        }
        assert_eq!(sol.x.last().unwrap()[(0, 0)], f);
    }
}

#[test]
fn a_long_horizon_converges_to_the_care_solution() {
    let a = dmatrix![0.0, 1.0; -2.0, -0.1];
    let b = dmatrix![0.0; 1.0];
    let q = DMatrix::identity(2, 2);
    let r = dmatrix![0.5];
    let f = DMatrix::identity(2, 2) * 10.0;
    let sol =
        differential_care(&a, &b, &q, &r, None, &f, 200.0, &[0.0, 100.0, 199.0, 200.0]).unwrap();
    let inf = care(&a, &b, &q, &r, None).unwrap();
    let err = (&sol.x[0] - &inf.x).norm() / inf.x.norm();
    assert!(err < 1e-12, "{err:e}");
    assert!((&sol.gains[0] - &inf.gain).norm() < 1e-12 * inf.gain.norm());
    assert!((&sol.x[3] - &f).norm() < 1e-14 * f.norm());
    // Away from T the gain differs from the stationary one.
    assert!((&sol.gains[2] - &inf.gain).norm() > 1e-3 * inf.gain.norm());
}

/// −Ẋ = AᵀX + XA − (XB + S)R⁻¹(BᵀX + Sᵀ) + Q, integrated backward by RK4.
// The arguments are the equation's own symbols; a struct would only hide them.
#[allow(clippy::too_many_arguments)]
fn rk4(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
    f: &DMatrix<f64>,
    horizon: f64,
    steps: usize,
) -> DMatrix<f64> {
    let rinv = r.clone().try_inverse().unwrap();
    let rhs = |x: &DMatrix<f64>| {
        let k = &rinv * (b.transpose() * x + s.transpose());
        a.transpose() * x + x * a - k.transpose() * r * &k + q
    };
    let h = horizon / steps as f64;
    let mut x = f.clone();
    for _ in 0..steps {
        let k1 = rhs(&x);
        let k2 = rhs(&(&x + &k1 * (h / 2.0)));
        let k3 = rhs(&(&x + &k2 * (h / 2.0)));
        let k4 = rhs(&(&x + &k3 * h));
        x += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
    }
    x
}

#[test]
fn random_systems_with_cross_term_match_rk4() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    for _ in 0..3 {
        let (n, m) = (4, 2);
        let mut draw =
            |r: usize, c: usize| DMatrix::from_fn(r, c, |_, _| rng.random_range(-1.0..1.0));
        let a = draw(n, n);
        let b = draw(n, m);
        let c = draw(n, n);
        let s = draw(n, m) * 0.2;
        let g = draw(n, n);
        let r = DMatrix::identity(m, m);
        let q = c.transpose() * c + &s * s.transpose() + DMatrix::identity(n, n) * 0.1;
        let f = g.transpose() * g;
        let horizon = 1.5;
        let sol = differential_care(&a, &b, &q, &r, Some(&s), &f, horizon, &[0.0]).unwrap();
        let reference = rk4(&a, &b, &q, &r, &s, &f, horizon, 3000);
        let err = (&sol.x[0] - &reference).norm() / reference.norm();
        assert!(err < 1e-10, "{err:e}");
        // K(t) = R⁻¹(BᵀX(t) + Sᵀ), with R = I.
        let k = b.transpose() * &reference + s.transpose();
        let err = (&sol.gains[0] - &k).norm() / k.norm();
        assert!(err < 1e-10, "gain: {err:e}");
    }
}

#[test]
fn bad_arguments_are_rejected() {
    let one = dmatrix![1.0];
    let call = |f: &DMatrix<f64>, horizon: f64, times: &[f64]| {
        differential_care(&one, &one, &one, &one, None, f, horizon, times)
    };
    assert!(matches!(
        call(&one, 0.0, &[0.0]),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        call(&one, f64::NAN, &[0.0]),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        call(&one, 1.0, &[1.5]),
        Err(Error::InvalidParameter { .. })
    ));
    assert!(matches!(
        call(&dmatrix![-1.0], 1.0, &[0.0]),
        Err(Error::NotPositiveSemidefinite { .. })
    ));
    assert!(matches!(
        call(&DMatrix::identity(2, 2), 1.0, &[0.0]),
        Err(Error::DimensionMismatch { .. })
    ));
    // F must be symmetric (to the relative symmetry tolerance).
    let two = DMatrix::<f64>::identity(2, 2);
    let skew = dmatrix![1.0, 0.5; 0.0, 1.0];
    let e = differential_care(&two, &two, &two, &two, None, &skew, 1.0, &[0.0]).unwrap_err();
    assert!(matches!(e, Error::NotSymmetric { .. }), "{e}");
    // No stabilizing solution: the method says so.
    let e =
        differential_care(&one, &dmatrix![0.0], &one, &one, None, &one, 1.0, &[0.0]).unwrap_err();
    assert!(matches!(e, Error::NotStabilizable { .. }), "{e}");
}

/// x(τ) of dx/dτ = q + 2ax − x², x(0) = 0 (a scalar mode with b = r = 1 and
/// F = 0), in a form with no cancellation: with s = √(a² + q),
/// x = q(1 − e^{−2sτ}) / ((s − a) + (s + a)e^{−2sτ}), s − a = q/(s + a) for a > 0.
fn scalar_mode(a: f64, q: f64, tau_secs: f64) -> f64 {
    let s = (a * a + q).sqrt();
    let s_minus_a = if a > 0.0 { q / (s + a) } else { s - a };
    q * -(-2.0 * s * tau_secs).exp_m1() / (s_minus_a + (s + a) * (-2.0 * s * tau_secs).exp())
}

/// An unstable mode weighted by q down to 1e-14 beside a stable one: every
/// X(t) returned is within the promised tolerance of the exact solution,
/// relative to the larger of X(t) and X∞, and where the closed form cancels
/// (the weak mode still far below its steady state) the solver says so
/// instead of answering.
#[test]
fn finite_horizon_is_accurate_or_refused() {
    let seed: u64 = rand::random();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let a = dmatrix![1.0, 0.0; 0.0, -1.0];
    let identity = DMatrix::<f64>::identity(2, 2);
    let zero = DMatrix::zeros(2, 2);
    let horizon_secs = 30.0;
    let solve = |q: &DMatrix<f64>, t_secs: f64| {
        differential_care(
            &a,
            &identity,
            q,
            &identity,
            None,
            &zero,
            horizon_secs,
            &[t_secs],
        )
    };
    let (mut answered, mut refused) = (0, 0);
    for _ in 0..300 {
        let q_weak = 10f64.powf(rng.random_range(-14.0..0.0));
        let q = dmatrix![q_weak, 0.0; 0.0, 1.0];
        let t_secs: f64 = rng.random_range(0.0..=horizon_secs);
        let tau_secs = horizon_secs - t_secs;
        let want = DMatrix::from_diagonal(&nalgebra::dvector![
            scalar_mode(1.0, q_weak, tau_secs),
            scalar_mode(-1.0, 1.0, tau_secs)
        ]);
        let steady = DMatrix::from_diagonal(&nalgebra::dvector![
            1.0 + (1.0 + q_weak).sqrt(),
            2f64.sqrt() - 1.0
        ]);
        match solve(&q, t_secs) {
            Ok(sol) => {
                answered += 1;
                let error = (&sol.x[0] - &want).norm() / want.norm().max(steady.norm());
                assert!(
                    error <= FINITE_HORIZON_TOLERANCE,
                    "seed {seed}: q = {q_weak:e}, t = {t_secs} s: X = {} against {want} ({error:e})",
                    sol.x[0]
                );
            }
            Err(e) => {
                refused += 1;
                assert!(matches!(e, Error::Inaccurate { .. }), "seed {seed}: {e}");
                let text = e.to_string();
                assert!(!text.contains('\n') && text.contains("exceeds"), "{text}");
            }
        }
    }
    // The draws cover both sides.
    assert!(
        answered > 100 && refused > 10,
        "seed {seed}: {answered} answered, {refused} refused"
    );
    // Well inside the cancelling region the estimate is far beyond the tolerance.
    let q = dmatrix![1e-12, 0.0; 0.0, 1.0];
    let e = solve(&q, 16.0).unwrap_err();
    assert!(
        matches!(e, Error::Inaccurate { estimate, .. } if estimate > 1e-4),
        "{e}"
    );
}
