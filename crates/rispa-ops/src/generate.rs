//! `generate` end to end: a request in, a trajectory file (or its contents) out.
//!
//! [`Generate`] is what a front end asks for: the scenario (or the targets
//! file it comes from), the ring (a SPA count if the caller gives one, and
//! where the parameters come from), a calibration file, the simulation
//! options and an output. Its [`Step::run`] reads the input files once,
//! decides the SPA count (the caller's, the parameters', the scenario's,
//! else the default), builds the core's request, and either streams the run
//! into a file ([`generate_file`]) or collects it ([`generate_trajectory`]).
//! Both give the same file for the same request, but for the start time and
//! the interface.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use rispa_core::control::{GainRecord, LqrDesign};
use rispa_core::controller::ControllerSpec;
use rispa_core::generate::{GenerateRequest, Generation, RingSpec};
use rispa_core::scenario::Scenario;
use rispa_core::simulate::Integration;
use rispa_core::simulate::SimulationOptions;
use rispa_core::static_map::StaticMap;
use rispa_core::trajectory::EventKind;
use serde::Serialize;

use rispa_mcap::error::{Error, Result};

use crate::context::{Context, Status, Step};
use crate::inputs::{
    load_calibration, load_targets, refuse_outputs_over_inputs, InputFile, OutputFile, ParamsInput,
};
use rispa_mcap::file::TrajectoryFile;
use rispa_mcap::output::Output;
use rispa_mcap::provenance::{Attachment, Invocation, Provenance};
use rispa_mcap::scene::RingGeometry;
use rispa_mcap::writer::{write_sample, write_trajectory_into, TrajectoryWriter};

/// The scenario of a [`Generate`]: given, or read from a targets table.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioInput {
    /// The scenario itself.
    Given(Scenario),
    /// A targets table (CSV: `time_secs`, then one occlusion per SPA).
    Targets(PathBuf),
}

/// The starting occlusion of a [`Generate`].
#[derive(Debug, Clone, PartialEq)]
pub enum InitialOcclusion {
    /// One occlusion for every SPA.
    All(f64),
    /// One occlusion per SPA.
    PerSpa(Vec<f64>),
}

/// Where a [`Generate`] puts its trajectory.
#[derive(Debug, Clone, PartialEq)]
pub enum Destination {
    /// Streamed into a file, sample by sample (a stop removes it).
    File(PathBuf),
    /// Collected in memory ([`GenerateReport::file`]).
    Memory,
}

/// `generate` as a front end asks for it: files by path, plain values.
#[derive(Debug, Clone, PartialEq)]
pub struct Generate {
    /// What the SPAs should do.
    pub scenario: ScenarioInput,
    /// The SPA count, if the caller gives one; else the parameters', the
    /// scenario's (one occlusion per SPA) or the default.
    pub spas: Option<usize>,
    /// Where the parameters come from.
    pub params: ParamsInput,
    /// Seed of the fabrication spread.
    pub seed: u64,
    /// Rate, duration, integrator, largest RK4 step; its
    /// `initial_occlusion` is ignored in favour of [`Generate::initial_occlusion`].
    pub simulation: SimulationOptions,
    /// Where the SPAs start; None: where the scenario says.
    pub initial_occlusion: Option<InitialOcclusion>,
    /// A calibration file whose per-SPA maps replace the linear static map.
    pub calibration: Option<PathBuf>,
    /// Accept targets at which neighbouring tips overlap.
    pub allow_overlap: bool,
    /// The feedback law.
    pub controller: ControllerSpec,
    /// Where the trajectory goes.
    pub destination: Destination,
}

impl Generate {
    /// A request for `scenario` on the default ring, with the defaults, into `destination`.
    pub fn new(scenario: Scenario, destination: Destination) -> Self {
        Generate {
            scenario: ScenarioInput::Given(scenario),
            spas: None,
            params: ParamsInput::Defaults,
            seed: rispa_core::defaults::SEED,
            simulation: SimulationOptions::default(),
            initial_occlusion: None,
            calibration: None,
            allow_overlap: false,
            controller: ControllerSpec::default(),
            destination,
        }
    }

