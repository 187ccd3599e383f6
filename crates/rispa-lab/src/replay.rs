//! Replaying a trajectory on a rig, open or closed loop, repeated, recorded.
//!
//! **Input** ([`ReplayPlan`]): a trajectory file's `/rispa/command` pressures
//! at their rate, its `/rispa/reference`, and its first `/rispa/state` (where
//! the trajectory assumes the ring starts).
//!
//! **Checks before any valve moves** ([`replay`]): the SPA count against the
//! rig's channels, every command against the valve range, the calibration
//! against the rig's identity, `--speed max` against a real rig, and the
//! options; then the output file is created. Each failure is one
//! [`Error`] line and leaves no file.
//!
//! **Each repeat**: vent and rest (`rest_secs`, the ring relaxes), hold the
//! pressure that puts it where the trajectory starts (`settle_secs`), then
//! run the trajectory tick by tick: read the rig, estimate the occlusion from
//! the counts (calibrated, or the nominal sensor law with a warning), then
//! command — the recorded pressure (open loop, as the paper did) or the
//! [`ClosedLoop`] law on the estimates. Every tick is recorded:
//! `/rispa/reference` and `/rispa/command` as sent, `/rispa/sensors` as
//! measured (counts, calibrated occlusion, valve feedback, `valid`), and on a
//! simulated rig `/rispa/truth`; every message carries `repeat`.
//!
//! **Faults** are watched on every tick from the settle phase on: a sensor
//! that stops answering is logged (closed loop: its SPA falls back to
//! feed-forward until it answers again); a valve whose feedback disagrees
//! with the pressure its set-points should give (a first-order valve model)
//! by more than the tolerance for several ticks in a row — a stuck valve or a
//! leak — is a fault: logged, vented, and the replay stops.
//!
//! **The end of each repeat** ([`crate::release`]): after the trajectory
//! the last set-points are held and then driven to 0 kPa through the
//! valves, still watched, so a stuck valve or a leak in the last ticks is
//! caught (in the last repeat too) before a vent's dump path hides it.
//!
//! **Every exit** vents the rig and says so in `/rispa/log`, then reads the
//! feedback until every channel is down (a channel that is not ends the run
//! with [`Error::VentFailed`]), and finishes the file with everything
//! recorded so far, the release and the vent check included (phase
//! `release`): the normal end, a stop request (a signal), a fault, a rig
//! error, and a panic (caught, recorded, re-raised).

use std::collections::BTreeMap;
use std::panic::{catch_unwind, resume_unwind, AssertUnwindSafe};
use std::path::{Path, PathBuf};

use rispa_core::controller::{ControllerSpec, FallbackChange};
use rispa_core::model::RingModel;
use rispa_core::params::RingParams;
use rispa_core::trajectory::EventKind;
use rispa_core::units::{kpa_to_pa, m_to_mm, pa_to_kpa, secs_to_nanos};
use rispa_mcap::provenance::{json_text, Attachment, Invocation, Provenance};
use rispa_mcap::{Command, LogLevel, Phase, Recording, Reference, Sensors, SharedTee, StateTopic};
use serde::{Deserialize, Serialize};

use rispa_analysis::analysis::AnalysisOptions;
use rispa_analysis::calibration::Calibration;
use rispa_analysis::final_error::FinalErrors;
use rispa_core::closed_loop::{ClosedLoop, ClosedLoopDesign, ClosedLoopSettings};
use rispa_core::identity::RigIdentity;
use rispa_hw::pacing::{signal_name, JitterStats, LoopClock, OverrunPolicy, Pacing, StopRequest};
use rispa_hw::safety::{SafeRig, VentReason};
use rispa_hw::traits::{Rig, RigReading, ValveDynamics};

use crate::error::{Error, Result};
use crate::faults::{
    valve_fault_message, ConsistencyMonitor, ConsistencySettings, Contradiction, ValveMonitor,
};
pub use crate::faults::{FaultRecord, FaultSettings};
use crate::record::{jitter_message, listen, truth_state, Recorder, SafetyQueue};
use crate::release::{read_for_check, vent_failed, ReleaseTicks, VentCheck, VentWatch};

/// What a trajectory file asks a rig to do.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayPlan {
    /// The file it came from (for the metadata).
    pub source: String,
    /// Number of SPAs.
    pub n_spas: usize,
    /// Command rate (Hz).
    pub rate_hz: f64,
    /// Pressure per tick and SPA (Pa).
    pub pressure_pa: Vec<Vec<f64>>,
    /// Reference occlusion per tick and SPA; empty if the file has none.
    pub reference_occlusion: Vec<Vec<f64>>,
    /// Where the trajectory assumes the ring starts (occlusion per SPA), if it says.
    pub initial_occlusion: Option<Vec<f64>>,
    /// The model the trajectory was generated with.
    pub params: RingParams,
    /// The file's `rispa` metadata (kept in the recording as `source_*`).
    pub source_metadata: BTreeMap<String, String>,
    /// The file's attachments, (name, media type, bytes).
    pub attachments: Vec<(String, String, Vec<u8>)>,
}

impl ReplayPlan {
    /// Reads a trajectory file.
    ///
    /// # Errors
    /// The reader's error for a missing, truncated or foreign file, and those of [`ReplayPlan::from_recording`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self> {
        let recording = rispa_mcap::read(path.as_ref())?;
        Self::from_recording(&recording)
    }

    /// The plan of a recording read with [`rispa_mcap::read`].
    ///
    /// # Errors
    /// [`Error::Trajectory`] for a file with no commands, a rig recording
    /// (its messages carry `repeat`), commands not evenly spaced in time, or
    /// a reference that does not pair up with the commands.
    pub fn from_recording(recording: &Recording) -> Result<Self> {
        let source = recording.path.display().to_string();
        let rate_hz = command_rate_hz(recording, &source)?;
        let n_spas = recording.n_spas.unwrap_or(0);
        let reference_occlusion = reference_rows(recording, &source)?;
        let metadata = recording
            .metadata
            .get(rispa_mcap::RISPA_METADATA)
            .cloned()
            .unwrap_or_default();
        let params = source_params(&metadata, n_spas)?;
        Ok(Self {
            source,
            n_spas,
            rate_hz,
            pressure_pa: recording
                .command
                .iter()
                .map(|m| m.data.pressure_kpa.iter().map(|&p| kpa_to_pa(p)).collect())
                .collect(),
            reference_occlusion,
            initial_occlusion: recording.state.first().map(|m| m.data.occlusion.clone()),
            params,
            source_metadata: metadata,
            attachments: recording
                .attachments
                .iter()
                .map(|a| (a.name.clone(), a.media_type.clone(), a.data.clone()))
                .collect(),
        })
    }

    /// Duration of one pass (s).
    pub fn duration_secs(&self) -> f64 {
        self.pressure_pa.len().saturating_sub(1) as f64 / self.rate_hz
    }
}

/// The error of trajectory `source`: `why` it cannot be replayed.
fn bad_trajectory(source: &str, why: String) -> Error {
    Error::Trajectory(format!("trajectory {source}: {why}"))
}

