//! Online control of the ring from its sensors: discrete LQR with integral
//! action, calibrated feed-forward, and a steady-state Kalman filter for the
//! velocity the sensors do not measure.
//!
//! **Model.** Each SPA alone (the paper's ring is decoupled), from its
//! parameters: $x = [q, \dot q]$, $\dot x = Ax + B(u + p_w)$ with
//! $p_w = k\,q_{rest}/g$ the pressure-equivalent of the rest displacement,
//! discretised exactly (zero-order hold, as the valves hold their set-point)
//! at the loop period $T$: $x_{k+1} = A_d x_k + B_d(u_k + p_w)$.
//!
//! **Integral action.** $z_{k+1} = z_k + T(y_k - r_k)$ on the *measured*
//! position, so that any static mismatch (spread, the unfolding region, a
//! calibration error) is driven out of the measurement: the median final
//! error then depends on the sensor calibration only. It integrates only
//! within a band around the target and while the command is inside the
//! valve range, or when integrating moves it back inside (anti-windup).
//!
//! **Gain.** [`crate::riccati::dlqr`] on the augmented
//! $(\begin{bmatrix}A_d&0\\TC&1\end{bmatrix}, \begin{bmatrix}B_d\\0\end{bmatrix})$
//! with the model's Bryson weights times $T$ (so that they approximate the
//! continuous cost), plus $1/z_s^2$ on the integral.
//!
//! **Observer.** The current-estimate Kalman filter
//! $\hat x_{k|k} = \hat x_{k|k-1} + M(y_k - C\hat x_{k|k-1})$ with the
//! stationary gain $M = PC^\mathsf{T}(CPC^\mathsf{T} + V)^{-1}$, $P$ from
//! [`crate::riccati::dare`] on the dual $(A_d^\mathsf{T}, C^\mathsf{T}, W, V)$:
//! $W$ from an input (pressure) disturbance, $V$ the sensor noise. It gives the velocity
//! for the LQR and smooths the position.
//!
//! **Law.** $u_k = u_{ff}(r_k) - K_x(\hat x_{k|k} - x_{d,k}) - K_z z_k$, clamped
//! to the valve range; $u_{ff}$ holds the reference on the calibrated
//! per-SPA map plus the damping of the reference velocity. When a sensor
//! drops out its SPA falls back to $u_{ff} - K_z z$ with the integral frozen.

use crate::controller::{riccati_recursion, ControllerSpec, FallbackChange, SdreLaw};
use crate::integrate::zoh;
use crate::model::RingModel;
use crate::params::{RingParams, SpaParams};
use crate::riccati::{dare, dlqr};
use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Tuning of the closed loop (SI units).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClosedLoopSettings {
    /// Acceptable integrated position error, $z_s$ (m·s).
    pub integral_scale_m_s: f64,
    /// Standard deviation of the position measurement, $\sqrt V$ (m).
    pub measurement_noise_m: f64,
    /// Standard deviation of an input (pressure) disturbance per period, which
    /// sets the process noise $W = B_d B_d^\mathsf{T}\sigma_p^2$ (Pa): how far the
    /// model's static map may be off.
    pub pressure_disturbance_pa: f64,
    /// The integral runs only while $|y - r|$ is below this (m), so that it
    /// corrects the static offset near the target instead of winding up during the rise.
    pub integral_band_m: f64,
    /// Which gain the loop uses (see the module docs): the static discrete
    /// LQR, finite-horizon LQR from each repeat's start, or the SDRE on the
    /// calibrated map.
    pub controller: ControllerSpec,
}

impl Default for ClosedLoopSettings {
    /// 0.5 mm·s on the integral, 0.1 mm sensor noise (about 0.4 % occlusion),
    /// 5 kPa input disturbance, integral within 0.5 mm (2 % occlusion) of the target.
    fn default() -> Self {
        Self {
            integral_scale_m_s: crate::defaults::CLOSED_LOOP_INTEGRAL_SCALE_M_S,
            measurement_noise_m: crate::defaults::CLOSED_LOOP_MEASUREMENT_NOISE_M,
            pressure_disturbance_pa: crate::defaults::CLOSED_LOOP_PRESSURE_DISTURBANCE_PA,
            integral_band_m: crate::defaults::CLOSED_LOOP_INTEGRAL_BAND_M,
            controller: ControllerSpec::Lqr,
        }
    }
}

