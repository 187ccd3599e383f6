//! Closed-loop simulation: LQR set-point control of the ring, sampled and held.
//!
//! The controller runs at the output rate (20 Hz by default): at each sample
//! it reads the state, computes $u = u_{ff} - K(x - x_d)$, clamps it to the
//! valve range and holds it until the next sample, as the valves on the rig
//! will. Between samples the plant advances
//! - **exactly** ([`Integrator::Exact`], the default for the linear model):
//!   by its zero-order-hold discretisation ([`crate::discretize`]), with no
//!   sub-steps and no stability limit, in the model's structure (O(n) per
//!   sample for decoupled SPAs, O(n log n) for a circulant ring);
//! - **by RK4** ([`Integrator::Rk4`], the default for a calibrated, nonlinear
//!   static map, and on request for the linear model to cross-check the
//!   exact path): sub-steps chosen from the stability limit
//!   ([`crate::integrate::plan_substeps`]), so the output rate does not depend
//!   on the internal step.
//!
//! [`Simulator`] yields one [`Step`] (a sample and its events) at a time, so a
//! long run can stream to a file; [`simulate`] collects them into a
//! [`Trajectory`].

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::control::{ClampTracker, Command, LqrDesign, SetpointController};
use crate::controller::{ControllerSpec, FeedbackLaw};
use crate::discretize::ExactPlant;
use crate::error::{ensure_finite, Error, Result};
use crate::integrate::{self, Rk4Plan};
use crate::model::RingModel;
use crate::scenario::Scenario;
use crate::trajectory::{Event, EventKind, Sample, Trajectory};
use crate::units::pa_to_kpa;

/// Most samples one simulation may produce.
pub const MAX_SAMPLES: usize = 10_000_000;
/// Most state values (samples × SPAs) one simulation may produce: with eight
/// numbers per value, about 2 GB when collected in memory.
pub const MAX_SAMPLE_VALUES: usize = 40_000_000;
/// Most RK4 sub-steps × SPAs one simulation may take (about a minute of CPU).
pub const MAX_RK4_WORK: f64 = 2e10;

/// How the plant advances between samples.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Integrator {
    /// Exact for the linear model, RK4 for a calibrated (nonlinear) one.
    #[default]
    Auto,
    /// The exact zero-order-hold discretisation (linear model only).
    Exact,
    /// Classical RK4 with a checked step.
    Rk4,
}

impl crate::choice::Choice for Integrator {
    const WHAT: &'static str = "integrator";
    const VARIANTS: &'static [(Self, &'static str, &'static str)] = &[
        (
            Integrator::Auto,
            "auto",
            "exact for the linear model, RK4 for a calibrated (nonlinear) one",
        ),
        (
            Integrator::Exact,
            "exact",
            "the exact zero-order-hold discretisation (linear model only)",
        ),
        (
            Integrator::Rk4,
            "rk4",
            "RK4 with a checked step (to cross-check the exact path)",
        ),
    ];
}

crate::choice_traits!(Integrator);

/// How to run a simulation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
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
    /// How the plant advances between samples.
    #[serde(default)]
    pub integrator: Integrator,
}

impl Default for SimulationOptions {
    fn default() -> Self {
        SimulationOptions {
            rate_hz: crate::defaults::RATE_HZ,
            duration_secs: None,
            initial_occlusion: None,
            max_step_secs: None,
            integrator: Integrator::Auto,
        }
    }
}

/// How a simulation advanced the plant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Integration {
    /// Exact zero-order hold; `exponentials` distinct blocks were discretised.
    Exact { exponentials: usize },
    /// RK4 with this plan.
    Rk4(Rk4Plan),
}

impl Integration {
    /// One line for logs: `exact zero-order hold (1 block)` or `RK4 step … s (… per sample)`.
    pub fn describe(&self) -> String {
        match self {
            Integration::Exact { exponentials } => format!(
                "exact zero-order hold ({exponentials} matrix exponential{})",
                if *exponentials == 1 { "" } else { "s" }
            ),
            Integration::Rk4(plan) => format!(
                "RK4 step {:.3e} s ({} per sample)",
                plan.step_secs, plan.substeps
            ),
        }
    }
}

