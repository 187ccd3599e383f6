//! `rispa generate`: arguments → `GenerateRequest` → a streamed MCAP file.

use std::ops::ControlFlow;

use anyhow::{Context, Result};
use rispa_analysis::calibration::Calibration;
use rispa_core::generate::{GenerateRequest, ParamsSource, RingSpec};
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{Integrator, SimulationOptions};
use rispa_mcap::{Attachment, Invocation};
use rispa_ops::generate::{generate_file, load_params, load_targets, GenerateInputs};

use super::{occlusion_flag, rig, Outcome};
use crate::cli::{CommonArgs, GenerateKind, IntegratorArg};

pub fn run(kind: GenerateKind) -> Result<Outcome> {
    let common = kind.common();
    let mut attachments = Vec::new();
    let scenario = scenario_of(&kind, &mut attachments)?;
    let request = request(scenario, common, &mut attachments)?;
    let inputs = GenerateInputs {
        invocation: Invocation::cli(),
        attachments,
    };
    let stop = rig::stop_on_signals()?;
    let bar = rig::progress_bar(0, "generate");
    let report = generate_file(&request, &inputs, &common.output, &mut |p| {
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        match stop.requested() {
            Some(_) => ControlFlow::Break(()),
            None => ControlFlow::Continue(()),
        }
    })
    .with_context(|| format!("cannot generate {}", common.output.display()))?;
    bar.finish_and_clear();
    let Some(path) = &report.path else {
        let signal = stop.requested().unwrap_or(rispa_hw::pacing::SIGINT);
        eprintln!(
            "interrupted by {}: nothing written ({} of the samples were done)",
            rispa_hw::pacing::signal_name(signal),
            report.samples
        );
        return Ok(Outcome::Exit(128 + signal as u8));
    };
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

/// The request the flags describe; input files join `attachments`.
fn request(
    scenario: Scenario,
    common: &CommonArgs,
    attachments: &mut Vec<Attachment>,
) -> Result<GenerateRequest> {
    let params = match &common.params {
        Some(path) => {
            let (overrides, file) = load_params(path)?;
            attachments.push(file);
            ParamsSource::Overrides(overrides)
        }
        None => ParamsSource::Defaults,
    };
    let initial_occlusion = common
        .initial_occlusion
        .as_deref()
        .map(|text| occlusion_flag("initial-occlusion", text).map(|o| vec![o; common.spas]))
        .transpose()?;
    let static_map = match &common.calibration {
        Some(path) => {
            let calibration = Calibration::load(path)?;
            attachments.push(Attachment::json("calibration.json", &calibration)?);
            Some(
                calibration
                    .static_map_for(common.spas)
                    .with_context(|| format!("--calibration {}", path.display()))?,
            )
        }
        None => None,
    };
    Ok(GenerateRequest {
        scenario,
        ring: RingSpec {
            spas: Some(common.spas),
            params,
            seed: common.seed,
        },
        simulation: SimulationOptions {
            rate_hz: common.rate_hz,
            duration_secs: common.duration_secs,
            initial_occlusion,
            max_step_secs: common.max_step_secs,
            integrator: match common.integrator {
                IntegratorArg::Auto => Integrator::Auto,
                IntegratorArg::Exact => Integrator::Exact,
                IntegratorArg::Rk4 => Integrator::Rk4,
            },
        },
        static_map,
        allow_overlap: common.allow_overlap,
        controller: super::controller_spec(&common.controller)?.unwrap_or_default(),
    })
}

/// The scenario of the subcommand; a targets file joins `attachments`.
fn scenario_of(kind: &GenerateKind, attachments: &mut Vec<Attachment>) -> Result<Scenario> {
    Ok(match kind {
        GenerateKind::Symmetric { occlusion, .. } => Scenario::Symmetric {
            occlusion: occlusion_flag("occlusion", occlusion)?,
        },
        GenerateKind::Asymmetric { occlusion, .. } => Scenario::Asymmetric {
            occlusions: occlusion
                .split(',')
                .map(|part| occlusion_flag("occlusion", part))
                .collect::<Result<Vec<f64>>>()?,
        },
        GenerateKind::Peristaltic {
            amplitude,
            frequency_cpm,
            cycles,
            baseline,
            ..
        } => Scenario::Peristaltic {
            amplitude: occlusion_flag("amplitude", amplitude)?,
            frequency_cpm: *frequency_cpm,
            cycles: *cycles,
            baseline: occlusion_flag("baseline", baseline)?,
        },
        GenerateKind::Custom { targets, .. } => {
            let (scenario, file) = load_targets(targets)?;
            attachments.push(file);
            scenario
        }
    })
}