/// The designed controller of one SPA.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SpaDesign {
    /// $A_d$ (row-major 2×2).
    pub ad: [[f64; 2]; 2],
    /// $B_d$ (m/Pa, m/(s·Pa)).
    pub bd: [f64; 2],
    /// $p_w$ (Pa).
    pub rest_pressure_pa: f64,
    /// $[K_q, K_v, K_z]$ (Pa/m, Pa·s/m, Pa/(m·s)).
    pub gain: [f64; 3],
    /// The Kalman gain $M$ (per unit of position innovation).
    pub observer_gain: [f64; 2],
    /// Spectral radius of the augmented closed loop (< 1).
    pub spectral_radius: f64,
    /// Damping over area, $c/g$ (Pa·s/m), for the velocity feed-forward.
    pub damping_pa_s_per_m: f64,
}

/// The plant with the integral state: $(\begin{bmatrix}A_d&0\\TC&1\end{bmatrix}, \begin{bmatrix}B_d\\0\end{bmatrix})$.
fn augmented(
    ad: &DMatrix<f64>,
    bd: &DMatrix<f64>,
    period_secs: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut aa = DMatrix::<f64>::zeros(3, 3);
    aa.view_mut((0, 0), (2, 2)).copy_from(ad);
    aa[(2, 0)] = period_secs;
    aa[(2, 2)] = 1.0;
    let mut ba = DMatrix::<f64>::zeros(3, 1);
    ba[(0, 0)] = bd[(0, 0)];
    ba[(1, 0)] = bd[(1, 0)];
    (aa, ba)
}

/// The Bryson weights of the augmented plant, times the period.
fn augmented_weights(
    params: &RingParams,
    settings: &ClosedLoopSettings,
    period_secs: f64,
) -> (DMatrix<f64>, DMatrix<f64>) {
    let (t, w) = (period_secs, &params.weights);
    let q = DMatrix::from_diagonal(&DVector::from_vec(vec![
        t / w.position_scale_m.powi(2),
        t / w.velocity_scale_m_per_s.powi(2),
        t / settings.integral_scale_m_s.powi(2),
    ]));
    let r = DMatrix::from_element(1, 1, t / w.pressure_scale_pa.powi(2));
    (q, r)
}

/// The augmented gain $[K_q, K_v, K_z]$ of one SPA with spring `stiffness_n_per_m`.
fn spa_gain(
    spa: &SpaParams,
    stiffness_n_per_m: f64,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    period_secs: f64,
) -> Result<[f64; 3]> {
    let m = spa.mass_kg;
    let a = DMatrix::from_row_slice(
        2,
        2,
        &[0.0, 1.0, -stiffness_n_per_m / m, -spa.damping_n_s_per_m / m],
    );
    let b = DMatrix::from_row_slice(2, 1, &[0.0, spa.area_m2 / m]);
    let (ad, bd) = zoh(&a, &b, period_secs)?;
    let (aa, ba) = augmented(&ad, &bd, period_secs);
    let lqr = dlqr(&aa, &ba, q, r, None)?;
    Ok([lqr.gain[(0, 0)], lqr.gain[(0, 1)], lqr.gain[(0, 2)]])
}

fn design_spa(
    spa: &SpaParams,
    params: &RingParams,
    period_secs: f64,
    settings: &ClosedLoopSettings,
) -> Result<SpaDesign> {
    let (m, c, k, g) = (
        spa.mass_kg,
        spa.damping_n_s_per_m,
        spa.stiffness_n_per_m,
        spa.area_m2,
    );
    let a = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, -k / m, -c / m]);
    let b = DMatrix::from_row_slice(2, 1, &[0.0, g / m]);
    let (ad, bd) = zoh(&a, &b, period_secs)?;
    let (aa, ba) = augmented(&ad, &bd, period_secs);
    let (q, r) = augmented_weights(params, settings, period_secs);
    let lqr = dlqr(&aa, &ba, &q, &r, None)?;
    let spectral_radius = lqr
        .closed_loop_eigenvalues
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    // Kalman filter on the dual problem.
    let cm = DMatrix::from_row_slice(1, 2, &[1.0, 0.0]);
    let wq = &bd * bd.transpose() * settings.pressure_disturbance_pa.powi(2)
        + DMatrix::identity(2, 2) * 1e-6 * settings.measurement_noise_m.powi(2);
    let v = DMatrix::from_element(1, 1, settings.measurement_noise_m.powi(2));
    let kalman = dare(&ad.transpose(), &cm.transpose(), &wq, &v, None)?;
    // X of the dual DARE is the prior covariance P; M = P Cᵀ (C P Cᵀ + V)⁻¹.
    let p = &kalman.x;
    let innovation = p[(0, 0)] + v[(0, 0)];
    let observer_gain = [p[(0, 0)] / innovation, p[(1, 0)] / innovation];
    Ok(SpaDesign {
        ad: [[ad[(0, 0)], ad[(0, 1)]], [ad[(1, 0)], ad[(1, 1)]]],
        bd: [bd[(0, 0)], bd[(1, 0)]],
        rest_pressure_pa: k * spa.rest_displacement_m / g,
        gain: [lqr.gain[(0, 0)], lqr.gain[(0, 1)], lqr.gain[(0, 2)]],
        observer_gain,
        spectral_radius,
        damping_pa_s_per_m: c / g,
    })
}