/// A finished simulation: the trajectory and how it was integrated.
#[derive(Debug, Clone)]
pub struct Simulation {
    pub trajectory: Trajectory,
    /// How the plant was advanced.
    pub integration: Integration,
    /// Spectral radius of the sampled closed loop $A_d - B_d K$ (< 1 means stable).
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
                let range = model.holdable_occlusion_range();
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
    ensure_finite("`rate_hz`", options.rate_hz)?;
    if options.rate_hz <= 0.0 || options.rate_hz > 10_000.0 {
        return Err(Error::invalid(
            "`rate_hz`",
            options.rate_hz,
            "a rate in (0, 10000] Hz",
        ));
    }
    if let Some(duration_secs) = options.duration_secs {
        ensure_finite("`duration_secs`", duration_secs)?;
        if duration_secs <= 0.0 {
            return Err(Error::invalid(
                "`duration_secs`",
                duration_secs,
                "a positive duration (s)",
            ));
        }
    }
    if let Some(step) = options.max_step_secs {
        ensure_finite("`max_step_secs`", step)?;
        if step <= 0.0 {
            return Err(Error::invalid(
                "`max_step_secs`",
                step,
                "a positive step (s)",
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

/// The number of sample intervals a run of `duration_secs` at `rate_hz` has,
/// checked against the limits before anything is allocated.
fn sample_intervals(duration_secs: f64, rate_hz: f64, n_spas: usize) -> Result<usize> {
    let intervals = (duration_secs * rate_hz).round();
    if intervals + 1.0 > MAX_SAMPLES as f64 {
        return Err(Error::invalid(
            "`duration_secs`",
            duration_secs,
            format!("at most {MAX_SAMPLES} samples at {rate_hz} Hz"),
        ));
    }
    if (intervals + 1.0) * n_spas as f64 > MAX_SAMPLE_VALUES as f64 {
        return Err(Error::invalid(
            "`duration_secs`",
            duration_secs,
            format!(
                "at most {MAX_SAMPLE_VALUES} samples × SPAs ({} samples of {n_spas} SPAs at {rate_hz} Hz)",
                MAX_SAMPLE_VALUES / n_spas.max(1)
            ),
        ));
    }
    if intervals < 1.0 {
        return Err(Error::invalid(
            "`duration_secs`",
            duration_secs,
            format!(
                "at least one sample interval ({} s at {rate_hz} Hz)",
                1.0 / rate_hz
            ),
        ));
    }
    Ok(intervals as usize)
}

/// How the plant advances, chosen once.
enum Stepper {
    Exact(ExactPlant),
    Rk4(Rk4Plan),
}

/// One output sample and the events at its instant.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub sample: Sample,
    /// Clamp onsets and releases at this sample.
    pub events: Vec<Event>,
}

/// A closed-loop simulation that yields its samples one at a time.
///
/// Every check runs in [`Simulator::new`], before the first sample: the
/// options, the scenario, the reachability of its set-points, the integrator
/// and its step, and the stability of the sampled closed loop.
pub struct Simulator<'a> {
    model: &'a RingModel,
    scenario: &'a Scenario,
    controller: SetpointController,
    law: FeedbackLaw,
    stepper: Stepper,
    clamps: ClampTracker,
    x: DVector<f64>,
    next_index: usize,
    intervals: usize,
    interval_secs: f64,
    rate_hz: f64,
    sampled_spectral_radius: f64,
    failed: bool,
}

impl<'a> Simulator<'a> {
    /// Prepares a simulation of `scenario` on `model` under the LQR `design`.
    ///
    /// # Errors
    /// Invalid options or scenario (by name), an unreachable set-point, an
    /// RK4 step forced past the stability limit or a run too long for RK4,
    /// the exact path asked for on a nonlinear model, or a sampled closed
    /// loop that is unstable at this rate.
    pub fn new(
        model: &'a RingModel,
        design: &LqrDesign,
        scenario: &'a Scenario,
        options: &SimulationOptions,
    ) -> Result<Self> {
        Self::with_controller(model, design, &ControllerSpec::Lqr, scenario, options)
    }

    /// As [`Simulator::new`], driven by the controller `spec` (see
    /// [`crate::controller`]); `design` is its LQR (the gain after a finite
    /// horizon, the SDRE's fallback).
    ///
    /// # Errors
    /// As [`Simulator::new`], and the controller's own ([`FeedbackLaw::new`]).
    pub fn with_controller(
        model: &'a RingModel,
        design: &LqrDesign,
        spec: &ControllerSpec,
        scenario: &'a Scenario,
        options: &SimulationOptions,
    ) -> Result<Self> {
        let n = model.n_spas();
        check_options(options, n)?;
        scenario.validate(n)?;
        check_reachable(model, scenario)?;
        let duration_secs = options
            .duration_secs
            .unwrap_or_else(|| scenario.default_duration_secs());
        let intervals = sample_intervals(duration_secs, options.rate_hz, n)?;
        let interval_secs = 1.0 / options.rate_hz;

        let (linear_plant, sampled_spectral_radius) =
            sampled_stability(model, design, interval_secs, options.rate_hz)?;
        let stepper = stepper(model, options, linear_plant, interval_secs, intervals)?;
        let x = initial_state(model, scenario, options)?;
        let law = FeedbackLaw::new(spec, model, design, options.rate_hz, intervals + 1)?;
        Ok(Simulator {
            model,
            scenario,
            controller: SetpointController::new(model, design.gain().clone()),
            law,
            stepper,
            clamps: ClampTracker::new(n),
            x,
            next_index: 0,
            intervals,
            interval_secs,
            rate_hz: options.rate_hz,
            sampled_spectral_radius,
            failed: false,
        })
    }

    /// The controller that drives the run.
    pub fn law(&self) -> &FeedbackLaw {
        &self.law
    }

    /// How the plant is advanced.
    pub fn integration(&self) -> Integration {
        match &self.stepper {
            Stepper::Exact(plant) => Integration::Exact {
                exponentials: plant.block_count(),
            },
            Stepper::Rk4(plan) => Integration::Rk4(*plan),
        }
    }

    /// Spectral radius of the sampled closed loop (< 1).
    pub fn sampled_spectral_radius(&self) -> f64 {
        self.sampled_spectral_radius
    }

    /// Samples the run will produce.
    pub fn sample_count(&self) -> usize {
        self.intervals + 1
    }

    /// Output rate (Hz).
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz
    }

    /// Time of the last sample (s).
    pub fn end_secs(&self) -> f64 {
        self.intervals as f64 * self.interval_secs
    }

    /// The event that opens the run.
    pub fn start_event(&self) -> Event {
        Event {
            time_secs: 0.0,
            kind: EventKind::Start,
            spa: None,
            message: format!(
                "start: {} scenario, {} SPAs ({}), {} Hz, {}; {} controller",
                self.scenario.name(),
                self.model.n_spas(),
                self.model.structure().name(),
                self.rate_hz,
                self.integration().describe(),
                self.law.spec().name()
            ),
        }
    }

    /// The event that closes the run.
    pub fn stop_event(&self) -> Event {
        Event {
            time_secs: self.end_secs(),
            kind: EventKind::Stop,
            spa: None,
            message: match &self.law {
                FeedbackLaw::Sdre(sdre) => format!(
                    "stop: {} samples; SDRE fell back to the LQR gain on {} of {} SPA-ticks",
                    self.sample_count(),
                    sdre.fallback_ticks(),
                    sdre.ticks()
                ),
                _ => format!("stop: {} samples", self.sample_count()),
            },
        }
    }

    /// An empty trajectory of this ring at this rate, to collect samples into.
    pub fn empty_trajectory(&self) -> Trajectory {
        let geometry = &self.model.params().geometry;
        Trajectory {
            lumen_radius_m: geometry.lumen_radius_m,
            spa_angles_rad: geometry.spa_angles_rad(),
            rate_hz: self.rate_hz,
            samples: Vec::new(),
            events: Vec::new(),
        }
    }

    /// The next sample, None after the last, or the error that stopped the run.
    ///
    /// # Errors
    /// [`Error::Diverged`] when the state stops being finite.
    pub fn next_step(&mut self) -> Option<Result<Step>> {
        if self.failed || self.next_index > self.intervals {
            return None;
        }
        let k = self.next_index;
        self.next_index += 1;
        let t_secs = k as f64 * self.interval_secs;
        let desired = self.desired(t_secs);
        let (gain, fallbacks) = self.law.gain(k, self.model, &self.x, &desired.x_d);
        let command =
            self.controller
                .command_with(gain, &self.x, &desired.x_d, &desired.feedforward_pa);
        let fallback_events = fallbacks.into_iter().map(|change| Event {
            time_secs: t_secs,
            kind: EventKind::Fallback,
            spa: Some(change.spa),
            message: change.message(),
        });
        let events = fallback_events
            .chain(self.clamp_events(t_secs, &command))
            .collect();
        let sample = self.sample(t_secs, desired, &command.applied_pa, command.clamped);
        if k < self.intervals {
            if let Err(error) = self.advance(&command.applied_pa, t_secs) {
                return Some(Err(error));
            }
        }
        Some(Ok(Step { sample, events }))
    }

    /// The reference at `t_secs` as a desired state and its feedforward.
    fn desired(&self, t_secs: f64) -> Desired {
        let model = self.model;
        let n = model.n_spas();
        let geometry = &model.params().geometry;
        let reference = self.scenario.reference(t_secs, n);
        let to_m = |values: &[f64]| {
            DVector::from_iterator(n, values.iter().map(|&o| geometry.displacement_m(o)))
        };
        let q_d = to_m(&reference.occlusion);
        let v_d = to_m(&reference.rate_per_sec);
        let a_d = to_m(&reference.acceleration_per_sec2);
        let feedforward_pa = model.inverse_dynamics_pa(&q_d, &v_d, &a_d);
        let mut x_d = DVector::<f64>::zeros(2 * n);
        x_d.rows_mut(0, n).copy_from(&q_d);
        x_d.rows_mut(n, n).copy_from(&v_d);
        Desired {
            reference_occlusion: reference.occlusion,
            q_d,
            x_d,
            feedforward_pa,
        }
    }

    /// The clamp and release events that `command` starts at `t_secs`.
    fn clamp_events(&mut self, t_secs: f64, command: &Command) -> Vec<Event> {
        self.clamps
            .observe(command)
            .into_iter()
            .map(|change| Event {
                time_secs: t_secs,
                kind: if change.clamped {
                    EventKind::Clamp
                } else {
                    EventKind::ClampRelease
                },
                spa: Some(change.spa),
                message: change.message(),
            })
            .collect()
    }

    /// The sample at `t_secs`: the reference, the command (`applied_pa`,
    /// `clamped`) and the state.
    fn sample(
        &self,
        t_secs: f64,
        desired: Desired,
        applied_pa: &DVector<f64>,
        clamped: Vec<bool>,
    ) -> Sample {
        let n = self.model.n_spas();
        let geometry = &self.model.params().geometry;
        Sample {
            time_secs: t_secs,
            reference_displacement_m: desired.q_d.iter().copied().collect(),
            reference_occlusion: desired.reference_occlusion,
            pressure_pa: applied_pa.iter().copied().collect(),
            clamped,
            displacement_m: self.x.rows(0, n).iter().copied().collect(),
            velocity_m_per_s: self.x.rows(n, n).iter().copied().collect(),
            occlusion: self
                .x
                .rows(0, n)
                .iter()
                .map(|&q| geometry.occlusion(q))
                .collect(),
        }
    }

    /// Advances the plant from `t_secs` by one interval under `held_pa`.
    ///
    /// # Errors
    /// [`Error::Diverged`] when the state stops being finite (and the run
    /// stops).
    fn advance(&mut self, held_pa: &DVector<f64>, t_secs: f64) -> Result<()> {
        let model = self.model;
        match &self.stepper {
            Stepper::Exact(plant) => plant.step(&mut self.x, held_pa),
            Stepper::Rk4(plan) => {
                // The command is held between samples, so the plant is
                // autonomous there: the sub-steps need no clock.
                for _ in 0..plan.substeps {
                    self.x = integrate::rk4_step(
                        |_, state| model.derivative(state, held_pa),
                        0.0,
                        &self.x,
                        plan.step_secs,
                    );
                }
            }
        }
        if self.x.iter().any(|v| !v.is_finite()) {
            self.failed = true;
            return Err(Error::Diverged {
                time_secs: t_secs + self.interval_secs,
            });
        }
        Ok(())
    }
}

/// The desired state of one sample.
struct Desired {
    /// The reference's occlusion per SPA.
    reference_occlusion: Vec<f64>,
    /// Desired displacement (m).
    q_d: DVector<f64>,
    /// Desired state: displacement (m), then velocity (m/s).
    x_d: DVector<f64>,
    /// The pressure that holds the reference without error (Pa).
    feedforward_pa: DVector<f64>,
}

/// The exact linear plant at `interval_secs` (of the linear model when `model`
/// is calibrated) and the spectral radius of its sampled closed loop.
///
/// # Errors
/// [`Error::UnstableClosedLoop`] for a radius ≥ 1, and the discretisation's.
fn sampled_stability(
    model: &RingModel,
    design: &LqrDesign,
    interval_secs: f64,
    rate_hz: f64,
) -> Result<(ExactPlant, f64)> {
    // The sampled closed loop is checked on the exact linear plant either way.
    let linear_plant = if model.is_linear() {
        ExactPlant::new(model, interval_secs)?
    } else {
        let linear = RingModel::new(model.params().clone())?;
        ExactPlant::new(&linear, interval_secs)?
    };
    let sampled_spectral_radius = linear_plant.closed_loop_spectral_radius(design.gain())?;
    if sampled_spectral_radius >= 1.0 {
        return Err(Error::UnstableClosedLoop {
            spectral_abscissa: sampled_spectral_radius.ln() * rate_hz,
        });
    }
    Ok((linear_plant, sampled_spectral_radius))
}

/// How the plant is advanced: the chosen integrator (auto: exact for a linear
/// model, RK4 else), reusing `linear_plant` where it is the model's own.
///
/// # Errors
/// The exact path on a nonlinear model, an RK4 step past the stability limit,
/// or more RK4 work than [`MAX_RK4_WORK`].
fn stepper(
    model: &RingModel,
    options: &SimulationOptions,
    linear_plant: ExactPlant,
    interval_secs: f64,
    intervals: usize,
) -> Result<Stepper> {
    let integrator = match (options.integrator, model.is_linear()) {
        (Integrator::Auto, true) => Integrator::Exact,
        (Integrator::Auto, false) => Integrator::Rk4,
        (chosen, _) => chosen,
    };
    Ok(match integrator {
        Integrator::Exact | Integrator::Auto => Stepper::Exact(if model.is_linear() {
            linear_plant
        } else {
            ExactPlant::new(model, interval_secs)?
        }),
        Integrator::Rk4 => {
            let plan = integrate::plan_substeps(
                interval_secs,
                &model.stiffest_eigenvalues()?,
                options.max_step_secs,
            )?;
            let work = plan.substeps as f64 * intervals as f64 * model.n_spas() as f64;
            if work > MAX_RK4_WORK {
                return Err(Error::invalid(
                    "integrator",
                    work,
                    format!(
                        "RK4 sub-steps × samples × SPAs up to {MAX_RK4_WORK:e} ({} per sample here); use the exact integrator for the linear model, or fewer SPAs or samples",
                        plan.substeps
                    ),
                ));
            }
            Stepper::Rk4(plan)
        }
    })
}

/// The state at t = 0: at rest at the options' or the scenario's initial
/// occlusion, else where the lowest pressure holds the ring.
///
/// # Errors
/// The static map's, for the lowest pressure.
fn initial_state(
    model: &RingModel,
    scenario: &Scenario,
    options: &SimulationOptions,
) -> Result<DVector<f64>> {
    let n = model.n_spas();
    let geometry = &model.params().geometry;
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
    Ok(x)
}

/// Simulates `scenario` on `model` under the LQR `design`, collecting every sample.
///
/// # Errors
/// As [`Simulator::new`] and [`Simulator::next_step`].
pub fn simulate(
    model: &RingModel,
    design: &LqrDesign,
    scenario: &Scenario,
    options: &SimulationOptions,
) -> Result<Simulation> {
    collect(Simulator::new(model, design, scenario, options)?)
}

/// Runs `simulator` to the end, collecting every sample.
///
/// # Errors
/// As [`Simulator::next_step`].
pub fn collect(mut simulator: Simulator<'_>) -> Result<Simulation> {
    let mut trajectory = simulator.empty_trajectory();
    trajectory.samples.reserve_exact(simulator.sample_count());
    trajectory.events.push(simulator.start_event());
    while let Some(step) = simulator.next_step() {
        let step = step?;
        trajectory.samples.push(step.sample);
        trajectory.events.extend(step.events);
    }
    trajectory.events.push(simulator.stop_event());
    Ok(Simulation {
        trajectory,
        integration: simulator.integration(),
        sampled_spectral_radius: simulator.sampled_spectral_radius(),
    })
}

/// The open-loop response of the linear model to `pressure_pa[k]` held from
/// `times_secs[k]` to `times_secs[k + 1]` (exact zero-order hold, one
/// discretisation per distinct interval), from rest at
/// `initial_displacement_m`: the (displacement (m), velocity (m/s)) at every time.
///
/// # Errors
/// [`Error::DimensionMismatch`] for rows of the wrong length,
/// [`Error::InvalidParameter`] for times that do not increase or a nonlinear
/// model, [`Error::Diverged`] for a non-finite state.
pub fn open_loop(
    model: &RingModel,
    times_secs: &[f64],
    pressure_pa: &[Vec<f64>],
    initial_displacement_m: &[f64],
) -> Result<Vec<(Vec<f64>, Vec<f64>)>> {
    let n = model.n_spas();
    if pressure_pa.len() != times_secs.len() {
        return Err(Error::dimension(
            "pressure rows",
            times_secs.len(),
            pressure_pa.len(),
        ));
    }
    if initial_displacement_m.len() != n {
        return Err(Error::dimension(
            "initial displacement",
            n,
            initial_displacement_m.len(),
        ));
    }
    let mut x = DVector::<f64>::zeros(2 * n);
    x.rows_mut(0, n).copy_from_slice(initial_displacement_m);
    let mut states = Vec::with_capacity(times_secs.len());
    let mut plant: Option<ExactPlant> = None;
    for k in 0..times_secs.len() {
        states.push((
            x.rows(0, n).iter().copied().collect(),
            x.rows(n, n).iter().copied().collect(),
        ));
        if k + 1 == times_secs.len() {
            break;
        }
        let row = &pressure_pa[k];
        if row.len() != n {
            return Err(Error::dimension(format!("pressure row {k}"), n, row.len()));
        }
        let dt_secs = times_secs[k + 1] - times_secs[k];
        let reuse =
            matches!(&plant, Some(p) if (p.period_secs() - dt_secs).abs() <= 1e-12 * dt_secs);
        if !reuse {
            plant = Some(ExactPlant::new(model, dt_secs)?);
        }
        if let Some(plant) = &plant {
            plant.step(&mut x, &DVector::from_column_slice(row));
        }
        if x.iter().any(|v| !v.is_finite()) {
            return Err(Error::Diverged {
                time_secs: times_secs[k + 1],
            });
        }
    }
    Ok(states)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Gain;
    use crate::model::test_rings::ring;
    use crate::static_map::{PiecewiseMap, StaticMap};
    use nalgebra::DMatrix;

    fn run_for(rate_hz: f64, duration_secs: f64) -> SimulationOptions {
        SimulationOptions {
            rate_hz,
            duration_secs: Some(duration_secs),
            ..SimulationOptions::default()
        }
    }

    fn prepare<'a>(
        model: &'a RingModel,
        scenario: &'a Scenario,
        options: &SimulationOptions,
    ) -> Result<Simulator<'a>> {
        Simulator::new(model, &LqrDesign::new(model)?, scenario, options)
    }

