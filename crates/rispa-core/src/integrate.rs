//! Fixed-step RK4 with a stability check, and exact zero-order-hold discretisation.
//!
//! Soft bellows are stiff: the default SPA has a fast pole near $c/m \approx 3.5\cdot10^4$ 1/s,
//! so an explicit step of a few milliseconds would blow up. [`plan_substeps`]
//! chooses the RK4 step from the eigenvalues of the system so that every mode
//! lies inside RK4's stability region, and refuses a step the caller forces
//! beyond it.

use nalgebra::{DMatrix, DVector};
use num_complex::Complex64;

use crate::error::{ensure_finite, Error, Result};

/// Fraction of the stability limit that [`plan_substeps`] uses when it picks the step.
pub const STABILITY_SAFETY: f64 = 0.8;

/// One classical RK4 step of $\dot x = f(t, x)$ from `t` with step `step_secs`.
pub fn rk4_step<F>(f: F, t_secs: f64, x: &DVector<f64>, step_secs: f64) -> DVector<f64>
where
    F: Fn(f64, &DVector<f64>) -> DVector<f64>,
{
    let h = step_secs;
    let k1 = f(t_secs, x);
    let k2 = f(t_secs + 0.5 * h, &(x + &k1 * (0.5 * h)));
    let k3 = f(t_secs + 0.5 * h, &(x + &k2 * (0.5 * h)));
    let k4 = f(t_secs + h, &(x + &k3 * h));
    x + (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0)
}

/// RK4's amplification factor $R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24$.
fn rk4_amplification(z: Complex64) -> f64 {
    (1.0 + z * (1.0 + z * (0.5 + z * (1.0 / 6.0 + z / 24.0)))).norm()
}

