//! `rispa generate`: arguments → `rispa_ops::Generate` → a streamed MCAP file.

use anyhow::{Context as _, Result};
use rispa_core::scenario::Scenario;
use rispa_core::simulate::SimulationOptions;
use rispa_ops::{Destination, Generate, InitialOcclusion, ScenarioInput, Status};

use super::{occlusion_flag, rig, Outcome};
use crate::cli::{CommonArgs, GenerateKind};

pub fn run(kind: GenerateKind) -> Result<Outcome> {
    let common = kind.common();
    let request = request(scenario_of(&kind)?, common)?;
    let report = rig::run_with_progress(&request, "generate", |_, _| {})
        .with_context(|| format!("cannot generate {}", common.output.display()))?;
    match (&report.status, &report.path) {
        (Status::Completed, Some(path)) => {
            eprintln!(
                "wrote {} ({} samples at {} Hz, {:.2} s, {} clamp{}; {})",
                path.display(),
                report.samples,
                report.rate_hz,
                report.duration_secs,
                report.clamps,
                if report.clamps == 1 { "" } else { "s" },
                report.integration
            );
            Ok(Outcome::Success)
        }
        (status, _) => {
            let signal = match status {
                Status::Interrupted { signal } => *signal,
                _ => rispa_hw::pacing::SIGINT,
            };
            eprintln!(
                "interrupted by {}: nothing written ({} of the samples were done)",
                rispa_hw::pacing::signal_name(signal),
                report.samples
            );
            Ok(Outcome::Exit(128 + signal as u8))
        }
    }
}

/// The request the flags describe.
fn request(scenario: ScenarioInput, common: &CommonArgs) -> Result<Generate> {
    let initial_occlusion = common
        .initial_occlusion
        .as_deref()
        .map(|text| occlusion_flag("initial-occlusion", text).map(InitialOcclusion::All))
        .transpose()?;
    Ok(Generate {
        scenario,
        spas: common.ring.spas,
        params: common.ring.params_input(),
        seed: common.ring.seed,
        simulation: SimulationOptions {
            rate_hz: common.rate_hz,
            duration_secs: common.duration_secs,
            initial_occlusion: None,
            max_step_secs: common.max_step_secs,
            integrator: common.integrator,
        },
        initial_occlusion,
        calibration: common.calibration.clone(),
        allow_overlap: common.allow_overlap,
        controller: super::controller_spec(&common.controller)?.unwrap_or_default(),
        destination: Destination::File(common.output.clone()),
    })
}

/// The scenario of the subcommand.
fn scenario_of(kind: &GenerateKind) -> Result<ScenarioInput> {
    Ok(match kind {
        GenerateKind::Symmetric { occlusion, .. } => ScenarioInput::Given(Scenario::Symmetric {
            occlusion: occlusion_flag("occlusion", occlusion)?,
        }),
        GenerateKind::Asymmetric { occlusion, .. } => ScenarioInput::Given(Scenario::Asymmetric {
            occlusions: occlusion
                .split(',')
                .map(|part| occlusion_flag("occlusion", part))
                .collect::<Result<Vec<f64>>>()?,
        }),
        GenerateKind::Peristaltic {
            amplitude,
            frequency_cpm,
            cycles,
            baseline,
            ..
        } => ScenarioInput::Given(Scenario::Peristaltic {
            amplitude: occlusion_flag("amplitude", amplitude)?,
            frequency_cpm: *frequency_cpm,
            cycles: *cycles,
            baseline: occlusion_flag("baseline", baseline)?,
        }),
        GenerateKind::Custom { targets, .. } => ScenarioInput::Targets(targets.clone()),
    })
}