/// The closed-loop design of a whole ring.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClosedLoopDesign {
    /// The settings it was made with.
    pub settings: ClosedLoopSettings,
    /// The loop period (s).
    pub period_secs: f64,
    /// One per SPA.
    pub spas: Vec<SpaDesign>,
}

impl ClosedLoopDesign {
    /// Designs the controller and observer of every SPA of `params` for period `period_secs`.
    ///
    /// # Errors
    /// [`Error::InvalidController`] for bad settings or a coupled ring; the Riccati
    /// solver's error if a design fails.
    pub fn new(
        params: &RingParams,
        period_secs: f64,
        settings: &ClosedLoopSettings,
    ) -> Result<Self> {
        let positive = [
            settings.integral_scale_m_s,
            settings.measurement_noise_m,
            settings.pressure_disturbance_pa,
            settings.integral_band_m,
            period_secs,
        ];
        if !positive.iter().all(|v| v.is_finite() && *v > 0.0) {
            return Err(Error::InvalidController(
                "closed-loop settings and the loop period must be positive and finite".into(),
            ));
        }
        if params.coupling_stiffness_n_per_m != 0.0 {
            return Err(Error::InvalidController("the closed loop is designed per SPA and needs a decoupled ring (coupling_stiffness_n_per_m = 0)".into()));
        }
        let spas = params
            .spas
            .iter()
            .map(|spa| design_spa(spa, params, period_secs, settings))
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            settings: settings.clone(),
            period_secs,
            spas,
        })
    }
}

/// What the controller of one tick decided.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlStep {
    /// Pressure asked for by the law (Pa).
    pub requested_pa: Vec<f64>,
    /// Pressure after the clamp to the valve range (Pa).
    pub applied_pa: Vec<f64>,
    /// Whether each SPA was clamped.
    pub clamped: Vec<bool>,
    /// Estimated velocity (m/s).
    pub velocity_m_per_s: Vec<f64>,
    /// SPAs whose SDRE solve failed this tick (they used the LQR gain), or recovered.
    pub fallbacks: Vec<FallbackChange>,
}

/// The gain schedule of the running loop.
#[derive(Debug, Clone)]
enum LoopLaw {
    /// The design's gain at every tick.
    Static,
    /// `gains[i][k]`: SPA i's gain at tick k of a repeat; the design's after.
    FiniteHorizon { gains: Vec<Vec<[f64; 3]>> },
    /// A DARE per SPA and tick on the calibrated map's secant stiffness.
    Sdre {
        model: Box<RingModel>,
        q: DMatrix<f64>,
        r: DMatrix<f64>,
        in_fallback: Vec<bool>,
        fallback_ticks: u64,
        ticks: u64,
    },
}

/// The running controller: observer and integrator states.
#[derive(Debug, Clone)]
pub struct ClosedLoop {
    design: ClosedLoopDesign,
    min_pa: f64,
    max_pa: f64,
    /// Prior estimate $\hat x_{k|k-1}$ per SPA.
    prior: Vec<[f64; 2]>,
    integral_m_s: Vec<f64>,
    started: bool,
    /// Ticks since the last reset (the finite horizon's clock).
    tick: usize,
    law: LoopLaw,
}

