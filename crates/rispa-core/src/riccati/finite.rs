//! The differential Riccati equation of finite-horizon LQR, solved in closed form.
//!
//! $$-\dot X = A^\mathsf{T}X + XA - (XB + S)R^{-1}(B^\mathsf{T}X + S^\mathsf{T}) + Q,\qquad X(T) = F.$$
//!
//! # Method
//! No time stepping. With $X_\infty$ the stabilizing CARE solution,
//! $A_c = A - BK_\infty$ and $G = BR^{-1}B^\mathsf{T}$, the difference
//! $Y = X - X_\infty$ obeys $-\dot Y = A_c^\mathsf{T}Y + YA_c - YGY$, whose solution
//! at time-to-go $\tau = T - t$ is
//! $$Y(t) = \Phi^\mathsf{T}\,Y_T\,\big(I + W(\tau)\,Y_T\big)^{-1}\,\Phi,\qquad
//! \Phi = e^{A_c\tau},\quad W(\tau) = W_\infty - \Phi W_\infty\Phi^\mathsf{T},$$
//! with $Y_T = F - X_\infty$ and $W_\infty$ the solution of
//! $A_cW_\infty + W_\infty A_c^\mathsf{T} + G = 0$ (differentiate to check: with
//! $M = Y_T(I + WY_T)^{-1}$, $\dot M = -M\dot WM$ and $\dot W = \Phi G\Phi^\mathsf{T}$).
//! Since $A_c$ is stable, every factor is bounded and decays: the formula is
//! exact at any horizon (in exact arithmetic; see below), where a backward
//! integrator of the (stiff, for soft bellows) equation must take steps below
//! the fastest closed-loop time constant, and where the Davison–Maki form
//! $e^{H\tau}$ of the Hamiltonian overflows. For $\tau \to \infty$ it gives $X_\infty$, for $\tau = 0$ exactly $F$.
//! The cost is one CARE, one Lyapunov solve, and one matrix exponential and
//! one n×n linear solve per requested time. It needs the stabilizing CARE
//! solution to exist (stabilizable, no undetectable mode on the axis).
//!
//! # Accuracy
//! In floating point the sum $X_\infty + Y$ cancels where $X(t)$ is far
//! below $X_\infty$: an unstable mode that Q weights weakly grows from F
//! slowly, and long before it settles $I + WY_T$ is close to singular (its
//! rounding error carries the little that $X_\infty$ remembers of Q). Each
//! $X(t)$ comes with a first-order estimate of its error (the rounding of
//! $I + WY_T$ amplified by $\lVert (I + WY_T)^{-1}\rVert$), relative to the
//! problem's scale $\max(\lVert X(t)\rVert, \lVert X_\infty\rVert)$, and is refused
//! ([`Error::Inaccurate`]) where the estimate exceeds [`FINITE_HORIZON_TOLERANCE`].
//! On problems solved exactly in the tests the estimate is a few times the
//! actual error.

use super::checks;
use super::dense::symmetrize;
use super::problem::{Equation, Problem, RiccatiOptions};
use crate::error::{Error, Result};
use crate::lyapunov::lyap;
use nalgebra::DMatrix;

/// The largest estimated error of $X(t)$, relative to
/// $\max(\lVert X(t)\rVert, \lVert X_\infty\rVert)$, that [`differential_care`]
/// returns; beyond it, [`Error::Inaccurate`].
pub const FINITE_HORIZON_TOLERANCE: f64 = 1e-8;

/// $X(t)$ and the time-varying gain $K(t)$ of finite-horizon LQR at requested times.
#[derive(Debug, Clone)]
pub struct FiniteHorizonSolution {
    /// The requested times (s), as given.
    pub times_secs: Vec<f64>,
    /// $X(t)$ at each time (symmetric).
    pub x: Vec<DMatrix<f64>>,
    /// $K(t) = R^{-1}(B^\mathsf{T}X(t) + S^\mathsf{T})$ at each time: $u(t) = -K(t)x(t)$.
    pub gains: Vec<DMatrix<f64>>,
    /// The stabilizing CARE solution $X_\infty$ that $X(t)$ tends to as $T - t \to \infty$.
    pub x_infinity: DMatrix<f64>,
}

