//! `rispa replay`: a trajectory on a rig, open or closed loop, repeated, recorded.

use std::collections::BTreeMap;

use anyhow::{bail, Context, Result};
use rispa_hw::analysis::{analyze, AnalysisOptions};
use rispa_hw::calibration::Calibration;
use rispa_hw::pacing::signal_name;
use rispa_hw::replay::{replay, ControlMode, ReplayOptions, ReplayPlan, ReplayStatus};

use super::{check_output, rig, Outcome};
use crate::cli::ReplayArgs;

pub fn run(args: &ReplayArgs) -> Result<Outcome> {
    check_output(&args.output)?;
    if args.output == args.trajectory {
        bail!(
            "-o {} is the trajectory itself: give another output file",
            args.output.display()
        );
    }
    let plan = ReplayPlan::load(&args.trajectory)
        .with_context(|| format!("cannot replay {}", args.trajectory.display()))?;
    let calibration = args
        .calibration
        .as_ref()
        .map(Calibration::load)
        .transpose()?;
    let (mut rig, pacing) = rig::open(&args.rig, 1.0 / plan.rate_hz)?;
    let mut metadata = BTreeMap::new();
    metadata.insert(
        "command_line".to_string(),
        std::env::args().collect::<Vec<_>>().join(" "),
    );
    metadata.insert("seed".to_string(), args.rig.seed.to_string());
    metadata.insert("rig_kind".to_string(), args.rig.rig.clone());
    if let Some(path) = &args.calibration {
        metadata.insert("calibration_file".to_string(), path.display().to_string());
    }
    if !args.rig.faults.is_empty() {
        metadata.insert("injected_faults".to_string(), args.rig.faults.join(","));
    }
    let options = ReplayOptions {
        repeats: args.repeats,
        pacing,
        control: if args.closed_loop {
            ControlMode::ClosedLoop(Default::default())
        } else {
            ControlMode::OpenLoop
        },
        rest_secs: args.rest_secs,
        settle_secs: args.settle_secs,
        metadata,
        ..ReplayOptions::default()
    };
    let stop = rig::stop_on_signals()?;
    let per_repeat = ((args.rest_secs + args.settle_secs) * plan.rate_hz)
        .round()
        .max(0.0) as u64
        + plan.pressure_pa.len() as u64;
    let bar = rig::progress_bar(per_repeat * u64::from(args.repeats.max(1)), "replay");
    let mut progress = |p: rispa_hw::replay::ReplayProgress| {
        bar.set_position(p.done);
        if p.done % 20 == 0 {
            bar.set_message(format!("repeat {}/{}", p.repeat + 1, args.repeats));
        }
    };
    let report = replay(
        &mut rig,
        &plan,
        calibration.as_ref(),
        &args.output,
        &options,
        &stop,
        Some(&mut progress),
    )?;
    bar.finish_and_clear();
    let path = report.path.display();
    match report.status {
        ReplayStatus::Completed => {
            let summary = rispa_mcap::read(&report.path)
                .ok()
                .and_then(|r| analyze(&r, &AnalysisOptions::default()).ok())
                .map(|a| {
                    format!(
                        "; median |final error| {:.2} % over SPAs",
                        a.median_abs_error * 100.0
                    )
                })
                .unwrap_or_default();
            eprintln!(
                "wrote {path}: {} repeats of {} ticks at {} Hz, {}{}{summary} (rispa analyze {path} for the table)",
                report.repeats_completed,
                plan.pressure_pa.len(),
                plan.rate_hz,
                if args.closed_loop { "closed loop" } else { "open loop" },
                if report.faults.is_empty() { String::new() } else { format!(", {} sensor dropouts logged", report.faults.len()) },
            );
            Ok(Outcome::Success)
        }
        ReplayStatus::Interrupted { signal } => {
            eprintln!(
                "interrupted by {}: all valves vented; {path} holds everything recorded so far ({} repeats done)",
                signal_name(signal),
                report.repeats_completed
            );
            Ok(Outcome::Exit(128 + signal as u8))
        }
        ReplayStatus::Faulted(fault) => {
            eprintln!(
                "error: replay stopped: {} (the recording is in {path})",
                fault.message
            );
            Ok(Outcome::Exit(3))
        }
    }
}
