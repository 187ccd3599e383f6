//! The generalized Riccati forms: descriptor systems (E), anti-stabilizing
//! solutions, complex data, indefinite and singular weights, LQR with integral
//! action, generalized Lyapunov and Stein equations, and their bad-input
//! errors. Residuals and closed loops are recomputed here from the returned X
//! and gain.

use nalgebra::{dmatrix, Complex, DMatrix};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rispa_core::linalg::eigenvalues;
use rispa_core::lyapunov::{dlyap_generalized, lyap_generalized};
use rispa_core::riccati::{
    care, care_complex, care_generalized, care_residual, care_structured, dare, dare_complex,
    dare_generalized, dare_residual, detect_structure, CareMethod, LqrProblem, RiccatiOptions,
};
use rispa_core::Error;

type C64 = Complex<f64>;

fn random(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<f64> {
    DMatrix::from_fn(rows, cols, |_, _| rng.random_range(-1.0..1.0))
}

fn random_complex(rows: usize, cols: usize, rng: &mut ChaCha8Rng) -> DMatrix<C64> {
    DMatrix::from_fn(rows, cols, |_, _| {
        C64::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0))
    })
}

/// A random problem with a stabilizing solution: (A, B) generic, Q ≻ 0, R ≻ 0.
fn problem(n: usize, m: usize, rng: &mut ChaCha8Rng) -> [DMatrix<f64>; 4] {
    let a = random(n, n, rng);
    let b = random(n, m, rng);
    let c = random(n, n, rng);
    let d = random(m, m, rng);
    [
        a,
        b,
        c.transpose() * c + DMatrix::identity(n, n) * 0.1,
        d.transpose() * d + DMatrix::identity(m, m) * 0.5,
    ]
}

/// The eigenvalues of E⁻¹(A − BK), recomputed from the gain.
fn pencil_eigenvalues(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    k: &DMatrix<f64>,
    e: Option<&DMatrix<f64>>,
) -> Vec<C64> {
    let closed = a - b * k;
    let m = match e {
        Some(e) => e.clone().lu().solve(&closed).expect("E invertible"),
        None => closed,
    };
    eigenvalues(&m).expect("eigenvalues")
}

/// Each reported eigenvalue matches a distinct recomputed one, to 1e-8 of
/// the spectral radius (or of 1).
fn same_spectrum(reported: &[C64], recomputed: &[C64], what: &str) {
    let scale = recomputed.iter().map(|l| l.norm()).fold(1.0, f64::max);
    crate::support::assert_same_spectrum(reported, recomputed, 1e-8 * scale, what);
}

#[test]
fn descriptor_care_and_dare_solve_the_generalized_equations() {
    let mut rng = ChaCha8Rng::seed_from_u64(41);
    for (n, m) in [(1, 1), (3, 2), (7, 3), (12, 4)] {
        let [a, b, q, r] = problem(n, m, &mut rng);
        let e = DMatrix::identity(n, n) + random(n, n, &mut rng) * 0.3;
        let s = random(n, m, &mut rng) * 0.05;
        let sol = care_generalized(
            &a,
            &b,
            &q,
            &r,
            Some(&s),
            Some(&e),
            &RiccatiOptions::default(),
        )
        .unwrap_or_else(|err| panic!("CARE n={n}: {err}"));
        let rel = care_residual(&a, &b, &q, &r, Some(&s), Some(&e), &sol.x).unwrap();
        assert!(rel <= sol.residual_floor, "CARE n={n}: residual {rel:e}");
        // K = R⁻¹(BᵀXE + Sᵀ), and the pencil (A − BK, E) is stable.
        let k = r
            .clone()
            .lu()
            .solve(&(b.transpose() * &sol.x * &e + s.transpose()))
            .unwrap();
        assert!((&sol.gain - &k).norm() <= 1e-10 * k.norm());
        let pencil = pencil_eigenvalues(&a, &b, &sol.gain, Some(&e));
        assert!(pencil.iter().all(|l| l.re < 0.0));
        same_spectrum(
            &sol.closed_loop_eigenvalues,
            &pencil,
            &format!("CARE n={n}"),
        );

        let spectral_radius = pencil_eigenvalues(&a, &b, &DMatrix::zeros(m, n), Some(&e))
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let ad = &a * (1.3 / spectral_radius);
        let sol = dare_generalized(
            &ad,
            &b,
            &q,
            &r,
            Some(&s),
            Some(&e),
            &RiccatiOptions::default(),
        )
        .unwrap_or_else(|err| panic!("DARE n={n}: {err}"));
        let rel = dare_residual(&ad, &b, &q, &r, Some(&s), Some(&e), &sol.x).unwrap();
        assert!(rel <= sol.residual_floor, "DARE n={n}: residual {rel:e}");
        // K = (R + BᵀXB)⁻¹(BᵀXA + Sᵀ), and the pencil (A − BK, E) is Schur stable.
        let k = (&r + b.transpose() * &sol.x * &b)
            .lu()
            .solve(&(b.transpose() * &sol.x * &ad + s.transpose()))
            .unwrap();
        assert!((&sol.gain - &k).norm() <= 1e-10 * k.norm(), "DARE n={n}");
        let pencil = pencil_eigenvalues(&ad, &b, &sol.gain, Some(&e));
        assert!(pencil.iter().all(|l| l.norm() < 1.0));
        same_spectrum(
            &sol.closed_loop_eigenvalues,
            &pencil,
            &format!("DARE n={n}"),
        );
    }
}

