//! `rispa replay`: arguments → `rispa_ops::Replay` → the recording, and a summary line.

use anyhow::Result;
use rispa_hw::pacing::signal_name;
use rispa_lab::replay::{ControlMode, Passes};
use rispa_ops::{Replay, Status};

use super::{rig, Outcome};
use crate::cli::ReplayArgs;

pub fn run(args: &ReplayArgs) -> Result<Outcome> {
    let controller = super::controller_spec(&args.controller)?;
    let control = ControlMode::from_flags(args.closed_loop, controller)?;
    let controller_name = controller.unwrap_or_default().name();
    let request = Replay {
        trajectory: args.trajectory.clone(),
        output: args.output.clone(),
        rig: rig::spec(&args.rig)?,
        calibration: args.calibration.clone(),
        passes: Passes {
            repeats: args.repeats,
            control,
            rest_secs: args.rest_secs,
            settle_secs: args.settle_secs,
        },
        spas_from_trajectory: args.rig.spas.is_none(),
    };
    let report = rig::run_live(&request, "replay", args.rig.live, |bar, p| {
        if p.done.is_multiple_of(20) {
            let repeat = p.repeat.unwrap_or(0);
            bar.set_message(format!("repeat {}/{}", repeat + 1, args.repeats));
        }
    })?;
    let path = report.path.display();
    match &report.status {
        Status::Completed => {
            let summary = report
                .median_abs_error
                .map(|e| format!("; median |final error| {:.2} % over SPAs", e * 100.0))
                .unwrap_or_default();
            let dropouts = if report.faults.is_empty() {
                String::new()
            } else {
                format!(", {} sensor dropouts logged", report.faults.len())
            };
            let late = match report.jitter.overruns {
                0 => String::new(),
                n => format!(", {n} late ticks (rispa.timing lines in the log)"),
            };
            let dropouts = dropouts + &late;
            eprintln!(
                "wrote {path}: {} repeats of {} ticks at {} Hz, {}{dropouts}{summary} (rispa analyze {path} for the table)",
                report.repeats_completed,
                report.plan_ticks,
                report.rate_hz,
                if args.closed_loop {
                    format!("closed loop ({controller_name})")
                } else {
                    "open loop".to_string()
                },
            );
            Ok(Outcome::Success)
        }
        Status::Interrupted { signal } => {
            eprintln!(
                "interrupted by {}: all valves vented; {path} holds everything recorded so far ({} repeats done)",
                signal_name(*signal),
                report.repeats_completed
            );
            Ok(Outcome::Exit(128 + *signal as u8))
        }
        Status::Faulted { fault } => {
            eprintln!(
                "error: replay stopped: {} (the recording is in {path})",
                fault.message
            );
            Ok(Outcome::Exit(3))
        }
    }
}
