//! `rispa generate`: closed-loop LQR simulation of a scenario, written as MCAP.

use std::collections::BTreeMap;
use std::time::{SystemTime, UNIX_EPOCH};

use anyhow::{bail, Context, Result};
use rispa_core::control::LqrDesign;
use rispa_core::model::RingModel;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{simulate, Simulation, SimulationOptions};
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
    let metadata = metadata(
        &model,
        &design,
        &scenario,
        &options,
        &run,
        common.seed,
        start_time_ns,
    )?;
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

/// The `rispa` metadata record: tool, model, controller, scenario, seed, start time.
fn metadata(
    model: &RingModel,
    design: &LqrDesign,
    scenario: &Scenario,
    options: &SimulationOptions,
    run: &Simulation,
    seed: u64,
    start_time_ns: u64,
) -> Result<BTreeMap<String, String>> {
    let matrix = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
        m.row_iter()
            .map(|row| row.iter().copied().collect())
            .collect()
    };
    let mut map = BTreeMap::new();
    map.insert("tool".into(), "rispa".into());
    map.insert("tool_version".into(), env!("CARGO_PKG_VERSION").into());
    map.insert("n_spas".into(), model.n_spas().to_string());
    map.insert(
        "model_parameters".into(),
        serde_json::to_string(model.params())?,
    );
    map.insert(
        "controller".into(),
        serde_json::to_string(&json!({
            "kind": "lqr",
            "weights": model.params().weights,
            "q": matrix(&design.q),
            "r": matrix(&design.r),
            "gain": matrix(design.gain()),
            "closed_loop_poles_per_s": design.closed_loop_poles().iter().map(|p| [p.re, p.im]).collect::<Vec<_>>(),
            "care_relative_residual": design.solution.relative_residual,
            "sampled_spectral_radius": run.sampled_spectral_radius,
        }))?,
    );
    map.insert("scenario".into(), serde_json::to_string(scenario)?);
    map.insert("seed".into(), seed.to_string());
    map.insert("start_time_ns".into(), start_time_ns.to_string());
    map.insert("rate_hz".into(), options.rate_hz.to_string());
    map.insert("rk4_step_secs".into(), run.rk4.step_secs.to_string());
    map.insert("occlusion_metric".into(), "radial: q / R0 per SPA".into());
    map.insert(
        "static_map".into(),
        match model.static_map() {
            rispa_core::static_map::StaticMap::Linear => "linear (model parameters)".into(),
            rispa_core::static_map::StaticMap::Calibrated { .. } => {
                "calibrated per SPA (attached calibration.json)".into()
            }
        },
    );
    Ok(map)
}