    fn calibrated(n: usize) -> RingModel {
        let map = PiecewiseMap::new(vec![-80e3, 140e3], vec![0.1, 1.0]).unwrap();
        ring(n, 0.0, 0.0)
            .with_static_map(StaticMap::Calibrated { maps: vec![map; n] })
            .unwrap()
    }

    /// Each option outside its range is refused, naming it; the ends of each
    /// range are allowed.
    #[test]
    fn options_outside_their_ranges_are_refused_by_name() {
        let model = ring(3, 0.0, 0.0);
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let step = |max_step_secs| SimulationOptions {
            max_step_secs: Some(max_step_secs),
            integrator: Integrator::Rk4,
            ..run_for(20.0, 1.0)
        };
        let start = |initial: Vec<f64>| SimulationOptions {
            initial_occlusion: Some(initial),
            ..run_for(20.0, 1.0)
        };
        for (options, name) in [
            (run_for(0.0, 1.0), "`rate_hz`"),
            (run_for(-20.0, 1.0), "`rate_hz`"),
            (run_for(10_000.5, 1.0), "`rate_hz`"),
            (run_for(f64::NAN, 1.0), "`rate_hz`"),
            (run_for(20.0, 0.0), "`duration_secs`"),
            (run_for(20.0, -1.0), "`duration_secs`"),
            (run_for(20.0, f64::INFINITY), "`duration_secs`"),
            (step(0.0), "`max_step_secs`"),
            (step(-1e-4), "`max_step_secs`"),
            (step(f64::NAN), "`max_step_secs`"),
            (start(vec![0.5; 2]), "initial occlusion"),
            (start(vec![0.5, 0.5, 1.01]), "initial occlusion[2]"),
            (start(vec![-0.01, 0.5, 0.5]), "initial occlusion[0]"),
            (start(vec![0.5, f64::NAN, 0.5]), "initial occlusion[1]"),
        ] {
            let err = prepare(&model, &hold, &options)
                .err()
                .map(|e| e.to_string());
            let err = err.unwrap_or_else(|| panic!("{name}: {options:?} accepted"));
            assert!(err.contains(name), "{name}: {err}");
        }
        for options in [
            run_for(10_000.0, 0.01),
            start(vec![0.0, 1.0, 0.5]),
            step(1e-5),
        ] {
            assert!(prepare(&model, &hold, &options).is_ok(), "{options:?}");
        }
    }