    /// The core's request and the input files to attach, every file read once.
    ///
    /// # Errors
    /// An input file that cannot be read or parsed, an SPA count out of range
    /// or one that disagrees with the parameters or the scenario, a
    /// calibration for another count.
    pub fn resolve(&self) -> crate::Result<(GenerateRequest, Vec<Attachment>)> {
        let mut attachments = Vec::new();
        let (params, file) = self.params.resolve()?;
        attachments.extend(file);
        let scenario = match &self.scenario {
            ScenarioInput::Given(scenario) => scenario.clone(),
            ScenarioInput::Targets(path) => {
                let (scenario, file) = load_targets(path)?;
                attachments.push(file);
                scenario
            }
        };
        let ring = RingSpec {
            spas: self.spas,
            params,
            seed: self.seed,
        };
        let implied = match &scenario {
            Scenario::Asymmetric { occlusions } => Some(occlusions.len()),
            Scenario::Custom { occlusions, .. } => occlusions.first().map(Vec::len),
            _ => None,
        };
        let mut simulation = self.simulation.clone();
        simulation.initial_occlusion = match &self.initial_occlusion {
            None => None,
            Some(InitialOcclusion::All(occlusion)) => {
                Some(vec![*occlusion; ring.spa_count(implied)?])
            }
            Some(InitialOcclusion::PerSpa(occlusions)) => {
                let n = ring.spa_count(implied)?;
                if occlusions.len() != n {
                    return Err(crate::Error::Options(format!(
                        "initial_occlusion: expected one value or one per SPA ({n}), got {}",
                        occlusions.len()
                    )));
                }
                Some(occlusions.clone())
            }
        };
        let static_map = match &self.calibration {
            Some(path) => {
                let (calibration, file) = load_calibration(path)?;
                attachments.push(file);
                Some(calibration.static_map_for(ring.spa_count(implied)?)?)
            }
            None => None,
        };
        let request = GenerateRequest {
            scenario,
            ring,
            simulation,
            static_map,
            allow_overlap: self.allow_overlap,
            controller: self.controller,
        };
        Ok((request, attachments))
    }
}

impl Generate {
    /// The files the request reads: its parameter file, targets table and calibration.
    pub fn input_files(&self) -> Vec<InputFile<'_>> {
        let mut inputs = Vec::new();
        if let ParamsInput::File(path) = &self.params {
            inputs.push(InputFile {
                what: "the parameter file",
                path,
            });
        }
        if let ScenarioInput::Targets(path) = &self.scenario {
            inputs.push(InputFile {
                what: "the targets file",
                path,
            });
        }
        if let Some(path) = &self.calibration {
            inputs.push(InputFile {
                what: "the calibration file",
                path,
            });
        }
        inputs
    }
}

impl Step for Generate {
    type Report = GenerateReport;

    fn run(&self, context: &mut Context<'_>) -> crate::Result<GenerateReport> {
        if let Destination::File(path) = &self.destination {
            refuse_outputs_over_inputs(path, &[OutputFile::output(path)], &self.input_files())?;
        }
        let (request, attachments) = self.resolve()?;
        let inputs = GenerateInputs {
            invocation: context.invocation.clone(),
            attachments,
        };
        match &self.destination {
            Destination::File(path) => Ok(generate_file(&request, &inputs, path, &mut |p| {
                context.progress(crate::Progress {
                    done: p.done as u64,
                    total: p.total as u64,
                    repeat: None,
                });
                match context.stopped() {
                    Some(_) => ControlFlow::Break(()),
                    None => ControlFlow::Continue(()),
                }
            })
            .map(|report| match report.path {
                Some(_) => report,
                None => GenerateReport {
                    status: Status::Interrupted {
                        signal: context.stopped().unwrap_or(rispa_hw::pacing::SIGINT),
                    },
                    ..report
                },
            })?),
            Destination::Memory => {
                let file = generate_trajectory(&request, &inputs)?;
                Ok(GenerateReport::of_file(file))
            }
        }
    }
}

/// What a front end adds to a [`GenerateRequest`]: who asked, and the input
/// files to attach (a parameter file, a targets table, a calibration).
#[derive(Debug, Clone)]
pub struct GenerateInputs {
    pub invocation: Invocation,
    pub attachments: Vec<Attachment>,
}

