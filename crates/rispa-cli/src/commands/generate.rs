//! `rispa generate`: closed-loop LQR simulation of a scenario, written as MCAP.

use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use rispa_core::control::LqrDesign;
use rispa_core::model::RingModel;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{simulate, SimulationOptions};
use serde_json::json;

use super::{check_output, check_spas, occlusion_flag};
use crate::cli::{CommonArgs, GenerateKind};
use crate::params_file;

/// A file to attach to the output: name, media type, bytes.
type Attachment = (String, String, Vec<u8>);

pub fn run(kind: GenerateKind) -> Result<()> {
    check_spas(kind.common().spas)?;
    let (scenario, common, mut attachments) = scenario_of(kind)?;
    check_output(&common.output)?;
    let (params, params_text) =
        params_file::load(common.params.as_deref(), common.spas, common.seed)?;
    if let Some(text) = params_text {
        attachments.push((
            "params.toml".into(),
            "application/toml".into(),
            text.into_bytes(),
        ));
    }
    let initial_occlusion = common
        .initial_occlusion
        .as_deref()
        .map(|text| occlusion_flag("initial-occlusion", text).map(|o| vec![o; common.spas]))
        .transpose()?;
    let options = SimulationOptions {
        rate_hz: common.rate_hz,
        duration_secs: common.duration_secs,
        initial_occlusion,
        max_step_secs: common.max_step_secs,
    };
    let mut model = RingModel::new(params)?;
    if let Some(path) = &common.calibration {
        let calibration = rispa_hw::calibration::Calibration::load(path)?;
        if calibration.rig.n_channels != common.spas {
            bail!(
                "--calibration {}: it is for the {}, but the ring has {} SPAs (--spas)",
                path.display(),
                calibration.rig,
                common.spas
            );
        }
        model = model
            .with_static_map(calibration.static_map()?)
            .map_err(|e| anyhow::anyhow!("--calibration {}: {e}", path.display()))?;
        attachments.push((
            "calibration.json".into(),
            "application/json".into(),
            serde_json::to_vec_pretty(&calibration)?,
        ));
    }
    let design = LqrDesign::new(&model).context("LQR design failed")?;
    let run = simulate(&model, &design, &scenario, &options)?;

    let start_time_ns = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0);
    let mut metadata = rispa_mcap::metadata::generation_record(
        &model,
        &design,
        &scenario,
        &options,
        &run,
        common.seed,
    )?;
    metadata.insert("start_time_ns".into(), start_time_ns.to_string());
    attachments.push((
        "config.json".into(),
        "application/json".into(),
        serde_json::to_vec_pretty(&json!({
            "scenario": scenario,
            "spas": common.spas,
            "rate_hz": common.rate_hz,
            "duration_secs": common.duration_secs,
            "initial_occlusion": options.initial_occlusion,
            "max_step_secs": common.max_step_secs,
            "seed": common.seed,
            "params_file": common.params.as_ref().map(|p| p.display().to_string()),
            "calibration_file": common.calibration.as_ref().map(|p| p.display().to_string()),
        }))?,
    ));
    let attachment_refs: Vec<(&str, &str, &[u8])> = attachments
        .iter()
        .map(|(name, media_type, data)| (name.as_str(), media_type.as_str(), data.as_slice()))
        .collect();
    let written = rispa_mcap::write_trajectory(
        &common.output,
        &run.trajectory,
        start_time_ns,
        &metadata,
        &attachment_refs,
    )
    .with_context(|| format!("cannot write {}", common.output.display()))?;
    let clamps = run
        .trajectory
        .events
        .iter()
        .filter(|e| {
            e.kind == rispa_core::trajectory::EventKind::Clamp && e.message.starts_with("clamp:")
        })
        .count();
    eprintln!(
        "wrote {} ({} samples at {} Hz, {:.2} s, {} clamp{})",
        written.display(),
        run.trajectory.samples.len(),
        options.rate_hz,
        run.trajectory.duration_secs(),
        clamps,
        if clamps == 1 { "" } else { "s" }
    );
    Ok(())
}

/// The scenario, the common flags and the attachments the scenario brings (the targets table).
fn scenario_of(kind: GenerateKind) -> Result<(Scenario, CommonArgs, Vec<Attachment>)> {
    Ok(match kind {
        GenerateKind::Symmetric { occlusion, common } => (
            Scenario::Symmetric {
                occlusion: occlusion_flag("occlusion", &occlusion)?,
            },
            common,
            Vec::new(),
        ),
        GenerateKind::Asymmetric { occlusion, common } => {
            let occlusions = occlusion
                .split(',')
                .map(|part| occlusion_flag("occlusion", part))
                .collect::<Result<Vec<f64>>>()?;
            if occlusions.len() != common.spas {
                bail!(
                    "--occlusion {occlusion}: gives {} occlusions, the ring has {} SPAs (--spas); give one per SPA",
                    occlusions.len(),
                    common.spas
                );
            }
            (Scenario::Asymmetric { occlusions }, common, Vec::new())
        }
        GenerateKind::Peristaltic {
            amplitude,
            frequency_cpm,
            cycles,
            baseline,
            common,
        } => {
            let scenario = Scenario::Peristaltic {
                amplitude: occlusion_flag("amplitude", &amplitude)?,
                frequency_cpm,
                cycles,
                baseline: occlusion_flag("baseline", &baseline)?,
            };
            scenario
                .validate(common.spas.max(1))
                .map_err(|e| anyhow::anyhow!("{e}"))?;
            (scenario, common, Vec::new())
        }
        GenerateKind::Custom { targets, common } => {
            let text = std::fs::read_to_string(&targets)
                .with_context(|| format!("cannot read targets file {}", targets.display()))?;
            let scenario = Scenario::parse_targets_csv(&text)
                .and_then(|s| s.validate(common.spas).map(|()| s))
                .map_err(|e| anyhow::anyhow!("targets file {}: {e}", targets.display()))?;
            let name = targets
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| "targets.csv".into());
            (
                scenario,
                common,
                vec![(name, "text/csv".into(), text.into_bytes())],
            )
        }
    })
}