    /// The sample limits hold exactly at their values, and a run needs one
    /// interval (half an interval rounds up to one).
    #[test]
    fn the_sample_count_is_checked_before_anything_is_allocated() {
        let rate_hz = 20.0;
        let most = (MAX_SAMPLES - 1) as f64 / rate_hz;
        assert_eq!(sample_intervals(most, rate_hz, 1).unwrap(), MAX_SAMPLES - 1);
        let err = sample_intervals(most + 1.0 / rate_hz, rate_hz, 1).unwrap_err();
        assert!(
            err.to_string()
                .contains(&format!("at most {MAX_SAMPLES} samples at 20 Hz")),
            "{err}"
        );
        let n = 8;
        let samples = MAX_SAMPLE_VALUES / n;
        let most = (samples - 1) as f64 / rate_hz;
        assert_eq!(sample_intervals(most, rate_hz, n).unwrap(), samples - 1);
        let err = sample_intervals(most + 1.0 / rate_hz, rate_hz, n).unwrap_err();
        assert!(
            err.to_string()
                .contains(&format!("({samples} samples of {n} SPAs at 20 Hz)")),
            "{err}"
        );
        assert_eq!(sample_intervals(0.5 / rate_hz, rate_hz, 1).unwrap(), 1);
        assert_eq!(sample_intervals(2.5, rate_hz, 3).unwrap(), 50);
        let err = sample_intervals(0.4 / rate_hz, rate_hz, 1).unwrap_err();
        assert!(
            err.to_string()
                .contains("at least one sample interval (0.05 s at 20 Hz)"),
            "{err}"
        );
    }

