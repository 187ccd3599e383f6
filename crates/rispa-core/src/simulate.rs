//! Closed-loop simulation: LQR set-point control of the ring, integrated with RK4.
//!
//! The controller runs at the output rate (20 Hz by default): at each sample it
//! reads the state, computes $u = u_{ff} - K(x - x_d)$, clamps it to the valve
//! range and holds it until the next sample, as the valves on the rig will.
//! Between samples the plant is integrated with RK4 sub-steps chosen from its
//! stability limit ([`crate::integrate::plan_substeps`]), so the output rate
//! does not depend on the internal step.

use nalgebra::DVector;

use crate::control::{LqrDesign, SetpointController};
use crate::error::{ensure_finite, Error, Result};
use crate::integrate::{self, Rk4Plan};
use crate::model::RingModel;
use crate::scenario::Scenario;
use crate::trajectory::{Event, EventKind, Sample, Trajectory};
use crate::units::pa_to_kpa;

/// Default output (and control) rate (Hz), the paper's logging rate.
pub const DEFAULT_RATE_HZ: f64 = 20.0;
/// Most samples one simulation may produce.
pub const MAX_SAMPLES: usize = 10_000_000;

/// How to run a simulation.
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationOptions {
    /// Output and control rate (Hz).
    pub rate_hz: f64,
    /// Length (s); None uses the scenario's own.
    pub duration_secs: Option<f64>,
    /// Starting occlusion per SPA; None starts where the scenario says
    /// (steps: fully retracted at the lowest valve pressure).
    pub initial_occlusion: Option<Vec<f64>>,
    /// Largest RK4 step (s); None picks one from the stability limit.
    pub max_step_secs: Option<f64>,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        SimulationOptions {
            rate_hz: DEFAULT_RATE_HZ,
            duration_secs: None,
            initial_occlusion: None,
            max_step_secs: None,
        }
    }
}

/// A finished simulation: the trajectory and how it was integrated.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub trajectory: Trajectory,
    /// The RK4 sub-stepping that was used.
    pub rk4: Rk4Plan,
    /// Spectral radius of the sampled closed loop $e^{A\,dt} - B_d K$ (< 1 means stable).
    pub sampled_spectral_radius: f64,
}

/// Checks that every set-point of `scenario` can be held inside the valve range.
///
/// # Errors
/// [`Error::InvalidScenario`] naming the SPA, the pressure it would need and the
/// occlusions that can be held.
pub fn check_reachable(model: &RingModel, scenario: &Scenario) -> Result<()> {
    let geometry = &model.params().geometry;
    let (low_pa, high_pa) = (
        model.params().pressure_min_pa,
        model.params().pressure_max_pa,
    );
    let range = model.holdable_occlusion_range();
    for setpoint in scenario.setpoints(model.n_spas()) {
        let q = DVector::from_iterator(
            setpoint.len(),
            setpoint.iter().map(|&o| geometry.displacement_m(o)),
        );
        let hold_pa = model.hold_pressure_pa(&q);
        for (i, &p) in hold_pa.iter().enumerate() {
            // A hair of tolerance so that the exact valve limits stay reachable.
            let slack_pa = 1e-9 * (high_pa - low_pa);
            if p < low_pa - slack_pa || p > high_pa + slack_pa {
                return Err(Error::InvalidScenario(format!(
                    "occlusion {:.3} of SPA {i} needs {:.1} kPa to hold, outside the valve range {:.0}..{:.0} kPa; this SPA can hold {:.3}..{:.3}",
                    setpoint[i],
                    pa_to_kpa(p),
                    pa_to_kpa(low_pa),
                    pa_to_kpa(high_pa),
                    range[i].0,
                    range[i].1.min(1.0),
                )));
            }
        }
    }
    Ok(())
}

fn check_options(options: &SimulationOptions, n_spas: usize) -> Result<()> {
    ensure_finite("rate_hz", options.rate_hz)?;
    if options.rate_hz <= 0.0 || options.rate_hz > 10_000.0 {
        return Err(Error::invalid(
            "rate_hz",
            options.rate_hz,
            "a rate in (0, 10000] Hz",
        ));
    }
    if let Some(duration_secs) = options.duration_secs {
        ensure_finite("duration_secs", duration_secs)?;
        if duration_secs <= 0.0 {
            return Err(Error::invalid(
                "duration_secs",
                duration_secs,
                "a positive duration (s)",
            ));
        }
    }
    if let Some(initial) = &options.initial_occlusion {
        if initial.len() != n_spas {
            return Err(Error::dimension("initial occlusion", n_spas, initial.len()));
        }
        for (i, &o) in initial.iter().enumerate() {
            ensure_finite(&format!("initial occlusion[{i}]"), o)?;
            if !(0.0..=1.0).contains(&o) {
                return Err(Error::invalid(
                    format!("initial occlusion[{i}]"),
                    o,
                    "a ratio in 0..1",
                ));
            }
        }
    }
    Ok(())
}