/// The controller as a file records it.
#[derive(Debug, Clone, Serialize)]
pub struct ControllerRecord {
    /// `lqr`, `finite-horizon` or `sdre`.
    pub kind: &'static str,
    /// The controller as requested (kind and options).
    pub spec: ControllerSpec,
    /// What the LQR design below is to this controller.
    pub lqr_role: &'static str,
    /// The Bryson scales.
    pub weights: rispa_core::params::LqrWeights,
    /// The state weight of one SPA: [1/q_s², 1/v_s²] (1/m², s²/m²).
    pub q_per_spa: [f64; 2],
    /// The input weight of one SPA: 1/p_s² (1/Pa²).
    pub r_per_spa: f64,
    /// How it was solved.
    pub method: rispa_core::control::DesignMethod,
    /// The whole gain, row by row (Pa/m, Pa·s/m), for rings of up to 64 SPAs.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gain: Option<Vec<Vec<f64>>>,
    /// The gain in its structure.
    pub gain_structured: GainRecord,
    /// Every closed-loop pole as [re, im] (1/s).
    pub closed_loop_poles_per_s: Vec<[f64; 2]>,
    /// The largest relative CARE residual of the design.
    pub care_relative_residual: f64,
    /// Spectral radius of the sampled closed loop (< 1).
    pub sampled_spectral_radius: f64,
}

impl ControllerRecord {
    /// The record of `design` for a ring of `n_spas`.
    pub fn of(spec: &ControllerSpec, design: &LqrDesign, sampled_spectral_radius: f64) -> Self {
        ControllerRecord {
            kind: spec.name(),
            spec: *spec,
            lqr_role: match spec {
                ControllerSpec::Lqr => "the controller",
                ControllerSpec::FiniteHorizon { .. } => {
                    "the gain after the horizon (the finite-horizon gains come from the same Q and R, with F = terminal_weight × Q)"
                }
                ControllerSpec::Sdre => {
                    "the fallback of a tick whose SDRE solve fails (logged as a fallback event); the SDRE uses the same Q and R"
                }
            },
            weights: design.weights.clone(),
            q_per_spa: design.q_block,
            r_per_spa: design.r_block,
            method: design.method,
            gain: design.dense_gain_record(),
            gain_structured: design.gain.describe(),
            closed_loop_poles_per_s: design.closed_loop_poles_re_im(),
            care_relative_residual: design.relative_residual,
            sampled_spectral_radius,
        }
    }
}

/// The provenance of a generated trajectory.
///
/// # Errors
/// [`Error::Serialize`] for a value that cannot be written.
pub fn generation_provenance(
    generation: &Generation,
    integration: &Integration,
    sampled_spectral_radius: f64,
    invocation: Invocation,
) -> Result<Provenance> {
    let model = &generation.model;
    let request = &generation.request;
    let n = model.n_spas();
    let mut provenance = Provenance::new("generate", invocation, n);
    provenance.parameters = Some(model.params().clone());
    provenance.controller = Some(
        serde_json::to_value(ControllerRecord::of(
            &request.controller,
            &generation.design,
            sampled_spectral_radius,
        ))
        .map_err(|source| Error::Serialize {
            what: "controller".into(),
            source,
        })?,
    );
    provenance.scenario =
        Some(
            serde_json::to_value(&request.scenario).map_err(|source| Error::Serialize {
                what: "scenario".into(),
                source,
            })?,
        );
    provenance.seed = Some(request.ring.seed);
    provenance.rate_hz = Some(request.simulation.rate_hz);
    provenance.detail("integrator", integration.describe());
    if let Integration::Rk4(plan) = integration {
        provenance.detail("rk4_step_secs", plan.step_secs);
    }
    provenance.detail("plant_structure", model.structure().name());
    provenance.detail(
        "static_map",
        match model.static_map() {
            StaticMap::Linear => "linear (model parameters)",
            StaticMap::Calibrated { .. } => "calibrated per SPA (attached calibration.json)",
        },
    );
    Ok(provenance)
}