    #[test]
    fn set_points_outside_the_valve_range_are_refused_naming_the_spa() {
        let model = ring(3, 0.0, 0.0);
        let (low, high) = model.holdable_occlusion_range()[2];
        let high = high.min(1.0);
        let with_third = |o: f64| Scenario::Asymmetric {
            occlusions: vec![0.5, 0.5, o],
        };
        assert!(check_reachable(&model, &with_third(low)).is_ok());
        assert!(check_reachable(&model, &with_third(high)).is_ok());
        let mut outside = Vec::new();
        if low >= 0.01 {
            outside.push(low - 0.01);
        }
        if high <= 0.99 {
            outside.push(high + 0.01);
        }
        assert!(!outside.is_empty(), "the valves reach every occlusion");
        for o in outside {
            let err = check_reachable(&model, &with_third(o))
                .unwrap_err()
                .to_string();
            assert!(
                err.contains("SPA 2") && err.contains("outside the valve range"),
                "{o}: {err}"
            );
            assert!(prepare(&model, &with_third(o), &run_for(20.0, 1.0)).is_err());
        }
    }

    /// The valve limits are reachable with a slack of 1e-9 of the valve range
    /// for rounding, and no more, on either side.
    #[test]
    fn the_valve_limits_hold_with_a_billionth_of_the_range_to_spare() {
        let mut params = crate::params::RingParams::paper(3).unwrap();
        params.pressure_max_pa = 60e3;
        let model = RingModel::new(params).unwrap();
        let (low_pa, high_pa) = (model.params().pressure_min_pa, 60e3);
        let range_pa = high_pa - low_pa;
        // The occlusion every SPA holds at pressure p (the SPAs are identical).
        let held_at = |p_pa: f64| {
            let q = model
                .static_displacement_m(&DVector::from_element(3, p_pa))
                .unwrap();
            model.params().geometry.occlusion(q[0])
        };
        let hold = |p_pa: f64| {
            check_reachable(
                &model,
                &Scenario::Symmetric {
                    occlusion: held_at(p_pa),
                },
            )
        };
        assert!(
            held_at(high_pa) < 0.99,
            "the valve must not reach full occlusion"
        );
        for limit_pa in [low_pa, high_pa] {
            let outward = if limit_pa == low_pa { -1.0 } else { 1.0 };
            assert!(hold(limit_pa).is_ok());
            assert!(hold(limit_pa + outward * 0.5e-9 * range_pa).is_ok());
            let err = hold(limit_pa + outward * 1.5e-9 * range_pa).unwrap_err();
            assert!(err.to_string().contains("SPA 0"), "{err}");
        }
    }

