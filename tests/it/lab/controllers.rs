//! The controllers on the mock rig: trajectories made by the SDRE and the
//! finite-horizon LQR, replayed open loop, and every controller in the online
//! closed loop.

use std::path::{Path, PathBuf};

use rispa_analysis::calibration::Calibration;
use rispa_core::controller::ControllerSpec;
use rispa_core::generate::{GenerateRequest, RingSpec};
use rispa_core::scenario::Scenario;
use rispa_core::simulate::SimulationOptions;
use rispa_lab::replay::ControlMode;
use rispa_mcap::Invocation;
use rispa_ops::generate::{generate_trajectory, GenerateInputs};

use crate::lab::replay::{calibration, fast, run};

/// A 5-SPA symmetric step made by `controller`, on the calibrated map when given.
fn trajectory(
    dir: &Path,
    occlusion: f64,
    controller: ControllerSpec,
    calibration: Option<&Calibration>,
    rate_hz: f64,
) -> PathBuf {
    let request = GenerateRequest {
        ring: RingSpec::with_spas(5),
        simulation: SimulationOptions {
            rate_hz,
            ..SimulationOptions::default()
        },
        static_map: calibration.map(|c| c.static_map().unwrap()),
        controller,
        ..GenerateRequest::new(Scenario::Symmetric { occlusion })
    };
    let inputs = GenerateInputs {
        invocation: Invocation::library(),
        attachments: Vec::new(),
    };
    let file = generate_trajectory(&request, &inputs).unwrap();
    let path = dir.join(format!(
        "{}-{occlusion}-{}.mcap",
        controller.name(),
        calibration.is_some()
    ));
    file.write(&path).unwrap();
    path
}

#[test]
fn the_sdre_trajectory_misses_40_percent_by_less_than_the_linear_lqr() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration();
    let error = |controller, map: Option<&Calibration>| {
        let traj = trajectory(dir.path(), 0.4, controller, map, 20.0);
        let (_, a) = run(
            &traj,
            &dir.path().join("o.mcap"),
            Some(cal),
            &fast(10, ControlMode::OpenLoop),
        );
        a.median_abs_error
    };
    let lqr = error(ControllerSpec::Lqr, None);
    let sdre = error(ControllerSpec::Sdre, Some(cal));
    let lqr_cal = error(ControllerSpec::Lqr, Some(cal));
    eprintln!("open-loop 40 %: LQR {lqr}, LQR with the calibration {lqr_cal}, SDRE {sdre}");
    // The SDRE's gain acts in the transient; the final value is the calibrated
    // feed-forward's, so the two calibrated trajectories end alike.
    assert!((sdre - lqr_cal).abs() < 0.01, "{sdre} vs {lqr_cal}");
    assert!(sdre < lqr / 2.0, "SDRE {sdre} vs LQR {lqr}");
    assert!(sdre < 0.02, "SDRE {sdre}");
}

#[test]
fn the_sdre_file_records_its_controller_and_solves_every_tick() {
    let dir = tempfile::tempdir().unwrap();
    let path = trajectory(
        dir.path(),
        0.4,
        ControllerSpec::Sdre,
        Some(calibration()),
        20.0,
    );
    let recording = rispa_mcap::read(&path).unwrap();
    let metadata = &recording.metadata[rispa_mcap::RISPA_METADATA];
    let controller: serde_json::Value = serde_json::from_str(&metadata["controller"]).unwrap();
    assert_eq!(controller["kind"], "sdre");
    assert_eq!(controller["spec"]["kind"], "sdre");
    let stop = recording
        .log
        .iter()
        .find(|l| l.name == "rispa.stop")
        .unwrap();
    assert!(
        stop.message.contains("on 0 of 1005 SPA-ticks"),
        "{}",
        stop.message
    );
}

#[test]
fn every_controller_tracks_the_reference_in_closed_loop_at_100_hz() {
    let dir = tempfile::tempdir().unwrap();
    let cal = calibration();
    for controller in [
        ControllerSpec::Lqr,
        ControllerSpec::FiniteHorizon {
            horizon_secs: 2.0,
            terminal_weight: 100.0,
        },
        ControllerSpec::Sdre,
    ] {
        let traj = trajectory(dir.path(), 0.4, ControllerSpec::Lqr, None, 100.0);
        let mode = ControlMode::from_flags(true, Some(controller)).unwrap();
        let out = dir.path().join(format!("{}.mcap", controller.name()));
        let (report, a) = run(&traj, &out, Some(cal), &fast(10, mode));
        assert_eq!(report.repeats_completed, 10, "{}", controller.name());
        assert!(
            a.median_abs_error < 0.01,
            "{}: {}",
            controller.name(),
            a.median_abs_error
        );
        let recording = rispa_mcap::read(&out).unwrap();
        let fallbacks = recording
            .log
            .iter()
            .filter(|l| l.name.starts_with("rispa.fallback"))
            .count();
        assert_eq!(fallbacks, 0, "{}", controller.name());
        let provenance = &recording.metadata[rispa_mcap::RISPA_METADATA];
        let control: serde_json::Value = serde_json::from_str(&provenance["control"]).unwrap();
        assert_eq!(
            control["controller"]["kind"],
            controller.name().replace('-', "_"),
            "{control}"
        );
    }
}

#[test]
fn a_controller_without_the_closed_loop_is_refused() {
    let err = ControlMode::from_flags(false, Some(ControllerSpec::Sdre))
        .unwrap_err()
        .to_string();
    assert!(err.contains("closed loop only"), "{err}");
    assert_eq!(err.lines().count(), 1);
    assert_eq!(
        ControlMode::from_flags(false, None).unwrap(),
        ControlMode::OpenLoop
    );
}