/// The attachments of a generated file: the request as `config.json`, then the inputs.
fn attachments_of(request: &GenerateRequest, inputs: &GenerateInputs) -> Result<Vec<Attachment>> {
    let mut attachments = vec![Attachment::json("config.json", request)?];
    attachments.extend(inputs.attachments.iter().cloned());
    Ok(attachments)
}

/// Runs `request` and collects the whole trajectory with its provenance.
///
/// # Errors
/// The request's and the simulation's errors (see [`GenerateRequest::prepare`]).
pub fn generate_trajectory(
    request: &GenerateRequest,
    inputs: &GenerateInputs,
) -> Result<TrajectoryFile> {
    let generation = request.prepare()?;
    let run = generation.simulate()?;
    let provenance = generation_provenance(
        &generation,
        &run.integration,
        run.sampled_spectral_radius,
        inputs.invocation.clone(),
    )?;
    Ok(TrajectoryFile {
        trajectory: run.trajectory,
        provenance,
        attachments: attachments_of(request, inputs)?,
    })
}

/// How far a streamed generation is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GenerateProgress {
    /// Samples written.
    pub done: usize,
    /// Samples in all.
    pub total: usize,
}

/// What a generation made.
#[derive(Debug, Clone, Serialize)]
pub struct GenerateReport {
    /// Completed, or interrupted by a signal (nothing is left then).
    #[serde(flatten)]
    pub status: Status,
    /// The finished file, or None when the run was stopped or kept in memory.
    pub path: Option<PathBuf>,
    /// SPAs in the ring.
    pub n_spas: usize,
    /// Samples written.
    pub samples: usize,
    /// Output and control rate (Hz).
    pub rate_hz: f64,
    /// From the first to the last sample (s).
    pub duration_secs: f64,
    /// How many times a command started being clamped.
    pub clamps: usize,
    /// How the plant was advanced.
    pub integration: String,
    /// The trajectory, when it was collected in memory.
    #[serde(skip)]
    pub file: Option<TrajectoryFile>,
}

impl GenerateReport {
    /// The report of a trajectory collected in memory.
    fn of_file(file: TrajectoryFile) -> Self {
        let samples = &file.trajectory.samples;
        GenerateReport {
            status: Status::Completed,
            path: None,
            n_spas: file.trajectory.spa_angles_rad.len(),
            samples: samples.len(),
            rate_hz: file.trajectory.rate_hz,
            duration_secs: samples.last().map_or(0.0, |s| s.time_secs),
            clamps: file
                .trajectory
                .events
                .iter()
                .filter(|e| e.kind == EventKind::Clamp)
                .count(),
            integration: file
                .provenance
                .details
                .get("integrator")
                .cloned()
                .unwrap_or_default(),
            file: Some(file),
        }
    }
}