    /// A finite-horizon law is causal: a run is the prefix of a longer run
    /// under the same horizon, to its last sample, even when the horizon
    /// outlasts both (the gains kept must cover every sample of the run).
    #[test]
    fn a_finite_horizon_run_is_the_prefix_of_a_longer_one() {
        let model = ring(3, 0.0, 0.0);
        let design = LqrDesign::new(&model).unwrap();
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let run = |spec: &ControllerSpec, secs: f64| {
            let simulator =
                Simulator::with_controller(&model, &design, spec, &hold, &run_for(20.0, secs))
                    .unwrap();
            collect(simulator).unwrap().trajectory.samples
        };
        let finite = ControllerSpec::FiniteHorizon {
            horizon_secs: 1.2,
            terminal_weight: 0.0,
        };
        let (short, long) = (run(&finite, 1.0), run(&finite, 2.0));
        assert_eq!(short.len(), 21);
        for (k, (a, b)) in short.iter().zip(&long).enumerate() {
            assert_eq!(a.pressure_pa, b.pressure_pa, "sample {k}");
        }
        // Near the end of the horizon the law is not the LQR one, so the
        // comparison above sees which gain each sample used.
        let lqr = run(&ControllerSpec::Lqr, 1.0);
        let differ = |k: usize| {
            short[k]
                .pressure_pa
                .iter()
                .zip(&lqr[k].pressure_pa)
                .any(|(a, b)| (a - b).abs() > 1.0)
        };
        assert!(differ(19) && differ(20));
    }

    /// An SDRE run's stop event counts the SPA-ticks it solved and those that
    /// fell back to the LQR gain.
    #[test]
    fn an_sdre_run_reports_its_fallbacks_when_it_stops() {
        let model = calibrated(3);
        let design = LqrDesign::new(&model).unwrap();
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let mut simulator = Simulator::with_controller(
            &model,
            &design,
            &ControllerSpec::Sdre,
            &hold,
            &run_for(20.0, 0.5),
        )
        .unwrap();
        while let Some(step) = simulator.next_step() {
            step.unwrap();
        }
        let FeedbackLaw::Sdre(sdre) = simulator.law() else {
            panic!("not an SDRE law");
        };
        assert_eq!(sdre.ticks(), 3 * 11);
        assert_eq!(
            simulator.stop_event().message,
            format!(
                "stop: 11 samples; SDRE fell back to the LQR gain on {} of 33 SPA-ticks",
                sdre.fallback_ticks()
            )
        );
        let lqr = prepare(&model, &hold, &run_for(20.0, 0.5)).unwrap();
        assert_eq!(lqr.stop_event().message, "stop: 11 samples");
    }

    #[test]
    fn the_integrator_follows_the_model() {
        let linear = ring(3, 0.0, 0.0);
        let nonlinear = calibrated(3);
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let integration = |model: &RingModel, integrator| {
            let options = SimulationOptions {
                integrator,
                ..run_for(20.0, 1.0)
            };
            prepare(model, &hold, &options).map(|s| s.integration())
        };
        let exact = Integration::Exact { exponentials: 1 };
        assert_eq!(integration(&linear, Integrator::Auto).unwrap(), exact);
        assert_eq!(integration(&linear, Integrator::Exact).unwrap(), exact);
        assert!(matches!(
            integration(&linear, Integrator::Rk4).unwrap(),
            Integration::Rk4(_)
        ));
        assert!(matches!(
            integration(&nonlinear, Integrator::Auto).unwrap(),
            Integration::Rk4(_)
        ));
        let err = integration(&nonlinear, Integrator::Exact)
            .unwrap_err()
            .to_string();
        assert!(err.contains("rk4"), "{err}");
        let names =
            [Integrator::Auto, Integrator::Exact, Integrator::Rk4].map(crate::choice::Choice::name);
        assert_eq!(names, ["auto", "exact", "rk4"]);
    }

    #[test]
    fn integrations_describe_themselves() {
        assert_eq!(
            Integration::Exact { exponentials: 1 }.describe(),
            "exact zero-order hold (1 matrix exponential)"
        );
        assert_eq!(
            Integration::Exact { exponentials: 3 }.describe(),
            "exact zero-order hold (3 matrix exponentials)"
        );
        let model = ring(2, 0.0, 0.0);
        let plan =
            integrate::plan_substeps(0.05, &model.stiffest_eigenvalues().unwrap(), None).unwrap();
        assert_eq!(
            Integration::Rk4(plan).describe(),
            format!(
                "RK4 step {:.3e} s ({} per sample)",
                plan.step_secs, plan.substeps
            )
        );
    }

    /// A gain too strong for a slow rate makes the sampled loop unstable:
    /// refused exactly when the spectral radius of $A_d - B_d K$ is at least one.
    #[test]
    fn a_sampled_loop_is_refused_exactly_when_it_is_unstable() {
        let model = ring(3, 0.0, 0.1);
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let mut design = LqrDesign::new(&model).unwrap();
        design.gain = Gain::PerSpa {
            blocks: vec![[3e7, 0.0]],
            index: vec![0; 3],
        };
        let (mut stable, mut unstable) = (0, 0);
        for rate_hz in [1000.0, 200.0, 20.0, 5.0, 1.0, 0.2] {
            let radius = ExactPlant::new(&model, 1.0 / rate_hz)
                .unwrap()
                .closed_loop_spectral_radius(&design.gain)
                .unwrap();
            match Simulator::new(&model, &design, &hold, &run_for(rate_hz, 20.0)) {
                Ok(simulator) => {
                    assert!(radius < 1.0, "{rate_hz} Hz: {radius}");
                    assert_eq!(simulator.sampled_spectral_radius(), radius);
                    stable += 1;
                }
                Err(Error::UnstableClosedLoop { spectral_abscissa }) => {
                    assert!(radius >= 1.0, "{rate_hz} Hz: {radius}");
                    let expected = radius.ln() * rate_hz;
                    assert!((spectral_abscissa - expected).abs() <= 1e-12 * expected.abs());
                    unstable += 1;
                }
                Err(e) => panic!("{rate_hz} Hz: {e}"),
            }
        }
        assert!(
            stable > 0 && unstable > 0,
            "{stable} stable, {unstable} unstable"
        );
    }