/// The command rate (Hz) of trajectory `recording` (named `source`).
///
/// # Errors
/// [`Error::Trajectory`] for fewer than 2 commands, a rig recording, commands
/// not evenly spaced in time, or a rate outside 0.1…1000 Hz.
fn command_rate_hz(recording: &Recording, source: &str) -> Result<f64> {
    let bad = |why: String| bad_trajectory(source, why);
    if recording.command.len() < 2 {
        return Err(bad(format!(
            "{} /rispa/command messages; a trajectory needs at least 2",
            recording.command.len()
        )));
    }
    if !recording.repeats().is_empty() {
        return Err(bad(
            "it is a rig recording (its messages carry `repeat`); replay a trajectory made by rispa generate".into(),
        ));
    }
    let times = recording.times_secs(&recording.command);
    let dt: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
    let mean_dt = (times[times.len() - 1] - times[0]) / dt.len() as f64;
    if !(mean_dt > 0.0)
        || dt
            .iter()
            .any(|d| (d - mean_dt).abs() > 0.01 * mean_dt + 1e-6)
    {
        return Err(bad(format!(
            "its commands are not evenly spaced in time (mean interval {mean_dt:.6} s); replay needs a fixed rate"
        )));
    }
    let rate_hz = 1.0 / mean_dt;
    if !(0.1..=1000.0).contains(&rate_hz) {
        return Err(bad(format!(
            "command rate {rate_hz:.3} Hz; allowed 0.1 … 1000 Hz"
        )));
    }
    Ok(rate_hz)
}

/// The reference occlusion per command of `recording` (named `source`);
/// empty if it has none.
///
/// # Errors
/// [`Error::Trajectory`] for a reference that does not pair up with the commands.
fn reference_rows(recording: &Recording, source: &str) -> Result<Vec<Vec<f64>>> {
    if recording.reference.is_empty() {
        Ok(Vec::new())
    } else if recording.reference.len() == recording.command.len() {
        Ok(recording
            .reference
            .iter()
            .map(|m| m.data.occlusion.clone())
            .collect())
    } else {
        Err(bad_trajectory(
            source,
            format!(
                "{} reference messages for {} commands; they must pair up",
                recording.reference.len(),
                recording.command.len()
            ),
        ))
    }
}

/// The model a trajectory of `n_spas` SPAs was generated with: its metadata's
/// `model_parameters` where they are valid for it, else the paper's ring.
///
/// # Errors
/// [`RingParams::paper`]'s.
fn source_params(metadata: &BTreeMap<String, String>, n_spas: usize) -> Result<RingParams> {
    let params = metadata
        .get("model_parameters")
        .and_then(|text| serde_json::from_str::<RingParams>(text).ok())
        .filter(|p| p.n_spas() == n_spas && p.validate().is_ok());
    Ok(match params {
        Some(p) => p,
        None => RingParams::paper(n_spas.max(1))?,
    })
}

/// Open loop (the recorded pressures) or closed loop (online LQR on the sensors).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum ControlMode {
    /// Send the trajectory's pressures as they are, as the paper did.
    OpenLoop,
    /// Track the trajectory's reference from the sensor estimates; needs a calibration.
    ClosedLoop(ClosedLoopSettings),
}

impl ControlMode {
    /// The mode a front end's flags describe: closed loop or not, and the
    /// controller if one was named.
    ///
    /// # Errors
    /// [`Error::Options`] for a controller without the closed loop.
    pub fn from_flags(closed_loop: bool, controller: Option<ControllerSpec>) -> Result<Self> {
        match (closed_loop, controller) {
            (false, None) => Ok(ControlMode::OpenLoop),
            (false, Some(spec)) => Err(Error::Options(format!(
                "controller {} applies to the closed loop only (`closed_loop`): an open-loop replay sends the trajectory's pressures, so choose its controller in rispa generate",
                spec.name()
            ))),
            (true, spec) => Ok(ControlMode::ClosedLoop(ClosedLoopSettings {
                controller: spec.unwrap_or_default(),
                ..ClosedLoopSettings::default()
            })),
        }
    }
}

/// The repeats a replay may make.
pub const REPEATS_RANGE: std::ops::RangeInclusive<u32> = 1..=10_000;

/// The refusal of `repeats` outside [`REPEATS_RANGE`] (any integer a front end was given).
pub fn repeats_refused(repeats: impl std::fmt::Display) -> Error {
    Error::Options(format!(
        "`repeats` = {repeats} is not allowed: give {} … {}",
        REPEATS_RANGE.start(),
        REPEATS_RANGE.end()
    ))
}

/// How a replay passes through its trajectory: what a user chooses (the
/// CLI's flags, Python's keywords and the ops request all carry this one
/// struct, so a new choice of the replay is a field here).
#[derive(Debug, Clone, PartialEq)]
pub struct Passes {
    /// Passes through the trajectory (each from the same start state).
    pub repeats: u32,
    /// Open or closed loop.
    pub control: ControlMode,
    /// Vented rest before each repeat (s).
    pub rest_secs: f64,
    /// Hold at the start pressure before each repeat (s).
    pub settle_secs: f64,
}

impl Default for Passes {
    /// One open-loop pass, 2 s rest, 3 s settle.
    fn default() -> Self {
        Self {
            repeats: rispa_core::defaults::REPEATS,
            control: ControlMode::OpenLoop,
            rest_secs: rispa_core::defaults::REST_SECS,
            settle_secs: rispa_core::defaults::SETTLE_SECS,
        }
    }
}

/// How to replay.
#[derive(Debug, Clone, PartialEq)]
pub struct ReplayOptions {
    /// The passes through the trajectory: repeats, control, rest and settle.
    pub passes: Passes,
    /// Real time, or as fast as possible (simulated rigs only).
    pub pacing: Pacing,
    /// What a late tick does (real time only).
    pub overrun: OverrunPolicy,
    /// Where every message recorded also goes as it is written (a live view).
    pub live: Option<SharedTee>,
    /// Fault detection.
    pub faults: FaultSettings,
    /// Closed loop: when sensors, valve feedback and the calibrated maps contradict each other.
    pub consistency: ConsistencySettings,
    /// Who asked (goes into the recording's provenance).
    pub invocation: Invocation,
    /// Extra provenance keys (the rig's kind and seed, the calibration file).
    pub details: BTreeMap<String, String>,
}

impl Default for ReplayOptions {
    /// One open-loop pass in real time, 2 s rest, 3 s settle.
    fn default() -> Self {
        Self {
            passes: Passes::default(),
            pacing: Pacing::RealTime,
            overrun: OverrunPolicy::Skip,
            live: None,
            faults: FaultSettings::default(),
            consistency: ConsistencySettings::default(),
            invocation: Invocation::library(),
            details: BTreeMap::new(),
        }
    }
}

/// How a replay ended.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayStatus {
    /// Every repeat ran to the end.
    Completed,
    /// A stop was requested (the signal number).
    Interrupted {
        /// The signal, e.g. [`rispa_hw::pacing::SIGINT`].
        signal: i32,
    },
    /// A valve fault stopped it.
    Faulted(FaultRecord),
}

/// What a replay did.
#[derive(Debug, Clone)]
pub struct ReplayReport {
    /// The recording.
    pub path: PathBuf,
    /// How it ended.
    pub status: ReplayStatus,
    /// Repeats run to the end.
    pub repeats_completed: u32,
    /// Trajectory ticks recorded (all repeats).
    pub ticks: u64,
    /// Loop timing (real time only).
    pub jitter: JitterStats,
    /// Every fault or dropout logged.
    pub faults: Vec<FaultRecord>,
    /// Ticks with at least one clamped command (closed loop).
    pub clamped_ticks: u64,
    /// Median |final error| over SPAs of a completed run, as the analysis of
    /// its recording gives it; None for a run that did not complete or has no
    /// reference. Accumulated as the run is recorded ([`FinalErrors`]).
    pub median_abs_error: Option<f64>,
    /// The check after the vent (a failed one ends the replay with
    /// [`Error::VentFailed`] instead of this report).
    pub vent: VentCheck,
}