/// Simulates `scenario` on `model` under the LQR `design`.
///
/// # Errors
/// Invalid options or scenario (by name), an unreachable set-point, an RK4 step
/// forced past the stability limit, a sampled closed loop that is unstable at
/// this rate, or divergence.
pub fn simulate(
    model: &RingModel,
    design: &LqrDesign,
    scenario: &Scenario,
    options: &SimulationOptions,
) -> Result<Simulation> {
    let n = model.n_spas();
    check_options(options, n)?;
    scenario.validate(n)?;
    check_reachable(model, scenario)?;
    let geometry = &model.params().geometry;
    let duration_secs = options
        .duration_secs
        .unwrap_or_else(|| scenario.default_duration_secs());
    let interval_secs = 1.0 / options.rate_hz;
    let intervals = (duration_secs * options.rate_hz).round();
    if intervals + 1.0 > MAX_SAMPLES as f64 {
        return Err(Error::invalid(
            "duration_secs",
            duration_secs,
            format!("at most {MAX_SAMPLES} samples at {} Hz", options.rate_hz),
        ));
    }
    if intervals < 1.0 {
        return Err(Error::invalid(
            "duration_secs",
            duration_secs,
            format!(
                "at least one sample interval ({interval_secs} s at {} Hz)",
                options.rate_hz
            ),
        ));
    }
    let intervals = intervals as usize;

    let system = model.state_space();
    // A calibrated static map may be stiffer than the linear spring somewhere.
    let rk4 = integrate::plan_substeps(
        interval_secs,
        &integrate::eigenvalues(&model.stiffest_state_matrix())?,
        options.max_step_secs,
    )?;
    let controller = SetpointController::new(model, design.gain().clone());
    let (ad, bd) = integrate::zoh(&system.a, &system.b, interval_secs)?;
    let sampled = ad - bd * controller.gain();
    let sampled_spectral_radius = integrate::eigenvalues(&sampled)?
        .iter()
        .map(|l| l.norm())
        .fold(0.0, f64::max);
    if sampled_spectral_radius >= 1.0 {
        return Err(Error::UnstableClosedLoop {
            spectral_abscissa: sampled_spectral_radius.ln() * options.rate_hz,
        });
    }

    let initial_displacement_m = match options
        .initial_occlusion
        .clone()
        .or_else(|| scenario.initial_occlusion(n))
    {
        Some(occlusion) => {
            DVector::from_iterator(n, occlusion.iter().map(|&o| geometry.displacement_m(o)))
        }
        None => model
            .static_displacement_m(&DVector::from_element(n, model.params().pressure_min_pa))?,
    };
    let mut x = DVector::<f64>::zeros(2 * n);
    x.rows_mut(0, n).copy_from(&initial_displacement_m);

    let mut samples = Vec::with_capacity(intervals + 1);
    let mut events = vec![Event {
        time_secs: 0.0,
        kind: EventKind::Start,
        spa: None,
        message: format!(
            "start: {} scenario, {n} SPAs, {} Hz, RK4 step {:.3e} s ({} per sample)",
            scenario.name(),
            options.rate_hz,
            rk4.step_secs,
            rk4.substeps
        ),
    }];
    let mut was_clamped = vec![false; n];
    for k in 0..=intervals {
        let t_secs = k as f64 * interval_secs;
        let reference = scenario.reference(t_secs, n);
        let q_d = DVector::from_iterator(
            n,
            reference
                .occlusion
                .iter()
                .map(|&o| geometry.displacement_m(o)),
        );
        let v_d = DVector::from_iterator(
            n,
            reference
                .rate_per_sec
                .iter()
                .map(|&r| geometry.displacement_m(r)),
        );
        let a_d = DVector::from_iterator(
            n,
            reference
                .acceleration_per_sec2
                .iter()
                .map(|&r| geometry.displacement_m(r)),
        );
        let feedforward_pa = model.inverse_dynamics_pa(&q_d, &v_d, &a_d);
        let mut x_d = DVector::<f64>::zeros(2 * n);
        x_d.rows_mut(0, n).copy_from(&q_d);
        x_d.rows_mut(n, n).copy_from(&v_d);
        let command = controller.command(&x, &x_d, &feedforward_pa);
        for (i, was) in was_clamped.iter_mut().enumerate() {
            if command.clamped[i] != *was {
                events.push(Event {
                    time_secs: t_secs,
                    kind: if command.clamped[i] {
                        EventKind::Clamp
                    } else {
                        EventKind::ClampRelease
                    },
                    spa: Some(i),
                    message: if command.clamped[i] {
                        format!(
                            "clamp: SPA {i} asked for {:.1} kPa, limited to {:.1} kPa",
                            pa_to_kpa(command.requested_pa[i]),
                            pa_to_kpa(command.applied_pa[i])
                        )
                    } else {
                        format!("clamp released: SPA {i} back inside the valve range")
                    },
                });
                *was = command.clamped[i];
            }
        }
        samples.push(Sample {
            time_secs: t_secs,
            reference_displacement_m: q_d.iter().copied().collect(),
            reference_occlusion: reference.occlusion,
            pressure_pa: command.applied_pa.iter().copied().collect(),
            clamped: command.clamped.clone(),
            displacement_m: x.rows(0, n).iter().copied().collect(),
            velocity_m_per_s: x.rows(n, n).iter().copied().collect(),
            occlusion: x
                .rows(0, n)
                .iter()
                .map(|&q| geometry.occlusion(q))
                .collect(),
        });
        if k == intervals {
            break;
        }
        let held_pa = command.applied_pa;
        for s in 0..rk4.substeps {
            let t0 = t_secs + s as f64 * rk4.step_secs;
            x = integrate::rk4_step(
                |_, state| model.derivative(state, &held_pa),
                t0,
                &x,
                rk4.step_secs,
            );
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time_secs: t_secs + interval_secs,
            });
        }
    }
    events.push(Event {
        time_secs: intervals as f64 * interval_secs,
        kind: EventKind::Stop,
        spa: None,
        message: format!("stop: {} samples", samples.len()),
    });
    Ok(Simulation {
        trajectory: Trajectory {
            lumen_radius_m: geometry.lumen_radius_m,
            spa_angles_rad: geometry.spa_angles_rad(),
            rate_hz: options.rate_hz,
            samples,
            events,
        },
        rk4,
        sampled_spectral_radius,
    })
}