#[test]
fn anti_stabilizing_solutions_have_anti_stable_closed_loops() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let anti = RiccatiOptions {
        stabilizing: false,
        ..RiccatiOptions::default()
    };
    for (n, m) in [(2, 1), (5, 2), (9, 3)] {
        let [a, b, q, r] = problem(n, m, &mut rng);
        let sol = care_generalized(&a, &b, &q, &r, None, None, &anti).unwrap();
        assert!(care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap() <= sol.residual_floor);
        assert!(pencil_eigenvalues(&a, &b, &sol.gain, None)
            .iter()
            .all(|l| l.re > 0.0));
        // Q ≻ 0: the anti-stabilizing X is negative definite.
        assert!(sol.x.clone().symmetric_eigen().eigenvalues.max() < 0.0);
        let stab = care(&a, &b, &q, &r, None).unwrap();
        assert!((&stab.x - &sol.x).norm() > 1e-3 * stab.x.norm());

        let radius = eigenvalues(&a)
            .unwrap()
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let ad = &a * (1.2 / radius);
        let sol = dare_generalized(&ad, &b, &q, &r, None, None, &anti).unwrap();
        let rel = dare_residual(&ad, &b, &q, &r, None, None, &sol.x).unwrap();
        // The anti-stabilizing DARE solutions of such draws are ill conditioned
        // (slycot's residuals on them are as large: 2e-13 to 5e-10).
        assert!(
            rel < 1e-9,
            "n={n}: {rel:e} ({:e} reported)",
            sol.relative_residual
        );
        assert!(pencil_eigenvalues(&ad, &b, &sol.gain, None)
            .iter()
            .all(|l| l.norm() > 1.0));
    }
    // The ring's decoupled structure takes the negated problem too.
    let a = dmatrix![0.0, 0.0, 1.0, 0.0; 0.0, 0.0, 0.0, 1.0; -2.0, 0.0, -1.0, 0.0; 0.0, -2.0, 0.0, -1.0];
    let b = dmatrix![0.0, 0.0; 0.0, 0.0; 1.0, 0.0; 0.0, 1.0];
    let (q, r) = (DMatrix::identity(4, 4), DMatrix::identity(2, 2));
    let structure = detect_structure(&a, &b, &q, &r, None);
    let sol = care_structured(&a, &b, &q, &r, None, &structure, &anti).unwrap();
    assert!(care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap() <= sol.residual_floor);
    assert!(pencil_eigenvalues(&a, &b, &sol.gain, None)
        .iter()
        .all(|l| l.re > 0.0));
}