/// Progress of a replay, for a progress bar.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayProgress {
    /// Ticks done, all phases and repeats.
    pub done: u64,
    /// Ticks in total.
    pub total: u64,
    /// The current repeat (0-based).
    pub repeat: u32,
}

/// Counts → occlusion: the calibration, or the nominal sensor law.
enum Estimator<'a> {
    Calibrated(&'a Calibration),
    Nominal { lumen_radius_m: f64 },
}

impl Estimator<'_> {
    fn occlusion(&self, channel: usize, counts: u32) -> f64 {
        match self {
            Self::Calibrated(c) => c.occlusion(channel, f64::from(counts)),
            Self::Nominal { lumen_radius_m } => {
                rispa_hw::mock::nominal_occlusion(f64::from(counts), *lumen_radius_m)
            }
        }
    }
}

/// Checks everything that can be checked before a valve moves.
fn validate<R: Rig>(
    rig: &SafeRig<R>,
    plan: &ReplayPlan,
    calibration: Option<&Calibration>,
    options: &ReplayOptions,
) -> Result<()> {
    let identity = rig.identity();
    if plan.n_spas != identity.n_channels {
        return Err(Error::Trajectory(format!(
            "trajectory {} has {} SPAs but the {identity}; generate it with `spas` = {}",
            plan.source, plan.n_spas, identity.n_channels
        )));
    }
    let limits = rig.limits();
    for (k, row) in plan.pressure_pa.iter().enumerate() {
        for (i, &p) in row.iter().enumerate() {
            if !limits.contains(p) {
                return Err(Error::Trajectory(format!(
                    "trajectory {}: command {k} (t = {:.2} s) asks SPA {i} for {:.1} kPa, outside the valve range {:.0} … {:.0} kPa of the rig; nothing was sent",
                    plan.source,
                    k as f64 / plan.rate_hz,
                    pa_to_kpa(p),
                    pa_to_kpa(limits.min_pa()),
                    pa_to_kpa(limits.max_pa())
                )));
            }
        }
    }
    options.pacing.check_rig(rig.simulated())?;
    if let Some(calibration) = calibration {
        calibration.check_rig(&identity)?;
    }
    if !REPEATS_RANGE.contains(&options.passes.repeats) {
        return Err(repeats_refused(options.passes.repeats));
    }
    for (name, value) in [
        ("rest_secs", options.passes.rest_secs),
        ("settle_secs", options.passes.settle_secs),
    ] {
        if !(value.is_finite() && (0.0..=3600.0).contains(&value)) {
            return Err(Error::Options(format!(
                "{name} = {value} is not allowed: give 0 … 3600 s"
            )));
        }
    }
    options.faults.valve_model(rig.valve_dynamics())?;
    if let ControlMode::ClosedLoop(_) = &options.passes.control {
        if calibration.is_none() {
            return Err(Error::Options("closed loop needs a calibration of this rig (`calibration` = cal.json from rispa calibrate): the sensors' counts must be turned into occlusion".into()));
        }
        if plan.reference_occlusion.is_empty() {
            return Err(Error::Trajectory(format!(
                "trajectory {} has no /rispa/reference to track in closed loop",
                plan.source
            )));
        }
    }
    Ok(())
}

/// Everything a replay works out before the first valve moves.
struct Prepared<'a> {
    plan: &'a ReplayPlan,
    options: &'a ReplayOptions,
    calibration: Option<&'a Calibration>,
    controller: Option<ClosedLoop>,
    estimator: Estimator<'a>,
    /// The pressure that puts the ring where the trajectory starts (Pa).
    start_pa: Vec<f64>,
    /// The pressure that holds each tick's reference (Pa, clamped to the
    /// valve range): the closed loop's feed-forward.
    hold_pa: Vec<Vec<f64>>,
    /// Each tick's reference rate (m/s), for the closed loop's feed-forward.
    reference_rate_m_per_s: Vec<Vec<f64>>,
    rest_ticks: u64,
    settle_ticks: u64,
    /// The model with the calibrated maps (when given): hold pressures and
    /// the closed loop's consistency check.
    model: RingModel,
    /// The valve model of the fault monitor (the rig's, or the options').
    valve: ValveDynamics,
}

/// Validates, designs the closed loop, and works out the start and hold
/// pressures from the model (with the calibrated maps, when given).
fn prepare<'a, R: Rig>(
    rig: &SafeRig<R>,
    plan: &'a ReplayPlan,
    calibration: Option<&'a Calibration>,
    options: &'a ReplayOptions,
) -> Result<Prepared<'a>> {
    validate(rig, plan, calibration, options)?;
    let n = plan.n_spas;
    let period_secs = 1.0 / plan.rate_hz;
    let r0 = plan.params.geometry.lumen_radius_m;
    let limits = rig.limits();
    let controller = match &options.passes.control {
        ControlMode::OpenLoop => None,
        ControlMode::ClosedLoop(settings) => {
            let design = ClosedLoopDesign::new(&plan.params, period_secs, settings)?;
            Some(design)
        }
    };
    let mut model = RingModel::new(plan.params.clone())?;
    if let Some(c) = calibration {
        model = model.with_static_map(c.static_map()?)?;
    }
    let controller = match controller {
        Some(design) => Some(ClosedLoop::new(
            design,
            &model,
            limits.min_pa(),
            limits.max_pa(),
        )?),
        None => None,
    };
    let hold = |occlusion: &[f64]| -> Vec<f64> {
        let q = nalgebra::DVector::from_iterator(n, occlusion.iter().map(|o| o * r0));
        model
            .hold_pressure_pa(&q)
            .iter()
            .map(|p| p.clamp(limits.min_pa(), limits.max_pa()))
            .collect()
    };
    let start_pa = match &plan.initial_occlusion {
        Some(occlusion) => hold(occlusion),
        None => vec![0.0; n],
    };
    let (hold_pa, reference_rate_m_per_s) = if controller.is_some() {
        let references = &plan.reference_occlusion;
        let rates = (0..references.len())
            .map(|k| {
                let next = references.get(k + 1).unwrap_or(&references[k]);
                (0..n)
                    .map(|i| (next[i] - references[k][i]) * plan.rate_hz * r0)
                    .collect()
            })
            .collect();
        (references.iter().map(|r| hold(r)).collect(), rates)
    } else {
        (Vec::new(), Vec::new())
    };
    let estimator = match calibration {
        Some(c) => Estimator::Calibrated(c),
        None => Estimator::Nominal { lumen_radius_m: r0 },
    };
    Ok(Prepared {
        plan,
        options,
        calibration,
        controller,
        estimator,
        start_pa,
        hold_pa,
        reference_rate_m_per_s,
        rest_ticks: (options.passes.rest_secs * plan.rate_hz).round() as u64,
        settle_ticks: (options.passes.settle_secs * plan.rate_hz).round() as u64,
        model,
        valve: options.faults.valve_model(rig.valve_dynamics())?,
    })
}

