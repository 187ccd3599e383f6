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
        let limit = rk4_stability_limit_secs(&[Complex64::new(0.0, 1.0)]);
        assert!((limit - 2.0 * 2f64.sqrt()).abs() < 1e-6, "{limit}");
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

    #[test]
    fn zoh_of_scalar_decay_is_exact() {
        let a = DMatrix::from_element(1, 1, -2.0);
        let b = DMatrix::from_element(1, 1, 3.0);
        let (ad, bd) = zoh(&a, &b, 0.1).unwrap();
        assert!((ad[(0, 0)] - (-0.2f64).exp()).abs() < 1e-14);
        assert!((bd[(0, 0)] - 1.5 * (1.0 - (-0.2f64).exp())).abs() < 1e-14);
    }
}