#[test]
fn complex_care_and_dare_solve_the_hermitian_equations() {
    let mut rng = ChaCha8Rng::seed_from_u64(43);
    for (n, m) in [(1, 1), (3, 1), (6, 2)] {
        let a = random_complex(n, n, &mut rng);
        let b = random_complex(n, m, &mut rng);
        let c = random_complex(n, n, &mut rng);
        let q = c.adjoint() * c + DMatrix::identity(n, n).map(|v: f64| C64::new(v * 0.1, 0.0));
        let d = random_complex(m, m, &mut rng);
        let r = d.adjoint() * d + DMatrix::identity(m, m).map(|v: f64| C64::new(v, 0.0));
        let sol = care_complex(&a, &b, &q, &r, None, None, &RiccatiOptions::default()).unwrap();
        assert!((&sol.x - sol.x.adjoint()).norm() == 0.0, "X is Hermitian");
        let rel = care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap();
        assert!(rel <= sol.residual_floor, "n={n}: {rel:e}");
        let closed = &a - &b * &sol.gain;
        // The eigenvalues of the real embedding are those of the complex
        // closed loop and their conjugates.
        let embedded = DMatrix::from_fn(2 * n, 2 * n, |i, j| {
            let v = closed[(i % n, j % n)];
            match (i < n, j < n) {
                (true, true) | (false, false) => v.re,
                (true, false) => -v.im,
                (false, true) => v.im,
            }
        });
        assert!(eigenvalues(&embedded).unwrap().iter().all(|l| l.re < 0.0));

        let radius = sol
            .closed_loop_eigenvalues
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let ad = a.map(|v| v / (radius.max(1.0) * 1.5));
        let sol = dare_complex(&ad, &b, &q, &r, None, None, &RiccatiOptions::default()).unwrap();
        let rel = dare_residual(&ad, &b, &q, &r, None, None, &sol.x).unwrap();
        assert!(rel <= sol.residual_floor, "DARE n={n}: {rel:e}");
        let closed = &ad - &b * &sol.gain;
        let embedded = DMatrix::from_fn(2 * n, 2 * n, |i, j| {
            let v = closed[(i % n, j % n)];
            match (i < n, j < n) {
                (true, true) | (false, false) => v.re,
                (true, false) => -v.im,
                (false, true) => v.im,
            }
        });
        assert!(eigenvalues(&embedded)
            .unwrap()
            .iter()
            .all(|l| l.norm() < 1.0));
    }
    // Q must be Hermitian.
    let one = dmatrix![C64::new(1.0, 0.0)];
    let e = care_complex(
        &one,
        &one,
        &dmatrix![C64::new(1.0, 1.0)],
        &one,
        None,
        None,
        &RiccatiOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::NotSymmetric { .. }), "{e}");
}

#[test]
fn modes_near_the_boundary_are_classified_by_their_conditioning() {
    // An uncontrollable mode inside, 1e-8 from the axis (from the unit circle):
    // stabilizable, so solved; at exactly 0 (on the circle): not.
    for inside in [true, false] {
        let margin = if inside { 1e-8 } else { 0.0 };
        let a = dmatrix![-margin, 0.0; 0.0, -1.0];
        let b = dmatrix![0.0; 1.0];
        let q = DMatrix::identity(2, 2);
        let r = dmatrix![1.0];
        let continuous = care(&a, &b, &q, &r, None);
        let ad = dmatrix![1.0 - margin, 0.0; 0.0, 0.5];
        let discrete = dare(&ad, &b, &q, &r, None);
        if inside {
            let sol = continuous.unwrap();
            assert!(
                care_residual(&a, &b, &q, &r, None, None, &sol.x).unwrap() <= sol.residual_floor
            );
            let sol = discrete.unwrap();
            assert!(
                dare_residual(&ad, &b, &q, &r, None, None, &sol.x).unwrap() <= sol.residual_floor
            );
        } else {
            assert!(matches!(continuous, Err(Error::NotStabilizable { .. })));
            assert!(matches!(discrete, Err(Error::NotStabilizable { .. })));
        }
    }
}

#[test]
fn lqr_with_integral_action_augments_the_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(44);
    let [a, b, _, r] = problem(4, 2, &mut rng);
    let c = random(2, 4, &mut rng);
    let q = DMatrix::identity(6, 6);
    for discrete in [false, true] {
        let a = if discrete { &a * 0.3 } else { a.clone() };
        let problem = LqrProblem {
            integral_action: Some(&c),
            discrete,
            ..LqrProblem::new(&a, &b, &q, &r)
        };
        let (aa, bb) = problem.system().unwrap();
        assert_eq!(aa.view((4, 0), (2, 4)), c.view((0, 0), (2, 4)));
        assert_eq!(aa[(4, 4)], if discrete { 1.0 } else { 0.0 });
        let sol = problem.solve().unwrap();
        assert_eq!(sol.gain.shape(), (2, 6));
        let margin = eigenvalues(&(&aa - &bb * &sol.gain))
            .unwrap()
            .iter()
            .map(|l| if discrete { l.norm() - 1.0 } else { l.re })
            .fold(f64::NEG_INFINITY, f64::max);
        assert!(margin < 0.0, "discrete={discrete}: {margin}");
        assert!(problem.cost_is_convex());
    }
    let bad = dmatrix![1.0, 0.0, 0.0];
    let e = LqrProblem {
        integral_action: Some(&bad),
        ..LqrProblem::new(&a, &b, &q, &r)
    }
    .solve()
    .unwrap_err();
    assert!(
        matches!(&e, Error::DimensionMismatch { what, .. } if what == "integral_action"),
        "{e}"
    );
    let indefinite =
        dmatrix![1.0, 0.0, 0.0, 0.0; 0.0, -1.0, 0.0, 0.0; 0.0, 0.0, 1.0, 0.0; 0.0, 0.0, 0.0, 1.0];
    assert!(!LqrProblem::new(&a, &b, &indefinite, &r).cost_is_convex());
}

