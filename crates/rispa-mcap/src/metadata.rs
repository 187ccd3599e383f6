//! The `rispa` metadata record of a generated trajectory, one definition for
//! the CLI and the Python module.

use std::collections::BTreeMap;

use rispa_core::control::LqrDesign;
use rispa_core::model::RingModel;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{Simulation, SimulationOptions};
use rispa_core::static_map::StaticMap;
use serde_json::json;

/// Tool, version, model parameters, controller (weights, Q, R, gain, poles,
/// CARE residual, sampled spectral radius), scenario, seed, rates, occlusion
/// metric and static map of a generated trajectory. The caller adds what only
/// it knows (`start_time_ns`, `interface`).
///
/// # Errors
/// When a value cannot be serialized to JSON (non-finite numbers).
pub fn generation_record(
    model: &RingModel,
    design: &LqrDesign,
    scenario: &Scenario,
    options: &SimulationOptions,
    run: &Simulation,
    seed: u64,
) -> serde_json::Result<BTreeMap<String, String>> {
    let rows = |m: &nalgebra::DMatrix<f64>| -> Vec<Vec<f64>> {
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
            "q": rows(&design.q),
            "r": rows(&design.r),
            "gain": rows(design.gain()),
            "closed_loop_poles_per_s": design
                .closed_loop_poles()
                .iter()
                .map(|p| [p.re, p.im])
                .collect::<Vec<_>>(),
            "care_relative_residual": design.solution.relative_residual,
            "sampled_spectral_radius": run.sampled_spectral_radius,
        }))?,
    );
    map.insert("scenario".into(), serde_json::to_string(scenario)?);
    map.insert("seed".into(), seed.to_string());
    map.insert("rate_hz".into(), options.rate_hz.to_string());
    map.insert("rk4_step_secs".into(), run.rk4.step_secs.to_string());
    map.insert("occlusion_metric".into(), "radial: q / R0 per SPA".into());
    map.insert(
        "static_map".into(),
        match model.static_map() {
            StaticMap::Linear => "linear (model parameters)".into(),
            StaticMap::Calibrated { .. } => "calibrated per SPA (attached calibration.json)".into(),
        },
    );
    Ok(map)
}