/// Solves the differential Riccati equation backward from $X(T) = F$ and
/// returns $X(t)$ and $K(t)$ at `times_secs` (each in $[0, T]$, any order).
///
/// This is finite-horizon LQR: minimizing
/// $x(T)^\mathsf{T}Fx(T) + \int_0^T x^\mathsf{T}Qx + u^\mathsf{T}Ru + 2x^\mathsf{T}Su\,dt$
/// gives $u(t) = -K(t)x(t)$. See the module docs for the (exact) method.
///
/// # Errors
/// Everything [`super::care`] reports for (A, B, Q, R, S) (the method needs
/// the stabilizing solution), [`Error::DimensionMismatch`] / [`Error::NotFinite`]
/// / [`Error::NotSymmetric`] / [`Error::NotPositiveSemidefinite`] for a bad $F$,
/// [`Error::InvalidParameter`] for a horizon that is not positive and finite
/// or a time outside $[0, T]$, [`Error::Inaccurate`] where the closed form's
/// estimated relative error exceeds [`FINITE_HORIZON_TOLERANCE`] (see the
/// module docs), and [`Error::IllConditioned`] if $I + W(\tau)Y_T$ is
/// singular in floating point (which $F \succeq 0$ rules out in exact arithmetic).
///
/// # Examples
/// ```
/// use nalgebra::dmatrix;
/// // Scalar: ẋ = u, cost ∫ x² + u²: X(t) = tanh(T − t) from X(T) = 0.
/// let one = dmatrix![1.0];
/// let sol = rispa_core::riccati::differential_care(
///     &dmatrix![0.0], &one, &one, &one, None, &dmatrix![0.0], 2.0, &[0.0, 1.5, 2.0],
/// )?;
/// for (t, x) in sol.times_secs.iter().zip(&sol.x) {
///     assert!((x[(0, 0)] - (2.0 - t).tanh()).abs() < 1e-13);
/// }
/// # Ok::<(), rispa_core::Error>(())
/// ```
// The signature is the public one of python-control's users (data, F, times).
#[allow(clippy::too_many_arguments)]
pub fn differential_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: Option<&DMatrix<f64>>,
    f: &DMatrix<f64>,
    horizon_secs: f64,
    times_secs: &[f64],
) -> Result<FiniteHorizonSolution> {
    check_times(horizon_secs, times_secs)?;
    let problem = Problem::new(Equation::Care, a, b, q, r).with_s(s);
    let p = problem.prepare("s")?;
    let n = p.n;
    let f = terminal_weight(f, n)?;
    let inf = problem.solve(&RiccatiOptions::default())?;
    let x_inf = inf.x;
    let ac = a - b * &inf.gain;
    let g = p.g();
    let w_inf = lyap(&ac, &g)?;
    let y_t = &f - &x_inf;
    let identity = DMatrix::<f64>::identity(n, n);
    let mut xs = Vec::with_capacity(times_secs.len());
    let mut gains = Vec::with_capacity(times_secs.len());
    for &t in times_secs {
        let tau = horizon_secs - t;
        let phi = (&ac * tau).exp();
        let w = &w_inf - &phi * &w_inf * phi.transpose();
        let m = &identity + &w * &y_t;
        let lu = m.lu();
        let singular = Error::IllConditioned {
            condition: f64::INFINITY,
        };
        let z = lu.solve(&phi).ok_or(singular.clone())?;
        let m_inverse = lu.try_inverse().ok_or(singular)?;
        let phi_y = phi.transpose() * &y_t;
        let mut x = &x_inf + &phi_y * &z;
        symmetrize(&mut x);
        if let Some(v) = x.iter().find(|v| !v.is_finite()) {
            return Err(Error::NotFinite {
                what: "X(t)".into(),
                value: *v,
            });
        }
        // X = X∞ + ΦᵀY_T·M⁻¹Φ cancels where X(t) is far below X∞ (an unstable
        // mode that Q weights weakly, long before it settles): M = I + W·Y_T is
        // then close to singular, and its rounding error ε(1 + ‖W‖‖Y_T‖) comes
        // back amplified by ‖M⁻¹‖. A first-order estimate of the forward error,
        // X∞ and W∞ taken as accurate to nε each, relative to the problem's
        // scale: the larger of ‖X(t)‖ and ‖X∞‖ (with F = 0, X(t) itself goes
        // to 0 at the horizon, where only its error against ‖X∞‖ means anything).
        let unit = f64::EPSILON * n as f64;
        let dm = unit * (1.0 + w.norm() * y_t.norm());
        let scale = x.norm().max(x_inf.norm()).max(f64::MIN_POSITIVE);
        let estimate =
            (unit * x_inf.norm() + phi_y.norm() * m_inverse.norm() * dm * z.norm()) / scale;
        if !(estimate <= FINITE_HORIZON_TOLERANCE) {
            return Err(Error::Inaccurate {
                what: format!("X(t) at t = {t} s ({tau} s before the horizon)"),
                estimate,
                tolerance: FINITE_HORIZON_TOLERANCE,
                remedy: "the closed form cancels there, for a mode still far below its \
                         steady state (weight it more in Q or F, or shorten the horizon)"
                    .into(),
            });
        }
        let mut k = b.transpose() * &x;
        if let Some(s) = s {
            k += s.transpose();
        }
        gains.push(p.r_factor.inverse_and_form(&k).0);
        xs.push(x);
    }
    Ok(FiniteHorizonSolution {
        times_secs: times_secs.to_vec(),
        x: xs,
        gains,
        x_infinity: x_inf,
    })
}

/// Checks the horizon (positive, finite) and that every time lies within it.
fn check_times(horizon_secs: f64, times_secs: &[f64]) -> Result<()> {
    if !(horizon_secs > 0.0 && horizon_secs.is_finite()) {
        return Err(Error::invalid(
            "horizon_secs",
            horizon_secs,
            "a positive finite horizon (s)",
        ));
    }
    if let Some(&t) = times_secs
        .iter()
        .find(|t| !(**t >= 0.0 && **t <= horizon_secs))
    {
        return Err(Error::invalid(
            "times_secs",
            t,
            format!("times within [0, {horizon_secs}] s"),
        ));
    }
    Ok(())
}

/// The terminal weight F, checked (n×n, finite, symmetric, positive
/// semidefinite) and symmetrized.
fn terminal_weight(f: &DMatrix<f64>, n: usize) -> Result<DMatrix<f64>> {
    if f.shape() != (n, n) {
        return Err(Error::dimension(
            "f",
            format!("{n}×{n}"),
            format!("{}×{}", f.nrows(), f.ncols()),
        ));
    }
    if let Some(v) = f.iter().find(|v| !v.is_finite()) {
        return Err(Error::NotFinite {
            what: "f".into(),
            value: *v,
        });
    }
    let f_norm = f.norm();
    let asym = (f - f.transpose()).norm();
    if f_norm > 0.0 && asym > checks::SYMMETRY_TOLERANCE * f_norm {
        return Err(Error::NotSymmetric {
            what: "f".into(),
            asymmetry: asym / f_norm,
        });
    }
    let mut f = f.clone();
    symmetrize(&mut f);
    checks::check_psd("f", &f, checks::PSD_TOLERANCE)?;
    Ok(f)
}