#[test]
fn generalized_lyapunov_and_stein_equations() {
    let mut rng = ChaCha8Rng::seed_from_u64(45);
    for n in [1, 4, 9] {
        let a = random(n, n, &mut rng) - DMatrix::identity(n, n) * 3.0;
        let e = DMatrix::identity(n, n) + random(n, n, &mut rng) * 0.2;
        let h = random(n, n, &mut rng);
        let q = &h * h.transpose();
        // The rounding floor of a residual: 4(2n + 2)ε times the moduli of its terms.
        let floor = |terms: f64| 4.0 * (2.0 * n as f64 + 2.0) * f64::EPSILON * terms;
        let x = lyap_generalized(&a, &q, Some(&e)).unwrap();
        let res = &a * &x * e.transpose() + &e * &x * a.transpose() + &q;
        let axe = a.abs() * x.abs() * e.abs().transpose();
        assert!(res.norm() <= floor(2.0 * axe.norm() + q.norm()));
        let radius = pencil_eigenvalues(&a, &DMatrix::zeros(n, 1), &DMatrix::zeros(1, n), Some(&e))
            .iter()
            .map(|l| l.norm())
            .fold(0.0, f64::max);
        let ad = &a * (0.8 / radius);
        let x = dlyap_generalized(&ad, &q, Some(&e)).unwrap();
        let res = &ad * &x * ad.transpose() - &e * &x * e.transpose() + &q;
        let axa = ad.abs() * x.abs() * ad.abs().transpose();
        let exe = e.abs() * x.abs() * e.abs().transpose();
        assert!(res.norm() <= floor(axa.norm() + exe.norm() + q.norm()));
    }
}

#[test]
fn new_options_have_one_line_errors() {
    let (a, b, q, r) = (
        dmatrix![-1.0, 0.0; 0.0, -2.0],
        dmatrix![1.0; 1.0],
        DMatrix::identity(2, 2),
        dmatrix![1.0],
    );
    let singular = dmatrix![1.0, 2.0; 2.0, 4.0];
    let errors = [
        care_generalized(
            &a,
            &b,
            &q,
            &r,
            None,
            Some(&singular),
            &RiccatiOptions::default(),
        )
        .unwrap_err(),
        dare_generalized(
            &a,
            &b,
            &q,
            &r,
            None,
            Some(&singular),
            &RiccatiOptions::default(),
        )
        .unwrap_err(),
        lyap_generalized(&a, &q, Some(&singular)).unwrap_err(),
        dlyap_generalized(&a, &q, Some(&DMatrix::zeros(2, 2))).unwrap_err(),
    ];
    for e in errors {
        assert!(
            matches!(&e, Error::Singular { what, .. } if what == "e"),
            "{e}"
        );
        assert!(!e.to_string().contains('\n'));
        assert!(e.to_string().starts_with("e must be nonsingular"), "{e}");
    }
    let e = care_generalized(
        &a,
        &b,
        &q,
        &r,
        None,
        Some(&DMatrix::identity(3, 3)),
        &RiccatiOptions::default(),
    )
    .unwrap_err();
    assert!(matches!(e, Error::DimensionMismatch { .. }), "{e}");
    let mut nan = DMatrix::identity(2, 2);
    nan[(0, 1)] = f64::NAN;
    let e =
        care_generalized(&a, &b, &q, &r, None, Some(&nan), &RiccatiOptions::default()).unwrap_err();
    assert!(matches!(e, Error::NotFinite { .. }), "{e}");
    for name in CareMethod::NAMES {
        assert!(CareMethod::from_name(name).is_some(), "{name}");
    }
    assert_eq!(CareMethod::from_name("qz"), None);
}
