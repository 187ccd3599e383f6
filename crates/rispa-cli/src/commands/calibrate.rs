//! `rispa calibrate`: the pressure staircase, the fits, the JSON and the staircase recording.

use anyhow::{bail, Result};
use rispa_core::units::kpa_to_pa;
use rispa_hw::calibration::{calibrate, staircase_path, CalibrationOptions};
use rispa_hw::pacing::signal_name;

use super::{check_output, rig, Outcome};
use crate::cli::CalibrateArgs;

pub fn run(args: &CalibrateArgs) -> Result<Outcome> {
    check_output(&args.output)?;
    let recording = staircase_path(&args.output);
    if recording == args.output {
        bail!(
            "-o {}: give the calibration a .json name; the staircase goes next to it",
            args.output.display()
        );
    }
    let base = CalibrationOptions::default();
    let options = CalibrationOptions {
        step_pa: kpa_to_pa(args.step_kpa),
        step_secs: args.step_secs,
        sample_at_secs: args.sample_at_secs,
        ..base
    };
    let levels = options.levels_pa()?;
    let (mut rig, pacing) = rig::open(&args.rig, 1.0 / options.rate_hz)?;
    let options = CalibrationOptions { pacing, ..options };
    let stop = rig::stop_on_signals()?;
    let per_step = (options.step_secs * options.rate_hz).round().max(1.0) as u64;
    let bar = rig::progress_bar(per_step * levels.len() as u64, "calibrate");
    let mut progress = |done: u64, _total: u64| bar.set_position(done);
    let run = calibrate(
        &mut rig,
        &options,
        &stop,
        Some(&recording),
        Some(&mut progress),
    )?;
    bar.finish_and_clear();
    if let Some(signal) = run.stopped_by {
        eprintln!(
            "interrupted by {}: all valves vented; no calibration fitted; the staircase so far is in {}",
            signal_name(signal),
            recording.display()
        );
        return Ok(Outcome::Exit(128 + signal as u8));
    }
    let Some(calibration) = run.calibration else {
        bail!("the staircase ended without a calibration");
    };
    calibration.save(&args.output)?;
    let worst_spa = calibration
        .spas
        .iter()
        .map(|s| s.interpolation_rms)
        .fold(0.0, f64::max);
    let worst_sensor = calibration
        .sensors
        .iter()
        .map(|s| s.rms_residual)
        .fold(0.0, f64::max);
    let range: Vec<String> = calibration
        .spas
        .iter()
        .map(|s| {
            format!(
                "{:.1}…{:.1} %",
                s.occlusion_range.0 * 100.0,
                s.occlusion_range.1 * 100.0
            )
        })
        .collect();
    eprintln!(
        "wrote {} ({} on the {}, {} steps) and {}: pressure maps interpolate within {:.2} % occlusion (RMS, worst SPA), sensor fits within {:.2} % (RMS, worst sensor); per SPA -80…140 kPa gives {}",
        args.output.display(),
        match calibration.reference_source {
            rispa_hw::calibration::ReferenceSource::MockTruth => "reference: mock truth",
            rispa_hw::calibration::ReferenceSource::External => "reference: external tracker",
        },
        calibration.rig,
        calibration.points.len(),
        recording.display(),
        worst_spa * 100.0,
        worst_sensor * 100.0,
        range.join(", ")
    );
    Ok(Outcome::Success)
}