    #[test]
    fn an_rk4_run_beyond_the_work_limit_is_refused_before_it_starts() {
        let n = 2000;
        let model = ring(n, 0.0, 0.0);
        let hold = Scenario::Symmetric { occlusion: 0.5 };
        let rate_hz = 20.0;
        // A forced step of 1/1000 of the interval, so that the limit is met exactly.
        let max_step_secs = Some(1.0 / rate_hz / 999.5);
        let plan = integrate::plan_substeps(
            1.0 / rate_hz,
            &model.stiffest_eigenvalues().unwrap(),
            max_step_secs,
        )
        .unwrap();
        assert_eq!(plan.substeps, 1000);
        let most = (MAX_RK4_WORK / (plan.substeps * n) as f64).floor();
        assert_eq!(most * (plan.substeps * n) as f64, MAX_RK4_WORK);
        assert!((most + 2.0) * (n as f64) < MAX_SAMPLE_VALUES as f64);
        let rk4 = |intervals: f64| SimulationOptions {
            integrator: Integrator::Rk4,
            max_step_secs,
            ..run_for(rate_hz, intervals / rate_hz)
        };
        let simulator = prepare(&model, &hold, &rk4(most)).unwrap();
        assert_eq!(simulator.sample_count(), most as usize + 1);
        let err = prepare(&model, &hold, &rk4(most + 1.0))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains(&format!("({} per sample here)", plan.substeps)),
            "{err}"
        );
        // The exact path has no such limit.
        let exact = SimulationOptions {
            integrator: Integrator::Exact,
            ..rk4(most + 1.0)
        };
        assert!(prepare(&model, &hold, &exact).is_ok());
    }

    /// The dense ZOH of the whole ring, drift as an extra input.
    fn dense_hold(model: &RingModel, dt_secs: f64) -> (DMatrix<f64>, DMatrix<f64>) {
        let n = model.n_spas();
        let ss = model.state_space();
        let mut b = DMatrix::zeros(2 * n, n + 1);
        b.view_mut((0, 0), (2 * n, n)).copy_from(&ss.b);
        b.set_column(n, model.drift());
        integrate::zoh(&ss.a, &b, dt_secs).unwrap()
    }

    /// The largest difference between the step from `x` under the held `u`
    /// and `next`, relative to the state's scale over the run.
    fn step_error(
        hold: &(DMatrix<f64>, DMatrix<f64>),
        (q, v): (&[f64], &[f64]),
        u: &[f64],
        (next_q, next_v): (&[f64], &[f64]),
        (q_scale, v_scale): (f64, f64),
    ) -> f64 {
        let n = q.len();
        let x = DVector::from_iterator(2 * n, q.iter().chain(v).copied());
        let u = DVector::from_iterator(n + 1, u.iter().copied().chain([1.0]));
        let predicted = &hold.0 * x + &hold.1 * u;
        (0..n)
            .map(|i| {
                ((predicted[i] - next_q[i]).abs() / q_scale)
                    .max((predicted[n + i] - next_v[i]).abs() / v_scale)
            })
            .fold(0.0, f64::max)
    }

    /// Every recorded sample follows from the one before under the pressure
    /// that sample records, held for one period: the dense zero-order hold
    /// of the whole ring, computed here, is the independent reference. RK4
    /// agrees to its truncation error.
    #[test]
    fn each_sample_follows_from_the_last_under_the_held_pressure() {
        let rate_hz = 20.0;
        let wave = Scenario::Peristaltic {
            amplitude: 0.5,
            frequency_cpm: 20.0,
            cycles: 1.0,
            baseline: 0.2,
        };
        for (model, integrator, tolerance) in [
            (ring(4, 80.0, 0.1), Integrator::Exact, 1e-10),
            (ring(5, 200.0, 0.0), Integrator::Exact, 1e-10),
            (ring(3, 0.0, 0.1), Integrator::Exact, 1e-10),
            (ring(3, 0.0, 0.1), Integrator::Rk4, 1e-7),
        ] {
            let n = model.n_spas();
            let design = LqrDesign::new(&model).unwrap();
            let options = SimulationOptions {
                integrator,
                ..run_for(rate_hz, 3.0)
            };
            let run = simulate(&model, &design, &wave, &options).unwrap();
            let samples = &run.trajectory.samples;
            assert_eq!(samples.len(), 61);
            let scale = |f: fn(&Sample) -> &Vec<f64>| {
                samples
                    .iter()
                    .flat_map(|s| f(s).iter())
                    .fold(0.0, |m: f64, v| m.max(v.abs()))
            };
            let scales = (scale(|s| &s.displacement_m), scale(|s| &s.velocity_m_per_s));
            let hold = dense_hold(&model, 1.0 / rate_hz);
            let (low, high) = (
                model.params().pressure_min_pa,
                model.params().pressure_max_pa,
            );
            let geometry = &model.params().geometry;
            let mut worst = 0.0_f64;
            for (k, pair) in samples.windows(2).enumerate() {
                let (s, next) = (&pair[0], &pair[1]);
                assert!((s.time_secs - k as f64 / rate_hz).abs() < 1e-12);
                worst = worst.max(step_error(
                    &hold,
                    (&s.displacement_m, &s.velocity_m_per_s),
                    &s.pressure_pa,
                    (&next.displacement_m, &next.velocity_m_per_s),
                    scales,
                ));
            }
            assert!(worst < tolerance, "{integrator:?}, n = {n}: {worst:e}");
            for s in samples {
                for i in 0..n {
                    let p = s.pressure_pa[i];
                    assert!((low..=high).contains(&p), "{p}");
                    assert_eq!(s.clamped[i], p == low || p == high, "{p}");
                    let o = geometry.occlusion(s.displacement_m[i]);
                    assert!((s.occlusion[i] - o).abs() < 1e-15);
                    let r = geometry.displacement_m(s.reference_occlusion[i]);
                    assert!((s.reference_displacement_m[i] - r).abs() < 1e-15);
                }
            }
            // The run starts at rest where the wave starts.
            let start = wave.initial_occlusion(n).unwrap();
            for (q, o) in samples[0].displacement_m.iter().zip(start) {
                assert!((q - geometry.displacement_m(o)).abs() < 1e-15);
            }
            assert!(samples[0].velocity_m_per_s.iter().all(|&v| v == 0.0));
            assert_eq!(run.integration, {
                let s = prepare(&model, &wave, &options).unwrap();
                s.integration()
            });
        }
    }

    #[test]
    fn a_run_opens_and_closes_with_its_events() {
        let model = ring(4, 80.0, 0.1);
        let hold = Scenario::Symmetric { occlusion: 0.6 };
        let options = SimulationOptions {
            initial_occlusion: Some(vec![0.2, 0.3, 0.4, 0.5]),
            ..run_for(25.0, 10.0)
        };
        let simulator = prepare(&model, &hold, &options).unwrap();
        assert_eq!(simulator.sample_count(), 251);
        assert_eq!(simulator.rate_hz(), 25.0);
        assert!((simulator.end_secs() - 10.0).abs() < 1e-12);
        let start = simulator.start_event();
        assert_eq!((start.kind, start.time_secs), (EventKind::Start, 0.0));
        for part in [
            hold.name(),
            "4 SPAs",
            "25 Hz",
            &simulator.integration().describe(),
            simulator.law().spec().name(),
        ] {
            assert!(start.message.contains(part), "{part}: {}", start.message);
        }
        let stop = simulator.stop_event();
        assert_eq!(stop.kind, EventKind::Stop);
        assert_eq!(stop.time_secs, simulator.end_secs());
        assert_eq!(stop.message, "stop: 251 samples");
        let run = collect(simulator).unwrap();
        let t = &run.trajectory;
        assert_eq!(t.samples.len(), 251);
        assert_eq!(t.rate_hz, 25.0);
        assert_eq!(t.events.first(), Some(&start));
        assert_eq!(t.events.last(), Some(&stop));
        let first = &t.samples[0].occlusion;
        for (o, want) in first.iter().zip([0.2, 0.3, 0.4, 0.5]) {
            assert!((o - want).abs() < 1e-12, "{first:?}");
        }
        // The loop holds the set-point by the end.
        let last = &t.samples[250].occlusion;
        assert!(last.iter().all(|o| (o - 0.6).abs() < 1e-3), "{last:?}");
        // Without a starting occlusion a hold starts at rest, retracted at
        // the lowest valve pressure.
        let rest = model
            .static_displacement_m(&DVector::from_element(4, model.params().pressure_min_pa))
            .unwrap();
        let mut from_rest = prepare(&model, &hold, &run_for(25.0, 1.0)).unwrap();
        let first = from_rest.next_step().unwrap().unwrap().sample;
        assert_eq!(first.displacement_m, rest.as_slice());
        let mut rest_of_run = 0;
        while let Some(step) = from_rest.next_step() {
            step.unwrap();
            rest_of_run += 1;
        }
        assert_eq!(rest_of_run, 25);
        assert!(from_rest.next_step().is_none());
    }

    /// Uneven intervals, an interval that comes back after another, against
    /// the dense hold of each.
    #[test]
    fn open_loop_follows_the_dense_hold_over_uneven_intervals() {
        let model = ring(4, 80.0, 0.1);
        let times_secs = [0.0, 0.05, 0.1, 0.2, 0.25, 0.55, 0.6];
        let pressure_pa: Vec<Vec<f64>> = (0..times_secs.len())
            .map(|k| (0..4).map(|i| 2e4 * ((k + 2 * i) as f64).sin()).collect())
            .collect();
        let start_m = [0.010, 0.011, 0.012, 0.013];
        let states = open_loop(&model, &times_secs, &pressure_pa, &start_m).unwrap();
        assert_eq!(states.len(), times_secs.len());
        assert_eq!(states[0], (start_m.to_vec(), vec![0.0; 4]));
        let q_scale = states
            .iter()
            .flat_map(|s| &s.0)
            .fold(0.0, |m: f64, v| m.max(v.abs()));
        let v_scale = states
            .iter()
            .flat_map(|s| &s.1)
            .fold(0.0, |m: f64, v| m.max(v.abs()));
        for k in 0..times_secs.len() - 1 {
            let hold = dense_hold(&model, times_secs[k + 1] - times_secs[k]);
            let error = step_error(
                &hold,
                (&states[k].0, &states[k].1),
                &pressure_pa[k],
                (&states[k + 1].0, &states[k + 1].1),
                (q_scale, v_scale),
            );
            assert!(error < 1e-10, "interval {k}: {error:e}");
        }
    }

    #[test]
    fn open_loop_refuses_bad_rows_and_times() {
        let model = ring(2, 0.0, 0.0);
        let rows = vec![vec![0.0; 2]; 3];
        let times = [0.0, 0.1, 0.2];
        let start = [0.01; 2];
        let refusal = |times: &[f64], rows: &[Vec<f64>], start: &[f64]| {
            open_loop(&model, times, rows, start)
                .unwrap_err()
                .to_string()
        };
        assert!(refusal(&times[..2], &rows, &start).contains("pressure rows"));
        assert!(refusal(&times, &rows, &start[..1]).contains("initial displacement"));
        let mut short = rows.clone();
        short[1].pop();
        assert!(refusal(&times, &short, &start).contains("pressure row 1"));
        assert!(refusal(&[0.0, 0.1, 0.1], &rows, &start).contains("period_secs"));
        let mut bad = rows.clone();
        bad[1][0] = f64::NAN;
        let err = open_loop(&model, &times, &bad, &start).unwrap_err();
        assert!(
            matches!(err, Error::Diverged { time_secs } if time_secs == 0.2),
            "{err}"
        );
        // The last row's pressures are never applied: its length is not checked.
        let mut last = rows.clone();
        last[2].clear();
        assert_eq!(open_loop(&model, &times, &last, &start).unwrap().len(), 3);
    }
}