/// The largest step (s) for which RK4 is stable on every eigenvalue `rates`
/// (1/s) of a linear system; infinite when every eigenvalue is zero.
///
/// For a decaying or oscillating mode the limit is where $|R(h\lambda)|$
/// reaches 1 along the ray of $\lambda$ (2.785/|λ| on the negative real axis,
/// 2.83/|λ| on the imaginary axis). A growing mode has no stability limit; it
/// gets the accuracy limit $h|\lambda| \le 1$ instead.
pub fn rk4_stability_limit_secs(rates: &[Complex64]) -> f64 {
    rates
        .iter()
        .filter(|lambda| lambda.norm() > 0.0)
        .map(|&lambda| {
            if lambda.re > 1e-12 * lambda.norm() {
                return 1.0 / lambda.norm();
            }
            // Bisection on h|λ| in (0, 3]: the RK4 region is star-shaped about the origin
            // in the closed left half-plane, and it lies within |z| < 3.
            let direction = lambda / lambda.norm();
            let (mut lo, mut hi) = (0.0_f64, 3.0_f64);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if rk4_amplification(direction * mid) <= 1.0 + 1e-12 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            lo / lambda.norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// How to cover one output interval with RK4 steps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rk4Plan {
    /// The internal step (s).
    pub step_secs: f64,
    /// Internal steps per output interval.
    pub substeps: usize,
    /// RK4's stability limit for this system (s).
    pub limit_secs: f64,
    /// Magnitude of the fastest eigenvalue (1/s).
    pub fastest_rate_per_sec: f64,
}

/// Chooses the RK4 sub-step for a linear system with eigenvalues `rates` so that
/// `interval_secs` (the output interval) is covered by equal stable steps.
///
/// Without `max_step_secs` the step is the largest that divides the interval
/// evenly and stays below [`STABILITY_SAFETY`] times the stability limit. With
/// it, the step is at most `max_step_secs`, which must itself be stable.
///
/// # Errors
/// [`Error::StepTooLarge`] when `max_step_secs` exceeds the stability limit;
/// [`Error::InvalidParameter`] for a non-positive interval or step.
pub fn plan_substeps(
    interval_secs: f64,
    rates: &[Complex64],
    max_step_secs: Option<f64>,
) -> Result<Rk4Plan> {
    ensure_finite("output interval (s)", interval_secs)?;
    if interval_secs <= 0.0 {
        return Err(Error::invalid(
            "output interval (s)",
            interval_secs,
            "a positive interval",
        ));
    }
    let limit_secs = rk4_stability_limit_secs(rates);
    let fastest_rate_per_sec = rates.iter().map(|l| l.norm()).fold(0.0, f64::max);
    let target_secs = match max_step_secs {
        Some(step) => {
            ensure_finite("max_step_secs", step)?;
            if step <= 0.0 {
                return Err(Error::invalid("max_step_secs", step, "a positive step (s)"));
            }
            if step > limit_secs {
                return Err(Error::StepTooLarge {
                    step_secs: step,
                    limit_secs,
                    fastest_rate_per_sec,
                });
            }
            step
        }
        None => STABILITY_SAFETY * limit_secs,
    };
    let substeps = (interval_secs / target_secs).ceil().max(1.0);
    if !substeps.is_finite() || substeps > 1e9 {
        return Err(Error::invalid(
            "max_step_secs",
            target_secs,
            "a step that covers the output interval in at most 1e9 sub-steps",
        ));
    }
    let substeps = substeps as usize;
    Ok(Rk4Plan {
        step_secs: interval_secs / substeps as f64,
        substeps,
        limit_secs,
        fastest_rate_per_sec,
    })
}

pub use crate::linalg::eigenvalues;

/// Exact zero-order-hold discretisation of $\dot x = Ax + Bu$ over `dt_secs`:
/// $A_d = e^{A\,dt}$, $B_d = \int_0^{dt} e^{A s}\,ds\,B$, from the exponential
/// of the block matrix $\begin{bmatrix}A & B\\0 & 0\end{bmatrix} dt$.
///
/// # Errors
/// [`Error::DimensionMismatch`] for non-square A or mismatched B,
/// [`Error::NotFinite`] for non-finite input or a non-finite exponential.
pub fn zoh(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    dt_secs: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>)> {
    let n = a.nrows();
    if a.ncols() != n {
        return Err(Error::dimension(
            "A",
            format!("{n}x{n}"),
            format!("{}x{}", n, a.ncols()),
        ));
    }
    if b.nrows() != n {
        return Err(Error::dimension("B rows", n, b.nrows()));
    }
    ensure_finite("dt_secs", dt_secs)?;
    if dt_secs <= 0.0 {
        return Err(Error::invalid("dt_secs", dt_secs, "a positive step (s)"));
    }
    if let Some(bad) = a.iter().chain(b.iter()).find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "A or B".into(),
            value: *bad,
        });
    }
    let m = b.ncols();
    let mut block = DMatrix::<f64>::zeros(n + m, n + m);
    block.view_mut((0, 0), (n, n)).copy_from(&(a * dt_secs));
    block.view_mut((0, n), (n, m)).copy_from(&(b * dt_secs));
    let exp = block.exp();
    if let Some(bad) = exp.iter().find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "matrix exponential".into(),
            value: *bad,
        });
    }
    Ok((
        exp.view((0, 0), (n, n)).into_owned(),
        exp.view((0, n), (n, m)).into_owned(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_on_negative_real_axis_is_2_785() {
        let limit = rk4_stability_limit_secs(&[Complex64::new(-1.0, 0.0)]);
        assert!((limit - 2.785).abs() < 1e-3, "{limit}");
        // On the imaginary axis |R| reaches 1 exactly at 2√2, and that step
        // (a purely oscillating mode neither grows nor decays) is allowed.
        let limit = rk4_stability_limit_secs(&[Complex64::new(0.0, 1.0)]);
        assert!(
            limit >= 8f64.sqrt() && limit < 8f64.sqrt() + 1e-12,
            "{limit}"
        );
    }

    #[test]
    fn forced_unstable_step_is_refused() {
        let rates = [Complex64::new(-4e4, 0.0)];
        let err = plan_substeps(0.05, &rates, Some(1e-3)).unwrap_err();
        assert!(matches!(err, Error::StepTooLarge { .. }), "{err}");
        let plan = plan_substeps(0.05, &rates, None).unwrap();
        assert!(plan.step_secs <= plan.limit_secs);
        assert!((plan.step_secs * plan.substeps as f64 - 0.05).abs() < 1e-15);
    }

    /// One RK4 step of a linear system is the degree-4 Taylor polynomial of
    /// the exponential: $x_1 = \sum_{k \le 4} (hA)^k x_0 / k!$, exactly up to rounding.
    #[test]
    fn a_step_of_a_linear_system_is_the_fourth_order_taylor_polynomial() {
        let a = DMatrix::from_row_slice(3, 3, &[-1.0, 2.0, 0.5, -3.0, -0.5, 1.0, 0.25, -1.5, -2.0]);
        let x0 = DVector::from_vec(vec![1.0, -2.0, 0.75]);
        let h = 0.3;
        let x1 = rk4_step(|_, x| &a * x, 0.0, &x0, h);
        let mut term = x0.clone();
        let mut series = x0.clone();
        for k in 1..=4 {
            term = &a * &term * (h / k as f64);
            series += &term;
        }
        assert!((&x1 - &series).amax() < 1e-14, "{x1} vs {series}");
        // And it is not exact: the fifth-order term is what RK4 leaves out.
        let fifth = &a * &term * (h / 5.0);
        assert!(fifth.amax() > 1e-4);
    }

    /// For $\dot x = f(t)$ a step is Simpson's rule, exact for a cubic: this
    /// checks the times at which the stages evaluate f (t, t + h/2, t + h).
    #[test]
    fn a_step_of_a_quadrature_is_simpsons_rule() {
        let f = |t: f64, _: &DVector<f64>| DVector::from_vec(vec![t * t * t, 1.0, t]);
        let (t0, h) = (1.5, 0.5);
        let x0 = DVector::from_vec(vec![2.0, 0.0, -1.0]);
        let x1 = rk4_step(f, t0, &x0, h);
        let t1: f64 = t0 + h;
        let exact = [
            2.0 + (t1.powi(4) - t0.powi(4)) / 4.0,
            h,
            -1.0 + (t1 * t1 - t0 * t0) / 2.0,
        ];
        for (got, want) in x1.iter().zip(exact) {
            assert!((got - want).abs() < 1e-14, "{got} vs {want}");
        }
    }

    /// On a problem whose right-hand side depends on both t and x, halving the
    /// step divides the error over a fixed horizon by about 2^4 = 16.
    #[test]
    fn the_global_error_is_fourth_order() {
        // x' = t x, x(0) = 1: x(t) = exp(t^2 / 2).
        let f = |t: f64, x: &DVector<f64>| x * t;
        let error_with = |steps: usize| {
            let h = 1.0 / steps as f64;
            let mut x = DVector::from_element(1, 1.0);
            for k in 0..steps {
                x = rk4_step(f, k as f64 * h, &x, h);
            }
            (x[0] - 0.5f64.exp()).abs()
        };
        let (coarse, fine) = (error_with(10), error_with(20));
        let ratio = coarse / fine;
        assert!((13.0..19.0).contains(&ratio), "{coarse} / {fine} = {ratio}");
    }

    #[test]
    fn a_growing_mode_gets_the_accuracy_limit_and_a_zero_mode_none() {
        let limit = rk4_stability_limit_secs(&[Complex64::new(3.0, 4.0)]);
        assert!((limit - 0.2).abs() < 1e-15, "{limit}");
        // Growing means a real part above 1e-12 of the magnitude, at any magnitude.
        let slow = rk4_stability_limit_secs(&[Complex64::new(1e-12, 1e-3)]);
        assert!((slow - 1e3).abs() < 1e-9, "{slow}");
        let fast = rk4_stability_limit_secs(&[Complex64::new(1e-10, 1e3)]);
        assert!((fast - 8f64.sqrt() * 1e-3).abs() < 1e-9, "{fast}");
        assert_eq!(
            rk4_stability_limit_secs(&[Complex64::new(0.0, 0.0)]),
            f64::INFINITY
        );
        assert_eq!(rk4_stability_limit_secs(&[]), f64::INFINITY);
        // The fastest mode sets the limit: 2.785 / 100 with a slow mode beside it.
        let limit =
            rk4_stability_limit_secs(&[Complex64::new(-1.0, 0.0), Complex64::new(-100.0, 0.0)]);
        assert!((limit - 0.027_852_935).abs() < 1e-8, "{limit}");
    }

    /// Along every ray of the left half-plane the limit is where |R(hλ)| reaches 1.
    #[test]
    fn the_limit_is_the_edge_of_the_stability_region() {
        for degrees in [95.0_f64, 120.0, 135.0, 150.0, 180.0] {
            let lambda = Complex64::from_polar(7.0, degrees.to_radians());
            let limit = rk4_stability_limit_secs(&[lambda]);
            let inside = rk4_amplification(lambda * limit * (1.0 - 1e-6));
            let outside = rk4_amplification(lambda * limit * (1.0 + 1e-6));
            assert!(
                inside <= 1.0 && outside > 1.0,
                "{degrees}°: {inside} {outside}"
            );
        }
        let r = rk4_amplification(Complex64::new(-1.0, 0.5));
        let z = Complex64::new(-1.0, 0.5);
        let want = (1.0 + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0).norm();
        assert!((r - want).abs() < 1e-15);
    }

    #[test]
    fn the_plan_covers_the_interval_with_the_fewest_stable_steps() {
        let rates = [Complex64::new(-10.0, 0.0)];
        let limit = rk4_stability_limit_secs(&rates);
        let plan = plan_substeps(1.0, &rates, None).unwrap();
        let steps = (1.0 / (STABILITY_SAFETY * limit)).ceil() as usize;
        assert_eq!(plan.substeps, steps);
        assert_eq!(plan.step_secs, 1.0 / steps as f64);
        assert_eq!(plan.limit_secs, limit);
        assert_eq!(plan.fastest_rate_per_sec, 10.0);
        // An interval shorter than the step is one step.
        let plan = plan_substeps(1e-3, &rates, None).unwrap();
        assert_eq!((plan.substeps, plan.step_secs), (1, 1e-3));
        // A forced step exactly at the limit is allowed, and used.
        let plan = plan_substeps(1.0, &rates, Some(limit)).unwrap();
        assert_eq!(plan.substeps, (1.0 / limit).ceil() as usize);
        let plan = plan_substeps(0.5, &rates, Some(0.1)).unwrap();
        assert_eq!(plan.substeps, 5);
        // No rates: no limit, one step per interval.
        let plan = plan_substeps(0.5, &[], None).unwrap();
        assert_eq!(plan.substeps, 1);
        assert_eq!(plan.fastest_rate_per_sec, 0.0);
    }

    #[test]
    fn bad_intervals_and_steps_are_refused_by_name() {
        let rates = [Complex64::new(-10.0, 0.0)];
        for interval in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let err = plan_substeps(interval, &rates, None).unwrap_err();
            assert!(err.to_string().contains("output interval"), "{err}");
        }
        for step in [0.0, -1e-3, f64::NAN] {
            let err = plan_substeps(1.0, &rates, Some(step)).unwrap_err();
            assert!(err.to_string().contains("max_step_secs"), "{err}");
        }
        match plan_substeps(1.0, &rates, Some(0.3)).unwrap_err() {
            Error::StepTooLarge {
                step_secs,
                limit_secs,
                fastest_rate_per_sec,
            } => {
                assert_eq!(step_secs, 0.3);
                assert_eq!(limit_secs, rk4_stability_limit_secs(&rates));
                assert_eq!(fastest_rate_per_sec, 10.0);
            }
            other => panic!("{other}"),
        }
        // At most 1e9 sub-steps per interval: exactly 1e9 is planned, one more is not.
        let plan = plan_substeps(1.0, &[], Some(1e-9)).unwrap();
        assert_eq!(plan.substeps, 1_000_000_000);
        let err = plan_substeps(1.0, &[], Some(0.999e-9)).unwrap_err();
        assert!(err.to_string().contains("1e9 sub-steps"), "{err}");
    }

    #[test]
    fn zoh_of_two_inputs_matches_the_closed_form() {
        // A = diag(-1, -4), B = [[1, 2], [3, 0]].
        let a = DMatrix::from_row_slice(2, 2, &[-1.0, 0.0, 0.0, -4.0]);
        let b = DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 3.0, 0.0]);
        let dt = 0.25;
        let (ad, bd) = zoh(&a, &b, dt).unwrap();
        let (e1, e4) = ((-dt).exp(), (-4.0 * dt).exp());
        let want_ad = DMatrix::from_row_slice(2, 2, &[e1, 0.0, 0.0, e4]);
        let (g1, g4) = (1.0 - e1, (1.0 - e4) / 4.0);
        let want_bd = DMatrix::from_row_slice(2, 2, &[g1, 2.0 * g1, 3.0 * g4, 0.0]);
        assert!((&ad - &want_ad).amax() < 1e-14, "{ad}");
        assert!((&bd - &want_bd).amax() < 1e-14, "{bd}");
        assert_eq!((bd.nrows(), bd.ncols()), (2, 2));
    }

    #[test]
    fn zoh_refuses_bad_shapes_steps_and_values() {
        let a = DMatrix::from_element(2, 2, -1.0);
        let b = DMatrix::from_element(2, 1, 1.0);
        let err = zoh(&DMatrix::zeros(2, 3), &b, 0.1).unwrap_err();
        assert!(matches!(err, Error::DimensionMismatch { .. }), "{err}");
        let err = zoh(&a, &DMatrix::zeros(3, 1), 0.1).unwrap_err();
        assert!(matches!(err, Error::DimensionMismatch { .. }), "{err}");
        for dt in [0.0, -0.1, f64::NAN] {
            let err = zoh(&a, &b, dt).unwrap_err();
            assert!(err.to_string().contains("dt_secs"), "{err}");
        }
        let mut bad = a.clone();
        bad[(1, 0)] = f64::NAN;
        let err = zoh(&bad, &b, 0.1).unwrap_err();
        assert!(err.to_string().contains("A or B"), "{err}");
        let mut bad_b = b.clone();
        bad_b[(0, 0)] = f64::INFINITY;
        assert!(zoh(&a, &bad_b, 0.1).is_err());
        // A finite system whose exponential overflows.
        let err = zoh(
            &DMatrix::from_element(1, 1, 1e3),
            &DMatrix::from_element(1, 1, 1.0),
            1.0,
        )
        .unwrap_err();
        assert!(err.to_string().contains("matrix exponential"), "{err}");
    }

    #[test]
    fn zoh_of_scalar_decay_is_exact() {
        let a = DMatrix::from_element(1, 1, -2.0);
        let b = DMatrix::from_element(1, 1, 3.0);
        let (ad, bd) = zoh(&a, &b, 0.1).unwrap();
        assert!((ad[(0, 0)] - (-0.2f64).exp()).abs() < 1e-14);
        assert!((bd[(0, 0)] - 1.5 * (1.0 - (-0.2f64).exp())).abs() < 1e-14);
    }
}
