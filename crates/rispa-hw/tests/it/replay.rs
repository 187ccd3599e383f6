//! Replay on the mock rig: the paper's experiment, open and closed loop, repeats, faults, exits.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use rispa_core::control::LqrDesign;
use rispa_core::model::RingModel;
use rispa_core::params::RingParams;
use rispa_core::scenario::Scenario;
use rispa_core::simulate::{simulate, SimulationOptions};
use rispa_hw::analysis::{analyze, Analysis, AnalysisOptions};
use rispa_hw::calibration::{calibrate, Calibration, CalibrationOptions};
use rispa_hw::closed_loop::ClosedLoopSettings;
use rispa_hw::pacing::{Pacing, StopRequest};
use rispa_hw::replay::{replay, ControlMode, ReplayOptions, ReplayPlan, ReplayReport};
use rispa_hw::{MockConfig, MockRig, SafeRig, ValveLimits};

pub const SEED: u64 = 7;

pub fn mock(seed: u64) -> SafeRig<MockRig> {
    SafeRig::new(
        MockRig::new(MockConfig::paper(5, seed)).unwrap(),
        ValveLimits::paper(),
    )
}

/// The calibration of the seed-7 mock, made once.
pub fn calibration() -> &'static Calibration {
    static CAL: OnceLock<Calibration> = OnceLock::new();
    CAL.get_or_init(|| {
        let mut rig = mock(SEED);
        let options = CalibrationOptions {
            pacing: Pacing::AsFastAsPossible,
            ..CalibrationOptions::default()
        };
        calibrate(&mut rig, &options, &StopRequest::new(), None, None)
            .unwrap()
            .calibration
            .unwrap()
    })
}

/// A symmetric step trajectory from the linear model (or with the calibrated feed-forward).
pub fn trajectory(dir: &Path, occlusion: f64, calibration: Option<&Calibration>) -> PathBuf {
    let params = RingParams::paper(5).unwrap();
    let mut model = RingModel::new(params).unwrap();
    if let Some(c) = calibration {
        model = model.with_static_map(c.static_map().unwrap()).unwrap();
    }
    let design = LqrDesign::new(&model).unwrap();
    let run = simulate(
        &model,
        &design,
        &Scenario::Symmetric { occlusion },
        &SimulationOptions::default(),
    )
    .unwrap();
    let mut metadata = BTreeMap::new();
    metadata.insert(
        "model_parameters".to_string(),
        serde_json::to_string(model.params()).unwrap(),
    );
    let path = dir.join(format!(
        "sym{occlusion}{}.mcap",
        if calibration.is_some() { "-cal" } else { "" }
    ));
    rispa_mcap::write_trajectory(
        &path,
        &run.trajectory,
        1_700_000_000_000_000_000,
        &metadata,
        &[],
    )
    .unwrap();
    path
}

pub fn fast(repeats: u32, control: ControlMode) -> ReplayOptions {
    ReplayOptions {
        repeats,
        pacing: Pacing::AsFastAsPossible,
        control,
        ..ReplayOptions::default()
    }
}

pub fn run(
    traj: &Path,
    out: &Path,
    calibration: Option<&Calibration>,
    options: &ReplayOptions,
) -> (ReplayReport, Analysis) {
    let mut rig = mock(SEED);
    let plan = ReplayPlan::load(traj).unwrap();
    let report = replay(
        &mut rig,
        &plan,
        calibration,
        out,
        options,
        &StopRequest::new(),
        None,
    )
    .unwrap();
    assert!(rig.is_vented());
    let recording = rispa_mcap::read(out).unwrap();
    (
        report,
        analyze(&recording, &AnalysisOptions::default()).unwrap(),
    )
}

#[test]
fn explore() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration();
    for occ in [0.4, 0.6, 0.8] {
        let lin = trajectory(dir.path(), occ, None);
        let calt = trajectory(dir.path(), occ, Some(cal));
        let (_, a) = run(
            &lin,
            &dir.path().join("a.mcap"),
            Some(cal),
            &fast(3, ControlMode::OpenLoop),
        );
        let (_, b) = run(
            &calt,
            &dir.path().join("b.mcap"),
            Some(cal),
            &fast(3, ControlMode::OpenLoop),
        );
        let (_, c) = run(
            &lin,
            &dir.path().join("c.mcap"),
            Some(cal),
            &fast(3, ControlMode::ClosedLoop(ClosedLoopSettings::default())),
        );
        let (_, d) = run(
            &lin,
            &dir.path().join("d.mcap"),
            None,
            &fast(3, ControlMode::OpenLoop),
        );
        for (name, x) in [
            ("open-linear", &a),
            ("open-cal", &b),
            ("closed", &c),
            ("open-uncal", &d),
        ] {
            eprintln!(
                "{occ} {name}: median |err| {:.4} max {:.4} truth {:?} settle {:?} nonlinear {}",
                x.median_abs_error,
                x.max_abs_error,
                x.truth_median_abs_error,
                x.rows
                    .iter()
                    .map(|r| r.measured.settling_time_secs)
                    .collect::<Vec<_>>(),
                x.nonlinear
            );
        }
    }
}
