//! `rispa calibrate`: arguments → `CalibrateRequest` → the calibration, and a summary line.

use anyhow::Result;
use rispa_analysis::calibration::ReferenceSource;
use rispa_core::units::kpa_to_pa;
use rispa_hw::pacing::signal_name;
use rispa_lab::staircase::CalibrationOptions;
use rispa_ops::{Calibrate, Status};

use super::{percent, rig, Outcome};
use crate::cli::CalibrateArgs;

pub fn run(args: &CalibrateArgs) -> Result<Outcome> {
    let request = Calibrate {
        output: args.output.clone(),
        rig: rig::spec(&args.rig)?,
        options: CalibrationOptions {
            step_pa: kpa_to_pa(args.step_kpa),
            step_secs: args.step_secs,
            sample_at_secs: args.sample_at_secs,
            direction: args.direction,
            ..CalibrationOptions::default()
        },
    };
    let report = rig::run_live(&request, "calibrate", args.rig.live, |_, _| {})?;
    let staircase = report.staircase_path.display();
    if let Status::Faulted { fault } = &report.status {
        eprintln!(
            "error: calibration stopped: {} (no calibration written; the staircase so far is in {staircase})",
            fault.message
        );
        return Ok(Outcome::Exit(3));
    }
    let Some(calibration) = &report.calibration else {
        let signal = match report.status {
            Status::Interrupted { signal } => signal,
            _ => rispa_hw::pacing::SIGINT,
        };
        eprintln!(
            "interrupted by {}: all valves vented; no calibration fitted; the staircase so far is in {staircase}",
            signal_name(signal),
        );
        return Ok(Outcome::Exit(128 + signal as u8));
    };
    let ranges: Vec<String> = calibration
        .spas
        .iter()
        .map(|s| {
            format!(
                "{:.1}…{}",
                s.occlusion_range.0 * 100.0,
                percent(s.occlusion_range.1, 1)
            )
        })
        .collect();
    eprintln!(
        "wrote {} ({} on the {}, {} steps) and {staircase}: pressure maps interpolate within {} occlusion (RMS, worst SPA), sensor fits within {} (RMS, worst sensor); per SPA -80…140 kPa gives {}",
        args.output.display(),
        match calibration.reference_source {
            ReferenceSource::MockTruth => "reference: the mock's simulated tracker",
            ReferenceSource::External => "reference: external tracker",
        },
        calibration.rig,
        report.steps,
        percent(report.worst_map_rms(), 2),
        percent(report.worst_sensor_rms(), 2),
        ranges.join(", ")
    );
    Ok(Outcome::Success)
}