impl ClosedLoop {
    /// The controller `design.settings.controller` of `model` (its
    /// calibrated map for the SDRE) with the valve range `min_pa … max_pa`.
    ///
    /// # Errors
    /// The core's errors for a finite horizon that does not fit the period or
    /// whose recursion fails, the SDRE on a model without a calibrated map.
    pub fn new(
        design: ClosedLoopDesign,
        model: &RingModel,
        min_pa: f64,
        max_pa: f64,
    ) -> Result<Self> {
        let n = design.spas.len();
        let period_secs = design.period_secs;
        let params = model.params();
        let law = match design.settings.controller {
            ControllerSpec::Lqr => LoopLaw::Static,
            ControllerSpec::FiniteHorizon {
                horizon_secs,
                terminal_weight,
            } => {
                let steps = (horizon_secs / period_secs).round();
                if !(steps >= 1.0 && steps <= crate::controller::HORIZON_MAX_STEPS as f64) {
                    return Err(Error::InvalidController(format!(
                            "horizon_secs = {horizon_secs} is not allowed: give at least one loop period ({period_secs} s) and at most {} periods",
                            crate::controller::HORIZON_MAX_STEPS
                        )));
                }
                let (q, r) = augmented_weights(params, &design.settings, period_secs);
                let gains = design
                    .spas
                    .iter()
                    .map(|d| {
                        let ad = DMatrix::from_row_slice(
                            2,
                            2,
                            &[d.ad[0][0], d.ad[0][1], d.ad[1][0], d.ad[1][1]],
                        );
                        let bd = DMatrix::from_column_slice(2, 1, &d.bd);
                        let (aa, ba) = augmented(&ad, &bd, period_secs);
                        let schedule = riccati_recursion(
                            &aa,
                            &ba,
                            &q,
                            None,
                            &r,
                            &(&q * terminal_weight),
                            steps as usize,
                            steps as usize,
                        )?;
                        Ok(schedule
                            .iter()
                            .map(|k| [k[(0, 0)], k[(0, 1)], k[(0, 2)]])
                            .collect())
                    })
                    .collect::<Result<Vec<_>>>()?;
                LoopLaw::FiniteHorizon { gains }
            }
            ControllerSpec::Sdre => {
                ControllerSpec::Sdre.check_model(model)?;
                let (q, r) = augmented_weights(params, &design.settings, period_secs);
                LoopLaw::Sdre {
                    model: Box::new(model.clone()),
                    q,
                    r,
                    in_fallback: vec![false; n],
                    fallback_ticks: 0,
                    ticks: 0,
                }
            }
        };
        Ok(Self {
            design,
            min_pa,
            max_pa,
            prior: vec![[0.0; 2]; n],
            integral_m_s: vec![0.0; n],
            started: false,
            tick: 0,
            law,
        })
    }

    /// SDRE only: (SPA-ticks that fell back to the LQR gain, SPA-ticks solved).
    pub fn fallback_counts(&self) -> Option<(u64, u64)> {
        match &self.law {
            LoopLaw::Sdre {
                fallback_ticks,
                ticks,
                ..
            } => Some((*fallback_ticks, *ticks)),
            _ => None,
        }
    }

    /// The gain of SPA `i` this tick, at estimated position `q_m` with
    /// reference `q_d_m`; an SDRE fallback change, if any.
    fn gain(&mut self, i: usize, q_m: f64, q_d_m: f64) -> ([f64; 3], Option<FallbackChange>) {
        let d = &self.design.spas[i];
        match &mut self.law {
            LoopLaw::Static => (d.gain, None),
            LoopLaw::FiniteHorizon { gains } => (*gains[i].get(self.tick).unwrap_or(&d.gain), None),
            LoopLaw::Sdre {
                model,
                q,
                r,
                in_fallback,
                fallback_ticks,
                ticks,
            } => {
                *ticks += 1;
                let kappa = SdreLaw::secant_stiffness_n_per_m(model, i, q_m, q_d_m);
                let solved = if kappa.is_finite() && kappa > 0.0 {
                    spa_gain(model.spa(i), kappa, q, r, self.design.period_secs)
                } else {
                    Err(Error::InvalidController(format!(
                        "secant stiffness {kappa} N/m is not positive"
                    )))
                };
                match solved {
                    Ok(gain) => {
                        let change =
                            std::mem::replace(&mut in_fallback[i], false).then(|| FallbackChange {
                                spa: i,
                                started: false,
                                cause: String::new(),
                            });
                        (gain, change)
                    }
                    Err(cause) => {
                        *fallback_ticks += 1;
                        let change = (!std::mem::replace(&mut in_fallback[i], true)).then(|| {
                            FallbackChange {
                                spa: i,
                                started: true,
                                cause: format!("κ = {kappa:.4e} N/m: {cause}"),
                            }
                        });
                        (d.gain, change)
                    }
                }
            }
        }
    }

    /// The design.
    pub fn design(&self) -> &ClosedLoopDesign {
        &self.design
    }

    /// Forgets the estimates and the integral (before a repeat).
    pub fn reset(&mut self) {
        self.started = false;
        self.tick = 0;
        self.integral_m_s.iter_mut().for_each(|z| *z = 0.0);
    }