impl Prepared<'_> {
    /// Ticks in all, every phase of every repeat.
    fn total_ticks(&self) -> u64 {
        u64::from(self.options.passes.repeats)
            * (self.rest_ticks + self.settle_ticks + self.plan.pressure_pa.len() as u64)
    }

    /// The recording's provenance.
    fn provenance(&self, identity: &RigIdentity) -> Result<Provenance> {
        let plan = self.plan;
        let options = self.options;
        let mut provenance = Provenance::new("replay", options.invocation.clone(), plan.n_spas);
        provenance.parameters = Some(plan.params.clone());
        provenance.rate_hz = Some(plan.rate_hz);
        provenance.details = options.details.clone();
        provenance.detail_json("rig", identity)?;
        provenance.detail("repeats", options.passes.repeats);
        provenance.detail("ticks_per_repeat", plan.pressure_pa.len());
        provenance.detail_json("pacing", &options.pacing)?;
        provenance.detail("rest_secs", options.passes.rest_secs);
        provenance.detail("settle_secs", options.passes.settle_secs);
        provenance.detail("source_trajectory", &plan.source);
        provenance.detail_json("control", &options.passes.control)?;
        if let Some(c) = &self.controller {
            provenance.detail_json("closed_loop_design", c.design())?;
        }
        let faults = FaultSettings {
            valve: Some(self.valve),
            ..options.faults.clone()
        };
        provenance.detail_json("fault_detection", &faults)?;
        provenance.detail(
            "occlusion_source",
            match self.calibration {
                Some(_) => "/rispa/sensors occlusion: counts through the attached calibration (calibration.json)",
                None => "/rispa/sensors occlusion: the nominal sensor law, UNCALIBRATED (give --calibration)",
            },
        );
        for (key, value) in &plan.source_metadata {
            if matches!(key.as_str(), "scenario" | "seed" | "controller") {
                provenance.detail(&format!("source_{key}"), value);
            }
        }
        Ok(provenance)
    }

    /// The line that opens the recording's log.
    fn start_message(&self, identity: &RigIdentity) -> String {
        let mode = match &self.options.passes.control {
            ControlMode::ClosedLoop(settings) => match settings.controller {
                ControllerSpec::Lqr => "closed loop (LQR with integral action on the sensor estimates, Kalman observer)".to_string(),
                ControllerSpec::FiniteHorizon { horizon_secs, terminal_weight } => format!(
                    "closed loop (finite-horizon LQR over {horizon_secs} s from each repeat's start, terminal weight {terminal_weight}, then the LQR; integral action, Kalman observer)"
                ),
                ControllerSpec::Sdre => "closed loop (SDRE on the calibrated map, a DARE per SPA and tick, the LQR gain as the logged fallback; integral action, Kalman observer)".to_string(),
            },
            ControlMode::OpenLoop => "open loop (the trajectory's pressures)".to_string(),
        };
        format!(
            "start: replay of {} on the {identity}: {mode}, {} repeats of {} ticks at {} Hz, {}{}",
            self.plan.source,
            self.options.passes.repeats,
            self.plan.pressure_pa.len(),
            self.plan.rate_hz,
            match self.options.pacing {
                Pacing::RealTime => "real time",
                Pacing::AsFastAsPossible => "as fast as possible (simulated time)",
            },
            if self.calibration.is_none() {
                "; UNCALIBRATED sensors (nominal law)"
            } else {
                ""
            }
        )
    }
}

/// Creates the recording and writes its header: provenance, ring, attachments.
fn start_recording(
    output: &Path,
    prepared: &Prepared<'_>,
    identity: &RigIdentity,
    queue: SafetyQueue,
) -> Result<Recorder> {
    let provenance = prepared.provenance(identity)?;
    let mut recorder = Recorder::create(output, provenance.start_time_ns, queue)?;
    if let Some(live) = &prepared.options.live {
        recorder.writer().set_tee(Some(Box::new(live.clone())));
    }
    let plan = prepared.plan;
    let header: Result<()> = (|| {
        recorder.writer().set_provenance(&provenance)?;
        let ring = rispa_mcap::RingGeometry::new(
            plan.params.geometry.lumen_radius_m,
            plan.params.geometry.frame_inner_radius_m,
            plan.params.geometry.spa_angles_rad(),
        )?;
        recorder.writer().set_ring(&ring)?;
        for (name, media_type, data) in &plan.attachments {
            recorder
                .writer()
                .attach(&format!("source/{name}"), media_type, data)?;
        }
        if let Some(c) = prepared.calibration {
            let attachment = Attachment::json("calibration.json", c)?;
            recorder.writer().attach_all(&[attachment])?;
        }
        Ok(())
    })();
    match header {
        Ok(()) => Ok(recorder),
        Err(e) => {
            // Nothing was recorded yet: no file is left.
            recorder.discard()?;
            Err(e)
        }
    }
}

/// Replays `plan` on `rig`, writes the recording to `output`, and returns what happened.
///
/// The rig's safety listener is replaced for the run (its events become
/// `/rispa/log` lines) and removed at the end. See the [module docs](self).
///
/// # Errors
/// Before anything moves or any file is made: [`Error::Trajectory`],
/// [`Error::Calibration`], [`Error::Options`] (see [`validate`](self)), the
/// closed-loop design's error, and a file that cannot be created. During the
/// run: a rig error (the rig is vented and the file finished first) or a
/// write error. A stop request or a fault is not an error: see
/// [`ReplayReport::status`]. A panic inside the loop is re-raised after the
/// rig was vented and the file finished.
pub fn replay<R: Rig>(
    rig: &mut SafeRig<R>,
    plan: &ReplayPlan,
    calibration: Option<&Calibration>,
    output: &Path,
    options: &ReplayOptions,
    stop: &StopRequest,
    mut progress: Option<&mut dyn FnMut(ReplayProgress)>,
) -> Result<ReplayReport> {
    let prepared = prepare(rig, plan, calibration, options)?;
    let identity = rig.identity();
    let queue = listen(rig);
    let recorder = match start_recording(output, &prepared, &identity, queue) {
        Ok(recorder) => recorder,
        Err(e) => {
            rig.set_listener(None);
            return Err(e);
        }
    };
    let start_message = prepared.start_message(&identity);
    let n = plan.n_spas;
    let valve = prepared.valve;
    let mut run = Run {
        rig,
        recorder,
        stop,
        clock: LoopClock::start(options.pacing, 1.0 / plan.rate_hz).with_overrun(options.overrun),
        monitor: ValveMonitor::new(&options.faults, valve, 1.0 / plan.rate_hz, n),
        consistency: ConsistencyMonitor::new(&options.consistency, 1.0 / plan.rate_hz, n),
        last_counts: vec![0; n],
        answering: vec![true; n],
        report: ReplayReport {
            path: output.to_path_buf(),
            status: ReplayStatus::Completed,
            repeats_completed: 0,
            ticks: 0,
            jitter: JitterStats::default(),
            faults: Vec::new(),
            clamped_ticks: 0,
            median_abs_error: None,
            vent: VentCheck::default(),
        },
        final_errors: FinalErrors::new(n, &AnalysisOptions::default()),
        done: 0,
        total: prepared.total_ticks(),
        was_clamped: vec![false; n],
        last_command_pa: vec![0.0; n],
        peak_feedback_pa: 0.0,
        repeat: 0,
        vent_error: None,
        prepared,
    };
    let outcome = catch_unwind(AssertUnwindSafe(|| -> Result<Option<End>> {
        run.recorder
            .event(0.0, EventKind::Start, None, start_message)?;
        run.rig.rearm();
        for repeat in 0..options.passes.repeats {
            run.repeat = repeat;
            if let Some(end) = run.repeat(repeat, &mut progress)? {
                return Ok(Some(end));
            }
            run.report.repeats_completed += 1;
        }
        Ok(None)
    }));
    run.finish(outcome)
}

