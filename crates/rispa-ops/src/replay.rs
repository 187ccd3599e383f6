//! `replay`: a trajectory file on a rig, repeated and recorded, its final error measured as it runs.

use std::path::PathBuf;

use rispa_analysis::calibration::Calibration;
use rispa_hw::pacing::JitterStats;
use rispa_hw::{RigKind, RigSpec};
use rispa_lab::faults::FaultRecord;
use rispa_lab::replay::{replay, Passes, ReplayOptions, ReplayPlan, ReplayProgress, ReplayStatus};
use serde::Serialize;

use crate::context::{Context, Progress, Status, Step};
use crate::error::Result;
use crate::inputs::{refuse_outputs_over_inputs, refuse_special_input, InputFile, OutputFile};

/// A replay as a front end asks for it: the files by path, the rig by name.
#[derive(Debug, Clone, PartialEq)]
pub struct Replay {
    /// The trajectory file to replay.
    pub trajectory: PathBuf,
    /// The recording to write.
    pub output: PathBuf,
    /// The rig; its pacing is the replay's.
    pub rig: RigSpec,
    /// The rig's calibration file.
    pub calibration: Option<PathBuf>,
    /// The passes: repeats, open or closed loop, rest and settle.
    pub passes: Passes,
    /// A mock rig gets the trajectory's SPA count rather than the spec's
    /// (what a front end asks for when the user named no count).
    pub spas_from_trajectory: bool,
}

impl Replay {
    /// One open-loop pass of `trajectory` on `rig` into `output`, with the default rest and settle.
    pub fn new(trajectory: PathBuf, output: PathBuf, rig: RigSpec) -> Self {
        Replay {
            trajectory,
            output,
            rig,
            calibration: None,
            passes: Passes::default(),
            spas_from_trajectory: false,
        }
    }
}

/// What a [`Replay`] did.
#[derive(Debug, Clone, Serialize)]
pub struct ReplayReport {
    /// Completed, interrupted by a signal, or stopped by a rig fault.
    #[serde(flatten)]
    pub status: Status,
    /// The recording (finished in every case, with everything recorded).
    pub path: PathBuf,
    /// Repeats run to the end.
    pub repeats_completed: u32,
    /// Trajectory ticks recorded (all repeats).
    pub ticks: u64,
    /// Ticks per pass through the trajectory.
    pub plan_ticks: usize,
    /// The trajectory's rate (Hz).
    pub rate_hz: f64,
    /// Loop timing (real time only).
    pub jitter: JitterStats,
    /// Every fault or dropout logged.
    pub faults: Vec<FaultRecord>,
    /// Ticks with at least one clamped command (closed loop).
    pub clamped_ticks: u64,
    /// Median |final error| over SPAs of a completed run, as its recording's
    /// analysis gives it (accumulated while recording, not read back), if it
    /// could be made.
    pub median_abs_error: Option<f64>,
    /// The check after the vent: every channel came down (a vent that did
    /// not is [`rispa_lab::Error::VentFailed`], not a report).
    pub vent: rispa_lab::release::VentCheck,
}

impl Step for Replay {
    type Report = ReplayReport;

    /// Loads the trajectory and calibration, opens the rig, and replays; the
    /// final error comes with the replay (the recording is not read back).
    fn run(&self, context: &mut Context<'_>) -> Result<ReplayReport> {
        self.check_files()?;
        let plan = ReplayPlan::load(&self.trajectory)?;
        let calibration = self
            .calibration
            .as_ref()
            .map(Calibration::load)
            .transpose()?;
        let mut spec = self.rig.clone();
        if self.spas_from_trajectory && spec.kind == RigKind::Mock {
            spec.mock.n_spas = plan.n_spas;
        }
        // Before the rig opens: a refused privilege is one line, nothing moved.
        let realtime = spec.realtime.apply()?;
        let live = context.serve_live()?;
        let mut rig = spec.open(1.0 / plan.rate_hz)?;
        let mut options = self.options(context);
        options.live = live.as_ref().map(|(_, tee)| tee.clone());
        if !realtime.is_empty() {
            options
                .details
                .insert("realtime".into(), realtime.join(", "));
        }
        let stop = context.stop.clone();
        let mut progress = |p: ReplayProgress| {
            context.progress(Progress {
                done: p.done,
                total: p.total,
                repeat: Some(p.repeat),
            })
        };
        let report = replay(
            &mut rig,
            &plan,
            calibration.as_ref(),
            &self.output,
            &options,
            &stop,
            Some(&mut progress),
        )?;
        Ok(ReplayReport {
            status: match report.status {
                ReplayStatus::Completed => Status::Completed,
                ReplayStatus::Interrupted { signal } => Status::Interrupted { signal },
                ReplayStatus::Faulted(fault) => Status::Faulted { fault },
            },
            path: report.path,
            repeats_completed: report.repeats_completed,
            ticks: report.ticks,
            plan_ticks: plan.pressure_pa.len(),
            rate_hz: plan.rate_hz,
            jitter: report.jitter,
            faults: report.faults,
            clamped_ticks: report.clamped_ticks,
            median_abs_error: report.median_abs_error,
            vent: report.vent,
        })
    }
}

impl Replay {
    /// Refuses an output that is one of the inputs (the trajectory, the
    /// calibration, the rig configuration) and a rig configuration that is
    /// not a regular file, before anything is read.
    fn check_files(&self) -> Result<()> {
        let mut inputs = vec![InputFile {
            what: "the trajectory",
            path: &self.trajectory,
        }];
        if let Some(path) = &self.calibration {
            inputs.push(InputFile {
                what: "the calibration file",
                path,
            });
        }
        if let Some(path) = &self.rig.config_path {
            refuse_special_input(path, "rig configuration")?;
            inputs.push(InputFile {
                what: "the rig configuration",
                path,
            });
        }
        refuse_outputs_over_inputs(&self.output, &[OutputFile::output(&self.output)], &inputs)
    }

    /// The lab's options: the request's, the rig's pacing, who asked, and
    /// the rig and calibration file for the provenance.
    fn options(&self, context: &Context<'_>) -> ReplayOptions {
        let mut options = ReplayOptions {
            passes: self.passes.clone(),
            pacing: self.rig.pacing,
            overrun: self.rig.overrun,
            invocation: context.invocation.clone(),
            ..ReplayOptions::default()
        };
        for (key, value) in self.rig.describe() {
            options.details.insert(key.to_string(), value);
        }
        if let Some(path) = &self.calibration {
            options
                .details
                .insert("calibration_file".into(), path.display().to_string());
        }
        options
    }
}