    /// One tick: measurement `measured_m` (None where the sensor dropped out),
    /// reference position and velocity, feed-forward pressure; returns the command.
    pub fn step(
        &mut self,
        measured_m: &[Option<f64>],
        reference_m: &[f64],
        reference_m_per_s: &[f64],
        hold_pa: &[f64],
    ) -> ControlStep {
        let n = self.design.spas.len();
        let t = self.design.period_secs;
        let mut out = ControlStep {
            requested_pa: Vec::with_capacity(n),
            applied_pa: Vec::with_capacity(n),
            clamped: Vec::with_capacity(n),
            velocity_m_per_s: Vec::with_capacity(n),
            fallbacks: Vec::new(),
        };
        for i in 0..n {
            if !self.started {
                self.prior[i] = [measured_m[i].unwrap_or(reference_m[i]), 0.0];
            }
            let prior = self.prior[i];
            let observer_gain = self.design.spas[i].observer_gain;
            let estimate = match measured_m[i] {
                Some(y) => {
                    let innovation = y - prior[0];
                    [
                        prior[0] + observer_gain[0] * innovation,
                        prior[1] + observer_gain[1] * innovation,
                    ]
                }
                None => prior,
            };
            let (gain, fallback) = self.gain(i, estimate[0], reference_m[i]);
            out.fallbacks.extend(fallback);
            let d = &self.design.spas[i];
            let feedforward = hold_pa[i] + d.damping_pa_s_per_m * reference_m_per_s[i];
            let z = self.integral_m_s[i];
            let requested = match measured_m[i] {
                Some(_) => {
                    feedforward
                        - gain[0] * (estimate[0] - reference_m[i])
                        - gain[1] * (estimate[1] - reference_m_per_s[i])
                        - gain[2] * z
                }
                None => feedforward - gain[2] * z,
            };
            let applied = requested.clamp(self.min_pa, self.max_pa);
            if let Some(y) = measured_m[i]
                .filter(|y| (y - reference_m[i]).abs() < self.design.settings.integral_band_m)
            {
                let next = z + t * (y - reference_m[i]);
                let next_requested = requested - gain[2] * (next - z);
                let inside = requested == applied;
                let unwinds = (next_requested - applied).abs() < (requested - applied).abs();
                if inside || unwinds {
                    self.integral_m_s[i] = next;
                }
            }
            self.prior[i] = [
                d.ad[0][0] * estimate[0]
                    + d.ad[0][1] * estimate[1]
                    + d.bd[0] * (applied + d.rest_pressure_pa),
                d.ad[1][0] * estimate[0]
                    + d.ad[1][1] * estimate[1]
                    + d.bd[1] * (applied + d.rest_pressure_pa),
            ];
            out.requested_pa.push(requested);
            out.applied_pa.push(applied);
            out.clamped.push(requested != applied);
            out.velocity_m_per_s.push(estimate[1]);
        }
        self.started = true;
        self.tick += 1;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_design_is_stable_and_the_observer_converges() {
        let params = RingParams::paper(5).unwrap();
        let design = ClosedLoopDesign::new(&params, 0.05, &ClosedLoopSettings::default()).unwrap();
        for spa in &design.spas {
            assert!(spa.spectral_radius < 1.0, "{}", spa.spectral_radius);
            assert!(spa.gain[0] > 0.0 && spa.gain[2] > 0.0, "{:?}", spa.gain);
            assert!(spa.observer_gain[0] > 0.0 && spa.observer_gain[0] <= 1.0);
        }
        // On the design model itself: a step settles at the reference.
        let d = &design.spas[0];
        let model = RingModel::new(params.clone()).unwrap();
        let mut control = ClosedLoop::new(design.clone(), &model, -80e3, 140e3).unwrap();
        let r0 = 0.025;
        let mut x = [0.14 * r0, 0.0];
        let target = 0.6 * r0;
        let hold = (target - 0.46 * r0) * params.spas[0].stiffness_n_per_m / params.spas[0].area_m2;
        for _ in 0..200 {
            let step = control.step(
                &[Some(x[0]), Some(x[0]), Some(x[0]), Some(x[0]), Some(x[0])],
                &[target; 5],
                &[0.0; 5],
                &[hold; 5],
            );
            let u = step.applied_pa[0] + d.rest_pressure_pa;
            x = [
                d.ad[0][0] * x[0] + d.ad[0][1] * x[1] + d.bd[0] * u,
                d.ad[1][0] * x[0] + d.ad[1][1] * x[1] + d.bd[1] * u,
            ];
        }
        assert!((x[0] - target).abs() < 1e-4 * r0, "{}", x[0] / r0);
    }
}