/// Why a run ended early.
enum End {
    Signal(i32),
    Fault(FaultRecord),
}

/// The state of a running replay.
struct Run<'a, R: Rig> {
    rig: &'a mut SafeRig<R>,
    recorder: Recorder,
    prepared: Prepared<'a>,
    stop: &'a StopRequest,
    clock: LoopClock,
    monitor: ValveMonitor,
    consistency: ConsistencyMonitor,
    last_counts: Vec<u32>,
    answering: Vec<bool>,
    report: ReplayReport,
    /// The report's final error, accumulated tick by tick (the run is not kept).
    final_errors: FinalErrors,
    done: u64,
    total: u64,
    was_clamped: Vec<bool>,
    /// The set-points last sent (Pa).
    last_command_pa: Vec<f64>,
    /// The largest |feedback| read so far (Pa): where a vent may start from.
    peak_feedback_pa: f64,
    /// The repeat running (the last one during the release).
    repeat: u32,
    /// Why a vent during the run failed, if one did.
    vent_error: Option<String>,
}

/// What the loop returned: its end, or the panic that unwound it.
type Outcome = std::thread::Result<Result<Option<End>>>;

impl<R: Rig> Run<'_, R> {
    /// Vents (unless an error already did), writes the stop line, the timing
    /// and the end of the file, and turns the outcome into the report. A
    /// panic is re-raised once the file is finished.
    fn finish(mut self, outcome: Outcome) -> Result<ReplayReport> {
        let end_secs = self.clock.elapsed_secs();
        let vent_reason = match &outcome {
            Err(_) => VentReason::Panic,
            Ok(Ok(None)) => VentReason::Finished,
            Ok(Ok(Some(End::Signal(signal)))) => VentReason::Signal(signal_name(*signal)),
            Ok(Ok(Some(End::Fault(fault)))) => {
                VentReason::Error(format!("fault on SPA {}", fault.channel))
            }
            Ok(Err(e)) => VentReason::Error(e.to_string()),
        };
        // An error or a fault has vented the rig already (SafeRig does on a rig
        // error, the fault handler on a fault); every other end vents here. The
        // vent is logged through the listener; a failed vent is logged too and
        // reported below.
        let vent_result = if self.rig.is_vented() && matches!(vent_reason, VentReason::Error(_)) {
            Ok(())
        } else {
            self.rig.vent(vent_reason)
        };
        let vent_error = vent_result
            .err()
            .map(|e| e.to_string())
            .or(self.vent_error.take());
        let (vent, checked) = self.check_vent(vent_error);
        let end_secs = end_secs.max(self.clock.elapsed_secs());
        let jitter = self.clock.jitter();
        let stop_message = self.stop_message(&outcome);
        let footer = checked.and_then(|()| self.write_footer(end_secs, stop_message, &jitter));
        self.rig.set_listener(None);
        let Run {
            recorder,
            mut report,
            final_errors,
            ..
        } = self;
        let first_error = match &outcome {
            Ok(Err(e)) => Some(e.to_string()),
            _ => None,
        };
        let finished = recorder.finish_or_keep(footer, first_error);
        match outcome {
            Err(payload) => resume_unwind(payload),
            Ok(result) => {
                // A failed vent comes first, whatever else ended the run;
                // then a file that could not be finished (its error names
                // the temporary that holds the recording).
                if let Some(line) = vent.failure() {
                    let end = match &result {
                        Ok(None) => "after the run".to_string(),
                        Ok(Some(End::Signal(signal))) => format!("after {}", signal_name(*signal)),
                        Ok(Some(End::Fault(fault))) => format!("after {}", fault.message),
                        Err(e) => format!("after the error: {e}"),
                    };
                    let file = finished.as_deref().map_err(ToString::to_string);
                    return Err(vent_failed(line, &end, Some(file), vent));
                }
                finished?;
                let end = result?;
                report.vent = vent;
                report.jitter = jitter;
                report.median_abs_error = match end {
                    None => final_errors.median_abs_error(),
                    Some(_) => None,
                };
                report.status = match end {
                    None => ReplayStatus::Completed,
                    Some(End::Signal(signal)) => ReplayStatus::Interrupted { signal },
                    Some(End::Fault(fault)) => ReplayStatus::Faulted(fault),
                };
                Ok(report)
            }
        }
    }

    fn stop_message(&self, outcome: &Outcome) -> String {
        let report = &self.report;
        match outcome {
            Err(_) => "stop: a panic ended the replay".to_string(),
            Ok(Ok(None)) => format!(
                "stop: {} repeats done, {} ticks recorded",
                report.repeats_completed, report.ticks
            ),
            Ok(Ok(Some(End::Signal(signal)))) => format!(
                "stop: interrupted by {} during repeat {}; {} repeats done, {} ticks recorded",
                signal_name(*signal),
                report.repeats_completed,
                report.repeats_completed,
                report.ticks
            ),
            Ok(Ok(Some(End::Fault(fault)))) => format!(
                "stop: fault on channel {} — {}",
                fault.channel, fault.message
            ),
            Ok(Err(e)) => format!("stop: error: {e}"),
        }
    }

    fn write_footer(
        &mut self,
        end_secs: f64,
        stop_message: String,
        jitter: &JitterStats,
    ) -> Result<()> {
        self.recorder.drain(end_secs)?;
        self.recorder
            .event(end_secs, EventKind::Stop, None, stop_message)?;
        if jitter.ticks > 0 {
            self.recorder.log(
                end_secs,
                LogLevel::Info,
                "rispa.timing",
                &jitter_message(jitter),
            )?;
        }
        let mut timing = BTreeMap::new();
        timing.insert("jitter".to_string(), json_text("jitter", jitter)?);
        timing.insert(
            "period_secs".to_string(),
            (1.0 / self.prepared.plan.rate_hz).to_string(),
        );
        self.recorder
            .writer()
            .set_metadata("rispa.timing", &timing)?;
        Ok(())
    }

    /// Waits for the next tick; its time, or why the run ends now (a stop
    /// request, or a late tick under [`OverrunPolicy::Stop`]). Every late
    /// tick is logged (`rispa.timing`), with the deadlines it skipped.
    fn tick(
        &mut self,
        repeat: u32,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<std::result::Result<f64, End>> {
        let Some(time) = self.clock.wait(self.stop) else {
            let signal = self.stop.requested().unwrap_or(rispa_hw::pacing::SIGINT);
            return Ok(Err(End::Signal(signal)));
        };
        let skipped = self.clock.skipped();
        self.done += 1 + skipped;
        if let Some(progress) = progress.as_mut() {
            progress(ReplayProgress {
                done: self.done.min(self.total),
                total: self.total,
                repeat,
            });
        }
        let period_secs = self.clock.period_secs();
        for late in self.clock.take_late() {
            let line = late.message(period_secs);
            if self.clock.overrun() == OverrunPolicy::Stop {
                let message =
                    format!("fault: {line} (repeat {repeat}): the overrun policy is stop; venting and stopping");
                self.vent_on_fault(0);
                return Ok(Err(End::Fault(self.log_fault(time, repeat, 0, message)?)));
            }
            self.recorder
                .log(time, LogLevel::Warning, "rispa.timing", &line)?;
        }
        Ok(Ok(time))
    }

    /// Logs a sensor that stops or starts answering, and keeps the last good counts.
    fn watch_sensors(&mut self, reading: &RigReading, time_secs: f64, repeat: u32) -> Result<()> {
        for (i, counts) in reading.counts.iter().enumerate() {
            match (counts, self.answering[i]) {
                (None, true) => {
                    self.answering[i] = false;
                    let message = format!(
                        "fault: sensor {i} stopped answering at {time_secs:.2} s (repeat {repeat}); {}",
                        if self.prepared.controller.is_some() {
                            "its SPA falls back to feed-forward with the integral frozen"
                        } else {
                            "open loop continues; its occlusion repeats the last good value (valid = false)"
                        }
                    );
                    self.report.faults.push(FaultRecord {
                        time_secs,
                        repeat,
                        channel: i,
                        message: message.clone(),
                    });
                    self.recorder
                        .event(time_secs, EventKind::Fault, Some(i), message)?;
                }
                (Some(_), false) => {
                    self.answering[i] = true;
                    self.recorder.event(
                        time_secs,
                        EventKind::Fault,
                        Some(i),
                        format!("fault cleared: sensor {i} answers again at {time_secs:.2} s"),
                    )?;
                }
                _ => {}
            }
            if let Some(c) = counts {
                self.last_counts[i] = *c;
            }
        }
        Ok(())
    }

    /// Reads the rig, logs dropouts, checks the valves; returns the reading, or the fault.
    fn read(
        &mut self,
        time_secs: f64,
        repeat: u32,
    ) -> Result<std::result::Result<RigReading, FaultRecord>> {
        let reading = match self.rig.read_all() {
            Ok(reading) => reading,
            Err(e) if e.is_rig_fault() => return Ok(Err(self.rig_fault(time_secs, repeat, &e)?)),
            Err(e) => return Err(e.into()),
        };
        self.log_notes(time_secs)?;
        self.note_feedback(&reading);
        self.watch_sensors(&reading, time_secs, repeat)?;
        if let Some(found) = self.monitor.observe(&reading.pressure_pa) {
            let message = valve_fault_message(
                found,
                self.monitor.ticks(),
                &format!("{time_secs:.2} s (repeat {repeat})"),
            );
            let channel = found.0;
            self.vent_on_fault(channel);
            return Ok(Err(self.log_fault(time_secs, repeat, channel, message)?));
        }
        Ok(Ok(reading))
    }

    /// Sends `pressure_pa`; a hardware failure of the rig is a fault (the
    /// rig has vented), anything else an error.
    fn command(
        &mut self,
        pressure_pa: &[f64],
        time_secs: f64,
        repeat: u32,
    ) -> Result<Option<FaultRecord>> {
        match self.rig.command_all(pressure_pa) {
            Ok(()) => {
                self.monitor.commanded(pressure_pa);
                self.last_command_pa.clear();
                self.last_command_pa.extend_from_slice(pressure_pa);
                Ok(None)
            }
            Err(e) if e.is_rig_fault() => Ok(Some(self.rig_fault(time_secs, repeat, &e)?)),
            Err(e) => Err(e.into()),
        }
    }

    /// A hardware error of the rig (a bus transaction that failed after its
    /// retries): logged as a fault, and the replay stops (SafeRig has vented).
    fn rig_fault(
        &mut self,
        time_secs: f64,
        repeat: u32,
        e: &rispa_hw::Error,
    ) -> Result<FaultRecord> {
        let channel = match e {
            rispa_hw::Error::Channel { channel, .. } => *channel,
            _ => 0,
        };
        let message = format!(
            "fault: rig hardware at {time_secs:.2} s (repeat {repeat}): {e}; venting and stopping"
        );
        self.log_fault(time_secs, repeat, channel, message)
    }

    /// Records a fault that stops the replay: in the report and the log, with
    /// the vent that came with it.
    fn log_fault(
        &mut self,
        time_secs: f64,
        repeat: u32,
        channel: usize,
        message: String,
    ) -> Result<FaultRecord> {
        let fault = FaultRecord {
            time_secs,
            repeat,
            channel,
            message: message.clone(),
        };
        self.report.faults.push(fault.clone());
        self.recorder
            .event(time_secs, EventKind::Fault, Some(channel), message)?;
        self.recorder.drain(time_secs)?;
        Ok(fault)
    }

    /// The rig's notes (bus retries, mux resets) as warnings in the log.
    fn log_notes(&mut self, time_secs: f64) -> Result<()> {
        for note in self.rig.take_notes() {
            self.recorder
                .log(time_secs, LogLevel::Warning, "rispa.bus", &note)?;
        }
        Ok(())
    }

    /// Vents on a fault on `channel`; a vent that fails is logged by the
    /// rig and found by the vent check, and the fault stays the run's end.
    fn vent_on_fault(&mut self, channel: usize) {
        if let Err(e) = self
            .rig
            .vent(VentReason::Error(format!("fault on SPA {channel}")))
        {
            self.vent_error = Some(e.to_string());
        }
    }

    /// Keeps the largest |feedback| seen.
    fn note_feedback(&mut self, reading: &RigReading) {
        let peak = reading
            .pressure_pa
            .iter()
            .fold(0.0f64, |m, p| m.max(p.abs()));
        self.peak_feedback_pa = self.peak_feedback_pa.max(peak);
    }

    /// The release after each repeat's trajectory ([`crate::release`]):
    /// the last set-points held, then 0 kPa through the valves, every tick
    /// read, watched and recorded (phase `release`): a valve that stuck in
    /// this repeat is caught here, before the rest's vent hides it.
    fn release(
        &mut self,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<Option<End>> {
        let repeat = self.repeat;
        let last_pa = self.last_command_pa.clone();
        let ticks = ReleaseTicks::new(&self.monitor, &last_pa);
        self.recorder.log(
            self.clock.elapsed_secs(),
            LogLevel::Info,
            "rispa.replay",
            &format!(
                "release: the last set-points held for {} ticks, then 0 kPa through the valves for {} ticks, watched",
                ticks.hold, ticks.zero
            ),
        )?;
        let zero = vec![0.0; last_pa.len()];
        let mut k = 0;
        while k < ticks.total() {
            let time = match self.tick(repeat, progress)? {
                Ok(time) => time,
                Err(end) => return Ok(Some(end)),
            };
            let reading = match self.read(time, repeat)? {
                Ok(reading) => reading,
                Err(fault) => return Ok(Some(End::Fault(fault))),
            };
            let command = if k < ticks.hold { &last_pa } else { &zero };
            if let Some(fault) = self.command(command, time, repeat)? {
                return Ok(Some(End::Fault(fault)));
            }
            self.record(time, repeat, Phase::Release, None, &reading, command)?;
            k += 1 + self.clock.skipped();
        }
        Ok(None)
    }

    /// After the vent (`vent_error`: why the vent command failed, if it
    /// did): reads the feedback every tick, whatever stopped the run, until
    /// every channel is down or the vent's time is up ([`VentWatch`]); each
    /// reading recorded (phase `release`) and the result logged. Returns the
    /// check and the first recording error.
    fn check_vent(&mut self, vent_error: Option<String>) -> (VentCheck, Result<()>) {
        let n = self.prepared.plan.n_spas;
        let from_pa = self.peak_feedback_pa.max(
            self.last_command_pa
                .iter()
                .fold(0.0f64, |m, p| m.max(p.abs())),
        );
        let mut watch = VentWatch::new(&self.monitor, n, from_pa, vent_error);
        let zero = vec![0.0; n];
        let mut recorded = Ok(());
        let check = loop {
            let time = self.clock.wait_through_stop();
            for late in self.clock.take_late() {
                let line = late.message(self.clock.period_secs());
                if recorded.is_ok() {
                    recorded = self
                        .recorder
                        .log(time, LogLevel::Warning, "rispa.timing", &line);
                }
            }
            let reading = match read_for_check(self.rig) {
                Ok(reading) => reading,
                Err(e) => break watch.unreadable(e),
            };
            for (last, c) in self.last_counts.iter_mut().zip(&reading.counts) {
                if let Some(c) = c {
                    *last = *c;
                }
            }
            if recorded.is_ok() {
                recorded = self.log_notes(time).and_then(|()| {
                    self.record(time, self.repeat, Phase::Release, None, &reading, &zero)
                });
            }
            if let Some(check) = watch.observe(&reading.pressure_pa) {
                break check;
            }
        };
        let time = self.clock.elapsed_secs();
        let logged = match check.failure() {
            Some(line) => {
                log::error!("{line}");
                self.recorder
                    .log(time, LogLevel::Error, "rispa.safety", &line)
            }
            None => self.recorder.log(
                time,
                LogLevel::Info,
                "rispa.safety",
                &format!(
                    "vent check: every channel within {:.1} kPa of 0 kPa {:.2} s after the vent",
                    pa_to_kpa(self.monitor.tolerance_pa(0.0)),
                    check.check_secs
                ),
            ),
        };
        (check, recorded.and(logged))
    }

    /// One repeat: rest, settle, trajectory, release. Returns why it ended early, if it did.
    fn repeat(
        &mut self,
        repeat: u32,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<Option<End>> {
        if let Some(end) = self.rest(repeat, progress)? {
            return Ok(Some(end));
        }
        if let Some(end) = self.settle(repeat, progress)? {
            return Ok(Some(end));
        }
        if let Some(end) = self.run_trajectory(repeat, progress)? {
            return Ok(Some(end));
        }
        if let Some(end) = self.release(progress)? {
            return Ok(Some(end));
        }
        self.recorder.log(
            self.clock.elapsed_secs(),
            LogLevel::Info,
            "rispa.replay",
            &format!("repeat {repeat}: done"),
        )?;
        Ok(None)
    }

    /// The vented rest before a repeat.
    fn rest(
        &mut self,
        repeat: u32,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<Option<End>> {
        let t = self.clock.elapsed_secs();
        let rest_ticks = self.prepared.rest_ticks;
        if rest_ticks > 0 {
            self.rig.vent(VentReason::Requested(format!(
                "rest before repeat {repeat}"
            )))?;
            self.recorder.drain(t)?;
        }
        self.monitor.reset();
        let vented = vec![0.0; self.prepared.plan.n_spas];
        let mut k = 0;
        while k < rest_ticks {
            let time = match self.tick(repeat, progress)? {
                Ok(time) => time,
                Err(end) => return Ok(Some(end)),
            };
            k += 1 + self.clock.skipped();
            let reading = match self.read(time, repeat)? {
                Ok(reading) => reading,
                Err(fault) => return Ok(Some(End::Fault(fault))),
            };
            self.monitor.vented();
            self.recorder.drain(time)?;
            self.record(time, repeat, Phase::Rest, None, &reading, &vented)?;
        }
        self.rig.rearm();
        self.recorder.drain(self.clock.elapsed_secs())?;
        Ok(None)
    }

    /// The hold at the trajectory's start pressure before a repeat.
    fn settle(
        &mut self,
        repeat: u32,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<Option<End>> {
        let settle_ticks = self.prepared.settle_ticks;
        if settle_ticks > 0 {
            let start_kpa: Vec<String> = self
                .prepared
                .start_pa
                .iter()
                .map(|&p| format!("{:.1}", pa_to_kpa(p)))
                .collect();
            self.recorder.log(
                self.clock.elapsed_secs(),
                LogLevel::Info,
                "rispa.replay",
                &format!(
                    "repeat {repeat}: holding the start pressure [{}] kPa for {} s",
                    start_kpa.join(", "),
                    self.prepared.options.passes.settle_secs
                ),
            )?;
        }
        let mut k = 0;
        while k < settle_ticks {
            let time = match self.tick(repeat, progress)? {
                Ok(time) => time,
                Err(end) => return Ok(Some(end)),
            };
            k += 1 + self.clock.skipped();
            let reading = match self.read(time, repeat)? {
                Ok(reading) => reading,
                Err(fault) => return Ok(Some(End::Fault(fault))),
            };
            let start = self.prepared.start_pa.clone();
            if let Some(fault) = self.command(&start, time, repeat)? {
                return Ok(Some(End::Fault(fault)));
            }
            self.record(time, repeat, Phase::Settle, None, &reading, &start)?;
        }
        Ok(None)
    }

    /// The trajectory's ticks of one repeat.
    fn run_trajectory(
        &mut self,
        repeat: u32,
        progress: &mut Option<&mut dyn FnMut(ReplayProgress)>,
    ) -> Result<Option<End>> {
        if let Some(c) = self.prepared.controller.as_mut() {
            c.reset();
        }
        self.consistency.reset();
        self.recorder.log(
            self.clock.elapsed_secs(),
            LogLevel::Info,
            "rispa.replay",
            &format!("repeat {repeat}: trajectory starts"),
        )?;
        // A late tick sends its own sample; the samples of the deadlines it
        // skipped are not sent, so the trajectory keeps its timing.
        let n_samples = self.prepared.plan.pressure_pa.len();
        let mut next = 0;
        while next < n_samples {
            let time = match self.tick(repeat, progress)? {
                Ok(time) => time,
                Err(end) => return Ok(Some(end)),
            };
            let k = next;
            next += 1 + self.clock.skipped() as usize;
            let reading = match self.read(time, repeat)? {
                Ok(reading) => reading,
                Err(fault) => return Ok(Some(End::Fault(fault))),
            };
            if let Some(fault) = self.check_consistency(time, repeat, &reading)? {
                return Ok(Some(End::Fault(fault)));
            }
            let occlusion = self.estimates();
            let (pressure_pa, clamped, fallbacks) = self.control(k, &reading, &occlusion);
            for change in fallbacks {
                self.recorder.event(
                    time,
                    EventKind::Fallback,
                    Some(change.spa),
                    format!("{} (repeat {repeat})", change.message()),
                )?;
            }
            self.log_clamps(time, repeat, &pressure_pa, &clamped)?;
            if clamped.iter().any(|&c| c) {
                self.report.clamped_ticks += 1;
            }
            if let Some(fault) = self.command(&pressure_pa, time, repeat)? {
                return Ok(Some(End::Fault(fault)));
            }
            let reference = self.prepared.plan.reference_occlusion.get(k);
            self.record(
                time,
                repeat,
                Phase::Trajectory,
                reference,
                &reading,
                &pressure_pa,
            )?;
            self.report.ticks += 1;
        }
        self.final_errors.end_repeat();
        self.log_fallback_counts(repeat)?;
        Ok(None)
    }

    /// The SDRE's fallbacks to the LQR gain so far, after a repeat (closed loop).
    fn log_fallback_counts(&mut self, repeat: u32) -> Result<()> {
        if let Some((fallen, solved)) = self
            .prepared
            .controller
            .as_ref()
            .and_then(ClosedLoop::fallback_counts)
        {
            self.recorder.log(
                self.clock.elapsed_secs(),
                if fallen > 0 {
                    LogLevel::Warning
                } else {
                    LogLevel::Info
                },
                "rispa.replay",
                &format!(
                    "repeat {repeat}: the SDRE fell back to the LQR gain on {fallen} of {solved} SPA-ticks so far"
                ),
            )?;
        }
        Ok(())
    }

    /// The command of tick `k`: the trajectory's pressure (open loop) or the
    /// closed loop's, with which SPAs it clamped.
    fn control(
        &mut self,
        k: usize,
        reading: &RigReading,
        occlusion: &[f64],
    ) -> (Vec<f64>, Vec<bool>, Vec<FallbackChange>) {
        let prepared = &mut self.prepared;
        let n = prepared.plan.n_spas;
        let Some(controller) = prepared.controller.as_mut() else {
            return (
                prepared.plan.pressure_pa[k].clone(),
                vec![false; n],
                Vec::new(),
            );
        };
        let r0 = prepared.plan.params.geometry.lumen_radius_m;
        // `validate` guarantees a reference in closed loop.
        let reference = prepared
            .plan
            .reference_occlusion
            .get(k)
            .cloned()
            .unwrap_or_else(|| occlusion.to_vec());
        let measured: Vec<Option<f64>> = (0..n)
            .map(|i| reading.counts[i].map(|_| occlusion[i] * r0))
            .collect();
        let reference_m: Vec<f64> = reference.iter().map(|o| o * r0).collect();
        let step = controller.step(
            &measured,
            &reference_m,
            &prepared.reference_rate_m_per_s[k],
            &prepared.hold_pa[k],
        );
        (step.applied_pa, step.clamped, step.fallbacks)
    }

    fn log_clamps(
        &mut self,
        time: f64,
        repeat: u32,
        pressure_pa: &[f64],
        clamped: &[bool],
    ) -> Result<()> {
        for i in 0..clamped.len() {
            if clamped[i] != self.was_clamped[i] {
                self.was_clamped[i] = clamped[i];
                self.recorder.event(
                    time,
                    EventKind::Clamp,
                    Some(i),
                    if clamped[i] {
                        format!(
                            "clamp: SPA {i} limited to {:.1} kPa (repeat {repeat})",
                            pa_to_kpa(pressure_pa[i])
                        )
                    } else {
                        format!(
                            "clamp released: SPA {i} back inside the valve range (repeat {repeat})"
                        )
                    },
                )?;
            }
        }
        Ok(())
    }

    /// The occlusion the sensors' last good counts give, per SPA.
    fn estimates(&self) -> Vec<f64> {
        (0..self.prepared.plan.n_spas)
            .map(|i| self.prepared.estimator.occlusion(i, self.last_counts[i]))
            .collect()
    }

    /// Closed loop only: the calibrated maps fed the valve feedback must agree
    /// with the sensors once the pressure is steady; when they cannot all be
    /// true the rig is vented and the replay stops (a fault), instead of the
    /// loop driving a valve to its limit.
    fn check_consistency(
        &mut self,
        time_secs: f64,
        repeat: u32,
        reading: &RigReading,
    ) -> Result<Option<FaultRecord>> {
        if self.prepared.controller.is_none() {
            return Ok(None);
        }
        let n = self.prepared.plan.n_spas;
        let r0 = self.prepared.plan.params.geometry.lumen_radius_m;
        let feedback = nalgebra::DVector::from_column_slice(&reading.pressure_pa);
        let mapped = self.prepared.model.static_displacement_m(&feedback)?;
        let map_occlusion: Vec<f64> = mapped.iter().map(|q| q / r0).collect();
        let estimates = self.estimates();
        let sensors: Vec<Option<f64>> = (0..n)
            .map(|i| reading.counts[i].map(|_| estimates[i]))
            .collect();
        let Some(Contradiction {
            spa,
            feedback_pa,
            map_occlusion,
            sensor_occlusion,
        }) = self
            .consistency
            .observe(&reading.pressure_pa, &map_occlusion, &sensors)
        else {
            return Ok(None);
        };
        let message = format!(
            "fault: SPA {spa}'s sensor, valve feedback and calibration disagree at {time_secs:.2} s (repeat {repeat}): the calibrated map gives {:.1} % at the steady {:.1} kPa, the sensor reads {:.1} %; the calibration or the rig is wrong, venting and stopping",
            map_occlusion * 100.0,
            pa_to_kpa(feedback_pa),
            sensor_occlusion * 100.0,
        );
        self.vent_on_fault(spa);
        Ok(Some(self.log_fault(time_secs, repeat, spa, message)?))
    }

    fn record(
        &mut self,
        time_secs: f64,
        repeat: u32,
        phase: Phase,
        reference: Option<&Vec<f64>>,
        reading: &RigReading,
        pressure_pa: &[f64],
    ) -> Result<()> {
        let t = self.recorder.at(time_secs);
        let plan = self.prepared.plan;
        let r0_mm = m_to_mm(plan.params.geometry.lumen_radius_m);
        let occlusion = self.estimates();
        let truth = self.rig.truth();
        let writer = self.recorder.writer();
        if let Some(reference) = reference {
            writer.write_reference(
                t,
                &Reference {
                    occlusion: reference.clone(),
                    displacement_mm: reference.iter().map(|o| o * r0_mm).collect(),
                    repeat: Some(repeat),
                    phase: Some(phase),
                },
            )?;
        }
        writer.write_command(
            t,
            &Command {
                pressure_kpa: pressure_pa.iter().map(|&p| pa_to_kpa(p)).collect(),
                repeat: Some(repeat),
                phase: Some(phase),
            },
        )?;
        let valid: Vec<bool> = reading.counts.iter().map(Option::is_some).collect();
        if phase == Phase::Trajectory {
            // The times the file gets, less its start: the analysis' differences.
            let time_ns = secs_to_nanos(t);
            if let Some(reference) = reference {
                self.final_errors.reference(time_ns, reference);
            }
            self.final_errors
                .measured(time_ns, &occlusion, Some(&valid));
        }
        writer.write_sensors(
            t,
            &Sensors {
                counts: self.last_counts.clone(),
                occlusion: occlusion.clone(),
                pressure_kpa: reading.pressure_pa.iter().map(|&p| pa_to_kpa(p)).collect(),
                valid: Some(valid),
                repeat: Some(repeat),
                phase: Some(phase),
            },
        )?;
        if let Some(truth) = &truth {
            let mut state = truth_state(truth, r0_mm);
            state.repeat = Some(repeat);
            state.phase = Some(phase);
            writer.write_state(StateTopic::Truth, t, &state)?;
        }
        self.recorder.rig_scene(
            t,
            &plan.params.geometry,
            &occlusion,
            truth.as_ref(),
            reference.map(Vec::as_slice),
        )?;
        self.recorder.flush_if_due()
    }
}
