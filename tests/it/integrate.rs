//! RK4 order, its agreement with the exact zero-order hold, and the step check.

use nalgebra::{DMatrix, DVector};
use proptest::prelude::*;
use rispa::core::integrate::{eigenvalues, plan_substeps, rk4_step, zoh};
use rispa::core::model::RingModel;
use rispa::core::params::RingParams;
use rispa::core::Error;

/// Integrates ẋ = Ax + Bu (u held) over `t_end` with `steps` RK4 steps.
fn rk4_linear(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    x0: &DVector<f64>,
    u: &DVector<f64>,
    t_end: f64,
    steps: usize,
) -> DVector<f64> {
    let h = t_end / steps as f64;
    let mut x = x0.clone();
    for k in 0..steps {
        x = rk4_step(|_, s| a * s + b * u, k as f64 * h, &x, h);
    }
    x
}

fn stable_system(seed: &[f64], n: usize) -> DMatrix<f64> {
    // A = -(shift) I + small random part: eigenvalues in the left half-plane.
    let mut a = DMatrix::from_fn(n, n, |i, j| seed[(i * n + j) % seed.len()]);
    for i in 0..n {
        a[(i, i)] -= 3.0;
    }
    a
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// Halving the step divides the error by about 16.
    #[test]
    fn rk4_is_fourth_order(entries in proptest::collection::vec(-1.0f64..1.0, 16), n in 2usize..5) {
        let a = stable_system(&entries, n);
        let b = DMatrix::from_fn(n, 1, |i, _| 1.0 + i as f64);
        let x0 = DVector::from_fn(n, |i, _| entries[i] + 0.5);
        let u = DVector::from_element(1, 0.7);
        let t_end = 1.0;
        let (ad, bd) = zoh(&a, &b, t_end).unwrap();
        let exact = &ad * &x0 + &bd * &u;
        let coarse = (rk4_linear(&a, &b, &x0, &u, t_end, 20) - &exact).norm();
        let fine = (rk4_linear(&a, &b, &x0, &u, t_end, 40) - &exact).norm();
        prop_assume!(coarse > 1e-11); // below that, rounding dominates
        let ratio = coarse / fine;
        prop_assert!((12.0..=20.0).contains(&ratio), "error ratio {ratio} (coarse {coarse:e}, fine {fine:e})");
    }
}

#[test]
fn rk4_substeps_match_the_exact_hold_on_the_stiff_ring() {
    let model = RingModel::new(RingParams::paper(5).unwrap()).unwrap();
    let ss = model.state_space();
    let dt = 0.05;
    let plan = plan_substeps(dt, &eigenvalues(&ss.a).unwrap(), None).unwrap();
    assert!(plan.substeps > 100, "the ring is stiff: {plan:?}");
    // Drift w folded in as a constant input.
    let mut b = DMatrix::zeros(10, 6);
    b.view_mut((0, 0), (10, 5)).copy_from(&ss.b);
    b.view_mut((0, 5), (10, 1)).copy_from(model.drift());
    let mut u = DVector::from_element(6, 50e3);
    u[5] = 1.0;
    let x0 = DVector::from_fn(10, |i, _| if i < 5 { 0.004 } else { 0.0 });
    let (ad, bd) = zoh(&ss.a, &b, dt).unwrap();
    let exact = &ad * &x0 + &bd * &u;
    let rk4 = rk4_linear(&ss.a, &b, &x0, &u, dt, plan.substeps);
    let scale = exact.rows(0, 5).amax();
    assert!(
        (rk4.rows(0, 5) - exact.rows(0, 5)).amax() < 1e-9 * scale,
        "{rk4} vs {exact}"
    );
}

#[test]
fn a_forced_step_past_the_limit_is_refused_not_integrated() {
    let model = RingModel::new(RingParams::paper(5).unwrap()).unwrap();
    let rates = eigenvalues(&model.state_space().a).unwrap();
    let err = plan_substeps(0.05, &rates, Some(1e-3)).unwrap_err();
    match err {
        Error::StepTooLarge { limit_secs, .. } => assert!(limit_secs < 1e-4),
        other => panic!("expected StepTooLarge, got {other}"),
    }
}
