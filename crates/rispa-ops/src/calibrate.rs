//! `calibrate`: the staircase on a rig, fitted and saved next to its recording.

use std::path::{Path, PathBuf};

use rispa_analysis::calibration::{
    failed_staircase_path, running_staircase_path, staircase_path, Calibration,
};
use rispa_hw::RigSpec;
use rispa_lab::staircase::{calibrate, CalibrationOptions};
use rispa_mcap::output::{check_target, rename_finished, Output};
use serde::Serialize;

use crate::context::{Context, Progress, Status, Step};
use crate::error::{Error, Result};
use crate::inputs::{refuse_outputs_over_inputs, refuse_special_input, InputFile, OutputFile};

/// A calibration as a front end asks for it: the output file and the rig by name.
#[derive(Debug, Clone, PartialEq)]
pub struct Calibrate {
    /// The calibration JSON to write; the staircase goes next to it ([`staircase_path`]).
    pub output: PathBuf,
    /// The rig; its pacing is the staircase's.
    pub rig: RigSpec,
    /// The staircase (its pacing and invocation come from the rig and the context).
    pub options: CalibrationOptions,
}

/// What a [`Calibrate`] did.
#[derive(Debug, Clone, Serialize)]
pub struct CalibrateReport {
    /// Completed, interrupted by a signal, or stopped by a rig fault (no calibration then).
    #[serde(flatten)]
    pub status: Status,
    /// The calibration, saved at `path`; None when the staircase did not end.
    pub calibration: Option<Calibration>,
    /// The calibration file written.
    pub path: Option<PathBuf>,
    /// The staircase recording: beside the calibration when one was made,
    /// else kept under its failed name ([`failed_staircase_path`]), so that a
    /// previous calibration and its staircase stay as they were.
    pub staircase_path: PathBuf,
    /// Steps in the staircase.
    pub steps: usize,
}

impl CalibrateReport {
    /// The largest leave-one-out interpolation RMS of the pressure maps (occlusion).
    pub fn worst_map_rms(&self) -> f64 {
        self.calibration
            .as_ref()
            .map_or(0.0, Calibration::worst_map_rms)
    }

    /// The largest RMS residual of the sensor fits (occlusion).
    pub fn worst_sensor_rms(&self) -> f64 {
        self.calibration
            .as_ref()
            .map_or(0.0, Calibration::worst_sensor_rms)
    }
}

/// The files a calibration writes: the JSON, its staircase, the staircase
/// under its failed name, and the staircase while it runs.
struct CalibrationFiles {
    output: PathBuf,
    staircase: PathBuf,
    failed: PathBuf,
    running: PathBuf,
}

impl CalibrationFiles {
    /// The files of `output`, each refused if it is an input of the step or
    /// cannot be written, before any valve moves.
    fn check(output: &Path, rig: &RigSpec) -> Result<Self> {
        let files = CalibrationFiles {
            output: output.to_path_buf(),
            staircase: staircase_path(output),
            failed: failed_staircase_path(output),
            running: running_staircase_path(output),
        };
        if files.staircase == files.output {
            return Err(Error::Options(format!(
                "`output` = {}: give the calibration a .json name; the staircase goes next to it",
                output.display()
            )));
        }
        let mut inputs = Vec::new();
        if let Some(config) = &rig.config_path {
            refuse_special_input(config, "rig configuration")?;
            inputs.push(InputFile {
                what: "the rig configuration",
                path: config,
            });
        }
        let outputs = [
            OutputFile::output(output),
            OutputFile::derived("its staircase", &files.staircase),
            OutputFile::derived("its failed staircase", &files.failed),
            OutputFile::derived("its staircase in progress", &files.running),
        ];
        refuse_outputs_over_inputs(output, &outputs, &inputs)?;
        for file in &outputs {
            check_target(&file.path)?;
        }
        Ok(files)
    }

    /// Puts a finished calibration and its staircase in place together: the
    /// JSON is written beside its target first, then the staircase and the
    /// JSON are renamed; if anything fails, the old pair stays and the
    /// staircase is kept under its failed name.
    fn commit(&self, calibration: &mut Calibration) -> Result<()> {
        calibration.staircase.recording = self
            .staircase
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        let json = match calibration.save_pending(&self.output) {
            Ok(json) => json,
            Err(e) => {
                self.keep_failed()?;
                return Err(e.into());
            }
        };
        if let Err(e) = rename_finished(&self.running, &self.staircase) {
            json.abandon()?;
            self.keep_failed()?;
            return Err(e.into());
        }
        json.complete()?;
        Ok(())
    }

    /// Moves a finished staircase that made no calibration to its failed name
    /// (nothing to move when it was never finished); returns where it is.
    fn keep_failed(&self) -> Result<PathBuf> {
        if std::fs::symlink_metadata(&self.running).is_ok() {
            rename_finished(&self.running, &self.failed)?;
        }
        Ok(self.failed.clone())
    }
}