/// Runs `request` and streams it into a file at `path`, one sample at a time.
///
/// `progress` is called after every sample; returning
/// `ControlFlow::Break(())` stops the run (a signal), and the file is then
/// removed: a stopped generation leaves nothing. Any error also leaves no file.
///
/// # Errors
/// The request's, the simulation's and the writer's errors.
pub fn generate_file(
    request: &GenerateRequest,
    inputs: &GenerateInputs,
    path: impl AsRef<Path>,
    progress: &mut dyn FnMut(GenerateProgress) -> ControlFlow<()>,
) -> Result<GenerateReport> {
    let generation = request.prepare()?;
    let mut simulator = generation.simulator()?;
    let mut provenance = generation_provenance(
        &generation,
        &simulator.integration(),
        simulator.sampled_spectral_radius(),
        inputs.invocation.clone(),
    )?;
    let attachments = attachments_of(request, inputs)?;
    let geometry = &generation.model.params().geometry;
    let ring = RingGeometry::new(
        geometry.lumen_radius_m,
        geometry.frame_inner_radius_m,
        geometry.spa_angles_rad(),
    )?;
    let mut writer = TrajectoryWriter::create(path, provenance.start_time_ns)?;
    provenance.start_time_ns = writer.start_time_ns().unwrap_or(provenance.start_time_ns);
    let total = simulator.sample_count();
    let mut report = GenerateReport {
        status: Status::Completed,
        file: None,
        path: None,
        n_spas: generation.model.n_spas(),
        samples: 0,
        rate_hz: simulator.rate_hz(),
        duration_secs: simulator.end_secs(),
        clamps: 0,
        integration: simulator.integration().describe(),
    };
    let mut stream = |writer: &mut TrajectoryWriter| -> Result<ControlFlow<()>> {
        writer.set_provenance(&provenance)?;
        writer.attach_all(&attachments)?;
        writer.set_ring(&ring)?;
        writer.write_event(&simulator.start_event())?;
        while let Some(step) = simulator.next_step() {
            let step = step?;
            write_sample(writer, &ring, &step.sample)?;
            for event in &step.events {
                if event.kind == EventKind::Clamp {
                    report.clamps += 1;
                }
                writer.write_event(event)?;
            }
            report.samples += 1;
            if progress(GenerateProgress {
                done: report.samples,
                total,
            })
            .is_break()
            {
                return Ok(ControlFlow::Break(()));
            }
        }
        writer.write_event(&simulator.stop_event())?;
        Ok(ControlFlow::Continue(()))
    };
    match stream(&mut writer) {
        Ok(ControlFlow::Continue(())) => {
            report.path = Some(writer.finish()?);
            Ok(report)
        }
        Ok(ControlFlow::Break(())) => {
            writer.discard()?;
            Ok(report)
        }
        Err(e) => {
            // Nothing half-written may look finished: the temporary goes.
            writer.discard()?;
            Err(e)
        }
    }
}

/// Writes `file` with a writer over any output (for tests and tools).
///
/// # Errors
/// The writer's errors.
pub fn write_file_to<O: Output>(
    writer: TrajectoryWriter<O>,
    file: &TrajectoryFile,
) -> Result<O::Done> {
    write_trajectory_into(
        writer,
        &file.trajectory,
        &file.provenance,
        &file.attachments,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs() -> GenerateInputs {
        GenerateInputs {
            invocation: Invocation::library(),
            attachments: Vec::new(),
        }
    }

    #[test]
    fn streaming_and_collecting_write_the_same_messages() {
        let mut request = GenerateRequest::new(Scenario::Symmetric { occlusion: 0.6 });
        request.simulation.duration_secs = Some(1.0);
        let dir = tempfile::tempdir().unwrap();
        let streamed = dir.path().join("streamed.mcap");
        let report = generate_file(&request, &inputs(), &streamed, &mut |_| {
            ControlFlow::Continue(())
        })
        .unwrap();
        assert_eq!(report.samples, 21);
        let collected = generate_trajectory(&request, &inputs()).unwrap();
        let bytes = collected.to_bytes().unwrap();
        let a = rispa_mcap::read(&streamed).unwrap();
        let b = rispa_mcap::read_bytes("memory", &bytes).unwrap();
        let payloads = |r: &rispa_mcap::Recording| {
            (
                r.command.iter().map(|m| m.data.clone()).collect::<Vec<_>>(),
                r.state.iter().map(|m| m.data.clone()).collect::<Vec<_>>(),
                r.log.iter().map(|l| l.message.clone()).collect::<Vec<_>>(),
            )
        };
        assert_eq!(payloads(&a), payloads(&b));
        let strip = |r: &rispa_mcap::Recording| {
            let mut m = r.metadata["rispa"].clone();
            m.remove("start_time_ns");
            m
        };
        assert_eq!(strip(&a), strip(&b));
    }

    #[test]
    fn a_stopped_or_failed_generation_leaves_no_file() {
        let request = GenerateRequest::new(Scenario::Symmetric { occlusion: 0.6 });
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("stopped.mcap");
        let report = generate_file(&request, &inputs(), &path, &mut |p| {
            if p.done == 3 {
                ControlFlow::Break(())
            } else {
                ControlFlow::Continue(())
            }
        })
        .unwrap();
        assert_eq!(report.path, None);
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
        let bad = GenerateRequest::new(Scenario::Symmetric { occlusion: 1.5 });
        assert!(generate_file(&bad, &inputs(), &path, &mut |_| ControlFlow::Continue(())).is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