impl Step for Calibrate {
    type Report = CalibrateReport;

    /// Checks the request, opens the rig, runs the staircase, fits and saves
    /// the calibration and its staircase together.
    fn run(&self, context: &mut Context<'_>) -> Result<CalibrateReport> {
        let options = CalibrationOptions {
            pacing: self.rig.pacing,
            overrun: self.rig.overrun,
            invocation: context.invocation.clone(),
            live: None,
            ..self.options.clone()
        };
        let files = CalibrationFiles::check(&self.output, &self.rig)?;
        let steps = options.steps_pa()?.len();
        // Before the rig opens: a refused privilege is one line, nothing moved.
        self.rig.realtime.apply()?;
        let live = context.serve_live()?;
        let mut rig = self.rig.open(1.0 / options.rate_hz)?;
        let options = CalibrationOptions {
            live: live.as_ref().map(|(_, tee)| tee.clone()),
            ..options
        };
        let stop = context.stop.clone();
        let mut progress = |done: u64, total: u64| {
            context.progress(Progress {
                done,
                total,
                repeat: None,
            })
        };
        let run = calibrate(
            &mut rig,
            &options,
            &stop,
            Some(&files.running),
            Some(&mut progress),
        );
        let mut run = match run {
            Ok(run) => run,
            Err(rispa_lab::Error::VentFailed {
                message,
                check,
                recording,
            }) => {
                // The staircase is kept under its failed name: say that one.
                let kept = files.keep_failed()?;
                return Err(rispa_lab::Error::VentFailed {
                    message,
                    check,
                    recording: recording.map(|_| kept),
                }
                .into());
            }
            Err(e) => {
                files.keep_failed()?;
                return Err(e.into());
            }
        };
        let (path, staircase_path) = match run.calibration.as_mut() {
            Some(calibration) => {
                files.commit(calibration)?;
                (Some(self.output.clone()), files.staircase.clone())
            }
            None => (None, files.keep_failed()?),
        };
        let status = match (run.fault, run.stopped_by) {
            (Some(fault), _) => Status::Faulted { fault },
            (None, Some(signal)) => Status::Interrupted { signal },
            (None, None) => Status::Completed,
        };
        Ok(CalibrateReport {
            status,
            calibration: run.calibration,
            path,
            staircase_path,
            steps,
        })
    }
}

#[cfg(test)]
mod tests {
    use rispa_hw::pacing::Pacing;
    use rispa_hw::MockConfig;
    use rispa_mcap::provenance::{Invocation, Provenance};

    use super::*;

    /// The front ends' request: the rig's pacing (the mock's: as fast as
    /// possible) and the invocation reach the staircase, whose samples are one
    /// period (1 / rate) apart, and which has no timing log (nothing was timed).
    #[test]
    fn a_request_runs_at_its_rigs_pacing_and_records_who_asked() {
        let dir = tempfile::tempdir().unwrap();
        let output = dir.path().join("cal.json");
        let invocation = Invocation::python("rispa.calibrate('cal.json', rig='mock')");
        let request = Calibrate {
            output: output.clone(),
            rig: RigSpec::mock(MockConfig::paper(2, 9)),
            options: CalibrationOptions {
                // A real-time default that the mock's pacing must replace.
                pacing: Pacing::RealTime,
                pressure_min_pa: -80e3,
                pressure_max_pa: 140e3,
                step_pa: 20e3,
                step_secs: 1.0,
                sample_at_secs: 0.9,
                rate_hz: 40.0,
                ..CalibrationOptions::default()
            },
        };
        let report = request.run(&mut Context::new(invocation.clone())).unwrap();
        assert_eq!(report.path.as_deref(), Some(output.as_path()));
        let recording = rispa_mcap::read(&report.staircase_path).unwrap();
        let provenance = Provenance::from_record(&recording.metadata["rispa"]);
        assert_eq!(provenance.invocation, invocation);
        assert_eq!(provenance.rate_hz, Some(40.0));
        assert!(
            recording.log.iter().all(|l| l.name != "rispa.timing"),
            "an unpaced run has no timing to report"
        );
        // 12 steps of 40 ticks, then the release and the vent check (phase
        // `release`); a sensor frame per tick, 25 ms apart.
        let staircase = recording
            .sensors
            .iter()
            .filter(|s| s.data.phase.is_none())
            .count();
        assert_eq!(staircase, 12 * 40);
        assert!(recording.sensors.len() > staircase);
        let gaps: Vec<u64> = recording
            .sensors
            .windows(2)
            .map(|w| w[1].timestamp.to_nanos() - w[0].timestamp.to_nanos())
            .collect();
        assert!(
            gaps.iter().all(|&g| g.abs_diff(25_000_000) <= 1),
            "{gaps:?}"
        );
    }
}
